"""
The tracking optimal-control problem: the lower bound on the tracking error, and its plans.

The bound: minimise J = integral |p_K(t) - p_r(t)|^2 dt over [t0, t_f] subject to model (1),
|omega| <= omega_max, |v| <= v_max, |phi - theta| <= pi/2, from a given initial state, over
every command held constant for one control period (the same zero-order hold the controllers
use). Direct multiple shooting, each interval integrated with the package's RK4 at the plant
step, J by the trapezoid rule on the plant-step grid (exactly as ``tracking_errors`` measures
it); solved with CasADi + IPOPT (imported lazily: only this module needs it). Used by
``bench/limit.py`` for the bound and by ``controllers.optimal`` for its plan; it knows no
controller class (``cfg`` is anything with ``dt``, ``hitch_length``, ``v_max``, ``omega_max``).
"""

from dataclasses import dataclass
import math
import time
from typing import Optional, Protocol

import numpy as np

from .model import rk4_step
from .planner import Reference
from .train import symbolic, Train


class OcpSettings(Protocol):
    """What the OCP needs of a configuration (``ControllerConfig`` has it)."""

    dt: float
    hitch_length: float
    v_max: float
    omega_max: float


@dataclass(frozen=True)
class OcpResult:
    """Solution of the tracking OCP: node times t (N+1,), states X (N+1, nq), inputs U (N, 2)."""

    t: np.ndarray
    X: np.ndarray
    U: np.ndarray
    J: float
    success: bool
    status: str
    solve_time: float
    iterations: int


def solve_tracking_ocp(reference: Reference, q0: np.ndarray, cfg: OcpSettings,
                       t0: float = 0.0, t_end: Optional[float] = None,
                       plant_dt: float = 1e-3, guess_u: Optional[np.ndarray] = None,
                       guess_x: Optional[np.ndarray] = None, max_iter: int = 500,
                       max_cpu_time: float = 120.0, tol: float = 1e-10,
                       beta_max: float = math.pi / 2, u0: Optional[np.ndarray] = None,
                       train: Optional[Train] = None) -> OcpResult:
    """
    Solve the tracking OCP from q0 at t0 (s) to t_end (default: the reference's end).

    Control intervals of cfg.dt, each integrated with ``round(cfg.dt / plant_dt)`` RK4 steps.
    ``guess_u`` (N, 2) and/or ``guess_x`` (N+1, nq) initialise IPOPT. When ``cfg`` has a
    nonzero ``accel_limit`` / ``angular_accel_limit``, consecutive commands differ by at most
    limit * dt (the first from ``u0``, default rest): the drive-limited bound J*_acc.
    ``train``: a tugger train (``core.train``; q0 then [x, y, phi, theta_1 ... theta_N], the
    last axle tracked, every joint within ``beta_max``); default one on-axle trailer of
    ``cfg.hitch_length``, model (1).
    """
    import casadi as ca

    dt = cfg.dt
    m = int(round(dt / plant_dt))
    h = dt / m
    t_end = reference.duration if t_end is None else t_end
    n = int(round((t_end - t0) / dt))
    t_nodes = t0 + dt * np.arange(n + 1)
    sub_t = t0 + h * np.arange(n * m + 1)
    zr = np.array([reference.sample(float(t)).z for t in sub_t])  # (n*m+1, 2)
    train = train or Train((cfg.hitch_length,))
    nq = train.n + 3

    x = ca.SX.sym('x', nq)
    u = ca.SX.sym('u', 2)
    zref = ca.SX.sym('zref', 2, m + 1)

    def f(s: ca.SX) -> ca.SX:
        return symbolic(s, u, train)

    s = x
    cost = 0
    e0 = s[0:2] - zref[:, 0]
    prev = ca.dot(e0, e0)
    for j in range(m):
        k1 = f(s)
        k2 = f(s + 0.5 * h * k1)
        k3 = f(s + 0.5 * h * k2)
        k4 = f(s + h * k3)
        s = s + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        e = s[0:2] - zref[:, j + 1]
        cur = ca.dot(e, e)
        cost = cost + 0.5 * h * (prev + cur)
        prev = cur
    step = ca.Function('step', [x, u, zref], [s, cost]).expand()
    stepn = step.map(n, 'serial')

    opti = ca.Opti()
    X = opti.variable(nq, n + 1)
    U = opti.variable(2, n)
    zr_blocks = np.hstack([zr[k * m:(k + 1) * m + 1].T for k in range(n)])  # (2, n*(m+1))
    xn, cn = stepn(X[:, :n], U, zr_blocks)
    opti.subject_to(X[:, 1:] == xn)
    opti.subject_to(X[:, 0] == np.asarray(q0, dtype=float))
    opti.subject_to(opti.bounded(-cfg.v_max, U[0, :], cfg.v_max))
    opti.subject_to(opti.bounded(-cfg.omega_max, U[1, :], cfg.omega_max))
    for i in range(train.n):  # (every joint: beta_i = theta_{i-1} - theta_i)
        opti.subject_to(opti.bounded(-beta_max, X[2 + i, :] - X[3 + i, :], beta_max))
    # the drive's rate limits on the command sequence (0 = none), from the command in force
    u_prev = np.zeros(2) if u0 is None else np.asarray(u0, dtype=float)
    for i, name in enumerate(('accel_limit', 'angular_accel_limit')):
        lim = float(getattr(cfg, name, 0.0) or 0.0) * dt
        if lim > 0.0:
            du = ca.horzcat(U[i, 0] - u_prev[i], U[i, 1:] - U[i, :-1])
            opti.subject_to(opti.bounded(-lim, du, lim))
    total = ca.sum2(cn)
    opti.minimize(total)
    if guess_u is not None:
        opti.set_initial(U, np.asarray(guess_u, dtype=float).T)
    if guess_x is not None:
        opti.set_initial(X, np.asarray(guess_x, dtype=float).T)
    else:
        opti.set_initial(X, np.tile(np.asarray(q0, dtype=float)[:, None], (1, n + 1)))
    opti.solver('ipopt', {'print_time': False},
                {'max_iter': max_iter, 'tol': tol, 'print_level': 0, 'sb': 'yes',
                 'max_cpu_time': max_cpu_time, 'acceptable_tol': 1e-8})
    t_start = time.perf_counter()
    try:
        sol = opti.solve()
        success = True
        get = sol.value
        stats = sol.stats()
    except RuntimeError:
        success = False
        get = opti.debug.value
        stats = opti.debug.stats()
    elapsed = time.perf_counter() - t_start
    return OcpResult(t_nodes, np.array(get(X)).T.reshape(n + 1, nq),
                     np.array(get(U)).T.reshape(n, 2), float(get(total)),
                     success, str(stats.get('return_status', '')), elapsed,
                     int(stats.get('iter_count', -1)))


def linearise_plan(res: OcpResult, cfg: OcpSettings, plant_dt: float) -> tuple:
    """Jacobians A_k (N, 4, 4), B_k (N, 4, 2) of the one-period map along the plan."""
    m = int(round(cfg.dt / plant_dt))
    h = cfg.dt / m
    d = cfg.hitch_length

    def period(q: np.ndarray, u: np.ndarray) -> np.ndarray:
        for _ in range(m):
            q = rk4_step(q, u, d, h)
        return q

    n = len(res.U)
    a = np.empty((n, 4, 4))
    b = np.empty((n, 4, 2))
    eps = 1e-6
    for k in range(n):
        x, u = res.X[k], res.U[k]
        for i in range(4):
            dx = np.zeros(4)
            dx[i] = eps
            a[k, :, i] = (period(x + dx, u) - period(x - dx, u)) / (2 * eps)
        for i in range(2):
            du = np.zeros(2)
            du[i] = eps
            b[k, :, i] = (period(x, u + du) - period(x, u - du)) / (2 * eps)
    return a, b


def tv_lqr(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Gains K_k (N, 2, 4) of the finite-horizon discrete LQR along (A_k, B_k)."""
    n = len(a)
    p = q.copy()
    k_gain = np.empty((n, 2, 4))
    for k in range(n - 1, -1, -1):
        bt_p = b[k].T @ p
        k_gain[k] = np.linalg.solve(r + bt_p @ b[k], bt_p @ a[k])
        p = q + a[k].T @ p @ (a[k] - b[k] @ k_gain[k])
        p = 0.5 * (p + p.T)
    return k_gain
