"""
Closed-loop simulation: sampled controller (zero-order hold) on the RK4-integrated plant.

``simulate(controller, q0)`` is the ideal loop: the law sees the true state, its command acts
at once. With ``plant`` (a :class:`PlantConfig`: drive limits, lag, noise, delay, hitch
mismatch) and/or ``goal`` it runs the loop a robot runs: plant -> measurements -> the
controller node's estimator and supervisor (safety rules, the goal approach) -> the drive.
"""

from dataclasses import dataclass
import math
from typing import Callable, Dict, Optional, Tuple

import numpy as np

from .controllers import Controller
from .estimation import HITCH, StateEstimator, TRACTOR, TRAILER
from .goal import GoalConfig
from .metrics import TrackingSeries
from .model import check_positive, dynamics, hitch_angle, rk4_step
from .parameters import CONTROLLER, default
from .planner import Reference
from .plant import Drive, Plant, PlantConfig
from .replan import PlanQueue
from .supervisor import SafetyLimits, Supervisor
from .train import hitch_angles, rk4_step as train_rk4_step, start_state

#: A re-planner for ``simulate``: (t, the plan running) -> (new plan, its start) or None.
Planner = Callable[[float, Reference], Optional[Tuple[Reference, float]]]


@dataclass(frozen=True)
class Outcome:
    """
    How a supervised run ended: the supervisor's last status, and what the vehicle did.

    ``goal_error`` (m): K to the plan's last point when the run ends; ``max_hitch_angle``
    (rad): the largest true |phi - theta|; ``jackknifed``: it reached ``jackknife_limit``;
    ``goal_reached``: the supervisor reported it; ``non_finite_commands``: as counted;
    ``plan_switches``: with a ``planner``, how the new plans were taken (``PlanQueue.counts``);
    ``max_hitch_angles`` (rad): the largest true |beta_i| of each joint (a train's; one for
    model (1)), ``max_hitch_angle`` the largest of them.
    """

    status: str
    level: int
    goal_error: float
    goal_reached: bool
    max_hitch_angle: float
    jackknifed: bool
    non_finite_commands: int
    plan_switches: Optional[Dict[str, int]] = None
    max_hitch_angles: Tuple[float, ...] = ()


@dataclass(frozen=True)
class SimResult:
    """
    Time series of a closed-loop run, sampled every plant step.

    t (n,) s; q (n, 4) = [x, y, phi, theta] (a train's (n, N + 3), ``core.train``); v, omega
    (n,) the command held at each sample; ref_z (n, 2) m; ref_v_trailer, ref_v (n,) m/s the
    reference trailer and tractor speeds; saturated (n,) bool, True where the command was
    limited.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    ref_z: np.ndarray
    ref_v_trailer: np.ndarray
    ref_v: np.ndarray
    saturated: np.ndarray
    outcome: Optional[Outcome] = None

    def series(self) -> TrackingSeries:
        """Return the run as a TrackingSeries for the metrics."""
        cos_all = np.prod(np.cos(np.diff(-self.q[:, 2:], axis=1)), axis=1)
        return TrackingSeries(self.t, self.q[:, 0], self.q[:, 1], self.ref_z[:, 0],
                              self.ref_z[:, 1], self.v * cos_all, self.ref_v_trailer,
                              self.v, self.ref_v)


def _substeps(control_dt: float, control_rate: float, plant_dt: float) -> int:
    ratio = control_dt / plant_dt
    sub = int(round(ratio))
    if sub < 1 or abs(ratio - sub) > 1e-9 * ratio:
        raise ValueError(f'control_rate {control_rate} Hz: the control period must be a '
                         f'whole number of plant steps of {plant_dt} s')
    return sub


def simulate(controller: Controller, q0: np.ndarray, t_end: Optional[float] = None,
             plant_dt: float = 1e-3, plant: Optional[PlantConfig] = None,
             goal: Optional[GoalConfig] = None, filter_time_constant: float = 0.0,
             limits: SafetyLimits = SafetyLimits(), fit_plan: bool = False,
             plan_late: float = 0.0,
             late_start_tolerance: float = default('late_start_tolerance', CONTROLLER),
             planner: Optional['Planner'] = None) -> SimResult:
    """
    Run ``controller`` against model (1) from ``q0`` over [0, t_end] s.

    A train (``config.hitch_lengths``): against the train, from q0 of N + 3 coordinates, or
    from a model (1) start [x, y, phi, theta] with every trailer along theta.

    The controller runs every 1/control_rate s (which must be a whole number of plant steps)
    and its command is held in between; the plant is RK4-integrated at ``plant_dt`` s.
    ``t_end`` defaults to the reference's duration. With ``plant`` or ``goal`` the run is
    supervised (module docstring; ``filter_time_constant``, ``limits`` and ``fit_plan`` as the
    node's parameters), ``t_end`` defaults to the end of the goal approach, and ``outcome`` is set.
    ``plan_late`` (s, supervised only) hands the plan over that long after its start, as a plan
    that reached the node late; the supervisor then starts it on arrival or not
    (``late_start_tolerance``, the node's parameter). ``t`` is always the run's own clock.
    A ``core.routes.Route`` as the controller's reference always runs supervised: segment by
    segment, each with its own direction.
    ``planner`` (supervised) is asked every control period, with the run's time t (s) and the
    plan running then, for a new plan: ``(plan, start)`` (start in s of the run's clock) or
    None; new plans are handed over as the node does (``core.replan.PlanQueue``): a robot stack
    that re-plans.
    """
    cfg = controller.config
    plant_dt = check_positive('plant_dt', plant_dt)
    if cfg.train is not None and len(q0) == 4:  # (a model (1) start: the carts in line)
        q0 = start_state(q0, cfg.train)
    sub = _substeps(cfg.dt, cfg.control_rate, plant_dt)
    if (plant is not None or goal is not None or planner is not None
            or getattr(controller.reference, 'segments', None)):
        # (a route runs segment by segment: in the supervisor)
        return _supervised(controller, q0, t_end, plant_dt, sub, plant or PlantConfig(),
                           goal or GoalConfig(tolerance=0.0), filter_time_constant, limits,
                           fit_plan, _non_negative('plan_late', plan_late),
                           late_start_tolerance, planner)
    reference = controller.reference
    t_end = reference.duration if t_end is None else check_positive('t_end', t_end)
    n = int(math.floor(t_end / plant_dt + 1e-9)) + 1
    d = cfg.hitch_length
    t = np.arange(n) * plant_dt
    train = cfg.train
    q = np.empty((n, 4 if train is None else train.n + 3))
    v = np.empty(n)
    omega = np.empty(n)
    ref_z = np.empty((n, 2))
    ref_vk = np.empty(n)
    ref_v = np.empty(n)
    sat = np.zeros(n, dtype=bool)
    state = np.asarray(q0, dtype=float).copy()
    controller.reset(0.0, state)
    u = np.zeros(2)
    limited = False
    for k in range(n):
        tk = t[k]
        sample = reference.sample(tk)
        if k % sub == 0:
            cmd = controller.step(tk, state, sample)
            u = np.array([cmd.v, cmd.omega])
            limited = cmd.limited
        rs = controller.reference_state(sample)
        q[k], v[k], omega[k], ref_z[k] = state, u[0], u[1], sample.z
        ref_vk[k], ref_v[k], sat[k] = rs.v_trailer, rs.v, limited
        if k + 1 < n:
            state = (rk4_step(state, u, d, plant_dt) if train is None
                     else train_rk4_step(state, u, train, plant_dt))
    return SimResult(t, q, v, omega, ref_z, ref_vk, ref_v, sat)


def _non_negative(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f'{name} must be a finite number >= 0, got {value!r}')
    return value


def _supervised(controller: Controller, q0: np.ndarray, t_end: Optional[float],
                plant_dt: float, sub: int, plant_cfg: PlantConfig, goal: GoalConfig,
                filter_time_constant: float, limits: SafetyLimits, fit_plan: bool,
                plan_late: float, late_start_tolerance: float,
                planner: Optional['Planner'] = None) -> SimResult:
    """Run the loop of a robot: plant, sensors, estimator, supervisor (see ``simulate``)."""
    cfg = controller.config
    reference = controller.reference
    train = cfg.train
    plant = Plant(q0, cfg.hitch_length, plant_cfg, train)
    est = StateEstimator(cfg.hitch_length, max_prediction=limits.input_timeout,
                         drive=Drive.from_config(cfg),
                         filter_time_constant=filter_time_constant, train=train)
    sup = Supervisor(cfg, limits, est.required, goal=goal, fit_plan=fit_plan,
                     late_start_tolerance=late_start_tolerance)
    sup.set_plan(reference, controller)
    reference = sup.reference  # (stretched to fit the limits with fit_plan)
    queue = PlanQueue(sup)
    queue.start = sup.late_start(plan_late) - plan_late  # (the plan's start on the run's clock)
    settle = 1.0
    if t_end is None:
        t_end = reference.duration + (goal.timeout + settle if goal.tolerance > 0 else 0.0)
    n = int(math.floor(check_positive('t_end', t_end) / plant_dt + 1e-9)) + 1
    t = np.arange(n) * plant_dt
    q = np.empty((n, len(plant.q)))
    cmd = np.zeros((n, 2))
    ref_z = np.empty((n, 2))
    ref_vk = np.empty(n)
    ref_v = np.empty(n)
    sat = np.zeros(n, dtype=bool)
    u = np.zeros(2)
    limited = False
    stop_at = math.inf
    k = 0
    for k in range(n):
        tk = float(t[k])
        if k % sub == 0 and planner is not None:
            offer = planner(tk, sup.reference)
            if offer is not None:
                queue.offer(offer[0], offer[1], tk, tk)
        tp = queue.plan_time(tk, tk)  # plan time
        reference = sup.reference
        if k % sub == 0:
            for m in plant.measure(tk):
                est.update(TRAILER, m.trailer, m.stamp)
                est.update(TRACTOR, m.tractor, m.stamp)
                est.update(HITCH, m.hitches or (m.hitch,), m.stamp)
                for name in est.required:
                    sup.received_input(name, tk)
            qm = est.state(tk)
            law = sup.controller
            if law.needs_preparation and not law.prepared and qm is not None:
                # from the first measurement (with odom_delay it comes after the start): sim
                # time stands still while the law prepares, as if it had been ready
                law.prepare(tp, qm)
            decision = sup.decide(tk, tp, qm)
            queue.settle()
            tp = queue.plan_time(tk, tk)
            u = np.array([decision.v, decision.omega])
            est.applied(u[0], u[1], tk)
            limited = decision.command is not None and decision.command.limited
            st = decision.status.message
            if stop_at == math.inf and tp > reference.duration and (
                    st.startswith('goal') or st == 'finished'):
                stop_at = tk + settle
        sample = reference.sample(tp)
        if train is None or k % sub == 0:  # (a train's flat inverse: at the control steps)
            rs = (reference.state(tp, cfg.hitch_length) if sup.route is not None
                  else sup.controller.reference_state(sample))
        q[k], cmd[k], ref_z[k] = plant.q, plant.drive.actual, sample.z
        ref_vk[k], ref_v[k], sat[k] = rs.v_trailer, rs.v, limited
        if tk >= stop_at:
            break
        if k + 1 < n:
            plant.advance(u, plant_dt)
    m = k + 1
    joints = (np.abs([hitch_angle(p[2], p[3]) for p in q[:m]])[:, None] if train is None
              else np.abs([hitch_angles(p) for p in q[:m]]))
    beta = joints.max(axis=1)
    st = sup.status
    goal_xy = reference.sample(reference.duration).z
    outcome = Outcome(st.message, int(st.level), float(np.hypot(*(q[m - 1, :2] - goal_xy))),
                      st.message.startswith('goal reached'), float(beta.max()),
                      bool(beta.max() >= limits.jackknife_limit or sup.counts['jackknifes']),
                      sup.counts['non_finite_commands'],
                      dict(queue.counts) if planner is not None else None,
                      tuple(float(b) for b in joints.max(axis=0)))
    return SimResult(t[:m], q[:m], cmd[:m, 0], cmd[:m, 1], ref_z[:m], ref_vk[:m], ref_v[:m],
                     sat[:m], outcome)


def replay_feedforward(reference: Reference, d: float, q0: np.ndarray, t_end: float,
                       dt: float = 1e-3) -> Tuple[np.ndarray, np.ndarray]:
    """
    Open-loop replay of the flat feedforward (v_r(t), omega_r(t)) from ``q0``.

    RK4 with the input evaluated at each stage's time (no hold), so the result measures the
    flat inverse itself. Returns (t (n,), q (n, 4)).
    """
    n = int(math.floor(t_end / dt + 1e-9)) + 1
    t = np.arange(n) * dt
    q = np.empty((n, 4))
    q[0] = q0

    def u_at(tt: float) -> np.ndarray:
        s = reference.state(tt, d)
        return np.array([s.v, s.omega])

    for k in range(n - 1):
        tk, qk = t[k], q[k]
        k1 = dynamics(qk, u_at(tk), d)
        um = u_at(tk + 0.5 * dt)
        k2 = dynamics(qk + 0.5 * dt * k1, um, d)
        k3 = dynamics(qk + 0.5 * dt * k2, um, d)
        k4 = dynamics(qk + dt * k3, u_at(tk + dt), d)
        q[k + 1] = qk + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return t, q
