"""
The exact flat tracker of an on-axle tugger train: N trailers, the last axle tracked (#26).

The last axle midpoint z is the train's flat output (``core.train``); omega first shows in
z^(N+2), and so does the (N + 1)-th derivative of the last axle's speed v_N. The law extends the
state by xi = (v_N, v_N', ..., v_N^(N)) (a chain of integrators with input mu = v_N^(N+1)) and
linearises exactly: from the measured train and xi, truncated Taylor series (``Jet``) of the
train's motion give z^(1 ... N + 1) and z^(N+2) = A + B (mu, omega), affine in the new inputs
(B's columns in closed form, ``omega_gain``); the virtual input w = z_r^(N+2) - sum_j k_j
(z^(j)-z_r^(j)) (N + 2 poles, all at ``train_pole``) is met by solving B (mu, omega) = w - A.
The tractor is commanded v = v_N / prod cos(beta_i) (the hold interval's mean, as ``flat``) and
omega. N = 1 is the ``flat`` law's linearisation. A late step advances xi over the periods it
missed in one call (``catch_up``). The first joint, the one omega drives, is kept within
``hitch_limit`` (``limit_omega``, as ``flat``); every other joint moves with the tractor's speed
only (beta_i' = v g_i(beta), i >= 2), so |v| is held where that joint would pass the limit
within the drive's braking (``limit_speed_for_joints``). The drive: v leads by ``drive_lag``
times its rate, v is rate-limited from the command in force as the drive will (``accel_limit``),
and under that limit the speed extension follows the drive (anti-windup, as ``flat``); omega's
rate limit is left to the drive (the hitch guard plans with it).

Below ``v_eps`` the omega channel's gain, which goes as |v_N|^(N + 1), is floored at its value
at v_eps (the ``flat`` law's regularisation), and with ``low_speed_fade`` omega fades out as
(v_N / v_eps)^2 (as ``flat``: at rest the tractor does not turn on the spot); |v| <= v_max
and the plan's sign clamp v with the same anti-windup as ``flat`` (the extension stops only in
the direction the clamp held).
"""

import dataclasses
import math
from typing import List, Optional, Sequence, Tuple

import numpy as np

from .base import braking_rate, clamp, Command, Controller, ControllerConfig, limit_omega
from ..drive import rate_limit
from ..flatness import FlatState, REST_SPEED
from ..planner import FlatSample, Reference
from ..train import flat_inverse, hitch_angles, Jet, Train


def train_series(q: Sequence[float], xi: Sequence[float], mu: float, omega: float,
                 train: Train) -> Tuple[Jet, Jet]:
    """
    Return the Taylor series of the last axle's (x, y) to order N + 2 about now.

    ``q`` the train's state [x, y, phi, theta_1, ..., theta_N], ``xi`` (v_N, ..., v_N^(N))
    (m/s, m/s^2, ...), ``mu`` = v_N^(N+1) and ``omega`` (rad/s) held: on-axle, v_{i-1} =
    v_i / cos(beta_i), theta_i' = v_{i-1} sin(beta_i) / d_i, phi' = omega.
    """
    n = train.n
    top = n + 2
    speed = Jet.of_derivatives(list(xi) + [mu])  # (order N + 1)
    yaw = Jet([omega] + [0.0] * (top - 1))
    states = [Jet([float(c)]) for c in q]  # x, y, phi, theta_1 ... theta_N (order 0)
    for k in range(top):
        headings = states[2:]
        v = speed.truncated(k)
        rates: List[Jet] = [None] * (n + 1)  # type: ignore[list-item]
        rates[0] = yaw.truncated(k)
        for i in range(n, 0, -1):  # (the last trailer first: v_{i-1} from v_i)
            s, c = (headings[i - 1] - headings[i]).sincos()
            v_prev = v / c
            rates[i] = v_prev * s / train.hitch_lengths[i - 1]
            v = v_prev
        s_n, c_n = headings[n].sincos()
        v_n = speed.truncated(k)
        derivs = [v_n * c_n, v_n * s_n] + rates
        states = [jet.integral(float(q[j])) for j, jet in enumerate(derivs)]
    return states[0], states[1]


def omega_gain(q: Sequence[float], v_n: float, train: Train) -> float:
    """
    Return dz^(N+2)/domega along the last trailer's normal (m/s^(N+2) per rad/s).

    omega first shows in phi' and so in theta_1'', and each joint passes the highest derivative
    on with d theta_i' / d theta_{i-1} = v_i / (d_i cos^2 beta_i) (v_{i-1} = v_i / cos beta_i
    moves with theta_{i-1} too); z^(N+2) holds it as v_N theta_N^(N+1) n(theta_N). Hence v_N
    prod_i v_i / (d_i cos^2 beta_i): what one more ``train_series`` with omega = 1 measures
    (to 1e-8 relative), at a fraction of its cost.
    """
    beta = hitch_angles(q)
    gain, v = v_n, v_n
    for i in range(train.n, 0, -1):  # (the last trailer first: v_{i-1} from v_i)
        c = math.cos(float(beta[i - 1]))
        gain *= v / (train.hitch_lengths[i - 1] * c * c)
        v /= c
    return gain


def joint_rates_per_speed(beta: Sequence[float], train: Train) -> np.ndarray:
    """
    Return g_i with beta_i' = v g_i (i = 2 ... N; 1/m) for the tractor's speed v.

    On-axle: v_i = v prod_{j <= i} cos(beta_j), theta_i' = v_{i-1} sin(beta_i) / d_i, and
    beta_i = theta_{i-1} - theta_i.
    """
    d = train.hitch_lengths
    speed = np.concatenate([[1.0], np.cumprod(np.cos(beta))])  # v_0 / v ... v_N / v
    turn = speed[:-1] * np.sin(beta) / np.asarray(d)  # theta_i' / v, i = 1 ... N
    return turn[:-1] - turn[1:]


def limit_speed_for_joints(v: float, beta: Sequence[float], train: Train,
                           cfg: ControllerConfig) -> Tuple[float, bool]:
    """
    Hold |v| where a joint would pass ``hitch_limit``; return (v, held).

    Joint i >= 2 moves outwards at |v g_i| (``joint_rates_per_speed``); braking at accel_limit
    a in steps of a dt, it travels |g_i| (v^2 / (2 a) + |v| dt / 2) more, plus the lag's
    |v g_i| lag: |v| is held so that this stays within the room to the limit (one period's
    travel without a). Joint 1, which omega turns, is pushed out by v at |v| sin(beta_1) / d_1
    (reversing): |v| is held where omega_max could no longer hold it (the jackknife speed).
    """
    a, dt = cfg.accel_limit, cfg.dt
    allowed = math.inf
    # joint 1: beta_1' = omega + v g_1, omega countering at most omega_max (as it brakes at
    # angular_accel_limit alpha): |v g_1| <= omega_max + what the room to the limit allows
    g_1 = -math.sin(beta[0]) / train.hitch_lengths[0]
    if v * g_1 * beta[0] > 0.0:
        # (less the period's travel the rate-limited speed may still make past omega_max)
        room = cfg.hitch_limit - abs(beta[0]) - max(0.0, abs(v * g_1) - cfg.omega_max) * dt
        alpha = cfg.angular_accel_limit
        rate = room / dt if room > 0.0 else 0.0
        if alpha > 0.0 and room > 0.0:
            rate = min(rate, braking_rate(room, alpha, dt))
        if a > 0.0 and room > 0.0:  # (what omega_max cannot counter shrinks as v brakes)
            rate = min(rate, braking_rate(room, a * abs(g_1), dt))
        allowed = (cfg.omega_max + rate) / abs(g_1)
    g = joint_rates_per_speed(beta, train)
    for beta_i, g_i in zip(beta[1:], g):
        if v * g_i * beta_i <= 0.0 or g_i == 0.0:
            continue  # (this joint straightens, or stands)
        rate = abs(g_i)
        room = cfg.hitch_limit - abs(beta_i) - cfg.drive_lag * abs(v) * rate
        if room <= 0.0:
            allowed = 0.0
            continue
        reach = room / (rate * dt)
        if a > 0.0:  # (the joint's room in speed: room / rate)
            reach = min(reach, braking_rate(room / rate, a, dt))
        allowed = min(allowed, reach)
    if abs(v) <= allowed:
        return v, False
    return math.copysign(allowed, v), True


def _advanced(xi: np.ndarray, mu: float, h: float) -> np.ndarray:
    """Return the chain of integrators xi (xi_k' = xi_{k+1}, the last' = mu) h s later."""
    n = len(xi) - 1
    return np.array([sum(xi[j] * h ** (j - k) / math.factorial(j - k) for j in range(k, n + 1))
                     + mu * h ** (n + 1 - k) / math.factorial(n + 1 - k)
                     for k in range(n + 1)])


def _derivatives(jet: Jet) -> np.ndarray:
    """Return f, f', ..., f^(K) of a series."""
    return np.array([c * math.factorial(k) for k, c in enumerate(jet.c)])


class TrainFlatTracker:
    """The law of the module docstring for ``train`` on ``reference`` (the last axle's)."""

    name = 'flat'

    def __init__(self, config: ControllerConfig, train: Train, reference: Reference,
                 poles: Optional[Sequence[float]] = None) -> None:
        if not train.on_axle:
            raise ValueError('the flat law drives on-axle trains only (an off-axle hitch is not '
                             'flat): use the mpc law')
        self.config, self.train, self.reference = config, train, reference
        n = train.n
        self.set_poles(list(poles) if poles is not None else [config.train_pole] * (n + 2))
        self.xi = np.zeros(n + 1)
        self._omega: Optional[float] = None  # the law's last omega (rad/s), before the hold
        self._omega_sent = 0.0  # the omega in force (rad/s), for the hitch guard
        self._v_sent = 0.0  # the v in force (m/s), for the drive's rate limit
        self._mu = 0.0  # the last step's mu, held over missed periods (``catch_up``)
        self._late = 0.0  # missed time (s) the next step's rate limit allows for

    def set_poles(self, poles: Sequence[float]) -> None:
        """Place the N + 2 error poles (1/s, each < 0); ValueError otherwise."""
        n = self.train.n
        if len(poles) != n + 2 or any(p >= 0.0 for p in poles):
            raise ValueError(f'{n} trailers need {n + 2} poles, all < 0, got {list(poles)!r}')
        self.gains = np.real(np.poly(list(poles)))[1:][::-1]  # k_0 ... k_{N+1}

    def reset(self, t: float, q: Sequence[float], omega_now: float = 0.0) -> None:
        """
        Start (v_N, ...) from the reference's speed and its derivatives at t (s).

        ``omega_now``: the omega in force (rad/s), where the hitch guard's braking starts.
        """
        n = self.train.n
        r = self.reference.derivatives(t, n + 2)
        sign = -1.0 if self.reference.reverse else 1.0
        if math.hypot(*r[1]) >= REST_SPEED:
            dx, dy = Jet.of_derivatives(r[1:, 0]), Jet.of_derivatives(r[1:, 1])
            speed = (dx * dx + dy * dy).sqrt() * sign
        else:  # at rest: v_N along the trailer's heading there (exact on a straight start)
            h = self.reference.rest_heading(t)
            speed = Jet.of_derivatives(r[1:] @ np.array([math.cos(h), math.sin(h)]))
        self.xi = _derivatives(speed)[:n + 1]
        self._omega = None
        self._omega_sent = float(omega_now)
        self._mu, self._late = 0.0, 0.0
        self._v_sent = float(self.xi[0]) / max(float(np.prod(np.cos(hitch_angles(q)))), 1e-3)

    def catch_up(self, elapsed: float) -> None:
        """
        Advance xi over ``elapsed`` s of missed periods at once, the last mu held.

        Exact for that mu (the chain's Taylor series); the next step's rate limit allows for
        the time that passed. One call where stepping through the periods would cost a law
        step each (``core.controllers.base.step_caught_up``).
        """
        self.xi = _advanced(self.xi, self._mu, elapsed)
        self._late += elapsed

    def speed_in_force(self, v: float) -> None:
        """Take v (m/s) as the speed the drive was sent last: where its rate limit starts."""
        self._v_sent = float(v)

    def step(self, t: float, q: Sequence[float]) -> Command:
        """Command (v, omega) for the measured train q at t (s); advance xi by dt."""
        if t > self.reference.duration:
            return Command(0.0, 0.0, finished=True)
        cfg, train, n = self.config, self.train, self.train.n
        top = n + 2
        r = self.reference.derivatives(t, top)
        x0, y0 = train_series(q, self.xi, 0.0, 0.0, train)
        z = np.stack([_derivatives(x0), _derivatives(y0)], axis=1)  # (N + 3, 2)
        a = z[top]
        theta = float(q[-1])
        tangent = np.array([math.cos(theta), math.sin(theta)])
        normal = np.array([-tangent[1], tangent[0]])
        # (mu enters z^(N+2) = (v_N e(theta_N))^(N+1) only as mu e(theta_N): its column is
        # the tangent; omega's is the normal times omega_gain)
        b_omega = omega_gain(q, float(self.xi[0]), train)
        b = np.column_stack([tangent, b_omega * normal])
        w = r[top] - sum(k * (z[j] - r[j]) for j, k in enumerate(self.gains))
        need = w - a
        v_n = float(self.xi[0])
        if abs(v_n) < cfg.v_eps:  # (the gain goes as |v_N|^(N+1): floored at v_eps)
            scale = (cfg.v_eps / max(abs(v_n), 1e-9)) ** (n + 1)
            b_omega = math.copysign(max(abs(b_omega) * scale, 1e-12), b_omega or 1.0)
        omega = float(normal @ need) / b_omega
        mu = float(tangent @ (need - b[:, 1] * omega)) / float(tangent @ b[:, 0])
        if cfg.low_speed_fade and abs(v_n) < cfg.v_eps:
            omega *= (v_n / cfg.v_eps) ** 2  # (at rest the tractor does not turn on the spot)
        # (held for dt, omega is sent as the law's value mid-interval: extrapolated from the
        # last one, as ``flat`` sends v_K's mean; it removes an O(dt) lag the chain amplifies)
        last, self._omega = self._omega, omega
        if last is not None:
            omega += 0.5 * (omega - last)
        v, v_sat, joints_held = self._speed(q, mu)
        # the first joint is the one omega drives (beta_1' = omega - theta_1', theta_1' from
        # the speed sent): held within hitch_limit as ``flat`` holds its one
        beta = hitch_angles(q)
        theta_1_dot = v * math.sin(beta[0]) / train.hitch_lengths[0]
        omega, w_sat, guarded = limit_omega(omega, float(beta[0]), theta_1_dot, cfg,
                                            self._omega_sent)
        self._omega_sent = omega
        return Command(v, omega, v_sat, w_sat, hitch_limited=guarded or joints_held)

    def _speed(self, q: Sequence[float], mu: float) -> Tuple[float, bool, bool]:
        """
        Return the tractor's v (the interval's mean, clamped, joints held) and what held it.

        Advances xi exactly over dt (with the anti-windup).
        """
        cfg, n = self.config, self.train.n
        dt, xi = cfg.dt, self.xi
        cos_all = float(np.prod(np.cos(hitch_angles(q))))
        mean = sum(xi[k] * dt ** k / math.factorial(k + 1) for k in range(n + 1))
        mean += mu * dt ** (n + 1) / math.factorial(n + 2)
        # with a drive lag tau, lead by tau dv/dt so that the wheels realise v (as ``flat``;
        # dv/dt of the tractor from v_N' with the joints as they are)
        lead = cfg.drive_lag * float(xi[1]) / cos_all
        v_wanted = mean / cos_all + lead
        v, v_sat = clamp(v_wanted, cfg.v_max)
        if (v < 0.0) if not self.reference.reverse else (v > 0.0):
            v, v_sat = 0.0, True
        v, joints_held = limit_speed_for_joints(v, hitch_angles(q), self.train, cfg)
        v_sat = v_sat or joints_held
        v_out = rate_limit(v, self._v_sent, cfg.accel_limit, dt + self._late)
        self._late = 0.0
        drive_held = v_out != v
        v, self._v_sent = v_out, v_out
        new = _advanced(xi, mu, dt)
        if v_sat or drive_held:  # (anti-windup: the speed follows what is sent; at a clamp the
            # extension's derivatives stop in the direction it held, as ``flat``)
            new[0] = (v - lead) * cos_all + (new[0] - mean)
        if v_sat:
            held = v_wanted - v
            new[1:] = [0.0 if c * held > 0.0 else c for c in new[1:]]
        self.xi = new
        self._mu = 0.0 if v_sat or drive_held else mu  # (held only where nothing clamps)
        return v, v_sat or drive_held, joints_held


def train_reference_state(law: Controller, train: Train, sample: FlatSample) -> FlatState:
    """
    Return the reference's state at a sample as ``FlatState`` for a train (its last trailer).

    x, y, theta: the last axle and its heading; phi, v, omega: the tractor's from the flat
    inverse (on-axle, in motion); else the single trailer of the last hitch as an estimate.
    """
    base = Controller.reference_state(law, sample)
    if not train.on_axle or math.hypot(*sample.dz) < REST_SPEED:
        return base
    try:
        q, u = flat_inverse(law.reference.derivatives(sample.t, train.n + 2), train,
                            law.reference.reverse)
    except ValueError:
        return base
    return dataclasses.replace(base, theta=float(q[-1]), phi=float(q[2]), v=float(u[0]),
                               omega=float(u[1]))


class TrainController(Controller):
    """A train's law as a ``Controller`` the supervisor runs (plans, hand-overs, the end)."""

    def __init__(self, config: ControllerConfig, reference: Reference) -> None:
        super().__init__(config, reference)
        train = config.train
        if train is None:
            raise ValueError(f'{type(self).__name__} needs a train (hitch_lengths)')
        self.train = train

    def reference_state(self, sample: FlatSample) -> FlatState:
        """Return the train's reference state (``train_reference_state``)."""
        return train_reference_state(self, self.train, sample)


class TrainFlatController(TrainController):
    """``controller: flat`` for an on-axle train (``hitch_lengths``): ``TrainFlatTracker``."""

    name = 'flat'

    def __init__(self, config: ControllerConfig, reference: Reference) -> None:
        super().__init__(config, reference)
        self.law = TrainFlatTracker(config, self.train, reference)

    def reset(self, t: float, q: np.ndarray) -> None:
        """Start at t (s) from q at the reference's speed, from the command in force."""
        self.law.reference = self.reference
        self.law.reset(t, q, float(self.u_sent[1]))
        if any(self.u_sent):
            self.law.speed_in_force(self.u_sent[0])

    def take_over(self, t: float, q: np.ndarray, u: Sequence[float]) -> None:
        """Start at t (s) from q in motion under u = (v, omega): v_N from v, no acceleration."""
        self.start_from(u)
        self.reset(t, q)
        cos_all = float(np.prod(np.cos(hitch_angles(q))))
        self.law.xi = np.zeros_like(self.law.xi)
        self.law.xi[0] = float(u[0]) * cos_all

    def follow_reference(self, reference: Reference) -> None:
        """Track ``reference`` from now on, keeping the extension state."""
        self.reference = self.law.reference = reference

    def follow(self, v: float, beta: Sequence[float]) -> None:
        """
        Track a command another law applied (v in m/s; every hitch angle, rad).

        Keeps v_N warm (v_N = v prod cos(beta_i)), so that a switch to this law is bumpless.
        """
        self.law.xi[0] = v * float(np.prod(np.cos(np.atleast_1d(beta))))
        self.law.speed_in_force(v)

    def catch_up(self, elapsed: float) -> bool:
        """Advance the tracker over ``elapsed`` s of missed periods in one call (True)."""
        self.law.catch_up(elapsed)
        return True

    def reconfigure(self, config: ControllerConfig) -> None:
        """Take new limits and poles at run time (the train is fixed at start)."""
        super().reconfigure(config)
        self.law.config = config
        self.law.set_poles([config.train_pole] * (self.train.n + 2))

    def command(self, q: np.ndarray, sample: FlatSample) -> Command:
        """One period of the tracker at the sample's time (within the drive's rate limits)."""
        cmd = self.law.step(sample.t, q)
        self.u_sent = np.array([cmd.v, cmd.omega])
        return cmd
