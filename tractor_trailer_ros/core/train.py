"""
Tugger trains: a tractor pulling N trailers, each hitched on or behind the previous axle.

The general N-trailer (issue #26: ``controllers.train_flat`` tracks an on-axle train in the
core; the supervisor, the other laws and the nodes still drive model (1)).
State ``q = [x, y, phi, theta_1, ..., theta_N]``: the **last** trailer's axle midpoint (m), the
tractor heading phi and each trailer's heading (rad); input ``u = [v, omega]`` of the tractor
(m/s, rad/s), as model (1). Trailer i has hitch length ``d_i`` (m, its axle to its hitch point)
and hitch offset ``a_i`` (m, that hitch point behind the previous axle; 0 = on-axle). With
theta_0 = phi, v_0 = v, omega_0 = omega and beta_i = theta_{i-1} - theta_i:

    omega_i = (v_{i-1} sin beta_i - a_i omega_{i-1} cos beta_i) / d_i
    v_i     =  v_{i-1} cos beta_i + a_i omega_{i-1} sin beta_i

and the last axle moves at v_N along theta_N. N = 1, a = 0 is model (1).

With every a_i = 0 the train is flat, the last axle midpoint z its flat output (Rouchon,
Fliess, Levine, Martin 1993): theta_N = arg z', P_{i-1} = P_i + d_i (cos theta_i, sin theta_i),
theta_{i-1} = arg P_{i-1}', up to the tractor: v = |P_0'| and omega = theta_0'. ``flat_inverse``
computes it on truncated Taylor series (``Jet``): omega needs z's derivatives up to N + 2.
Off-axle trains are not flat (Michalek): the MPC is the tool there.
"""

from dataclasses import dataclass
import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from .model import check_positive

#: Most trailers a train may have.
MAX_TRAILERS = 5


@dataclass(frozen=True)
class Train:
    """A tractor and N trailers: hitch lengths d_i and offsets a_i (m), tractor first."""

    hitch_lengths: Tuple[float, ...]
    hitch_offsets: Tuple[float, ...] = ()

    def __post_init__(self) -> None:
        d = tuple(check_positive('hitch length', v) for v in self.hitch_lengths)
        if not 1 <= len(d) <= MAX_TRAILERS:
            raise ValueError(f'a train has 1 to {MAX_TRAILERS} trailers, got {len(d)}')
        a = tuple(float(v) for v in self.hitch_offsets) or (0.0,) * len(d)
        if len(a) != len(d):
            raise ValueError(f'{len(d)} hitch lengths need {len(d)} hitch offsets, got {len(a)}')
        for i, off in enumerate(a):
            if not math.isfinite(off) or off < 0.0:
                raise ValueError(f'hitch offset {i + 1} must be finite and >= 0, got {off!r}')
            if i > 0 and off >= d[i - 1]:
                raise ValueError(f'hitch offset {i + 1} ({off} m) must be shorter than trailer '
                                 f'{i}, {d[i - 1]} m')
        object.__setattr__(self, 'hitch_lengths', d)
        object.__setattr__(self, 'hitch_offsets', a)

    @property
    def n(self) -> int:
        """Return the number of trailers."""
        return len(self.hitch_lengths)

    @property
    def on_axle(self) -> bool:
        """Tell whether every hitch is on the previous axle (the train is then flat)."""
        return not any(self.hitch_offsets)


def vehicle_train(hitch_lengths: Sequence[float], hitch_offsets: Sequence[float] = ()
                  ) -> Optional[Train]:
    """
    Return the train of the ``hitch_lengths`` / ``hitch_offsets`` parameters, or None.

    None for model (1): no lengths (one trailer of ``hitch_length``), or one on-axle trailer.
    ValueError naming what is wrong.
    """
    if not hitch_lengths:
        if any(hitch_offsets):
            raise ValueError('hitch_offsets need hitch_lengths (one per trailer)')
        return None
    train = Train(tuple(hitch_lengths), tuple(hitch_offsets))
    return None if train.n == 1 and train.on_axle else train


def joint_names(hitch_joint: str, n: int) -> List[str]:
    """Return the hitch joints' names in joint_states: ``hitch_joint``, or ``<it>_1 ... _N``."""
    return [hitch_joint] if n == 1 else [f'{hitch_joint}_{i}' for i in range(1, n + 1)]


def trailer_frames(trailer_frame_id: str, n: int) -> List[str]:
    """Return the trailers' frames, first to last: ``<it>_1 ... _(N-1)``, then the tracked one."""
    return [f'{trailer_frame_id}_{i}' for i in range(1, n)] + [trailer_frame_id]


def describe(train: Train) -> str:
    """Return the train in a few words, for a log line: '2 trailers, d = 0.5, 0.5 m'."""
    text = (f"{train.n} trailer{'s' if train.n > 1 else ''}, d = "
            + ', '.join(f'{d:g}' for d in train.hitch_lengths) + ' m')
    if not train.on_axle:
        text += ', a = ' + ', '.join(f'{a:g}' for a in train.hitch_offsets) + ' m'
    return text


def chain(q: Sequence[Any], u: Sequence[Any], train: Train, cos: Any = math.cos,
          sin: Any = math.sin) -> Tuple[List[Any], ...]:
    """
    Return the headings, speeds and yaw rates of tractor and trailers (0 ... N) at q, u.

    On floats by default; ``cos``, ``sin`` of CasADi give its expressions (``symbolic``). The
    offset terms are left out of on-axle joints, so that one on-axle trailer is model (1)'s
    expression to the operation.
    """
    headings = [q[2]] + [q[i] for i in range(3, 3 + train.n)]
    v, w = [u[0]], [u[1]]
    for i, (d, a) in enumerate(zip(train.hitch_lengths, train.hitch_offsets), start=1):
        b = headings[i - 1] - headings[i]
        cb, sb = cos(b), sin(b)
        if a:
            w.append((v[-1] * sb - a * w[-1] * cb) / d)
            v.append(v[-1] * cb + a * w[-2] * sb)
        else:
            w.append(v[-1] * sb / d)
            v.append(v[-1] * cb)
    return headings, v, w


def rates(q: Sequence[Any], u: Sequence[Any], train: Train, cos: Any = math.cos,
          sin: Any = math.sin) -> List[Any]:
    """Return dq/dt as a list (floats, or CasADi expressions with its ``cos``, ``sin``)."""
    headings, v, w = chain(q, u, train, cos, sin)
    return [v[-1] * cos(headings[-1]), v[-1] * sin(headings[-1]), w[0], *w[1:]]


def dynamics(q: Sequence[float], u: Sequence[float], train: Train) -> np.ndarray:
    """Right-hand side dq/dt of the train (module docstring) for q (N + 3,) and u (2,)."""
    return np.array(rates([float(c) for c in q], [float(c) for c in u], train))


def symbolic(q: Any, u: Any, train: Train) -> Any:
    """Return dq/dt as a CasADi column for symbolic q (N + 3) and u (2)."""
    import casadi as ca
    return ca.vertcat(*rates(q, u, train, ca.cos, ca.sin))


def _float_rates(x: List[float], v: float, w: float, lengths: Sequence[float],
                 offsets: Sequence[float]) -> List[float]:
    """``rates`` on floats, the same operations in the same order, without its lists."""
    out = [0.0, 0.0, w]
    for i, (d, a) in enumerate(zip(lengths, offsets)):
        b = x[2 + i] - x[3 + i]
        cb, sb = math.cos(b), math.sin(b)
        if a:
            w, v = (v * sb - a * w * cb) / d, v * cb + a * w * sb
        else:
            w, v = v * sb / d, v * cb
        out.append(w)
    out[0], out[1] = v * math.cos(x[-1]), v * math.sin(x[-1])
    return out


def rk4_step(q: np.ndarray, u: Sequence[float], train: Train, dt: float) -> np.ndarray:
    """Advance the train by one classical Runge-Kutta step of ``dt`` s with ``u`` held."""
    x = [float(c) for c in q]  # (on floats: a third of the time of numpy's small arrays)
    v, w = float(u[0]), float(u[1])
    body = (v, w, train.hitch_lengths, train.hitch_offsets)
    k1 = _float_rates(x, *body)
    k2 = _float_rates([a + 0.5 * dt * b for a, b in zip(x, k1)], *body)
    k3 = _float_rates([a + 0.5 * dt * b for a, b in zip(x, k2)], *body)
    k4 = _float_rates([a + dt * b for a, b in zip(x, k3)], *body)
    return np.array([a + dt / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                     for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)])


def axles(q: Sequence[float], train: Train) -> np.ndarray:
    """Return the axle midpoints (N + 1, 2), tractor first (m): P_{i-1} = P_i + d_i e(theta_i)."""
    pts = [np.array([float(q[0]), float(q[1])])]
    thetas = [float(t) for t in q[3:]]
    headings = [float(q[2])] + thetas
    for i in range(train.n, 0, -1):  # (from the last trailer to the tractor)
        th, d, a = headings[i], train.hitch_lengths[i - 1], train.hitch_offsets[i - 1]
        hitch = pts[0] + d * np.array([math.cos(th), math.sin(th)])
        ph = headings[i - 1]
        pts.insert(0, hitch + a * np.array([math.cos(ph), math.sin(ph)]))
    return np.array(pts)


def hitch_angles(q: Sequence[float]) -> np.ndarray:
    """Return beta_1 ... beta_N = theta_{i-1} - theta_i (rad), wrapped to (-pi, pi]."""
    h = np.asarray([q[2], *q[3:]], dtype=float)
    return np.remainder(h[:-1] - h[1:] + math.pi, 2.0 * math.pi) - math.pi


def headings_from_joints(first: float, betas: Sequence[float]) -> List[float]:
    """Return the headings phi, theta_1 ... theta_N (rad) from phi and beta_1 ... beta_N."""
    headings = [float(first)]
    for b in betas:
        headings.append(headings[-1] - float(b))
    return headings


class Jet:
    """
    A truncated Taylor series c_0 + c_1 s + ... + c_K s^K of a signal about t (c_k = f^(k)/k!).

    Arithmetic keeps K; ``derivative`` loses one order. What the flat inverse needs: +, -, *,
    /, sqrt, sin, cos, atan2.
    """

    def __init__(self, coefficients: Sequence[float]) -> None:
        self.c = np.asarray(coefficients, dtype=float)

    @classmethod
    def of_derivatives(cls, values: Sequence[float]) -> 'Jet':
        """Return the jet of f(t), f'(t), ..., f^(K)(t)."""
        return cls([v / math.factorial(k) for k, v in enumerate(values)])

    @property
    def order(self) -> int:
        """Return K."""
        return len(self.c) - 1

    @property
    def value(self) -> float:
        """Return f(t)."""
        return float(self.c[0])

    def _lift(self, other: object) -> 'Jet':
        if isinstance(other, Jet):
            k = min(self.order, other.order)
            return other.truncated(k)
        return Jet(np.concatenate([[float(other)], np.zeros(self.order)]))

    def truncated(self, order: int) -> 'Jet':
        """Return the series to ``order``."""
        return Jet(self.c[:order + 1])

    def __add__(self, other: object) -> 'Jet':
        o = self._lift(other)
        return Jet(self.c[:o.order + 1] + o.c)

    __radd__ = __add__

    def __neg__(self) -> 'Jet':
        return Jet(-self.c)

    def __sub__(self, other: object) -> 'Jet':
        return self + (-self._lift(other))

    def __rsub__(self, other: object) -> 'Jet':
        return (-self) + other

    def __mul__(self, other: object) -> 'Jet':
        if not isinstance(other, Jet):
            return Jet(self.c * float(other))
        o = self._lift(other)
        a = self.c[:o.order + 1]
        return Jet(np.convolve(a, o.c)[:len(a)])

    __rmul__ = __mul__

    def __truediv__(self, other: object) -> 'Jet':
        if not isinstance(other, Jet):
            return Jet(self.c / float(other))
        b = self._lift(other).c
        a = self.c[:len(b)]
        q = np.zeros(len(b))
        for k in range(len(b)):
            q[k] = (a[k] - np.dot(b[1:k + 1], q[k - 1::-1][:k])) / b[0]
        return Jet(q)

    def sqrt(self) -> 'Jet':
        """Return the series of the square root of f (f(t) > 0)."""
        a, s = self.c, np.zeros(len(self.c))
        s[0] = math.sqrt(a[0])
        for k in range(1, len(a)):
            s[k] = (a[k] - np.dot(s[1:k], s[k - 1:0:-1])) / (2.0 * s[0])
        return Jet(s)

    def sincos(self) -> Tuple['Jet', 'Jet']:
        """Return the series of sin(f) and cos(f)."""
        u, n = self.c, len(self.c)
        s, c = np.zeros(n), np.zeros(n)
        s[0], c[0] = math.sin(u[0]), math.cos(u[0])
        j = np.arange(n)
        for k in range(1, n):
            s[k] = np.dot(j[1:k + 1] * u[1:k + 1], c[k - 1::-1][:k]) / k
            c[k] = -np.dot(j[1:k + 1] * u[1:k + 1], s[k - 1::-1][:k]) / k
        return Jet(s), Jet(c)

    def derivative(self) -> 'Jet':
        """Return the series of f' (one order less)."""
        return Jet(self.c[1:] * np.arange(1, len(self.c)))

    def integral(self, value: float) -> 'Jet':
        """Return the series of F with F' = f and F(t) = ``value`` (one order more)."""
        return Jet(np.concatenate([[value], self.c / np.arange(1, len(self.c) + 1)]))


def atan2_jet(y: Jet, x: Jet, branch: float = 0.0) -> Jet:
    """Return the series of atan2(y, x), its value on the 2 pi branch nearest ``branch``."""
    rate = (x * y.derivative() - y * x.derivative()) / (x * x + y * y).truncated(x.order - 1)
    value = math.atan2(y.value, x.value)
    value += 2.0 * math.pi * round((branch - value) / (2.0 * math.pi))
    return rate.integral(value)


def flat_inverse(z: Sequence[Sequence[float]], train: Train, reverse: bool = False
                 ) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return the state q and input (v, omega) of an on-axle train from its flat output.

    ``z``: [x, y] of the last axle and their derivatives, [[x, y], [x', y'], ..., up to order
    N + 2] (m, s). ``reverse``: the train backs up (each axle moves against its heading).
    ValueError for an off-axle train, too few derivatives, or an axle at rest.
    """
    if not train.on_axle:
        raise ValueError('an off-axle train is not flat: no flat inverse (use the mpc law)')
    zz = np.asarray(z, dtype=float)
    if zz.ndim != 2 or zz.shape[1] != 2 or len(zz) < train.n + 3:
        raise ValueError(f'{train.n} trailers need z and its derivatives up to order '
                         f'{train.n + 2}')
    px, py = Jet.of_derivatives(zz[:, 0]), Jet.of_derivatives(zz[:, 1])
    sign = -1.0 if reverse else 1.0
    thetas: List[float] = []
    speed = 0.0
    heading = None
    for i in range(train.n, -1, -1):  # trailer N, ..., trailer 1, then the tractor
        vx, vy = px.derivative(), py.derivative()
        if math.hypot(vx.value, vy.value) < 1e-9:
            raise ValueError('an axle at rest: the flat output gives no heading there')
        heading = atan2_jet(sign * vy, sign * vx, thetas[0] if thetas else 0.0)
        thetas.insert(0, heading.value)
        if i == 0:
            speed = sign * math.hypot(vx.value, vy.value)
            break
        d = train.hitch_lengths[i - 1]
        s, c = heading.sincos()
        px, py = px.truncated(heading.order) + d * c, py.truncated(heading.order) + d * s
    omega = float(heading.derivative().value)
    q = np.array([zz[0, 0], zz[0, 1], thetas[0], *thetas[1:]])
    return q, np.array([speed, omega])


def start_state(q0: Sequence[float], train: Train) -> np.ndarray:
    """Return the train at a model (1) start [x, y, phi, theta]: every trailer along theta."""
    return np.array([float(q0[0]), float(q0[1]), float(q0[2])] + [float(q0[3])] * train.n)


def simulate_train(law: Any, train: Train, q0: Sequence[float], t_end: float,
                   plant_dt: float = 1e-3, drive: Optional[Any] = None) -> Dict[str, Any]:
    """
    Run ``law`` (``step(t, q)``, e.g. ``TrainFlatTracker``) on the ideal train from q0.

    The paper's loop: the law sees the true state, its command is held for its period, RK4 at
    ``plant_dt`` s; ``drive`` (``core.drive.Drive``): the wheels' rate limits and lag, stepped
    at ``plant_dt`` (default: each command realised at once). Returns arrays per control
    period: ``t`` (s), ``q`` (n, N + 3), ``v``, ``omega`` (the commands), ``ref_z`` (n, 2),
    ``error`` (m, the last axle from the reference), ``hitch`` (n, N, rad); and ``J`` (m^2 s),
    the integral of error^2 by the trapezoid on the plant steps (as ``tracking_errors`` and the
    bound of ``core.ocp``).
    """
    dt = law.config.dt
    sub = max(1, int(round(dt / plant_dt)))
    h = dt / sub
    q = np.asarray(q0, dtype=float)
    rows: Dict[str, List[Any]] = {k: [] for k in ('t', 'q', 'v', 'omega', 'ref_z')}
    steps = int(round(t_end / dt))
    sq = []  # error^2 at the plant steps
    for k in range(steps + 1):
        t = k * dt
        v = w = 0.0
        if k < steps:
            cmd = law.step(t, q)
            v, w = cmd.v, cmd.omega
        z = law.reference.sample(t).z
        for key, value in zip(rows, (t, q.copy(), v, w, z)):
            rows[key].append(value)
        sq.append(float((q[0] - z[0]) ** 2 + (q[1] - z[1]) ** 2))
        if k < steps:
            for j in range(sub):
                u = (v, w) if drive is None else drive.advance(v, w, h)
                q = rk4_step(q, u, train, h)
                if j < sub - 1:
                    zj = law.reference.sample(t + (j + 1) * h).z
                    sq.append(float((q[0] - zj[0]) ** 2 + (q[1] - zj[1]) ** 2))
    out = {key: np.array(value) for key, value in rows.items()}
    out['error'] = np.hypot(*(out['q'][:, :2] - out['ref_z']).T)
    out['hitch'] = np.array([hitch_angles(qq) for qq in out['q']])
    e2 = np.array(sq)
    out['J'] = float(h * (e2.sum() - 0.5 * (e2[0] + e2[-1])))
    return out
