"""
Reaching the goal after the plan: the trailer is driven on along the end of the plan.

A flat tracker cannot stabilise a point at rest (Brockett), and a real drive leaves the trailer
short of the plan's end when the plan's time is over. So, after the end, while K is farther than
``tolerance`` (m) from the goal G, the exact flat tracker (whichever law tracked the plan) drives
short rest-to-rest straight S-curves on the plan's final line (through G along the trailer's
final heading), in the plan's own direction of travel, from K's projection on that line to G:
each starts with the trailer's own heading and only the lateral offset to correct. A trailer
that backed up to beside its goal pulls forward along the line (the stable direction) and backs
in again; one that stopped beside its goal on a forward plan backs up straight along the line,
slowly, and drives in again (at most ``MAX_BACKOFFS`` times). Before each segment the tractor is
brought to rest (the drive's lag and limits included). Each segment is timed from the distance,
a gentle speed and the drive's acceleration. It gives up, with the reason, when the trailer has
overshot G (going back past the goal is a route plan's job, not a terminal correction's), stopped
beside it once more after its back-offs, or longer than ``timeout`` (s) after the end of the
plan. It does not make a miss worse: on a segment towards G it stops when K gets farther from G
than when the segment began (by more than ``tolerance``), and its segments keep the hitch within
the largest angle the plan itself used (``WORSE_HITCH`` more, within ``hitch_limit``). A train's
segments are driven by the mpc law (``_plan_segment``).
"""

import dataclasses
from dataclasses import dataclass
import math
from typing import Any, Callable, Dict, Optional, Tuple

import numpy as np

from .controllers import Command, Controller, ControllerConfig
from .controllers.base import step_caught_up
from .drive import DEFAULT_ACCEL, rate_limit
from .parameters import CONTROLLER, default
from .planner import CubicSCurve, Reference

APPROACHING, REACHED, FAILED = 'approaching', 'reached', 'failed'
#: Straight back-offs a forward plan may make when it stopped beside its goal.
MAX_BACKOFFS = 2
#: The approach keeps |phi - theta| within the plan's largest plus this (rad).
WORSE_HITCH = math.radians(10.0)


@dataclass(frozen=True)
class GoalConfig:
    """``tolerance`` (m; 0 = stop where the plan ends) and ``timeout`` (s) of the approach."""

    tolerance: float = default('goal_tolerance', CONTROLLER)
    timeout: float = default('finish_timeout', CONTROLLER)
    speed: float = 0.4
    back_off: float = 0.6

    @classmethod
    def from_params(cls, values: Dict[str, Any]) -> 'GoalConfig':
        """Build from parameter values ``goal_tolerance`` and ``finish_timeout``."""
        kw = {}
        if 'goal_tolerance' in values:
            kw['tolerance'] = float(values['goal_tolerance'])
        if 'finish_timeout' in values:
            kw['timeout'] = float(values['finish_timeout'])
        return cls(**kw)


class GoalApproach:
    """
    The approach of one plan's goal (module docstring); ``step(t, q)``, t in s.

    ``t_start``: when the approach starts (default: the plan's end), for ``timeout``.

    ``factory(config, reference)`` builds the law for each segment.
    """

    def __init__(self, plan: Reference, config: ControllerConfig, goal: GoalConfig,
                 factory: Callable[[ControllerConfig, Reference], Controller],
                 u_now: Tuple[float, float] = (0.0, 0.0), t_start: Optional[float] = None
                 ) -> None:
        self.plan, self.config, self.goal, self.factory = plan, config, goal, factory
        self.t_end = plan.duration if t_start is None else t_start
        self.target = np.asarray(plan.sample(plan.duration).z, dtype=float).copy()
        heading = plan.rest_heading(plan.duration)
        self.axis = np.array([math.cos(heading), math.sin(heading)])
        self.normal = np.array([-self.axis[1], self.axis[0]])
        self.segment: Optional[Controller] = None
        self.segment_start = 0.0
        self.segments = 0
        self.phase = APPROACHING
        self.u_now = u_now
        self.error = math.inf
        self.settle_until: Optional[float] = None
        self.reason = ''  # why the goal cannot be reached
        self.backoffs = 0
        self.t_last: Optional[float] = None
        self.heading_in: Optional[float] = None  # |K - G| (m) as a segment towards G began
        # its segments' hitch limit: what the plan itself asked, and a margin
        d = config.hitch_length
        worst = max(abs(s.phi - s.theta) for s in (
            plan.state(float(t), d) for t in np.linspace(0.0, plan.duration, 101)))
        self.config = dataclasses.replace(config, hitch_limit=min(
            config.hitch_limit, max(worst + WORSE_HITCH, 2.0 * WORSE_HITCH)))

    def distance(self, q: np.ndarray) -> float:
        """Return |K - G| (m)."""
        return float(math.hypot(q[0] - self.target[0], q[1] - self.target[1]))

    def _plan_segment(self, t: float, q: np.ndarray) -> bool:
        """Plan the next segment toward G; False (with ``reason``) when none can get there."""
        rel = np.asarray(q[:2], dtype=float) - self.target
        along = float(rel @ self.axis)  # > 0: K ahead of G in the trailer's forward sense
        lateral = float(rel @ self.normal)
        motion = -1.0 if self.plan.reverse else 1.0
        remaining = -along * motion  # > 0: G lies ahead in the plan's direction of travel
        tol = self.goal.tolerance
        if remaining < -tol:
            self.reason = (f'overshot the goal by {-remaining:.3f} m (going back is a '
                           'manoeuvre of its own, for a route plan)')
            return False
        start = self.target + along * self.axis
        end = self.target
        reverse = self.plan.reverse
        too_close = remaining < 0.5 * tol or (
            self.plan.reverse and abs(lateral) > 0.5 * tol and remaining < 4.0 * abs(lateral))
        # (a back-off moves away from G by design; a segment towards G must not)
        self.heading_in = None if too_close else self.distance(q)
        if too_close:
            back = max(self.goal.back_off, 6.0 * abs(lateral))
            if self.plan.reverse:
                # backing into a goal: pull forward along the line (the stable direction), so
                # that the next reverse segment has room to correct the offset on its way
                end, reverse = self.target + back * self.axis, False
            elif self.backoffs < MAX_BACKOFFS:
                # stopped beside the goal: back up straight along the line, slowly, then drive
                # in again with room to correct the offset
                end, reverse = self.target - back * self.axis, True
                self.backoffs += 1
            else:
                self.reason = f'stopped beside the goal, {abs(lateral):.3f} m off its line'
                return False
        dist = float(np.linalg.norm(end - start))
        acc = 0.5 * (self.config.accel_limit or DEFAULT_ACCEL[0])
        duration = max(1.5 * dist / self.goal.speed, math.sqrt(6.0 * dist / acc), 1.0)
        if dist < 1e-4:
            end = start + (-1.0 if reverse else 1.0) * 1e-4 * self.axis
        # the exact tracker drives every segment, whichever law tracked the plan: it corrects
        # the lateral offset (the paper's law does not, erratum 4); a train, the mpc law: an
        # off-axle hitch has no flat tracker (not flat), and the on-axle train's, its N + 2
        # poles held slow by the drive's lag, corrected a few cm of lateral offset too little
        # over a segment (two carts on the stress preset stopped 5-12 cm beside the goal)
        cfg = self.config.with_controller('flat' if self.config.train is None else 'mpc')
        self.segment = self.factory(cfg, CubicSCurve(start, end, duration, reverse))
        self.segment.start_from(self.u_now)
        self.segment.reset(0.0, q)
        self.segment_start = t
        self.segments += 1
        return True

    def _settle(self, t: float) -> Optional[Command]:
        """Bring the tractor to rest (ramped at the drive's limits) before a new segment."""
        cfg = self.config
        if self.settle_until is None:
            a = cfg.accel_limit or DEFAULT_ACCEL[0]
            self.settle_until = t + abs(self.u_now[0]) / a + 3.0 * cfg.drive_lag + 0.1
        if t >= self.settle_until:
            return None
        dt = cfg.dt if self.t_last is None else max(t - self.t_last, 0.0)
        v = rate_limit(0.0, self.u_now[0], cfg.accel_limit, dt)
        w = rate_limit(0.0, self.u_now[1], cfg.angular_accel_limit, dt)
        self.u_now = (v, w)
        return Command(v, w)

    def step(self, t: float, q: np.ndarray) -> Tuple[Optional[Command], str]:
        """Return (command or None for zero, phase) at plan time t (s) for state q."""
        if self.phase != APPROACHING:
            return None, self.phase
        self.error = self.distance(q)
        if self.heading_in is not None and self.error > self.heading_in + max(
                self.goal.tolerance, 0.02):
            self.phase = FAILED
            self.reason = (f'driving in, K got farther from the goal than '
                           f'{self.heading_in:.3f} m: stopped')
            return None, self.phase
        if t - self.t_end > self.goal.timeout:
            self.phase = FAILED
            return None, self.phase
        seg_t = t - self.segment_start
        if self.segment is None or seg_t > self.segment.reference.duration:
            settling = self._settle(t)
            self.t_last = t
            if settling is not None:
                return settling, self.phase
            self.settle_until = None
            if self.error <= self.goal.tolerance:
                self.phase = REACHED
                return None, self.phase
            if not self._plan_segment(t, q):
                self.phase = FAILED
                return None, self.phase
            seg_t = 0.0
        last = None if self.t_last is None else self.t_last - self.segment_start
        cmd = step_caught_up(self.segment, last, seg_t, q)  # (a late step: periods missed)
        self.u_now = (cmd.v, cmd.omega)
        self.t_last = t
        return cmd, self.phase
