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
from typing import Any, Dict, Optional, Sequence, Tuple

import numpy as np

from ..flatness import flat_to_state, FlatState, REST_SPEED
from ..parameters import CONTROLLER, default, param
from ..planner import FlatSample, Reference

#: ControllerConfig fields that are also ROS parameters (same names in config/*.yaml).
PARAMETERS = ('controller', 'hitch_length', 'control_rate', 'omega_max', 'v_max', 'paper_poles',
              'flat_poles', 'hitch_limit', 'v_eps')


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
    the omega channel is regularised (m/s). ``initial_speed``: the law's initial v (m/s; None:
    the reference's).
    """

    controller: str = _d('controller')
    hitch_length: float = _d('hitch_length')
    control_rate: float = _d('control_rate')
    omega_max: float = _d('omega_max')
    v_max: float = _d('v_max')
    paper_poles: Tuple[float, ...] = _d('paper_poles')
    flat_poles: Tuple[float, ...] = _d('flat_poles')
    hitch_limit: float = _d('hitch_limit')
    v_eps: float = _d('v_eps')
    initial_speed: Optional[float] = None

    def __post_init__(self) -> None:
        """Validate every field against the schema; raise ValueError naming a bad one."""
        for name in PARAMETERS:
            object.__setattr__(self, name, param(name, CONTROLLER).check(getattr(self, name)))
        if self.initial_speed is not None and not math.isfinite(self.initial_speed):
            raise ValueError('initial_speed must be finite')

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


def limit_omega(omega: float, beta: float, theta_dot: float, cfg: ControllerConfig
                ) -> Tuple[float, bool, bool]:
    """Stop beta growing past hitch_limit, then saturate |omega| <= omega_max."""
    limited = False
    if (beta >= cfg.hitch_limit and omega > theta_dot) or \
            (beta <= -cfg.hitch_limit and omega < theta_dot):
        omega, limited = theta_dot, True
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


class Controller:
    """Common interface and lifecycle of the tracking laws (module docstring)."""

    name = ''
    #: True when ``prepare`` does slow work (seconds) that should run before the start.
    needs_preparation = False

    def __init__(self, config: ControllerConfig, reference: Reference) -> None:
        self.config = config
        self.reference = reference
        self.prepared = False

    def reference_state(self, sample: FlatSample) -> FlatState:
        """Flat inverse of a reference sample, with the heading at rest from the reference."""
        heading = None
        if math.hypot(sample.dz[0], sample.dz[1]) < REST_SPEED:
            heading = self.reference.rest_heading(sample.t)
        return flat_to_state(sample.z, sample.dz, sample.ddz, sample.dddz,
                             self.config.hitch_length, self.reference.reverse, heading)

    def prepare(self, t: float, q: np.ndarray) -> None:
        """Do the slow work for a start at t (s) from q, e.g. in a thread; then ``reset``."""
        self.prepared = True

    def reset(self, t: float, q: np.ndarray) -> None:  # pragma: no cover - interface
        """Initialise the internal state at time t (s) from the measured state q."""
        raise NotImplementedError

    def reconfigure(self, config: ControllerConfig) -> None:
        """Take new gains and limits at run time, keeping the internal (extension) state."""
        if config.controller != self.name:
            raise ValueError(f'cannot turn a {self.name!r} controller into {config.controller!r}')
        self.config = config
        self._gains()

    def _gains(self) -> None:
        """Recompute gains from ``self.config`` (laws with gains override it)."""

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
            cmd = self.command(q, sample)
        except (OverflowError, ZeroDivisionError, ValueError):
            return Command(0.0, 0.0, invalid=True)
        if not (math.isfinite(cmd.v) and math.isfinite(cmd.omega)):
            return Command(0.0, 0.0, invalid=True)
        return cmd

    def command(self, q: np.ndarray, sample: FlatSample) -> Command:  # pragma: no cover
        """One control period of the law itself (no end-of-plan or finiteness guard)."""
        raise NotImplementedError
