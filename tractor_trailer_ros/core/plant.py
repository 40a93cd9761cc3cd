"""
A tractor-trailer as a real one behaves: a drive with limits and lag, and imperfect sensors.

Between the command (v, omega) and model (1):

- a velocity limiter as ros2_control's diff_drive_controller applies it (``accel_limit`` m/s^2,
  ``angular_accel_limit`` rad/s^2), at every integration step;
- a first-order drive lag (``drive_lag``, s) from the limited command to the wheels' velocity;
- the plant's true hitch length (``true_hitch_length``, m; 0 = the nominal one).

Between the state and what the robot reports: Gaussian noise on the poses (``odom_noise_xy`` m
on x and y, ``odom_noise_yaw`` rad on phi and theta) and on the hitch angle (``hitch_noise``,
rad), a transport delay (``odom_delay``, s): a measurement is delivered that much later,
stamped with the time it was taken; measurements only every 1 / ``odom_rate`` s (0: at every
call); a constant bias on the trailer's heading (``heading_bias``, rad); and wheels whose true
speed is ``speed_scale`` times what the drive reports (a wheel radius off). ``noise_seed``
makes a run reproducible. Every effect is off at its default (0, or 1 for ``speed_scale``), so
:class:`Plant` with the default :class:`PlantConfig` is exactly model (1) with RK4.
"""

from collections import deque
from dataclasses import dataclass, fields, replace
import math
from typing import Any, Deque, Dict, List, Optional, Tuple

import numpy as np

from .drive import Drive, rate_limit  # noqa: F401 - (where they were: users import them)
from .model import check_positive, hitch_angle, rk4_scalar, tractor_position
from .parameters import param, PLANT
from .train import axles, chain, hitch_angles, rk4_step, Train


@dataclass(frozen=True)
class PlantConfig:
    """Drive and sensor effects (SI units; 0 = off). See the module docstring."""

    accel_limit: float = 0.0
    angular_accel_limit: float = 0.0
    drive_lag: float = 0.0
    odom_noise_xy: float = 0.0
    odom_noise_yaw: float = 0.0
    hitch_noise: float = 0.0
    odom_delay: float = 0.0
    true_hitch_length: float = 0.0
    odom_rate: float = 0.0
    heading_bias: float = 0.0
    speed_scale: float = 1.0
    noise_seed: int = 0

    def __post_init__(self) -> None:
        """Validate every field against the schema (ValueError naming a bad one)."""
        for f in fields(self):
            object.__setattr__(self, f.name, param(f.name, PLANT).check(getattr(self, f.name)))

    @classmethod
    def from_params(cls, values: Dict[str, Any], **overrides: Any) -> 'PlantConfig':
        """Build from parameter values (unknown keys ignored) and the non-None overrides."""
        kw = {k: values[k] for k in PLANT_PARAMETERS if k in values}
        kw.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**kw)

    def hitch_length(self, nominal: float) -> float:
        """Return the plant's true d (m): ``true_hitch_length``, or ``nominal`` at 0."""
        return self.true_hitch_length or nominal

    @property
    def ideal(self) -> bool:
        """Tell whether every effect is off."""
        return all(getattr(self, f.name) == f.default for f in fields(self)
                   if f.name != 'noise_seed')


#: Plant-model fields that are ROS parameters (``plant_simulator``; the same names).
PLANT_PARAMETERS = tuple(f.name for f in fields(PlantConfig))


@dataclass(frozen=True)
class Measurement:
    """
    What the robot reports at ``stamp`` (s): trailer pose, tractor pose, hitch angle.

    A train's: the last trailer's pose, speed and yaw rate; ``hitch`` the first joint's,
    ``hitches`` every joint's (beta_1 ... beta_N) and ``joint_rates`` their rates (rad/s).
    """

    stamp: float
    trailer: Tuple[float, float, float]
    tractor: Tuple[float, float, float]
    hitch: float
    trailer_speed: float
    trailer_rate: float
    tractor_twist: Tuple[float, float]
    hitches: Tuple[float, ...] = ()
    joint_rates: Tuple[float, ...] = ()


class Plant:
    """
    Model (1) behind a :class:`Drive`, with sensors (module docstring).

    ``q`` is the true state [x, y, phi, theta]; ``advance(command, dt)`` integrates by dt (s)
    with RK4; ``measure(t)`` takes a measurement at t and returns those due by t (delayed).
    With ``train`` (``core.train``) the vehicle is that train, q = [x, y, phi, theta_1, ...,
    theta_N] (the last trailer's K); ``true_hitch_length`` then scales every hitch length by
    its ratio to ``hitch_length`` (the last trailer's), the noise is drawn for every joint.
    """

    def __init__(self, q0: np.ndarray, hitch_length: float,
                 config: PlantConfig = PlantConfig(), train: Optional[Train] = None) -> None:
        self.config = config
        self.d = check_positive('hitch_length', config.hitch_length(hitch_length))
        self.train = train
        if train is not None:
            scale = self.d / hitch_length
            self.train = Train(tuple(scale * d for d in train.hitch_lengths),
                               train.hitch_offsets)
            if len(q0) != train.n + 3:
                raise ValueError(f'a train of {train.n} trailers has {train.n + 3} coordinates, '
                                 f'got {len(q0)}')
        self.q = np.asarray(q0, dtype=float).copy()
        self.drive = Drive.from_config(config)
        self.rng = np.random.default_rng(config.noise_seed)
        self.pending: Deque[Measurement] = deque()
        self._next_sample = -math.inf  # (odom_rate) when the next measurement is taken, s

    def advance(self, command: np.ndarray, dt: float, steps: int = 1) -> None:
        """Integrate ``steps`` steps of dt (s) with ``command`` = [v, omega] at the drive."""
        cv, cw = float(command[0]), float(command[1])
        drive, d = self.drive, self.d
        scale = self.config.speed_scale
        if self.train is not None:
            q = self.q
            for _ in range(steps):
                v, w = drive.advance(cv, cw, dt)
                q = rk4_step(q, (scale * v, scale * w), self.train, dt)
            self.q = q
            return
        x, y, phi, theta = (float(v) for v in self.q)
        for _ in range(steps):
            v, w = drive.advance(cv, cw, dt)
            x, y, phi, theta = rk4_scalar(x, y, phi, theta, scale * v, scale * w, d, dt)
        self.q = np.array([x, y, phi, theta])

    def _noisy(self, sigma: float, n: int) -> np.ndarray:
        return self.rng.normal(0.0, sigma, n) if sigma > 0.0 else np.zeros(n)

    def true_measurement(self, t: float) -> Measurement:
        """Return the exact measurement of the state now (no noise), stamped t (s)."""
        if self.train is not None:
            return self._train_measurement(t)
        x, y, phi, theta = self.q
        px, py = tractor_position(self.q, self.d)
        v, w = self.drive.actual
        return Measurement(t, (x, y, theta), (px, py, phi), hitch_angle(phi, theta),
                           v * math.cos(phi - theta), v * math.sin(phi - theta) / self.d, (v, w))

    def _train_measurement(self, t: float) -> Measurement:
        q, train = self.q, self.train
        p0 = axles(q, train)[0]
        v, w = self.drive.actual
        scale = self.config.speed_scale
        headings, speeds, rates_ = chain([float(c) for c in q], (scale * v, scale * w), train)
        betas = tuple(float(b) for b in hitch_angles(q))
        return Measurement(t, (float(q[0]), float(q[1]), float(q[-1])),
                           (float(p0[0]), float(p0[1]), float(q[2])), betas[0], speeds[-1],
                           rates_[-1], (v, w), betas,
                           tuple(rates_[i - 1] - rates_[i] for i in range(1, train.n + 1)))

    def measure(self, t: float) -> List[Measurement]:
        """Take a measurement stamped t (s); return every one whose delivery time has come."""
        c = self.config
        if c.odom_rate > 0.0:
            if t + 1e-9 < self._next_sample:
                return self._due(t)  # (between two samples of the sensor: nothing new)
            period = 1.0 / c.odom_rate  # (on its own grid: a caller's jitter keeps the rate)
            nxt = self._next_sample + period
            self._next_sample = nxt if t < nxt <= t + period else t + period
        m = self.true_measurement(t)
        nxy = self._noisy(c.odom_noise_xy, 4)
        nyaw = self._noisy(c.odom_noise_yaw, 2)
        nh = self._noisy(c.hitch_noise, max(1, len(m.hitches)))
        noisy = replace(m, trailer=(m.trailer[0] + nxy[0], m.trailer[1] + nxy[1],
                                    m.trailer[2] + nyaw[0] + c.heading_bias),
                        tractor=(m.tractor[0] + nxy[2], m.tractor[1] + nxy[3],
                                 m.tractor[2] + nyaw[1]),
                        hitch=m.hitch + nh[0],
                        hitches=tuple(b + n for b, n in zip(m.hitches, nh)))
        self.pending.append(noisy)
        return self._due(t)

    def _due(self, t: float) -> List[Measurement]:
        """Return the measurements whose delivery time (stamp + odom_delay) has come by t."""
        out = []
        while self.pending and self.pending[0].stamp + self.config.odom_delay <= t + 1e-12:
            out.append(self.pending.popleft())
        return out
