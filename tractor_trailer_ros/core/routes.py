"""
Routes: waypoints (or a planner's dense path) for K, forward and reverse, into a trajectory.

A route is an ordered list of segments, each a direction (``forward`` | ``reverse``) and
waypoints for the trailer point K (x, y in m), with an optional final heading of the trailer
(rad). Each segment becomes a :class:`SegmentTrajectory` of the flat output, continuous to the
third derivative (as the flat tracker needs), rest to rest; segments meet at rest. Per segment:

1. **Geometry.** A dense path (a planner's, points closer than ``DENSE``) is smoothed along
   itself and resampled: it loses its noise. Of sparse waypoints, nearly collinear ones are
   merged (Ramer-Douglas-Peucker within ``tolerance`` m) and every corner is replaced by a blend
   whose heading turns as a septic smoothstep over its length (curvature and its first two
   derivatives 0 at both ends, so omega and domega/dt stay continuous), of ``corner_radius``
   where the legs allow. A quintic spline through the points, in arc length, straight at both
   ends, is the curve.
2. **The hitch.** Along the path, beta = atan(s d kappa) (s = +1 forward, -1 in reverse): the
   hitch angle is geometric. A curve that needs |beta| > ``hitch_limit`` is rejected, naming the
   segment and the waypoint.
3. **Timing.** With p the arc length, |v| = p' G(p), omega = p' H(p), dv/dt = s (p'' G + p'^2 G'),
   domega/dt = p'' H + p'^2 H' (G = sqrt(1 + d^2 kappa^2), H = kappa + s d kappa' / (1 + d^2
   kappa^2)). The time-optimal profile of p'^2 under v_max, omega_max, accel_limit and
   angular_accel_limit is found by forward and backward integration (``optimal_duration``);
   the planned one uses ``MARGIN`` of each limit, is smoothed (C2 in p, so z''' is continuous)
   and scaled until every sample, through the flat maps, is within the limits. In reverse the
   speed also keeps |v| / d <= ``REVERSE_RATE`` (the rate at which the hitch angle diverges).

At a cusp (a reverse segment after a forward one, or the opposite) the two segments must meet
on one tangent line: the hitch angle cannot jump at rest. Blends end straight, so the curvature
matches; a kink is rejected with the segment and waypoint.
"""

from dataclasses import dataclass, field
import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
from scipy.interpolate import CubicSpline, make_interp_spline
from scipy.ndimage import gaussian_filter1d

from .drive import DEFAULT_ACCEL
from .planner import FlatSample, Reference

#: Fraction of each limit the planned profile may use (the rest is margin for the feedback).
MARGIN = 0.8
#: Fraction of hitch_limit the geometry may ask for.
HITCH_MARGIN = 0.95
#: A path whose points are closer than this (m, median) is a planner's: it is smoothed along
#: itself and resampled every RESAMPLE m instead of having its corners blended.
DENSE = 0.2
RESAMPLE = 0.25
#: Backing up, the hitch angle diverges at the rate |v| / d: the planned reverse speed keeps
#: that rate below this (1/s), so that the feedback, lag and delay included, stays ahead of it.
REVERSE_RATE = 1.0


class RouteError(ValueError):
    """A route that is malformed or cannot be driven: the message says where and why."""


@dataclass(frozen=True)
class Segment:
    """One leg of a route: direction, waypoints of K (m), optional final trailer heading (rad)."""

    direction: str
    waypoints: np.ndarray
    final_heading: Optional[float] = None

    @property
    def sign(self) -> float:
        """+1 forward, -1 in reverse."""
        return -1.0 if self.direction == 'reverse' else 1.0


@dataclass(frozen=True)
class RouteLimits:
    """What the planned trajectory must respect (SI units), and the hitch length d (m)."""

    hitch_length: float
    v_max: float
    omega_max: float
    accel_limit: float
    angular_accel_limit: float
    hitch_limit: float

    @classmethod
    def from_config(cls, cfg: Any) -> 'RouteLimits':
        """Build from a ControllerConfig (drive limits of 0 become DEFAULT_ACCEL)."""
        return cls(cfg.hitch_length, cfg.v_max, cfg.omega_max,
                   cfg.accel_limit or DEFAULT_ACCEL[0],
                   cfg.angular_accel_limit or DEFAULT_ACCEL[1], cfg.hitch_limit)


def parse_route(data: Any) -> Tuple[str, List[Segment]]:
    """Return (frame_id, segments) of a route file's content; RouteError naming what is wrong."""
    if not isinstance(data, dict):
        raise RouteError('a route is a mapping with frame_id and segments')
    _known_keys(data, ROUTE_KEYS, 'the route')
    frame = data.get('frame_id', 'odom')
    if not isinstance(frame, str) or not frame:
        raise RouteError('frame_id must be a non-empty string')
    raw = data.get('segments')
    if not isinstance(raw, list) or not raw:
        raise RouteError('segments must be a non-empty list')
    segments = []
    for k, seg in enumerate(raw):
        where = f'segment {k}'
        if not isinstance(seg, dict):
            raise RouteError(f'{where}: must be a mapping with direction and waypoints')
        _known_keys(seg, SEGMENT_KEYS, where)
        direction = seg.get('direction', 'forward')
        if direction not in ('forward', 'reverse'):
            raise RouteError(f"{where}: direction must be 'forward' or 'reverse', got "
                             f'{direction!r}')
        heading = seg.get('final_heading')
        if heading is not None:
            if isinstance(heading, bool) or not isinstance(heading, (int, float)) \
                    or not math.isfinite(heading):
                raise RouteError(f'{where}: final_heading must be a finite number (rad)')
            heading = float(heading)
        segments.append(Segment(direction, _waypoints(seg.get('waypoints'), where), heading))
    for k in range(1, len(segments)):
        gap = float(np.hypot(*(segments[k].waypoints[0] - segments[k - 1].waypoints[-1])))
        if gap > 1e-3:
            raise RouteError(f'segment {k} waypoint 0: starts {gap:.3f} m from where segment '
                             f'{k - 1} ends (segments meet at rest, at one point)')
    return frame, segments


#: The keys of a route file, and of each of its segments (anything else is a typo: refused).
ROUTE_KEYS = ('frame_id', 'segments')
SEGMENT_KEYS = ('direction', 'waypoints', 'final_heading')


def _known_keys(mapping: Dict[Any, Any], known: Tuple[str, ...], where: str) -> None:
    unknown = [k for k in mapping if k not in known]
    if unknown:
        raise RouteError(f"{where}: unknown key {', '.join(map(repr, unknown))} (known: "
                         f"{', '.join(known)})")


def _waypoints(raw: Any, where: str) -> np.ndarray:
    if not isinstance(raw, (list, tuple, np.ndarray)) or len(raw) < 2:
        raise RouteError(f'{where}: waypoints must be a list of at least two [x, y] points')
    pts = []
    for i, p in enumerate(raw):
        try:
            if any(isinstance(v, (bool, str)) for v in p):
                raise TypeError('not numbers')
            x, y = (float(v) for v in p)
        except (TypeError, ValueError):
            raise RouteError(f'{where} waypoint {i}: must be [x, y] numbers, got {p!r}') \
                from None
        if not (math.isfinite(x) and math.isfinite(y)) or max(abs(x), abs(y)) > 1e7:
            raise RouteError(f'{where} waypoint {i}: [{x}, {y}] is not a finite position '
                             'within 1e7 m')
        if pts and math.hypot(x - pts[-1][0], y - pts[-1][1]) < 1e-6:
            continue  # a repeated point
        pts.append((x, y))
    if len(pts) < 2:
        raise RouteError(f'{where}: needs two distinct waypoints')
    return np.array(pts)


# -- geometry ---------------------------------------------------------------------------------
def simplify(points: np.ndarray, tolerance: float) -> np.ndarray:
    """Ramer-Douglas-Peucker: drop points within ``tolerance`` m of the simplified polyline."""
    keep = np.zeros(len(points), dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, len(points) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a, b = points[i], points[j]
        ab = b - a
        n = math.hypot(*ab)
        rel = points[i + 1:j] - a
        dist = (np.abs(ab[0] * rel[:, 1] - ab[1] * rel[:, 0]) / n if n > 0
                else np.hypot(rel[:, 0], rel[:, 1]))
        k = int(np.argmax(dist))
        if dist[k] > tolerance:
            keep[i + 1 + k] = True
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return points[keep]


def _is_dense(points: np.ndarray) -> bool:
    return len(points) >= 5 and float(np.median(np.hypot(*np.diff(points, axis=0).T))) < DENSE


def resample(points: np.ndarray, step: float) -> np.ndarray:
    """Points every ``step`` m of arc length along the polyline (both ends kept)."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    n = max(2, int(round(s[-1] / step)) + 1)
    at = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(at, s, points[:, 0]), np.interp(at, s, points[:, 1])], axis=1)


def denoise(points: np.ndarray, tolerance: float) -> np.ndarray:
    """
    Smooth a dense path along itself (a Gaussian over about ``5 tolerance`` m); ends kept.

    A planner's noise of the order of the tolerance goes; turns of a metre stay (their apex
    moves inward by a few millimetres).
    """
    spacing = float(np.median(np.hypot(*np.diff(points, axis=0).T)))
    width = 5.0 * tolerance / max(spacing, 1e-6)
    m = min(len(points) - 1, int(4 * width) + 1)
    # odd reflection about each end: the ends stay exactly where they are, and straight
    # (curvature 0, as the trailer at rest must start and stop)
    ext = np.concatenate([2.0 * points[0] - points[m:0:-1], points,
                          2.0 * points[-1] - points[-2:-m - 2:-1]])
    out = np.stack([gaussian_filter1d(ext[:, i], width, mode='nearest') for i in (0, 1)],
                   axis=1)
    return out[m:m + len(points)]


def _smoothstep(x: np.ndarray) -> np.ndarray:
    """Septic smoothstep: 0 -> 1 with three vanishing derivatives at both ends."""
    return x ** 4 * (35.0 - 84.0 * x + 70.0 * x * x - 20.0 * x ** 3)


def _blend(corner: np.ndarray, a: np.ndarray, b: np.ndarray, tangent: float,
           step: float) -> np.ndarray:
    """Points of the blend from corner - tangent a to corner + tangent b (unit legs a, b)."""
    turn = math.atan2(a[0] * b[1] - a[1] * b[0], a @ b)
    sigma = np.linspace(0.0, 1.0, 4001)
    heading = math.atan2(a[1], a[0]) + turn * _smoothstep(sigma)
    unit = np.stack([np.cos(heading), np.sin(heading)], axis=1)
    cum = np.concatenate([[[0.0, 0.0]], np.cumsum(0.5 * (unit[1:] + unit[:-1]), axis=0)
                          * (sigma[1] - sigma[0])])  # a blend of length 1
    length = tangent * float(np.hypot(*(a + b))) / float(np.hypot(*cum[-1]))
    n = max(2, int(math.ceil(length / step)) + 1)
    at = np.linspace(0.0, 1.0, n)  # uniform in arc length: the blend runs at unit speed
    pts = np.stack([np.interp(at, sigma, cum[:, 0]), np.interp(at, sigma, cum[:, 1])], axis=1)
    return corner - tangent * a + length * pts


def blend_corners(points: np.ndarray, radius: float, step: float = 0.02) -> np.ndarray:
    """Densify the polyline (every ``step`` m) with each corner blended (module docstring)."""
    n = len(points)
    legs = np.diff(points, axis=0)
    lengths = np.hypot(legs[:, 0], legs[:, 1])
    units = legs / lengths[:, None]
    tangents = np.zeros(n)
    for i in range(1, n - 1):
        turn = math.atan2(units[i - 1][0] * units[i][1] - units[i - 1][1] * units[i][0],
                          units[i - 1] @ units[i])
        tangents[i] = radius * math.tan(min(abs(turn), math.pi - 1e-6) / 2.0)
    for k in range(n - 1):  # two blends may share a leg, but not overlap on it
        need = tangents[k] + tangents[k + 1]
        cap = (0.5 if 0 < k < n - 2 else 0.9) * lengths[k]
        if need > cap and need > 0.0:
            f = cap / need
            tangents[k] *= f
            tangents[k + 1] *= f
    out = [points[:1]]
    for k in range(n - 1):
        a0 = points[k] + tangents[k] * units[k]
        a1 = points[k + 1] - tangents[k + 1] * units[k]
        if k > 0 and tangents[k] > 0.0:
            out.append(_blend(points[k], units[k - 1], units[k], tangents[k], step)[1:])
        span = float(np.hypot(*(a1 - a0)))
        m = max(1, int(math.ceil(span / step)))
        out.append(a0 + np.outer(np.linspace(0.0, 1.0, m + 1)[1:], a1 - a0))
    return _dedupe(np.concatenate(out))


def _dedupe(pts: np.ndarray) -> np.ndarray:
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.hypot(*np.diff(pts, axis=0).T) > 1e-6
    return pts[keep]


class Curve:
    """A quintic spline C(p) in (nearly) arc length p in [0, length], straight at its ends."""

    def __init__(self, points: np.ndarray, start: Optional[Tuple[np.ndarray, float]] = None
                 ) -> None:
        p = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
        # straight at both ends (C'' = C''' = 0): the trailer at rest has beta = 0; or, joining
        # a plan in motion, ``start`` = (unit tangent, curvature in 1/m) there
        ends = [(2, np.zeros(2)), (3, np.zeros(2))]
        first = ends
        if start is not None:
            u, kappa = np.asarray(start[0], dtype=float), float(start[1])
            first = [(1, u), (2, kappa * np.array([-u[1], u[0]]))]
        self.spline = make_interp_spline(p, points, k=5, bc_type=(first, ends))
        self.length = float(p[-1])
        self.derivs = [self.spline.derivative(k) for k in (1, 2, 3)]

    def at(self, p: Any) -> Tuple[np.ndarray, ...]:
        """Return C, C', C'', C''' at p (arrays of shape (..., 2))."""
        return (self.spline(p),) + tuple(dv(p) for dv in self.derivs)


def geometry(seg: Segment, limits: RouteLimits, corner_radius: float, tolerance: float,
             where: str) -> Curve:
    """Return the curve of one segment (module docstring, steps 1-2); RouteError if undrivable."""
    pts = seg.waypoints
    if seg.final_heading is not None:
        # arrive along the final heading: motion along it forward, against it in reverse
        motion = seg.sign * np.array([math.cos(seg.final_heading),
                                      math.sin(seg.final_heading)])
        lead = min(max(2.0 * corner_radius, 2.0 * limits.hitch_length),
                   0.5 * float(np.hypot(*(pts[-1] - pts[-2]))))
        pre = pts[-1] - lead * motion
        pts = np.vstack([pts[:-1], pre, pts[-1:]]) if float(
            np.hypot(*(pre - pts[-2]))) > 1e-3 else pts
    if _is_dense(pts):
        # a planner's path: smoothed along itself, resampled every RESAMPLE m, interpolated
        curve = Curve(resample(denoise(pts, tolerance), RESAMPLE))
    else:
        simple = simplify(pts, tolerance)
        legs = np.diff(simple, axis=0)
        units = legs / np.hypot(legs[:, 0], legs[:, 1])[:, None]
        for i in range(1, len(simple) - 1):
            if units[i - 1] @ units[i] < math.cos(math.radians(179.0)):
                raise RouteError(f'{where} waypoint {_nearest(seg.waypoints, simple[i])}: a '
                                 'hairpin (it turns back on itself); split it into a forward '
                                 'and a reverse segment')
        curve = Curve(blend_corners(simple, corner_radius))
    check_hitch(curve, limits, where, seg.waypoints)
    return curve


def check_hitch(curve: Curve, limits: RouteLimits, where: str, waypoints: np.ndarray) -> None:
    """Raise RouteError naming the waypoint where ``curve`` needs over HITCH_MARGIN x limit."""
    p = np.linspace(0.0, curve.length, max(200, int(curve.length / 0.01)))
    _, c1, c2, _ = curve.at(p)
    kappa = (c1[:, 0] * c2[:, 1] - c1[:, 1] * c2[:, 0]) / np.hypot(c1[:, 0], c1[:, 1]) ** 3
    beta = np.arctan(limits.hitch_length * np.abs(kappa))
    worst = int(np.argmax(beta))
    if beta[worst] > HITCH_MARGIN * limits.hitch_limit:
        xy = curve.at(p[worst])[0]
        raise RouteError(
            f'{where} waypoint {_nearest(waypoints, xy)}: the turn needs |phi - theta| = '
            f'{math.degrees(beta[worst]):.1f} deg > {HITCH_MARGIN:g} x hitch_limit '
            f'{math.degrees(limits.hitch_limit):.1f} deg (radius {1.0 / abs(kappa[worst]):.3f} '
            f'm; widen the turn or lower corner_radius only where the legs are short)')


def _nearest(points: np.ndarray, xy: np.ndarray) -> int:
    return int(np.argmin(np.hypot(*(points - xy).T)))


# -- timing -----------------------------------------------------------------------------------
@dataclass
class Profile:
    """G, H and their derivatives along p (module docstring, step 3) on a uniform grid."""

    p: np.ndarray
    G: np.ndarray
    H: np.ndarray
    dG: np.ndarray
    dH: np.ndarray


def profile_of(curve: Curve, d: float, sign: float, n: int, upto: Optional[float] = None
               ) -> Profile:
    """Evaluate G and H (and d/dp) on n points of the curve (or of its first ``upto`` m)."""
    p = np.linspace(0.0, curve.length if upto is None else min(upto, curve.length), n)
    _, c1, c2, c3 = curve.at(p)
    speed = np.hypot(c1[:, 0], c1[:, 1])
    cross = c1[:, 0] * c2[:, 1] - c1[:, 1] * c2[:, 0]
    kappa = cross / speed ** 3
    dcross = c1[:, 0] * c3[:, 1] - c1[:, 1] * c3[:, 0]
    ddot = c1[:, 0] * c2[:, 0] + c1[:, 1] * c2[:, 1]
    dkappa = (dcross * speed ** 2 - 3.0 * cross * ddot) / speed ** 5 / speed  # d kappa / ds
    g = np.sqrt(1.0 + (d * kappa) ** 2)
    h = kappa + sign * d * dkappa / (1.0 + (d * kappa) ** 2)
    G, H = speed * g, speed * h
    return Profile(p, G, H, np.gradient(G, p), np.gradient(H, p))


def _accel_bounds(x: float, i: int, pr: Profile, lim: RouteLimits, m: float
                  ) -> Tuple[float, float]:
    """Bounds on p'' at grid point i with p'^2 = x from |dv/dt| and |domega/dt|."""
    lo, hi = -math.inf, math.inf
    for coef, slope, bound in ((pr.G[i], pr.dG[i], m * lim.accel_limit),
                               (pr.H[i], pr.dH[i], m * lim.angular_accel_limit)):
        if abs(coef) < 1e-9:
            continue
        a, b = (-bound - x * slope) / coef, (bound - x * slope) / coef
        lo, hi = max(lo, min(a, b)), min(hi, max(a, b))
    return lo, hi


def topp(pr: Profile, lim: RouteLimits, m: float, sign: float = 1.0, x0: float = 0.0
         ) -> np.ndarray:
    """
    Time-optimal p'^2 on the grid within m times each limit (and reverse), ending at rest.

    It starts at rest, or at p'^2 = ``x0`` (m^2/s^2: a plan joined in motion) where the limits
    allow it.
    """
    n = len(pr.p)
    dp = pr.p[1] - pr.p[0]
    xmax = np.minimum((m * lim.v_max / np.maximum(pr.G, 1e-9)) ** 2,
                      (m * lim.omega_max / np.maximum(np.abs(pr.H), 1e-9)) ** 2)
    zero_inertia = np.abs(pr.H) < 1e-6
    xmax[zero_inertia] = np.minimum(xmax[zero_inertia], m * lim.angular_accel_limit
                                    / np.maximum(np.abs(pr.dH[zero_inertia]), 1e-9))
    x = xmax.copy()
    if sign < 0.0:
        x = np.minimum(x, (REVERSE_RATE * lim.hitch_length / np.maximum(pr.G, 1e-9)) ** 2)
    x[0] = min(float(x0), float(x[0]))
    for i in range(n - 1):
        _, hi = _accel_bounds(x[i], i, pr, lim, m)
        x[i + 1] = min(x[i + 1], max(0.0, x[i] + 2.0 * dp * max(hi, 0.0)))
    x[-1] = 0.0
    for i in range(n - 1, 0, -1):
        lo, _ = _accel_bounds(x[i], i, pr, lim, m)
        x[i - 1] = min(x[i - 1], max(0.0, x[i] - 2.0 * dp * min(lo, 0.0)))
    return x


def duration_of(p: np.ndarray, x: np.ndarray) -> float:
    """Time (s) to run the profile p'^2 = x (exact for x linear between grid points)."""
    r = np.sqrt(np.maximum(x, 0.0))
    den = r[1:] + r[:-1]
    if np.any(den <= 0.0):
        return math.inf
    return float(np.sum(2.0 * np.diff(p) / den))


def _odd_smooth(x: np.ndarray, width: float) -> np.ndarray:
    """Gaussian smoothing with odd extensions about both end values (keeps x(0), x(end))."""
    if width <= 0.0:
        return x
    n = len(x)
    ext = np.concatenate([2.0 * x[0] - x[:0:-1], x, 2.0 * x[-1] - x[-2::-1]])
    return gaussian_filter1d(ext, width, mode='nearest')[n - 1:2 * n - 1]


class SegmentTrajectory(Reference):
    """
    z(t) = C(p(t)) of one segment, rest to rest; ``reverse`` for a reversing segment.

    The profile p'^2 = x(p) (a C2 cubic spline) gives the times t(p) (exact where x is linear
    between grid points); p(t) is the quintic spline through them, at rest at both ends, and
    its derivatives are the speed, acceleration and jerk along the path: positions and
    derivatives are of one function, so knots sampled from it (the plan over ROS) interpolate
    consistently.
    """

    def __init__(self, curve: Curve, p: np.ndarray, x: np.ndarray, reverse: bool) -> None:
        self.curve, self.reverse = curve, bool(reverse)
        self.p = p
        self.x = np.maximum(x, 0.0)
        self.x[-1] = 0.0  # (it may start in motion: a plan joined mid-run)
        self.law = CubicSpline(p, self.x)
        self.dlaw = self.law.derivative(1)
        r = np.sqrt(self.x)
        dt = 2.0 * np.diff(p) / np.maximum(r[1:] + r[:-1], 1e-12)
        self.times = np.concatenate([[0.0], np.cumsum(dt)])
        self.duration = float(self.times[-1])
        self._time_law: Optional[List[Any]] = None

    def _law(self) -> List[Any]:
        """Return p(t) and its first three derivatives (built on first use)."""
        if self._time_law is None:
            a0, a1 = (0.5 * float(self.dlaw(v)) for v in (self.p[0], self.p[-1]))
            v0 = math.sqrt(float(self.x[0]))
            spline = make_interp_spline(self.times, self.p, k=5,
                                        bc_type=([(1, v0), (2, a0)], [(1, 0.0), (2, a1)]))
            self._time_law = [spline] + [spline.derivative(k) for k in (1, 2, 3)]
        return self._time_law

    def _p_at(self, t: float) -> float:
        if t <= 0.0:
            return 0.0
        if t >= self.duration:
            return float(self.p[-1])
        return float(min(max(self._law()[0](t), 0.0), self.p[-1]))

    def sample(self, t: float) -> FlatSample:
        """Flat output and its derivatives at t (s), held at the ends."""
        p = self._p_at(t)
        c0, c1, c2, c3 = self.curve.at(p)
        if 0.0 < t < self.duration or (t == 0.0 and self.x[0] > 0.0):
            _, dl, ddl, dddl = self._law()
            v, a, j = float(dl(t)), float(ddl(t)), float(dddl(t))
        else:
            v = a = j = 0.0
        return FlatSample(t, np.asarray(c0, dtype=float), c1 * v, c2 * v * v + c1 * a,
                          c3 * v ** 3 + 3.0 * c2 * v * a + c1 * j)

    def samples(self, times: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """z, z', z'' ((n, 2) each) at ``times`` (s), vectorised (a plan of 10^5 knots)."""
        t = np.asarray(times, dtype=float)
        law, dl, ddl, _ = self._law()
        inside = ((t > 0.0) & (t < self.duration)) | ((t == 0.0) & (self.x[0] > 0.0))
        inner = np.clip(law(np.clip(t, 0.0, self.duration)), 0.0, self.p[-1])
        p = np.where(t <= 0.0, 0.0, np.where(t >= self.duration, self.p[-1], inner))
        v = np.where(inside, dl(np.clip(t, 0.0, self.duration)), 0.0)[:, None]
        a = np.where(inside, ddl(np.clip(t, 0.0, self.duration)), 0.0)[:, None]
        c0, c1, c2, _ = self.curve.at(p)
        return np.asarray(c0, dtype=float), c1 * v, c2 * v * v + c1 * a

    def rest_heading(self, t: float) -> float:
        """Trailer heading (rad) where slow: the curve's tangent there (reversed in reverse)."""
        c1 = self.curve.at(self._p_at(t))[1]
        sign = -1.0 if self.reverse else 1.0
        return math.atan2(sign * c1[1], sign * c1[0])


def time_segment(curve: Curve, sign: float, lim: RouteLimits, smoothing: float = 0.3,
                 speed: float = 0.0) -> Tuple[SegmentTrajectory, float]:
    """
    (trajectory within the limits, time-optimal duration at the full limits) of a curve.

    From rest, or from ``speed`` (m/s of K along the curve: a plan joined in motion), which
    is kept while the rest of the profile is slowed down to fit the limits.
    """
    n = int(min(3000, max(300, curve.length / 0.01)))
    pr = profile_of(curve, lim.hitch_length, sign, n)
    x0 = float(speed) ** 2
    optimal = duration_of(pr.p, topp(pr, lim, 1.0, sign, x0))
    x = topp(pr, lim, MARGIN, sign, x0)
    width = smoothing / (pr.p[1] - pr.p[0])
    feasible = x.copy()
    for _ in range(4):  # smooth, keep under the feasible profile, smooth again
        x = np.minimum(_odd_smooth(x, width), feasible)
    x = _odd_smooth(x, 0.5 * width)
    # slowed uniformly: local slow-downs gave faster plans (1.36-1.40 x the optimum), but the
    # dock route on the realistic plant then missed its goal (tracking too near the limits)
    traj = SegmentTrajectory(curve, pr.p, x, sign < 0.0)
    for _ in range(20):
        ratios = grid_ratios(traj, pr, lim) / 0.98  # (2 % between grid points)
        worst = float(ratios.max())
        if worst <= 1.0:
            break
        x = x * _slow_down(pr, x, max(worst, 1.001), lim, ratios)
        traj = SegmentTrajectory(curve, pr.p, x, sign < 0.0)
    return traj, optimal


def _slow_down(pr: Profile, x: np.ndarray, worst: float, lim: RouteLimits,
               ratios: np.ndarray) -> np.ndarray:
    """
    Factors on p'^2 that slow a profile by ``worst``; a start in motion keeps its speed.

    From rest the factor is uniform (1 / worst^2). In motion it goes from 1 at the start to
    1 / worst^2 over the distance the drive needs to shed the difference at half of
    ``accel_limit`` (a smoothstep: the acceleration stays continuous); uniform when the limits
    are exceeded within that span (``ratios``: value / limit per grid point).
    """
    k = 1.0 / worst ** 2
    span = max(x[0] * (1.0 - k) / (0.5 * lim.accel_limit), 5.0 * (pr.p[1] - pr.p[0]))
    if x[0] <= 0.0 or float(ratios[pr.p <= span].max()) > 1.0:
        return np.full_like(x, k)
    s = np.clip(pr.p / span, 0.0, 1.0)
    return 1.0 - (1.0 - k) * s ** 3 * (10.0 - 15.0 * s + 6.0 * s * s)


def grid_ratios(traj: SegmentTrajectory, pr: Profile, lim: RouteLimits) -> np.ndarray:
    """
    Return, per grid point, the largest value / limit of |v|, |omega|, |dv/dt|, |domega/dt|.

    Speeds scale with k, accelerations with k^2 under a slow-down by k: hence the square roots
    of the acceleration ratios.
    """
    x = np.maximum(traj.law(pr.p), 0.0)
    half_dx = 0.5 * traj.dlaw(pr.p)
    r = np.sqrt(x)
    return np.max([r * pr.G / lim.v_max, np.abs(r * pr.H) / lim.omega_max,
                   np.sqrt(np.abs(half_dx * pr.G + x * pr.dG) / lim.accel_limit),
                   np.sqrt(np.abs(half_dx * pr.H + x * pr.dH) / lim.angular_accel_limit)],
                  axis=0)


def limit_ratio(reference: Reference, lim: RouteLimits, n: int = 3000) -> float:
    """Largest sample / limit over |v|, |omega|, |dv/dt|, |domega/dt| (and |beta| / limit)."""
    from .timescale import profile
    beta, v, w, dv, dw = profile(reference, lim.hitch_length, 0.0, reference.duration, n)
    return float(max(np.abs(v).max() / lim.v_max, np.abs(w).max() / lim.omega_max,
                     np.sqrt(np.abs(dv).max() / lim.accel_limit),
                     np.sqrt(np.abs(dw).max() / lim.angular_accel_limit),
                     np.abs(beta).max() / lim.hitch_limit))


@dataclass
class Route(Reference):
    """
    Segments one after the other in time; ``locate(t)`` gives the segment and its time.

    Planned segments are :class:`SegmentTrajectory`; a route received as knots (``decoding``)
    has sampled ones. ``optimal``: the time-optimal durations, when planned here.
    """

    segments: List[Reference]
    optimal: List[float] = field(default_factory=list)
    frame_id: str = 'odom'
    offsets: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.offsets = np.concatenate([[0.0], np.cumsum([s.duration for s in self.segments])])
        self.duration = float(self.offsets[-1])
        self.reverse = self.segments[0].reverse

    def locate(self, t: float) -> Tuple[int, float]:
        """Return (index of the segment running at t, its local time)."""
        k = int(np.searchsorted(self.offsets, t, side='right')) - 1
        k = min(max(k, 0), len(self.segments) - 1)
        return k, t - float(self.offsets[k])

    def sample(self, t: float) -> FlatSample:
        """Flat output at route time t (s)."""
        k, tl = self.locate(t)
        s = self.segments[k].sample(tl)
        return FlatSample(t, s.z, s.dz, s.ddz, s.dddz)

    def samples(self, times: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """z, z', z'' ((n, 2) each) at route times (s), segment by segment."""
        t = np.asarray(times, dtype=float)
        ks = np.clip(np.searchsorted(self.offsets, t, side='right') - 1, 0,
                     len(self.segments) - 1)
        out = [np.zeros((len(t), 2)) for _ in range(3)]
        for k in np.unique(ks):
            m = ks == k
            for arr, part in zip(out, self.segments[k].samples(t[m] - self.offsets[k])):
                arr[m] = part
        return out[0], out[1], out[2]

    def rest_heading(self, t: float) -> float:
        """Trailer heading (rad) at rest at route time t."""
        k, tl = self.locate(t)
        return self.segments[k].rest_heading(tl)

    def state(self, t: float, d: float) -> Any:
        """Flat inverse at route time t with the running segment's direction."""
        k, tl = self.locate(t)
        return self.segments[k].state(tl, d)

    def report(self) -> Dict[str, Any]:
        """Durations (s): planned and time-optimal per segment and in total."""
        return {'duration': self.duration, 'optimal_duration': float(sum(self.optimal)),
                'segments': [{'direction': 'reverse' if s.reverse else 'forward',
                              'duration': s.duration, 'optimal_duration': o,
                              'length': s.curve.length}
                             for s, o in zip(self.segments, self.optimal)]}

    def path_points(self, step: float = 0.005) -> np.ndarray:
        """Points of the planned path of K every ``step`` m (or s, for sampled segments)."""
        out = []
        for seg in self.segments:
            curve = getattr(seg, 'curve', None)
            if curve is not None:
                out.append(curve.at(np.linspace(0.0, curve.length,
                                                max(2, int(curve.length / step))))[0])
            else:
                out.append(np.array([seg.sample(t).z for t in
                                     np.linspace(0.0, seg.duration,
                                                 max(2, int(seg.duration / step)))]))
        return np.concatenate(out)


def plan_route(segments: Sequence[Segment], limits: RouteLimits, corner_radius: float = 1.0,
               tolerance: float = 0.08, frame_id: str = 'odom') -> Route:
    """Plan every segment (module docstring); RouteError naming the segment if one cannot."""
    if not segments:
        raise RouteError('a route needs at least one segment')
    curves = [geometry(s, limits, corner_radius, tolerance, f'segment {k}')
              for k, s in enumerate(segments)]
    for k in range(1, len(curves)):
        end = curves[k - 1].at(curves[k - 1].length)[1]
        start = curves[k].at(0.0)[1]
        cos = float(end @ start / (np.hypot(*end) * np.hypot(*start)))
        angle = math.degrees(math.acos(max(-1.0, min(1.0, abs(cos)))))
        if angle > 2.0:
            raise RouteError(f'segment {k} waypoint 0: the segments meet at {angle:.1f} deg '
                             'off one tangent line; the hitch angle cannot jump at rest (start '
                             'the segment along the line the previous one ended on)')
    trajs, optimal = [], []
    for curve, seg in zip(curves, segments):
        traj, opt = time_segment(curve, seg.sign, limits)
        trajs.append(traj)
        optimal.append(opt)
    return Route(trajs, optimal, frame_id)


def load_route(path: str) -> Tuple[str, List[Segment]]:
    """Read and parse a route YAML file; RouteError (with the path) if unreadable."""
    import yaml
    try:
        with open(path, 'rb') as fh:
            data = yaml.safe_load(fh.read().decode('utf-8'))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise RouteError(f'route file {path}: {exc}'.splitlines()[0]) from None
    except RecursionError:
        raise RouteError(f'route file {path}: nested too deeply to be a route') from None
    try:
        return parse_route(data)
    except RouteError as exc:
        raise RouteError(f'route file {path}: {exc}') from None
