"""
Re-planning in motion: a new path joined onto the plan that runs, and the hand-over between them.

A robot stack re-plans all the time (Nav2's bt_navigator sends a new path about once a second).
A plan that started from rest at the trailer each time would brake the vehicle at every path
and throw the hitch straight mid-turn. Instead (trajectory stitching, as automotive planners do)
the new plan starts where the running plan will be at the join time ``t_join`` (a little ahead of
now, to cover planning and transport): same point, direction of motion, curvature and speed. The
controller switches at that instant; since the references meet, the law keeps its internal
state (``continues``) and the command flows on without a step.

``join_segment`` builds that plan: a quintic merge (position, tangent and curvature matched at
the join, the path's tangent where it meets it) over a merge length that grows until the hitch
angle it needs is within the limits, then the rest of the path, timed from the join speed.
``Shifted`` lets a law keep its own clock across the switch.
"""

import math
from typing import Optional, Tuple

import numpy as np

from .flatness import REST_SPEED
from .planner import FlatSample, Reference
from .routes import (_is_dense, blend_corners, check_hitch, Curve, denoise, MARGIN,
                     profile_of, RESAMPLE, resample, RouteError, RouteLimits,
                     SegmentTrajectory, simplify, time_segment)

#: Shortest merge from the join point onto the path (m); it grows (x2) until drivable.
MERGE_LENGTH = 1.0
#: Seconds of travel the merge covers at least (at the join speed).
MERGE_TIME = 1.0
#: The merge is lengthened until it can be run at this fraction of v_max (or the join speed),
#: with the hitch within half its limit: a merge the vehicle must crawl through is not one.
MERGE_SPEED = 0.3
#: A new plan continues the running one when, at the join, they are this close (m, m/s): the
#: law keeps its state, and a difference of speed is a tracking error it corrects.
JOIN_TOLERANCE = (0.05, 1.0)


class Shifted(Reference):
    """``plan`` delayed by ``offset`` s: sample(t) is plan.sample(t - offset), stamped t."""

    def __init__(self, plan: Reference, offset: float) -> None:
        self.plan, self.offset = plan, float(offset)
        self.duration = plan.duration + self.offset
        self.reverse = plan.reverse

    def sample(self, t: float) -> FlatSample:
        """Return the plan's sample at t - offset, with time t (s)."""
        s = self.plan.sample(t - self.offset)
        return FlatSample(t, s.z, s.dz, s.ddz, s.dddz)

    def rest_heading(self, t: float) -> float:
        """Return the plan's rest heading at t - offset (rad)."""
        return self.plan.rest_heading(t - self.offset)


def continues(old: Reference, t_join: float, new: Reference) -> bool:
    """Tell whether ``new`` at 0 meets ``old`` at ``t_join`` (s): position and velocity."""
    a, b = old.sample(t_join), new.sample(0.0)
    return (float(np.hypot(*(a.z - b.z))) <= JOIN_TOLERANCE[0]
            and float(np.hypot(*(a.dz - b.dz))) <= JOIN_TOLERANCE[1]
            and bool(old.reverse) == bool(new.reverse))


def join_state(reference: Reference, t: float
               ) -> Tuple[np.ndarray, np.ndarray, float, float, float]:
    """
    Return where ``reference`` is at t (s), as the join needs it.

    Point (m), unit direction of motion, curvature (1/m), its arc-length rate (1/m^2) and the
    speed (m/s).

    At rest the direction is the trailer's heading (its opposite in reverse), the curvature 0.
    """
    s = reference.sample(t)
    speed = float(np.hypot(*s.dz))
    if speed < REST_SPEED:
        heading = reference.rest_heading(t)
        sign = -1.0 if reference.reverse else 1.0
        return (s.z.copy(), sign * np.array([math.cos(heading), math.sin(heading)]), 0.0, 0.0,
                0.0)
    u = s.dz / speed

    def cross(a: np.ndarray, b: np.ndarray) -> float:
        return float(a[0] * b[1] - a[1] * b[0])

    kappa = cross(s.dz, s.ddz) / speed ** 3
    dkappa = (cross(s.dz, s.dddz) / speed ** 3
              - 3.0 * cross(s.dz, s.ddz) * float(s.dz @ s.ddz) / speed ** 5) / speed
    return s.z.copy(), u, kappa, dkappa, speed


def _frame(u: np.ndarray, kappa: float, dkappa: float, length: float) -> np.ndarray:
    """Return the first three derivatives (rows) over [0, 1], of ``length`` m."""
    n = np.array([-u[1], u[0]])
    return np.array([length * u, length ** 2 * kappa * n,
                     length ** 3 * (dkappa * n - kappa * kappa * u)])


def _merge(p0: np.ndarray, g0: Tuple[np.ndarray, float, float], p1: np.ndarray,
           g1: Tuple[np.ndarray, float, float], step: float = 0.02) -> np.ndarray:
    """
    Points (every ~step m) of a septic Hermite from p0 to p1 (m).

    ``g0``, ``g1`` = (unit tangent, curvature 1/m, its arc-length derivative 1/m^2) at each
    end: tangent, curvature and its rate are continuous (so is the reference's omega).
    """
    length = float(np.hypot(*(p1 - p0)))
    f0, f1 = _frame(*g0, length), _frame(*g1, length)
    powers = np.arange(8)
    rows = []
    for at in (0.0, 1.0):
        for k in range(4):  # the k-th derivative of s^i at s = at
            coef = np.array([math.perm(i, k) if i >= k else 0 for i in powers], dtype=float)
            rows.append(coef * np.array([at ** (i - k) if i >= k else 0.0 for i in powers]))
    rhs = np.array([p0, *f0, p1, *f1])
    c = np.linalg.solve(np.array(rows), rhs)  # (8, 2)
    s = np.linspace(0.0, 1.0, max(3, int(math.ceil(1.5 * length / step)) + 1))
    return np.vander(s, 8, increasing=True) @ c


def _fine(points: np.ndarray, tolerance: float, radius: float) -> np.ndarray:
    """Return the path as a fine polyline (dense: smoothed, resampled; sparse: corners blended)."""
    if len(points) >= 5 and _is_dense(points):
        return resample(denoise(points, tolerance), RESAMPLE)
    if len(points) < 3:
        return resample(points, 0.05)
    return blend_corners(simplify(points, tolerance), radius)


def _menger(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """Signed curvature (1/m) of the circle through three points."""
    ab, bc, ca = (float(np.hypot(*v)) for v in (b - a, c - b, a - c))
    cross = float((b - a)[0] * (c - a)[1] - (b - a)[1] * (c - a)[0])
    return 2.0 * cross / (ab * bc * ca) if ab * bc * ca > 1e-12 else 0.0


def _geometry_at(line: np.ndarray, k: int) -> Tuple[np.ndarray, float, float]:
    """Return the unit tangent, curvature (1/m), its arc-length rate (1/m^2) at point k."""
    n = len(line)
    if n < 3:
        chord = line[-1] - line[0]
        return chord / max(float(np.hypot(*chord)), 1e-12), 0.0, 0.0
    k = min(max(k, 1), n - 2)
    chord = line[k + 1] - line[k - 1]
    u = chord / max(float(np.hypot(*chord)), 1e-12)
    kappa = _menger(line[k - 1], line[k], line[k + 1])
    if 2 <= k <= n - 3:
        before = _menger(line[k - 2], line[k - 1], line[k])
        after = _menger(line[k], line[k + 1], line[k + 2])
        return u, kappa, (after - before) / max(float(np.hypot(*chord)), 1e-12)
    return u, kappa, 0.0


def _keeps_speed(curve: Curve, limits: RouteLimits, sign: float, speed: float, upto: float
                 ) -> bool:
    """Tell whether the first ``upto`` m of ``curve`` can be run at ``speed`` (m/s)."""
    pr = profile_of(curve, limits.hitch_length, sign, int(max(300, upto / 0.01)), upto)
    _, c1, c2, _ = curve.at(pr.p)
    kappa = (c1[:, 0] * c2[:, 1] - c1[:, 1] * c2[:, 0]) / np.hypot(c1[:, 0], c1[:, 1]) ** 3
    if np.arctan(limits.hitch_length * np.abs(kappa)).max() > 0.5 * limits.hitch_limit:
        return False
    return bool(np.all(speed * pr.G <= MARGIN * limits.v_max)
                and np.all(speed * np.abs(pr.H) <= MARGIN * limits.omega_max)
                and np.all(speed * speed * np.abs(pr.dH) <= MARGIN * limits.angular_accel_limit))


def join_segment(reference: Reference, t_join: float, path: np.ndarray, limits: RouteLimits,
                 corner_radius: float = 1.0, tolerance: float = 0.08,
                 merge_length: Optional[float] = None) -> SegmentTrajectory:
    """
    Plan ``path`` ((n, 2) m, in the direction of motion) from ``reference`` at ``t_join`` (s).

    The plan starts at the running reference's point, direction, curvature and speed
    (module docstring) and ends at rest at the path's last point. RouteError if no merge of up
    to the whole path is drivable within the limits, or the path ends behind the join.
    """
    p0, u0, kappa0, dkappa0, speed = join_state(reference, t_join)
    pts = np.asarray(path, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 1 or not np.all(np.isfinite(pts)):
        raise RouteError('the path needs at least one finite point')
    pts = _fine(pts, tolerance, corner_radius) if len(pts) > 1 else pts
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    spacing = min(RESAMPLE, float(np.median(np.diff(cum)))) if len(pts) > 1 else RESAMPLE
    i0 = int(np.argmin(np.hypot(*(pts - p0).T)))
    ahead = cum - cum[i0]
    length = merge_length or max(MERGE_LENGTH, MERGE_TIME * speed, 2.0 * limits.hitch_length)
    sign = -1.0 if reference.reverse else 1.0
    last_error: Optional[RouteError] = None
    while True:
        k = int(np.searchsorted(ahead, length))
        k = min(k, len(pts) - 1)
        p1 = pts[k]
        if float((p1 - p0) @ u0) <= 0.0 or float(np.hypot(*(p1 - p0))) < 0.1:
            raise last_error or RouteError('the path ends behind the trailer or at it: '
                                           'nothing to join')
        g1 = _geometry_at(pts, k) if k < len(pts) - 1 else (_geometry_at(pts, k)[0], 0.0, 0.0)
        # points on the merge itself (interpolated ones ring in the spline's third
        # derivative), at about the path's own spacing (a jump in spacing rings too)
        merge = _merge(p0, (u0, kappa0, dkappa0), p1, g1, step=1.5 * spacing)
        line = np.concatenate([merge, pts[k + 1:]])
        line = line[np.concatenate([[True], np.hypot(*np.diff(line, axis=0).T) > 1e-6])]
        try:
            curve = Curve(line, start=(u0, kappa0))
            check_hitch(curve, limits, 'the join onto the path', pts)
            if k == len(pts) - 1 or _keeps_speed(curve, limits, sign,
                                                 max(speed, MERGE_SPEED * limits.v_max),
                                                 float(np.hypot(*(p1 - p0)))):
                return time_segment(curve, sign, limits, speed=speed)[0]
        except RouteError as exc:
            last_error = exc
        if k == len(pts) - 1:
            raise last_error
        length *= 2.0


class PlanQueue:
    """
    The plan that runs and the one that comes next, with their starts on one clock.

    ``offer(plan, start, now)``: a plan that arrives while another runs waits for its start,
    then the supervisor switches to it (``Supervisor.switch_plan``); otherwise it is taken at
    once. ``plan_time(now)`` (call it every step, before ``decide``) is the time (s) from the
    running plan's start; ``settle()`` (after ``decide``) applies a start the supervisor moved.
    Times are numbers on the caller's clock; ``scale`` converts their differences to s (1e-9
    for ns).
    """

    def __init__(self, supervisor: object, scale: float = 1.0) -> None:
        self.supervisor = supervisor
        self.scale = float(scale)
        self.start: float = 0
        self.pending: Optional[Tuple[Reference, float]] = None
        self.last_switch = ''  # how the last plan was taken: 'joined', 'braking', 'started'
        #: How many plans were taken each way.
        self.counts = {'joined': 0, 'braking': 0, 'started': 0}

    def offer(self, plan: Reference, start: float, now: float, steady: float) -> str:
        """
        Take ``plan`` (starting at ``start``); ``now`` on the same clock, ``steady`` in s.

        Returns 'queued' (it waits for its start) or how it was taken.
        """
        sup = self.supervisor
        t = (now - self.start) * self.scale
        if sup.running(t) and start > now:
            self.pending = (plan, start)
            return 'queued'
        self.pending = None
        if sup.running(t):
            return self._switch(plan, start, steady)
        sup.set_plan(plan)
        self.start = start
        self.last_switch = 'started'
        self.counts['started'] += 1
        return 'started'

    def _switch(self, plan: Reference, start: float, steady: float) -> str:
        how = self.supervisor.switch_plan(plan, (start - self.start) * self.scale, steady)
        self.start = start
        self.last_switch = how
        self.counts[how] += 1
        return how

    def plan_time(self, now: float, steady: float) -> float:
        """Time (s) from the running plan's start at ``now``, after any switch that is due."""
        if self.pending is not None and now >= self.pending[1]:
            plan, start = self.pending
            self.pending = None
            self._switch(plan, start, steady)
        return (now - self.start) * self.scale

    def settle(self) -> None:
        """Move the start by what the supervisor asks (a plan that starts after braking)."""
        shift = self.supervisor.take_shift()
        if shift:
            delta = shift / self.scale
            self.start += int(round(delta)) if isinstance(self.start, int) else delta
