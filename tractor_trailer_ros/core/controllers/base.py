"""
Shared types of the tracking laws: their configuration, their command and their base class.

Every law is a sampled-data controller with a lifecycle: optionally ``prepare`` (slow work such
as solving a plan, safe to run in a thread before the start), then ``reset`` once at the start,
then ``step(t, q, sample)`` every control period ``dt``; the command is held (zero-order hold)
until the next step. Laws that keep an internal dynamic-extension state advance it by ``dt``
inside ``step``.
"""

import dataclasses
from dataclasses import dataclass
import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..drive import rate_limit
from ..flatness import flat_to_state, FlatState, REST_SPEED
from ..parameters import CONTROLLER, default, node_params, param
from ..planner import FlatSample, Reference
from ..train import describe, Train, vehicle_train


def _d(name: str) -> Any:
    return default(name, CONTROLLER)


@dataclass(frozen=True)
class ControllerConfig:
    """
    Controller settings shared by the core, ``simulate`` and the ROS nodes (SI units).

    Defaults, ranges and choices come from the parameter schema (``core.parameters``).
    ``paper_poles``: the two error poles of eq. (4) (1/s, < 0). ``flat_poles``: the three poles
    of the flat tracker's third-order error dynamics. ``hitch_limit``: the laws never command
    |phi - theta| beyond it (rad). ``v_eps``: |v| (paper) or |v_K| (flat) below which the 1/v of
    the omega channel is regularised (m/s). ``accel_limit`` (m/s^2), ``angular_accel_limit``
    (rad/s^2), ``drive_lag`` (s): the drive the commands go to (0 = ideal); every law's command
    sequence respects the limits, and its internal states follow what the drive can do.
    ``low_speed_fade``: below v_eps the steering feedback fades out with the speed instead of
    keeping its regularised gain (a tractor at rest does not turn on the spot).
    ``mpc_*``: the receding-horizon law's horizon, re-solve period, decision interval (s),
    solver and whether it is compiled (``controllers.mpc``).
    ``initial_speed``: the law's initial v (m/s; None: the reference's).
    """

    controller: str = _d('controller')
    hitch_length: float = _d('hitch_length')
    hitch_lengths: Tuple[float, ...] = _d('hitch_lengths')
    hitch_offsets: Tuple[float, ...] = _d('hitch_offsets')
    control_rate: float = _d('control_rate')
    omega_max: float = _d('omega_max')
    v_max: float = _d('v_max')
    paper_poles: Tuple[float, ...] = _d('paper_poles')
    flat_poles: Tuple[float, ...] = _d('flat_poles')
    train_pole: float = _d('train_pole')
    hitch_limit: float = _d('hitch_limit')
    v_eps: float = _d('v_eps')
    accel_limit: float = _d('accel_limit')
    angular_accel_limit: float = _d('angular_accel_limit')
    drive_lag: float = _d('drive_lag')
    low_speed_fade: bool = _d('low_speed_fade')
    mpc_horizon: float = _d('mpc_horizon')
    mpc_period: float = _d('mpc_period')
    mpc_step: float = _d('mpc_step')
    mpc_solver: str = _d('mpc_solver')
    mpc_jit: bool = _d('mpc_jit')
    initial_speed: Optional[float] = None

    def __post_init__(self) -> None:
        """Validate every field against the schema; raise ValueError naming a bad one."""
        for name in PARAMETERS:
            object.__setattr__(self, name, param(name, CONTROLLER).check(getattr(self, name)))
        if self.initial_speed is not None and not math.isfinite(self.initial_speed):
            raise ValueError('initial_speed must be finite')
        train = vehicle_train(self.hitch_lengths, self.hitch_offsets)  # (ValueError naming it)
        if self.hitch_lengths:
            train = Train(self.hitch_lengths, self.hitch_offsets)
            # (model (1) itself for one on-axle trailer: every law drives it; for a train, the
            # last trailer's: what the end of a plan and the markers use)
            object.__setattr__(self, 'hitch_length', train.hitch_lengths[-1])
            if train.n == 1 and train.on_axle:
                pass
            elif self.controller in ('paper', 'optimal'):
                raise ValueError(f'the {self.controller} law drives one on-axle trailer, not '
                                 f'this train ({describe(train)}): use controller: '
                                 + ('flat or mpc' if train.on_axle else 'mpc'))
            elif self.controller == 'flat' and not train.on_axle:
                raise ValueError('the flat law drives on-axle trains only, not this one '
                                 f'({describe(train)}: an off-axle hitch is not flat): use '
                                 'controller: mpc')

    @property
    def train(self) -> Optional[Train]:
        """Return the vehicle as a train, or None for model (1) (one on-axle trailer)."""
        return vehicle_train(self.hitch_lengths, self.hitch_offsets)

    @property
    def dt(self) -> float:
        """Control period (s)."""
        return 1.0 / self.control_rate

    @classmethod
    def from_params(cls, values: Dict[str, Any], **overrides: object) -> 'ControllerConfig':
        """Build from parameter values (unknown keys ignored) and the non-None overrides."""
        kw = {k: values[k] for k in PARAMETERS if k in values}
        kw.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**kw)

    def with_controller(self, controller: str) -> 'ControllerConfig':
        """Return the same settings for another tracking law."""
        return dataclasses.replace(self, controller=controller)


#: ControllerConfig fields that are also ROS parameters (same names in config/*.yaml): every
#: field the controller's schema has (``initial_speed`` is the core's own).
PARAMETERS = tuple(f.name for f in dataclasses.fields(ControllerConfig)
                   if f.name in node_params(CONTROLLER))


@dataclass(frozen=True)
class Command:
    """Tractor command: v (m/s, speed of P) and omega (rad/s), with what was limited."""

    v: float
    omega: float
    v_saturated: bool = False
    omega_saturated: bool = False
    hitch_limited: bool = False
    finished: bool = False
    invalid: bool = False

    @property
    def limited(self) -> bool:
        """Tell whether any limit changed the command."""
        return self.v_saturated or self.omega_saturated or self.hitch_limited


def char_poly(poles: Sequence[float]) -> np.ndarray:
    """Gains [k_{n-1}, ..., k_0] of prod (s - p_i) = s^n + k_{n-1} s^{n-1} + ... + k_0."""
    return np.real(np.poly(poles))[1:]


def clamp(value: float, limit: float) -> Tuple[float, bool]:
    """Clamp ``value`` to [-limit, limit]; also tell whether it was clamped."""
    if value > limit:
        return limit, True
    if value < -limit:
        return -limit, True
    return value, False


#: In reverse, |v| is held where the trailer's own swing v sin(beta) / d is at most this
#: fraction of omega_max, so that the tractor can always still catch the hitch.
REVERSE_GUARD = 0.5


def clamp_speed(v: float, beta: float, cfg: ControllerConfig,
                reverse: Optional[bool] = None) -> Tuple[float, bool]:
    """
    Clamp v to [-v_max, v_max] and, in reverse, to what keeps the hitch controllable.

    Backing up, the hitch angle grows by itself at |v sin(beta)| / d; once that exceeds
    omega_max no steering can stop a jackknife. So |v| <= REVERSE_GUARD omega_max d /
    |sin(beta)| when v < 0 (no limit at beta = 0; forward the swing is restoring).
    With ``reverse`` (the plan's direction) v never takes the other sign: a law that falls
    behind or overshoots at low speed waits instead of backing the trailer on a forward plan
    (or pulling it on a reverse one), where a hitch angle diverges unseen by the plan.
    """
    if reverse is not None and (v < 0.0 if not reverse else v > 0.0):
        return clamp_speed(0.0, beta, cfg)[0], True
    v_out, sat = clamp(v, cfg.v_max)
    if v_out < 0.0:
        sb = abs(math.sin(beta))
        if sb > 1e-9:
            v_guard = REVERSE_GUARD * cfg.omega_max * cfg.hitch_length / sb
            if -v_out > v_guard:
                v_out, sat = -v_guard, True
    return v_out, sat


def braking_rate(room: float, accel: float, dt: float) -> float:
    """
    Return the largest rate r (units/s) that braking at ``accel`` (units/s^2) stops in ``room``.

    Discrete: in steps of accel dt per period of dt s, r^2 / (2 accel) + r dt / 2 <= room;
    beyond the room (room < 0) the rate back to it, negative.
    """
    if room > 0.0:
        half = 0.5 * accel * dt
        return math.sqrt(half * half + 2.0 * accel * room) - half
    return -math.sqrt(2.0 * accel * -room)


def limit_omega(omega: float, beta: float, theta_dot: float, cfg: ControllerConfig,
                omega_now: float = 0.0) -> Tuple[float, bool, bool]:
    """
    Keep |beta| within hitch_limit, then saturate |omega| <= omega_max.

    beta' = omega - theta'. With an ideal drive, beta stops at the limit: omega - theta' is held
    below room / dt, so one period cannot step past it.
    With ``angular_accel_limit`` alpha, omega cannot fall back at once: beta would overshoot by
    (omega - theta')^2 / (2 alpha) (and by the lag times the rate); so omega - theta' is held
    below sqrt(2 alpha room), room being what is left to the limit (braking curve; in steps
    of alpha dt a period, r dt / 2 further: r^2 / (2 alpha) + r dt / 2 <= room).
    ``omega_now`` is the omega in force (rad/s).
    """
    limited = False
    alpha = cfg.angular_accel_limit
    for side in (1.0, -1.0):
        b = side * beta
        excess = side * (omega - theta_dot)
        rate_now = max(side * (omega_now - theta_dot), 0.0) if alpha > 0.0 else 0.0
        room = cfg.hitch_limit - b - cfg.drive_lag * rate_now
        allowed = room / cfg.dt  # at most the limit after one period (no overshoot)
        if alpha > 0.0:  # (braking in steps of alpha dt per period: r dt / 2 further)
            allowed = min(allowed, braking_rate(room, alpha, cfg.dt))
        if excess > allowed:
            omega, limited = theta_dot + side * allowed, True
    omega, sat = clamp(omega, cfg.omega_max)
    return omega, sat, limited


def regularised(v: float, eps: float, direction: float) -> float:
    """Push v away from 0 to at least eps in magnitude (sign of v, or direction at v = 0)."""
    if abs(v) >= eps:
        return v
    return math.copysign(eps, v if v != 0.0 else direction)


def reference_heading_rates(sample: FlatSample) -> Tuple[float, float]:
    """
    Return theta_r' and theta_r'' (rad/s, rad/s^2) from z' x z'' (erratum 3's numerator).

    Zero where the reference is at rest.
    """
    dx, dy = sample.dz
    ddx, ddy = sample.ddz
    dddx, dddy = sample.dddz
    s2 = dx * dx + dy * dy
    if s2 < REST_SPEED ** 2:
        return 0.0, 0.0
    cross = dx * ddy - ddx * dy
    theta_dot = cross / s2
    theta_ddot = (dx * dddy - dddx * dy) / s2 - 2.0 * cross * (dx * ddx + dy * ddy) / (s2 * s2)
    return theta_dot, theta_ddot


#: A step that comes this many control periods late or less first steps the law through the
#: periods it missed (its states, and the drive's rate limits, advance with the time that
#: passed); a longer gap is not caught up (its inputs are as old: input_timeout decides).
CATCH_UP = 10


def step_caught_up(law: 'Controller', last: Optional[float], t: float,
                   q: np.ndarray) -> Command:
    """
    Step ``law`` at its time t (s), first through the periods it missed since ``last`` (s).

    A late step (a loaded machine: the node's timer fired k periods late) would advance the
    law's states by one period while k passed, and let the drive's rate limits change the
    command by one period's worth: braking for the end of a plan at a fraction of
    ``accel_limit`` overran the goal (0.1-0.6 m under two busy loops). The missed periods (at
    most ``CATCH_UP``) are stepped with the same measurement q, their commands dropped; a law
    whose step is costly (``catch_up`` True) advances its states over them in one call instead
    (k steps of a train's flat law, 1 ms each, made the next step later still).
    """
    dt = law.config.dt
    if last is not None and 1.5 * dt < t - last <= (CATCH_UP + 1.5) * dt:
        missed_periods = int(round((t - last) / dt)) - 1
        if law.catch_up(missed_periods * dt):
            return law.step(t, q, law.reference.sample(t))
        for k in range(missed_periods, 0, -1):
            tk = t - k * dt
            missed = law.step(tk, q, law.reference.sample(tk))
            if missed.invalid or missed.finished:
                break
    return law.step(t, q, law.reference.sample(t))


class Controller:
    """Common interface and lifecycle of the tracking laws (module docstring)."""

    name = ''
    #: True when ``prepare`` does slow work (seconds) that should run before the start.
    needs_preparation = False
    #: False when the law also runs unprepared (its preparation only gives it a head start).
    preparation_required = True

    def __init__(self, config: ControllerConfig, reference: Reference) -> None:
        self.config = config
        self.reference = reference
        self.prepared = False
        #: The last command sent, [v, omega]: where the drive's rate limits start from.
        self.u_sent = np.zeros(2)

    def start_from(self, u: Sequence[float]) -> None:
        """Tell the law the command in force now (default rest), for the rate limits."""
        self.u_sent = np.array(u, dtype=float)

    def drive_limit(self, v: float, omega: float) -> Tuple[float, float, bool, bool]:
        """
        Rate-limit (v, omega) from the last command as the drive will; remember the result.

        Returns (v, omega, v limited, omega limited); unchanged at zero limits.
        """
        cfg = self.config
        v_out = rate_limit(v, float(self.u_sent[0]), cfg.accel_limit, cfg.dt)
        w_out = rate_limit(omega, float(self.u_sent[1]), cfg.angular_accel_limit, cfg.dt)
        self.u_sent = np.array([v_out, w_out])
        return v_out, w_out, v_out != v, w_out != omega

    def hitch_guard(self, omega: float, v: float, beta: float,
                    config: Optional[ControllerConfig] = None) -> Tuple[float, bool, bool]:
        """
        ``limit_omega`` with the trailer's rate under the speed the drive will really run.

        That is v (m/s) after the drive's rate limit, not the law's internal speed state, which
        after the clamps can differ from it (near the limit, 1 / cos(beta) amplifies that).
        ``config``: the limits to guard (default the law's own).
        """
        cfg = self.config if config is None else config
        v_real = rate_limit(v, float(self.u_sent[0]), cfg.accel_limit, cfg.dt)
        return limit_omega(omega, beta, v_real * math.sin(beta) / cfg.hitch_length, cfg,
                           float(self.u_sent[1]))

    def reference_state(self, sample: FlatSample) -> FlatState:
        """Flat inverse of a reference sample, with the heading at rest from the reference."""
        heading = None
        if math.hypot(sample.dz[0], sample.dz[1]) < REST_SPEED:
            heading = self.reference.rest_heading(sample.t)
        return flat_to_state(sample.z, sample.dz, sample.ddz, sample.dddz,
                             self.config.hitch_length, self.reference.reverse, heading)

    def diagnostics(self) -> Dict[str, str]:
        """Return key values of the law for the node's diagnostics; none here."""
        return {}

    def take_notes(self) -> List[Tuple[bool, str]]:
        """Return and clear the law's run-time events, (is a warning, line); none here."""
        return []

    def prepare(self, t: float, q: np.ndarray) -> None:
        """Do the slow work for a start at t (s) from q, e.g. in a thread; then ``reset``."""
        self.prepared = True

    def reset(self, t: float, q: np.ndarray) -> None:  # pragma: no cover - interface
        """Initialise the internal state at time t (s) from the measured state q."""
        raise NotImplementedError

    #: False for laws whose plan is made once for their reference (``optimal``).
    follows_new_plans = True

    def take_over(self, t: float, q: np.ndarray, u: Sequence[float]) -> None:
        """
        Start at t (s) from q with the vehicle in motion under command u = (v, omega).

        A law that takes over from another plan (or law) starts from what the drive does, not
        from its reference's speed, so the command goes on without a step.
        """
        self.reset(t, q)
        self.start_from(u)

    def follow_reference(self, reference: Reference) -> None:
        """Track ``reference`` from now on, keeping the internal state (joined in motion)."""
        self.reference = reference

    def reconfigure(self, config: ControllerConfig) -> None:
        """Take new gains and limits at run time, keeping the internal (extension) state."""
        if config.controller != self.name:
            raise ValueError(f'cannot turn a {self.name!r} controller into {config.controller!r}')
        self.config = config
        self._gains()

    def _gains(self) -> None:
        """Recompute gains from ``self.config`` (laws with gains override it)."""

    def catch_up(self, elapsed: float) -> bool:
        """
        Advance the law's states over ``elapsed`` s of missed periods; False: not done here.

        The default leaves it to ``step_caught_up``, which steps the law through them.
        """
        return False

    def step(self, t: float, q: np.ndarray, sample: FlatSample) -> Command:
        """
        Command for measured state q and reference sample at time t (s); advance by dt.

        Past the end of the reference the command is zero (``finished``): a flat tracker cannot
        stabilise a point at rest (Brockett), so the vehicle stops where the trajectory ends.
        A non-finite result is never returned: it becomes a zero command flagged ``invalid``.
        """
        if sample.t > self.reference.duration:
            return Command(0.0, 0.0, finished=True)
        try:
            with np.errstate(all='ignore'):  # a non-finite result is handled below, quietly
                cmd = self.command(q, sample)
            if math.isfinite(cmd.v) and math.isfinite(cmd.omega):
                return cmd
        except (OverflowError, ZeroDivisionError, ValueError):
            pass
        # never a non-finite command; and internal states that went non-finite start afresh
        # from the reference, so the next step can succeed
        self.u_sent = np.zeros(2)
        try:
            self.reset(sample.t, q)
        except (OverflowError, ZeroDivisionError, ValueError):
            pass
        return Command(0.0, 0.0, invalid=True)

    def command(self, q: np.ndarray, sample: FlatSample) -> Command:  # pragma: no cover
        """One control period of the law itself (no end-of-plan or finiteness guard)."""
        raise NotImplementedError
