"""
The receding-horizon tracking problem of ``controller: mpc``, built once, solved many times.

Stage state s = [x, y, phi, theta, v_c, omega_c] (+ [v_a, omega_a] with a drive lag): model (1)
(or a tugger train's, ``core.train``: [x, y, phi, theta_1 ... theta_N] first, the last axle
tracked) with the command (v_c, omega_c) as a state, whose rates (a, alpha) are the decisions.
So the command ramps linearly over each interval, exactly what a drive with acceleration limits
does, |a| <= accel_limit and |alpha| <= angular_accel_limit are plain bounds, and the problem keeps
the banded structure of an optimal-control problem (x_{k+1} = F(x_k, u_k)), which Fatrop and
the SQP/QP solvers exploit. With ``drive_lag`` tau the wheels follow the command as
v_a' = (v_c - v_a) / tau, and model (1) runs on (v_a, omega_a).

Cost: integral |p_K - p_r|^2 dt over the horizon (trapezoid on the RK4 sub-steps), a small
penalty on the rates, and a terminal term on the position error. Constraints: |v_c| <= v_max,
|omega_c| <= omega_max, |phi - theta| (every joint of a train) <= hitch_limit at every node
after the first. The parameters of one solve are the initial stage state and the reference
positions at the sub-steps. Pure CasADi; imported lazily (only ``controller: mpc`` and the
benchmarks need it).
"""

import contextlib
import dataclasses
from dataclasses import dataclass
import hashlib
import math
import os
from pathlib import Path
import shutil
import tempfile
import time
from typing import Any, Callable, Dict, Iterator, Optional, Sequence, Tuple

import numpy as np

from .parameters import CONTROLLER, default, param
from .train import symbolic, Train

#: The solvers measured side by side in ``bench/mpc.py`` (the schema's choices of mpc_solver).
SOLVERS = param('mpc_solver', CONTROLLER).choices


@dataclass(frozen=True)
class MpcSettings:
    """
    What one receding-horizon problem is made of (SI units).

    ``step`` (s): the interval of the decisions, a whole number of control periods ``dt`` (s);
    ``horizon`` (s): their span; ``exact_intervals``: how many first intervals model the
    command held per period exactly (one RK4 step per period; the rest one RK4 step per
    interval); ``rate_weight`` (s^4, on the rates in m/s^2 and rad/s^2): the penalty on the
    command rates beside the position error (m^2 s); ``terminal_weight`` (s): the weight of
    the final position error. The limits as ``ControllerConfig``'s (0 = no rate limit).
    ``train``: a tugger train (its last axle tracked); None = one trailer of ``hitch_length``.
    ``jit``: the solver's functions compiled to C (``compiled_solver``).
    """

    hitch_length: float
    v_max: float
    omega_max: float
    hitch_limit: float
    accel_limit: float = 0.0
    angular_accel_limit: float = 0.0
    drive_lag: float = 0.0
    horizon: float = default('mpc_horizon', CONTROLLER)
    step: float = default('mpc_step', CONTROLLER)
    dt: float = 0.01
    exact_intervals: int = 2
    rate_weight: float = 1e-6
    terminal_weight: float = 0.0
    solver: str = default('mpc_solver', CONTROLLER)
    train: Optional[Train] = None
    jit: bool = False

    @property
    def vehicle(self) -> Train:
        """Return the vehicle: ``train``, or one on-axle trailer of ``hitch_length``."""
        return self.train or Train((self.hitch_length,))

    @property
    def nq(self) -> int:
        """Vehicle state size: 4, or N + 3 with N trailers."""
        return self.vehicle.n + 3

    @property
    def intervals(self) -> int:
        """Count the decision intervals N."""
        return max(2, int(round(self.horizon / self.step)))

    @property
    def holds(self) -> int:
        """Control periods per interval (``step`` / ``dt``, at least 1)."""
        return max(1, int(round(self.step / self.dt)))

    @property
    def nx(self) -> int:
        """Stage state size: the vehicle's and the command (6 for model (1)), + 2 with a lag."""
        return self.nq + (4 if self.drive_lag > 0.0 else 2)


@dataclass(frozen=True)
class MpcSolution:
    """
    One solve: from t0 (s), nodes every ``step``; X (N+1, nx) stages, A (N, 2) rates.

    ``nq``: the vehicle's part of a stage (the command follows it).
    """

    t0: float
    step: float
    X: np.ndarray
    A: np.ndarray
    success: bool
    status: str
    solve_time: float
    iterations: int
    cost: float
    nq: int = 4

    @property
    def t_end(self) -> float:
        """End of the horizon (s)."""
        return self.t0 + self.step * len(self.A)

    def command(self, t: float, dt: float) -> np.ndarray:
        """Return the command [v, omega] to hold over the period dt (s) that starts at t (s)."""
        j = int(math.floor((t - self.t0) / dt + 0.5)) + 1  # periods since t0, this one too
        per = max(1, int(round(self.step / dt)))
        k, i = divmod(j, per)
        n, c = len(self.A), slice(self.nq, self.nq + 2)
        if k >= n:
            return self.X[n, c].copy()
        if j <= 0:
            return self.X[0, c].copy()
        return self.X[k, c] + self.A[k] * (dt * i) if i else self.X[k, c].copy()

    def shifted(self, t0: float) -> Tuple[np.ndarray, np.ndarray]:
        """Return this solution's stages and rates moved to start at t0 (s): a warm start."""
        n = len(self.A)
        ts = t0 + self.step * np.arange(n + 1)
        idx = np.clip((ts - self.t0) / self.step, 0.0, n)
        xs = np.array([np.interp(idx, np.arange(n + 1), self.X[:, i])
                       for i in range(self.X.shape[1])]).T
        ia = np.clip(np.floor(idx[:-1]).astype(int), 0, n - 1)
        return xs, self.A[ia]


def cache_dir() -> Path:
    """Return where compiled problems are kept: $XDG_CACHE_HOME/tractor_trailer_ros/mpc."""
    base = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    return Path(base) / 'tractor_trailer_ros' / 'mpc'


@contextlib.contextmanager
def _in_scratch_directory(parent: Path) -> Iterator[Path]:
    """
    Run the block in a new temporary directory under ``parent`` (removed after), then return.

    CasADi writes its C sources, objects and (loading) an empty jit_tmp*.c into the working
    directory. A node builds and loads at start, before it spins: nothing else here resolves
    relative paths meanwhile.
    """
    with tempfile.TemporaryDirectory(dir=parent) as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            yield Path(tmp)
        finally:
            os.chdir(cwd)


def compiled_solver(settings: MpcSettings, build: Callable[[Dict[str, Any]], Any]) -> Any:
    """
    Return the solver of ``settings`` compiled to C: loaded from the cache, or built and cached.

    ``build(options)`` makes the solver with CasADi's JIT options added (gcc -O1, the binary
    embedded in the solver's serialisation). The cache file is named by the settings and the
    CasADi version; written to a temporary file and renamed, so that a crash or a second
    process never leaves half a file under the name. RuntimeError if gcc is missing.
    """
    import casadi as ca

    # (the limits are the NLP's bounds, not its code: one build serves every value of them)
    code = dataclasses.replace(settings, **dict.fromkeys(MpcProblem.LIMITS, 0.0))
    key = hashlib.sha256(repr((code, ca.__version__)).encode()).hexdigest()[:20]
    path = cache_dir() / f'{settings.solver}-{key}.casadi'
    if path.is_file():
        try:
            with _in_scratch_directory(path.parent):
                return ca.Function.load(str(path))
        except RuntimeError:  # (unreadable: built again below)
            pass
    if shutil.which('gcc') is None:
        raise RuntimeError('mpc_jit needs gcc on the PATH (apt install gcc)')
    path.parent.mkdir(parents=True, exist_ok=True)
    with _in_scratch_directory(path.parent) as tmp:
        solver = build({'jit': True, 'compiler': 'shell', 'jit_serialize': 'embed',
                        'jit_cleanup': False,
                        'jit_options': {'flags': ['-O1'], 'verbose': False, 'cleanup': False}})
        solver.save(path.name)
        os.replace(tmp / path.name, path)
    return solver


class MpcProblem:
    """The NLP of module doc, built once for ``settings``; ``solve`` many times."""

    def __init__(self, settings: MpcSettings, options: Optional[Dict[str, Any]] = None) -> None:
        import casadi as ca

        if settings.solver not in SOLVERS:
            raise ValueError(f'mpc solver {settings.solver!r}: one of {", ".join(SOLVERS)}')
        self.settings = s = settings
        n, m, nx, nq = s.intervals, s.holds, s.nx, s.nq
        self.n, self.m, self.nx, self.nq = n, m, nx, nq
        h = s.dt
        train = s.vehicle
        lag = s.drive_lag
        cmd, act = slice(nq, nq + 2), slice(nq + 2, nq + 4)  # (the command, the wheels)

        x = ca.SX.sym('x', nx)
        a = ca.SX.sym('a', 2)
        zr = ca.SX.sym('zr', 2, m + 1)

        def f(st: Any, uc: Any) -> Any:
            # st: the vehicle [x, y, phi, theta ...] (+ [v_a, omega_a]); uc: the command held
            u = (st[nq], st[nq + 1]) if lag > 0.0 else (uc[0], uc[1])
            rows = symbolic(st, u, train)
            if lag > 0.0:
                rows = ca.vertcat(rows, (uc[0] - st[nq]) / lag, (uc[1] - st[nq + 1]) / lag)
            return rows

        # the command is held for each control period dt and steps by a dt between them,
        # exactly the sequence the law sends (and that a rate limit lets through)
        q = ca.vertcat(x[0:nq], x[act]) if lag > 0.0 else x[0:nq]
        e = q[0:2] - zr[:, 0]
        prev = ca.dot(e, e)
        cost = 0
        for j in range(m):
            uc = x[cmd] + a * (h * (j + 1))
            k1 = f(q, uc)
            k2 = f(q + 0.5 * h * k1, uc)
            k3 = f(q + 0.5 * h * k2, uc)
            k4 = f(q + h * k3, uc)
            q = q + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
            e = q[0:2] - zr[:, j + 1]
            cur = ca.dot(e, e)
            cost = cost + 0.5 * h * (prev + cur)
            prev = cur
        st = ca.vertcat(q[0:nq], x[cmd] + a * s.step, q[nq:nq + 2]) if lag > 0.0 else \
            ca.vertcat(q, x[cmd] + a * s.step)
        cost = cost + s.rate_weight * s.step * ca.dot(a, a)
        step_fn = ca.Function('F', [x, a, zr], [st, cost])

        # beyond the first ``exact_intervals``: one RK4 step per interval, the command ramping
        # linearly (the far horizon only shapes the plan; it is solved again before it counts)
        H = s.step
        zr2 = ca.SX.sym('zr2', 2, 2)
        q = ca.vertcat(x[0:nq], x[act]) if lag > 0.0 else x[0:nq]
        k1 = f(q, x[cmd])
        k2 = f(q + 0.5 * H * k1, x[cmd] + 0.5 * H * a)
        k3 = f(q + 0.5 * H * k2, x[cmd] + 0.5 * H * a)
        k4 = f(q + H * k3, x[cmd] + H * a)
        q = q + (H / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        e0, e1 = x[0:2] - zr2[:, 0], q[0:2] - zr2[:, 1]
        cost2 = 0.5 * H * (ca.dot(e0, e0) + ca.dot(e1, e1)) + s.rate_weight * H * ca.dot(a, a)
        st2 = ca.vertcat(q[0:nq], x[cmd] + a * H, q[nq:nq + 2]) if lag > 0.0 else ca.vertcat(
            q, x[cmd] + a * H)
        coarse_fn = ca.Function('F2', [x, a, zr2], [st2, cost2])
        # where each interval's reference columns start: m + 1 for exact, 2 for coarse ones
        ne = min(n, max(1, int(s.exact_intervals)))
        offsets = [k * H + j * h for k in range(ne) for j in range(m)]
        offsets += [k * H for k in range(ne, n + 1)]
        self._ref_offsets = np.array(offsets)
        col = [k * m for k in range(ne)] + [ne * m + (k - ne) for k in range(ne, n + 1)]

        # decision vector, stage-interleaved as Fatrop wants it: x0 a0 x1 a1 ... xN
        xs = [ca.SX.sym(f'x{k}', nx) for k in range(n + 1)]
        As = [ca.SX.sym(f'a{k}', 2) for k in range(n)]
        p_x0 = ca.SX.sym('x0', nx)
        p_zr = ca.SX.sym('zr', 2, len(offsets))
        w, g = [], []  # (their bounds: ``_set_bounds``, in the same order)
        total = 0
        for k in range(n + 1):
            # per stage, as Fatrop reads the structure: the dynamics gap, then the path rows
            w.append(xs[k])
            if k < n:
                w.append(As[k])
                if k < ne:
                    nxt, c = step_fn(xs[k], As[k], p_zr[:, col[k]:col[k] + m + 1])
                else:
                    nxt, c = coarse_fn(xs[k], As[k], p_zr[:, col[k]:col[k] + 2])
                total = total + c
                g.append(xs[k + 1] - nxt)
            # (then every joint's angle, theta_{i-1} - theta_i)
            g.append(xs[0] - p_x0 if k == 0 else xs[k][2:nq - 1] - xs[k][3:nq])
        e_end = xs[n][0:2] - p_zr[:, col[n]]
        total = total + s.terminal_weight * ca.dot(e_end, e_end)
        self._set_bounds(s)
        nlp = {'x': ca.vertcat(*w), 'p': ca.vertcat(p_x0, ca.vec(p_zr)), 'f': total,
               'g': ca.vertcat(*g)}
        extra = dict(options or {})
        if s.solver == 'fatrop':
            extra.setdefault('equality', [bool(v) for v in self._lbg == self._ubg])
        if s.jit:
            self.solver = compiled_solver(s, lambda opts: self._make(ca, nlp, s.solver,
                                                                     dict(extra, **opts)))
        else:
            self.solver = self._make(ca, nlp, s.solver, extra)
        self._stride = nx + 2
        self._lam_g: Optional[np.ndarray] = None
        self._lam_x: Optional[np.ndarray] = None

    @staticmethod
    def _make(ca: Any, nlp: Dict[str, Any], solver: str, extra: Dict[str, Any]) -> Any:
        common = {'print_time': False, 'error_on_fail': False}
        if solver == 'fatrop':
            opts = dict(common, structure_detection='auto', expand=True,
                        fatrop={'print_level': 0, 'max_iter': 100, 'tol': 1e-6,
                                'mu_init': 1e-2})
            opts['debug'] = False
            name = 'fatrop'
        elif solver == 'ipopt':
            opts = dict(common, expand=True,
                        ipopt={'print_level': 0, 'sb': 'yes', 'max_iter': 100, 'tol': 1e-6,
                               'warm_start_init_point': 'yes', 'mu_init': 1e-2,
                               'warm_start_bound_push': 1e-6, 'warm_start_mult_bound_push': 1e-6})
            name = 'ipopt'
        else:
            rti = solver.startswith('rti')
            opts = dict(common, expand=True, qpsol='qrqp',
                        qpsol_options={'print_iter': False, 'print_header': False,
                                       'error_on_fail': False},
                        print_header=False, print_iteration=False, print_status=False,
                        max_iter=1 if rti else 30, hessian_approximation='exact',
                        convexify_strategy='regularize', convexify_margin=1e-6)
            name = 'sqpmethod'
        opts.update(extra)
        return ca.nlpsol('mpc', name, nlp, opts)

    #: The settings that are only bounds: changed in place by ``update_limits``, no rebuild.
    LIMITS = ('v_max', 'omega_max', 'hitch_limit', 'accel_limit', 'angular_accel_limit')

    def _set_bounds(self, s: MpcSettings) -> None:
        """Variable and constraint bounds of settings ``s`` (the layout of ``__init__``)."""
        n, nx, big = self.n, self.nx, 1e3
        a_lim = [s.accel_limit or big, s.angular_accel_limit or big]
        nq = s.nq
        x_hi = [np.inf] * nq + [s.v_max, s.omega_max] + [np.inf] * (nx - nq - 2)
        lbw, ubw, lbg, ubg = [], [], [], []
        for k in range(n + 1):
            lbw += [-v for v in x_hi]
            ubw += x_hi
            if k < n:
                lbw += [-a_lim[0], -a_lim[1]]
                ubw += a_lim
                lbg += [0.0] * nx
                ubg += [0.0] * nx
            if k == 0:
                lbg += [0.0] * nx
                ubg += [0.0] * nx
            else:
                lbg += [-s.hitch_limit] * (nq - 3)
                ubg += [s.hitch_limit] * (nq - 3)
        self._lbw, self._ubw = np.array(lbw, float), np.array(ubw, float)
        self._lbg, self._ubg = np.array(lbg, float), np.array(ubg, float)

    def update_limits(self, settings: MpcSettings) -> bool:
        """
        Take ``settings`` that differ from this problem's in ``LIMITS`` only; False otherwise.

        The limits are bounds of the NLP, so a ``ros2 param set omega_max`` needs no rebuild.
        """
        same = dataclasses.replace(settings, **{k: getattr(self.settings, k)
                                                for k in self.LIMITS})
        if same != self.settings:
            return False
        self._set_bounds(settings)
        self.settings = settings
        return True

    def reference_times(self, t0: float) -> np.ndarray:
        """Return the times (s) of the reference positions that a solve from t0 (s) takes."""
        return t0 + self._ref_offsets

    def direction_bounds(self, v0: float, direction: float,
                         allowance: float) -> Tuple[np.ndarray, np.ndarray]:
        """
        Return the variable bounds with v against ``direction`` (+1 / -1) within allowance.

        ``allowance`` (m/s) against the plan's direction; from a v0 beyond it, v may come
        back at the drive's acceleration (``accel_limit``), so that the bounds stay feasible.
        """
        lbw, ubw = self._lbw.copy(), self._ubw.copy()
        s = self.settings
        a = s.accel_limit or 1e3
        idx = np.arange(self.n + 1) * self._stride + self.nq  # (v at each node)
        t = np.arange(self.n + 1) * s.step
        if direction > 0.0:
            lbw[idx] = np.maximum(lbw[idx], np.minimum(-allowance, v0 + a * t))
        else:
            ubw[idx] = np.minimum(ubw[idx], np.maximum(allowance, v0 - a * t))
        return lbw, ubw

    def solve(self, t0: float, x0: Sequence[float], zr: np.ndarray,
              warm: Optional[MpcSolution] = None,
              bounds: Optional[Tuple[np.ndarray, np.ndarray]] = None) -> MpcSolution:
        """
        Solve from stage state x0 at t0 (s) along reference positions zr (N m + 1, 2).

        ``warm``: the previous solution, shifted to t0 for the initial guess (and its
        multipliers reused); without it the guess is x0 held, zero rates. ``bounds``: the
        variable bounds for this solve (``direction_bounds``), else the problem's.
        """
        n, nx = self.n, self.nx
        x0 = np.asarray(x0, dtype=float)
        if warm is not None and warm.X.shape == (n + 1, nx):
            xs, As = warm.shifted(t0)
            xs[0] = x0
        else:
            xs, As = np.tile(x0, (n + 1, 1)), np.zeros((n, 2))
            self._lam_g = self._lam_x = None
        w0 = np.concatenate([np.concatenate([xs[k], As[k]]) for k in range(n)] + [xs[n]])
        # (p: x0, then the reference column by column: x_0, y_0, x_1, y_1, ...)
        args = {'x0': w0, 'p': np.concatenate([x0, np.asarray(zr, float).reshape(-1)]),
                'lbx': self._lbw, 'ubx': self._ubw, 'lbg': self._lbg, 'ubg': self._ubg}
        if bounds is not None:
            args['lbx'], args['ubx'] = bounds
        if self._lam_g is not None and warm is not None:
            args.update(lam_g0=self._lam_g, lam_x0=self._lam_x)
        t_start = time.perf_counter()
        out = self.solver(**args)
        elapsed = time.perf_counter() - t_start
        stats = self.solver.stats()
        wopt = np.array(out['x']).ravel()
        ok = bool(stats.get('success', False)) or (
            self.settings.solver.startswith('rti') and np.all(np.isfinite(wopt)))
        ok = ok and bool(np.all(np.isfinite(wopt)))
        if ok:
            self._lam_g = np.array(out['lam_g']).ravel()
            self._lam_x = np.array(out['lam_x']).ravel()
        st = self._stride
        X = np.array([wopt[k * st:k * st + nx] for k in range(n + 1)])
        A = np.array([wopt[k * st + nx:k * st + nx + 2] for k in range(n)])
        return MpcSolution(t0, self.settings.step, X, A, ok, str(stats.get('return_status', '')),
                           elapsed, int(stats.get('iter_count', -1)), float(out['f']), self.nq)
