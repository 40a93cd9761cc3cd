"""
``trajectory_publisher``'s planning of received paths, in a thread of its own.

A path comes as bytes (``cdr.decode_path``: no 10^5 message objects in the executor). It is
checked (frame, poses, ``max_path_length``, ``max_start_offset``), planned (from rest at the
trailer, or joined onto the plan that runs, ``core.replan``), sampled into knots and encoded
(``conversions.EncodedPlan``) in a worker thread, so the node keeps publishing and answers
SIGINT while a long path is planned; the newest path waiting replaces an older one. The node
takes each outcome at its next tick (``take``): it stamps a plan only once it is ready.
"""

from dataclasses import dataclass
import math
import time
from types import SimpleNamespace
from typing import Any, Callable, Dict, Optional, Tuple

import numpy as np

from .conversions import EncodedPlan
from .latest_worker import LatestWorker
from ..cdr import CdrError, decode_path
from ..core.planner import Reference
from ..core.replan import join_segment
from ..core.routes import parse_route, plan_route, RouteError, RouteLimits
from ..decoding import plan_from_cdr

#: More poses than this are refused before they are read (a path of 100 km at 0.1 m).
MAX_PATH_POSES = 1_000_000


def route_limits(p: Dict[str, Any]) -> RouteLimits:
    """Return the limits a route is planned within, from the node's parameter values."""
    return RouteLimits.from_config(SimpleNamespace(**p))


@dataclass
class Job:
    """A path to plan: its bytes, the trailer's pose, the plan running then (or None)."""

    raw: bytes
    pose: Tuple[float, float, float]
    running: Optional[Tuple[Reference, int]]  # (plan, start ns)
    lead: float = 0.0  # s ahead of now to join at (0: from rest)
    attempt: int = 0
    v_max: float = 0.0  # plan within this |v| (m/s) below the node's v_max (0: v_max)


@dataclass
class Outcome:
    """A planned path ('rest' or 'joined', with its knots) or a refusal ('error', ``line``)."""

    kind: str
    job: Job
    line: str = ''
    plan: Optional[Reference] = None
    encoded: Optional[EncodedPlan] = None
    sampled: Optional[Reference] = None
    start_ns: int = 0  # joined: the join


class PathPlanner:
    """Plans the paths given to ``submit`` in a daemon thread (module docstring)."""

    def __init__(self, node: Any, post: Optional[Callable[['Outcome'], 'Outcome']] = None
                 ) -> None:
        self.node, self.post = node, post
        self.worker = LatestWorker(self._outcome, 'path-planner')
        self.submit, self.take = self.worker.submit, self.worker.take

    def warm_up(self) -> None:
        """Plan a short path here and now: the first plan's imports and caches, not a goal's."""
        from ..cdr import encode_path
        poses = np.array([(x, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0) for x in np.linspace(0.0, 2.0, 41)])
        self._outcome(Job(encode_path(0, self.node.p['frame_id'], [0] * len(poses), poses),
                          (0.0, 0.0, 0.0), None))

    def _outcome(self, job: Job) -> Outcome:
        try:
            out = self._plan(job)
            return self.post(out) if self.post is not None and out.kind != 'error' else out
        except (CdrError, RouteError, ValueError) as exc:
            return Outcome('error', job, str(exc))

    def _plan(self, job: Job) -> Outcome:
        p = self.node.p
        if 0.0 < job.v_max < p['v_max']:  # (a speed limit)
            p = dict(p, v_max=job.v_max)
        _, frame, xy = decode_path(job.raw, MAX_PATH_POSES)
        if frame and frame != p['frame_id']:
            return Outcome('error', job, f"path in frame '{frame}', plans in "
                           f"'{p['frame_id']}': refused")
        refused = f'path of {len(xy)} poses refused: '
        why = unplannable(xy, job.pose[:2], p)
        if why:
            return Outcome('error', job, refused + why + '; keeping the previous plan')
        t0 = time.perf_counter()
        join_ns = 0
        if job.running is not None:
            plan_running, start_ns = job.running
            join_ns = self.node.get_clock().now().nanoseconds + int(job.lead * 1e9)
            plan = join_segment(plan_running, (join_ns - start_ns) * 1e-9, xy, route_limits(p),
                                p['corner_radius'], p['path_tolerance'])
        else:
            plan = self._from_rest(xy, job.pose, p)
        if plan.duration > p['max_plan_duration']:
            return Outcome('error', job, refused + f'its plan takes {plan.duration:.0f} s > '
                           f"max_plan_duration {p['max_plan_duration']:g} s")
        enc = EncodedPlan.of(plan, p['sample_rate'], p['hitch_length'], p['frame_id'])
        how = 'joined onto the running plan' if join_ns else 'planned'
        line = (f'path of {len(xy)} poses {how} in {1e3 * (time.perf_counter() - t0):.0f} ms: '
                f'{plan.duration:.2f} s')
        return Outcome('joined' if join_ns else 'rest', job, line, plan, enc,
                       plan_from_cdr(enc.knots), join_ns)

    def _from_rest(self, xy: np.ndarray, pose: Tuple[float, float, float],
                   p: Dict[str, Any]) -> Reference:
        """Plan from K along the trailer's heading (the plan starts with the hitch straight)."""
        x, y, theta = pose
        sign = -1.0 if p['path_direction'] == 'reverse' else 1.0
        lead = (x + sign * 0.2 * math.cos(theta), y + sign * 0.2 * math.sin(theta))
        pts = [tuple(pt) for pt in xy.tolist()]
        if math.hypot(pts[0][0] - x, pts[0][1] - y) < 0.2:
            pts = pts[1:]  # the planner's path starts at the robot: start at K itself
        seg = parse_route({'segments': [{'direction': p['path_direction'],
                                         'waypoints': [(x, y), lead] + pts}]})[1]
        return plan_route(seg, route_limits(p), p['corner_radius'], p['path_tolerance'])


def unplannable(xy: np.ndarray, at: Tuple[float, float], p: Dict[str, Any]) -> str:
    """Say why a path cannot be planned in bounded time and memory ('' if it can)."""
    if len(xy) == 0:
        return 'it has no poses'
    if not np.all(np.isfinite(xy)):
        return 'a pose is not finite'
    length = float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) > 1 else 0.0
    if length > p['max_path_length']:
        return f"{length:.0f} m long > max_path_length {p['max_path_length']:g} m"
    near = float(np.hypot(*(xy - np.asarray(at)).T).min())
    if near > p['max_start_offset']:
        return (f'its nearest pose is {near:.1f} m from the trailer > max_start_offset '
                f"{p['max_start_offset']:g} m")
    return ''
