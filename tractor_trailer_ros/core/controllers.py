"""
Trailer tracking controllers: the paper's law (eqs 3-8, corrected) and an exact flat tracker.

Both are sampled-data controllers: ``reset`` once, then ``step(t, q, sample)`` every control
period ``dt``; the command is held (zero-order hold) until the next step. Each keeps an internal
dynamic-extension state (the paper integrates v' = lambda_1 xi; the flat tracker integrates
v_K and a), advanced by ``dt`` inside ``step``.
"""

import dataclasses
from dataclasses import dataclass
import math
from typing import Optional, Sequence, Tuple

import numpy as np

from .flatness import flat_to_state, FlatState, REST_SPEED
from .model import check_positive, hitch_angle, paper_printed_rows, r_inverse, wrap_angle
from .planner import FlatSample, Reference

CONTROLLERS = ('paper', 'flat', 'optimal')
#: ControllerConfig fields that are also ROS parameters (same names in config/*.yaml).
PARAMETERS = ('controller', 'hitch_length', 'control_rate', 'omega_max', 'v_max', 'paper_poles',
              'flat_poles', 'hitch_limit', 'v_eps')


@dataclass(frozen=True)
class ControllerConfig:
    """
    Controller settings shared by the core, ``simulate`` and the ROS nodes (SI units).

    ``paper_poles``: the two error poles of eq. (4) (1/s, < 0). ``flat_poles``: the three poles
    of the flat tracker's third-order error dynamics. ``hitch_limit``: the tracker never commands
    |phi - theta| beyond it (rad). ``v_eps``: |v| (paper) or |v_K| (flat) below which the 1/v of
    the omega channel is regularised (m/s).
    """

    controller: str = 'flat'
    hitch_length: float = 0.5
    control_rate: float = 100.0
    omega_max: float = 1.0
    v_max: float = 3.0
    paper_poles: Tuple[float, ...] = (-40.0, -40.0)
    flat_poles: Tuple[float, ...] = (-6.0, -6.0, -6.0)
    hitch_limit: float = math.radians(85.0)
    v_eps: float = 0.05
    initial_speed: Optional[float] = None
    paper_rows: str = 'corrected'

    def __post_init__(self) -> None:
        """Validate every field; raise ValueError naming the offending parameter."""
        if self.controller not in CONTROLLERS:
            raise ValueError(f'controller must be one of {CONTROLLERS}, got {self.controller!r}')
        for name in ('hitch_length', 'control_rate', 'omega_max', 'v_max', 'v_eps'):
            check_positive(name, getattr(self, name))
        if not 0.0 < self.hitch_limit < math.pi / 2:
            raise ValueError(f'hitch_limit must be in (0, pi/2) rad, got {self.hitch_limit!r}')
        for name, n in (('paper_poles', 2), ('flat_poles', 3)):
            poles = tuple(float(p) for p in getattr(self, name))
            if len(poles) != n:
                raise ValueError(f'{name} must have {n} entries, got {len(poles)}')
            if not all(math.isfinite(p) and p < 0.0 for p in poles):
                raise ValueError(f'{name}: every pole must be finite and < 0, got {poles}')
            object.__setattr__(self, name, poles)
        if self.paper_rows not in ('corrected', 'printed'):
            raise ValueError("paper_rows must be 'corrected' or 'printed', "
                             f'got {self.paper_rows!r}')
        if self.initial_speed is not None and not math.isfinite(self.initial_speed):
            raise ValueError('initial_speed must be finite')

    @property
    def dt(self) -> float:
        """Control period (s)."""
        return 1.0 / self.control_rate

    @classmethod
    def from_params(cls, values: dict, **overrides: object) -> 'ControllerConfig':
        """Build from parameter values (unknown keys ignored) and the non-None overrides."""
        kw = {k: values[k] for k in PARAMETERS if k in values}
        kw.update({k: v for k, v in overrides.items() if v is not None})
        for k in ('paper_poles', 'flat_poles'):
            if k in kw:
                kw[k] = tuple(float(p) for p in kw[k])
        return cls(**kw)

    def with_controller(self, controller: str) -> 'ControllerConfig':
        """Return the same settings for another tracking law."""
        return dataclasses.replace(self, controller=controller)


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


def _clamp(value: float, limit: float) -> Tuple[float, bool]:
    if value > limit:
        return limit, True
    if value < -limit:
        return -limit, True
    return value, False


def _limit_omega(omega: float, beta: float, theta_dot: float, cfg: ControllerConfig
                 ) -> Tuple[float, bool, bool]:
    """Stop beta growing past hitch_limit, then saturate |omega| <= omega_max."""
    limited = False
    if (beta >= cfg.hitch_limit and omega > theta_dot) or \
            (beta <= -cfg.hitch_limit and omega < theta_dot):
        omega, limited = theta_dot, True
    omega, sat = _clamp(omega, cfg.omega_max)
    return omega, sat, limited


def _regularised(v: float, eps: float, direction: float) -> float:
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


class Controller:
    """Common interface of the tracking controllers."""

    name = ''

    def __init__(self, config: ControllerConfig, reference: Reference) -> None:
        self.config = config
        self.reference = reference

    def reference_state(self, sample: FlatSample) -> FlatState:
        """Flat inverse of a reference sample, with the heading at rest from the reference."""
        heading = None
        if math.hypot(sample.dz[0], sample.dz[1]) < REST_SPEED:
            heading = self.reference.rest_heading(sample.t)
        return flat_to_state(sample.z, sample.dz, sample.ddz, sample.dddz,
                             self.config.hitch_length, self.reference.reverse, heading)

    def reset(self, t: float, q: np.ndarray) -> None:  # pragma: no cover - interface
        """Initialise the internal state at time t (s) from the measured state q."""
        raise NotImplementedError

    def reconfigure(self, config: ControllerConfig) -> None:
        """Take new gains and limits at run time, keeping the internal (extension) state."""
        if config.controller != self.name:
            raise ValueError(f'cannot turn a {self.name!r} controller into {config.controller!r}')
        self.config = config
        self._gains()

    def _gains(self) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def step(self, t: float, q: np.ndarray, sample: FlatSample) -> Command:
        """
        Command for measured state q and reference sample at time t (s); advance by dt.

        Past the end of the reference the command is zero (``finished``): a flat tracker cannot
        stabilise a point at rest (Brockett), so the vehicle stops where the trajectory ends.
        """
        if sample.t > self.reference.duration:
            return Command(0.0, 0.0, finished=True)
        cmd = self._step(q, sample)
        if not (math.isfinite(cmd.v) and math.isfinite(cmd.omega)):
            return Command(0.0, 0.0, invalid=True)  # never a non-finite command
        return cmd

    def _step(self, q: np.ndarray, sample: FlatSample) -> Command:  # pragma: no cover
        raise NotImplementedError


class PaperController(Controller):
    """
    The paper's law, eqs (3)-(8), with errata 2 and 3 corrected.

    xi = [x_r'', y_r'', th_r''] - K1 ([x', y', th'] - [x_r', y_r', th_r'])
         - K2 ([x, y, th] - [x_r, y_r, th_r]),   K1 = -(p1 + p2), K2 = p1 p2,
    v' = lambda_1 xi (row 1 of R^-1), omega = lambda_3 xi / v (row 3 of R^-1; the paper calls it
    lambda_2). x', y', th' are those of model (1) at the controller's own v.

    Treatment of the singularities (the paper leaves them open, erratum 5):
    the internal v starts at ``initial_speed`` (default: the reference speed v_r(t0), 0 on the
    S-curve); in omega, v is replaced by +-v_eps where |v| < v_eps (the sign of the reference's
    direction at v = 0); |v| <= v_max is enforced on the integrated state (anti-windup) and
    |omega| <= omega_max on the output. ``paper_rows='printed'`` uses the rows as printed,
    for the erratum test only.
    """

    name = 'paper'

    def __init__(self, config: ControllerConfig, reference: Reference) -> None:
        super().__init__(config, reference)
        self._gains()
        self.v = 0.0

    def _gains(self) -> None:
        self.k1, self.k2 = char_poly(self.config.paper_poles)

    def reset(self, t: float, q: np.ndarray) -> None:
        """Set the internal speed to initial_speed, or to the reference's v_r(t)."""
        if self.config.initial_speed is not None:
            self.v = float(self.config.initial_speed)
        else:
            self.v = self.reference_state(self.reference.sample(t)).v

    def _step(self, q: np.ndarray, sample: FlatSample) -> Command:
        """One control period of the corrected law."""
        cfg = self.config
        d = cfg.hitch_length
        x, y, phi, theta = (float(c) for c in q)
        ref = self.reference_state(sample)
        th_dot_r, th_ddot_r = reference_heading_rates(sample)
        beta = phi - theta
        v = self.v
        vel = np.array([v * math.cos(theta) * math.cos(beta),
                        v * math.sin(theta) * math.cos(beta), v * math.sin(beta) / d])
        vel_r = np.array([sample.dz[0], sample.dz[1], th_dot_r])
        err = np.array([x - sample.z[0], y - sample.z[1], wrap_angle(theta - ref.theta)])
        xi = (np.array([sample.ddz[0], sample.ddz[1], th_ddot_r])
              - self.k1 * (vel - vel_r) - self.k2 * err)
        if cfg.paper_rows == 'printed':
            lam1, lam3 = paper_printed_rows(phi, theta, d)
        else:
            rinv = r_inverse(phi, theta, d)
            lam1, lam3 = rinv[0], rinv[2]
        v_dot = float(lam1 @ xi)
        direction = -1.0 if self.reference.reverse else 1.0
        omega = float(lam3 @ xi) / _regularised(v, cfg.v_eps, direction)
        omega, w_sat, limited = _limit_omega(omega, hitch_angle(phi, theta),
                                             v * math.sin(beta) / d, cfg)
        # Mean of v over the hold interval (zero-order-hold compensation, as in FlatTracker).
        v_cmd, v_sat = _clamp(v + 0.5 * v_dot * cfg.dt, cfg.v_max)
        self.v, _ = _clamp(v + v_dot * cfg.dt, cfg.v_max)
        return Command(v_cmd, omega, v_sat, w_sat, limited)


class FlatTracker(Controller):
    """
    Exact flatness-based tracker on z = (x, y): dynamic feedback linearisation (erratum 4).

    Controller states (v_K, a); virtual input w = z_r''' - k2 (z'' - z_r'') - k1 (z' - z_r')
    - k0 (z - z_r), with z', z'' from the measured (phi, theta) and the controller states; then
    j = T.w + v_K^3 tan^2(b) / d^2, omega = v_K tan(b)/d + d cos^2(b) (N.w - 3 v_K a tan(b)/d)
    / v_K^2 (v_K^2 floored at v_eps^2), v = v_K / cos(b). Exact wherever v_K != 0, |b| < pi/2,
    forward and in reverse. (v_K, a) start from the reference's flat inverse at t0 (or from
    ``initial_speed``); |v| <= v_max clamps v_K (anti-windup).
    """

    name = 'flat'

    def __init__(self, config: ControllerConfig, reference: Reference) -> None:
        super().__init__(config, reference)
        self._gains()
        self.v_k = 0.0
        self.a = 0.0

    def _gains(self) -> None:
        self.k2, self.k1, self.k0 = char_poly(self.config.flat_poles)

    def reset(self, t: float, q: np.ndarray) -> None:
        """Initialise (v_K, a) from the reference at t, or v_K from initial_speed."""
        ref = self.reference_state(self.reference.sample(t))
        self.v_k, self.a = ref.v_trailer, ref.accel
        if self.config.initial_speed is not None:
            beta = float(q[2] - q[3])
            self.v_k = float(self.config.initial_speed) * math.cos(beta)
            self.a = 0.0

    def _step(self, q: np.ndarray, sample: FlatSample) -> Command:
        """One control period of the exact tracker."""
        cfg = self.config
        d, dt = cfg.hitch_length, cfg.dt
        x, y, phi, theta = (float(c) for c in q)
        beta = hitch_angle(phi, theta)
        # Keep the linearisation away from the jackknife singularity.
        b_lin = max(-cfg.hitch_limit, min(cfg.hitch_limit, beta))
        tan_b, cb = math.tan(b_lin), math.cos(b_lin)
        ct, st = math.cos(theta), math.sin(theta)
        v_k, a = self.v_k, self.a
        lat = v_k * v_k * tan_b / d
        dz = (v_k * ct, v_k * st)
        ddz = (a * ct - lat * st, a * st + lat * ct)
        w = [sample.dddz[i] - self.k2 * (ddz[i] - sample.ddz[i])
             - self.k1 * (dz[i] - sample.dz[i]) - self.k0 * ((x, y)[i] - sample.z[i])
             for i in range(2)]
        w_t = ct * w[0] + st * w[1]
        w_n = -st * w[0] + ct * w[1]
        jerk = w_t + v_k ** 3 * tan_b ** 2 / (d * d)
        theta_dot = v_k * tan_b / d
        v_k2 = max(v_k * v_k, cfg.v_eps ** 2)
        omega = theta_dot + d * cb * cb * (w_n - 3.0 * v_k * a * tan_b / d) / v_k2
        omega, w_sat, limited = _limit_omega(omega, beta, theta_dot, cfg)
        # Command the mean of v_K over the hold interval, so the zero-order hold moves K as far
        # as the continuous law would (removes an O(dt) along-track lag).
        v_hold = v_k + 0.5 * a * dt + jerk * dt * dt / 6.0
        v_cmd, v_sat = _clamp(v_hold / math.cos(beta), cfg.v_max)
        if v_sat:
            v_k = v_cmd * math.cos(beta)
            if a * v_k > 0.0:
                a = 0.0
            if jerk * v_k > 0.0:
                jerk = 0.0
        self.v_k = v_k + a * dt + 0.5 * jerk * dt * dt
        self.a = a + jerk * dt
        return Command(v_cmd, omega, v_sat, w_sat, limited)


class CommandReplay(Controller):
    """
    Play a command sequence ``commands`` (N, 2) = [v, omega], one row per control period.

    Open loop: how the bound's optimal commands are replayed through ``simulate``.
    """

    name = 'replay'

    def __init__(self, config: ControllerConfig, reference: Reference,
                 commands: np.ndarray) -> None:
        super().__init__(config, reference)
        self.commands = np.asarray(commands, dtype=float)

    def reset(self, t: float, q: np.ndarray) -> None:
        """Nothing to initialise."""

    def _step(self, q: np.ndarray, sample: FlatSample) -> Command:
        k = min(int(round(sample.t / self.config.dt)), len(self.commands) - 1)
        return Command(float(self.commands[k, 0]), float(self.commands[k, 1]))


def make_controller(config: ControllerConfig, reference: Reference) -> Controller:
    """Build the controller named by ``config.controller``."""
    if config.controller == 'paper':
        return PaperController(config, reference)
    if config.controller == 'optimal':
        from .optimal import OptimalPlanController
        return OptimalPlanController(config, reference)
    return FlatTracker(config, reference)
