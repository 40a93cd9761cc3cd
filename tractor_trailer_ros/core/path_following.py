"""
What Nav2's controller_server asks of a path follower, in numbers (pure).

The node is ``nodes/controller_server.py``.

- ``ProgressChecker``: Nav2's SimpleProgressChecker. The tracked point must move
  ``required_movement_radius`` (m) from where it last did within ``movement_time_allowance``
  (s), else the goal fails (FAILED_TO_MAKE_PROGRESS).
- ``distance_to_goal``: the feedback of FollowPath, the path's length from its pose nearest the
  tracked point to its end (m).
- ``speed_cap``: the limit of a nav2_msgs/SpeedLimit on |v| (m/s): a percentage of ``v_max``, or
  an absolute speed; 0 (either way) is no limit.
- ``FrameGraph``: planar transforms between fixed frames (from /tf), to bring a path given in
  Nav2's ``map`` into the frame of the odometry (AMCL or a SLAM node publish ``map -> odom``).
- ``GoalMonitor``: how a goal ends, step by step, with FollowPath's error codes (the supervisor's
  status, the inputs' age, the progress check, ``failure_tolerance``).
"""

from dataclasses import dataclass
import math
from typing import Dict, Optional, Sequence, Tuple

import numpy as np


class ProgressChecker:
    """Nav2's SimpleProgressChecker on the tracked point (module docstring)."""

    def __init__(self, radius: float, allowance: float) -> None:
        self.radius, self.allowance = float(radius), float(allowance)
        self.baseline: Optional[Tuple[float, float, float]] = None  # (x, y, t)

    def reset(self) -> None:
        """Forget the baseline: the next check starts the count (every new goal)."""
        self.baseline = None

    def check(self, x: float, y: float, t: float) -> bool:
        """Tell whether progress is made at (x, y) m at time t (s); False once it is not."""
        b = self.baseline
        if b is None or math.hypot(x - b[0], y - b[1]) > self.radius:
            self.baseline = (x, y, t)
            return True
        return t - b[2] <= self.allowance


def distance_to_goal(path: np.ndarray, x: float, y: float) -> float:
    """Return the length (m) of ``path`` (n, 2) from its pose nearest (x, y) to its end."""
    path = np.asarray(path, dtype=float)
    if len(path) < 2:
        return 0.0
    nearest = int(np.argmin(np.hypot(path[:, 0] - x, path[:, 1] - y)))
    return float(np.hypot(*np.diff(path[nearest:], axis=0).T).sum())


def speed_cap(limit: float, percentage: bool, v_max: float) -> float:
    """Return the |v| limit (m/s) of a SpeedLimit (``limit`` % or m/s); v_max when it is 0."""
    if not math.isfinite(limit) or limit <= 0.0:
        return v_max
    cap = v_max * min(limit, 100.0) / 100.0 if percentage else limit
    return min(v_max, cap)


def scale_to_cap(v: float, omega: float, cap: float) -> Tuple[float, float, float]:
    """Return (v, omega, factor): a command scaled so that |v| <= cap, its curvature kept."""
    if abs(v) <= cap or abs(v) <= 0.0:
        return v, omega, 1.0
    k = cap / abs(v)
    return v * k, omega * k, k


class FrameGraph:
    """The latest planar transform of each (parent, child) pair seen (x, y, yaw; m, rad)."""

    def __init__(self) -> None:
        self.edges: Dict[Tuple[str, str], Tuple[float, float, float]] = {}

    def take(self, parent: str, child: str, x: float, y: float, yaw: float) -> None:
        """Take the pose of ``child`` in ``parent``."""
        self.edges[(parent.lstrip('/'), child.lstrip('/'))] = (x, y, yaw)

    def points_in(self, target: str, source: str, xy: np.ndarray) -> Optional[np.ndarray]:
        """Return (n, 2) points of ``source`` in ``target`` (one transform either way) or None."""
        target, source = target.lstrip('/'), source.lstrip('/')
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        if target == source:
            return xy
        if (target, source) in self.edges:  # p_target = T p_source
            x, y, yaw = self.edges[(target, source)]
            c, s = math.cos(yaw), math.sin(yaw)
            return np.column_stack((x + c * xy[:, 0] - s * xy[:, 1],
                                    y + s * xy[:, 0] + c * xy[:, 1]))
        if (source, target) in self.edges:  # p_source = T p_target
            x, y, yaw = self.edges[(source, target)]
            c, s = math.cos(yaw), math.sin(yaw)
            dx, dy = xy[:, 0] - x, xy[:, 1] - y
            return np.column_stack((c * dx + s * dy, -s * dx + c * dy))
        return None


# FollowPath's result codes (nav2_msgs/action/FollowPath, Jazzy; a test compares them)
NONE, UNKNOWN, INVALID_CONTROLLER, TF_ERROR, INVALID_PATH = 0, 100, 101, 102, 103
PATIENCE_EXCEEDED, FAILED_TO_MAKE_PROGRESS, NO_VALID_CONTROL = 104, 105, 106

#: Inputs missing or stale this long (s) during a goal end it with TF_ERROR.
STALE_PATIENCE = 1.0


@dataclass(frozen=True)
class GoalEnd:
    """How a goal ends: 'succeed' or 'abort', its FollowPath error code and message."""

    outcome: str
    code: int
    message: str


class GoalMonitor:
    """
    The end of one follow_path goal, decided every control step (Nav2 Jazzy's semantics).

    Succeeded when the supervisor reports the goal reached (or 'finished' without a goal
    tolerance); FAILED_TO_MAKE_PROGRESS when its goal approach gives up, or when the trailer
    moves less than ``radius`` (m) in ``allowance`` (s) while the plan runs (the approach has
    its own bound); TF_ERROR when inputs are missing or stale for ``STALE_PATIENCE`` s;
    NO_VALID_CONTROL at an ERROR status (a jackknife stop, a fault of the law) or, with
    ``failure_tolerance`` > 0, PATIENCE_EXCEEDED once it lasts that long (-1: never).
    """

    def __init__(self, radius: float, allowance: float, failure_tolerance: float) -> None:
        self.progress = ProgressChecker(radius, allowance)
        self.failure_tolerance = float(failure_tolerance)
        self.invalid_since: Optional[float] = None  # s: control invalid since
        self.stale_since: Optional[float] = None

    def reset(self) -> None:
        """Start over (a new goal: Nav2 resets its checkers)."""
        self.progress.reset()
        self.invalid_since = self.stale_since = None

    def step(self, now: float, error: bool, status: str, stale: Sequence[str],
             xy: Optional[Tuple[float, float]], in_plan: bool, planned: bool
             ) -> Optional[GoalEnd]:
        """
        Return how the goal ends at steady time ``now`` (s), or None while it goes on.

        ``error``/``status``: the supervisor's status (ERROR level, message); ``stale``: the
        inputs older than their timeout; ``xy``: the trailer (m), None while unknown;
        ``in_plan``: the plan runs (not its goal approach); ``planned``: a plan was taken.
        """
        if status.startswith('goal reached') or (status == 'finished' and planned):
            return GoalEnd('succeed', NONE, status)
        if status.startswith('goal not reached'):
            return GoalEnd('abort', FAILED_TO_MAKE_PROGRESS, status)
        if stale:
            self.stale_since = self.stale_since if self.stale_since is not None else now
            if now - self.stale_since > STALE_PATIENCE:
                return GoalEnd('abort', TF_ERROR, f"no recent {', '.join(stale)} for more "
                               f'than {STALE_PATIENCE:g} s: the trailer pose is not known')
        else:
            self.stale_since = None
        tolerance = self.failure_tolerance
        if error:
            self.invalid_since = self.invalid_since if self.invalid_since is not None else now
            if tolerance == 0.0:
                return GoalEnd('abort', NO_VALID_CONTROL, status)
            if tolerance > 0.0 and now - self.invalid_since > tolerance:
                return GoalEnd('abort', PATIENCE_EXCEEDED, f'{status} for more than '
                               f'failure_tolerance {tolerance:g} s')
        else:
            self.invalid_since = None
        if xy is None:
            return None
        if not in_plan:
            self.progress.reset()
        elif not self.progress.check(xy[0], xy[1], now):
            return GoalEnd('abort', FAILED_TO_MAKE_PROGRESS,
                           f'the trailer moved less than {self.progress.radius:g} m in '
                           f'{self.progress.allowance:g} s')
        return None
