"""
The drive of a differential tractor, as ros2_control's diff_drive_controller makes it.

A velocity limiter (``accel_limit`` m/s^2, ``angular_accel_limit`` rad/s^2) and a first-order
lag (``drive_lag`` s). The plant simulates it; the controller predicts with it and keeps its
commands within it. Pure, no ROS.
"""

import math
from typing import Any, Optional, Tuple

import numpy as np

#: The accelerations (m/s^2, rad/s^2) plans are timed with when the drive has no limit (0).
DEFAULT_ACCEL = (1.0, 2.0)


def rate_limit(target: float, current: float, limit: float, dt: float) -> float:
    """Move ``current`` toward ``target`` by at most ``limit * dt`` (no limit at 0)."""
    if limit <= 0.0:
        return target
    step = limit * dt
    return min(current + step, max(current - step, target))


class Drive:
    """
    The velocity limiter and the first-order lag of a differential drive.

    ``limited`` is the command after the limiter, ``actual`` the velocity the wheels realise
    (both [v, omega]); ``step(command, dt)`` advances both by dt (s).
    """

    def __init__(self, accel_limit: float = 0.0, angular_accel_limit: float = 0.0,
                 lag: float = 0.0) -> None:
        self.limits = (float(accel_limit), float(angular_accel_limit))
        self.lag = float(lag)
        self._limited = (0.0, 0.0)  # (in floats: the plant steps them 1000 times a sim second)
        self._actual = (0.0, 0.0)

    @property
    def limited(self) -> np.ndarray:
        """Return the command after the limiter, [v, omega] (m/s, rad/s)."""
        return np.array(self._limited)

    @property
    def actual(self) -> np.ndarray:
        """Return the velocity the wheels realise, [v, omega] (m/s, rad/s)."""
        return np.array(self._actual)

    @property
    def passthrough(self) -> bool:
        """Tell whether the drive realises every command at once (no rate limit, no lag)."""
        return self.limits[0] <= 0.0 and self.limits[1] <= 0.0 and self.lag <= 0.0

    def copy(self) -> 'Drive':
        """Return a drive of the same limits, lag and state."""
        twin = Drive(*self.limits, self.lag)
        twin._limited, twin._actual = self._limited, self._actual
        return twin

    def reset(self, u: Optional[np.ndarray] = None) -> None:
        """Set both velocities to ``u`` (default rest)."""
        self._limited = (0.0, 0.0) if u is None else (float(u[0]), float(u[1]))
        self._actual = self._limited

    def step(self, command: np.ndarray, dt: float) -> np.ndarray:
        """Advance the limiter and the lag by dt (s) toward ``command``; return the actual u."""
        return np.array(self.advance(float(command[0]), float(command[1]), dt))

    def advance(self, v: float, omega: float, dt: float) -> Tuple[float, float]:
        """``step`` on floats: the actual (v, omega) (m/s, rad/s) after dt (s) toward them."""
        (lv, lw), (av, aw) = self._limited, self._actual
        lv = rate_limit(v, lv, self.limits[0], dt)
        lw = rate_limit(omega, lw, self.limits[1], dt)
        self._limited = (lv, lw)
        if self.lag > 0.0:
            k = 1.0 - math.exp(-dt / self.lag)
            self._actual = (av + k * (lv - av), aw + k * (lw - aw))
        else:
            self._actual = self._limited
        return self._actual

    @classmethod
    def from_config(cls, config: Any) -> 'Drive':
        """Build the drive of a config with accel_limit, angular_accel_limit, drive_lag."""
        return cls(config.accel_limit, config.angular_accel_limit, config.drive_lag)
