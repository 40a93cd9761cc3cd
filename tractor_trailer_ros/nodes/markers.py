"""
RViz / Foxglove pictures of one tractor-trailer: visualization_msgs/MarkerArray.

Namespaces (``ns``): ``tractor`` and ``trailer`` (outlines, LINE_STRIP), ``hitch`` (the drawbar
from K to the tractor's axle centre P, LINE_LIST), ``plan`` (the planned path of K, LINE_STRIP)
and ``trail`` (where K has been, LINE_STRIP), all in the plan's fixed frame. The outlines are
drawn from the hitch length d (m): a tractor 1.2 d long behind and ahead of P, a trailer from
0.3 d behind K to 0.2 d short of P, both 0.5 m wide (pictures, not collision shapes). A tugger
train (``core.train``): one ``trailer`` outline per cart (ids 0 for the last, the tracked one,
1 ... N - 1 from the tractor back), each from its own d_i, and every drawbar in ``hitch``.
"""

from collections import deque
import math
import time
from typing import Any, Deque, Iterable, List, Optional, Sequence, Tuple

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
import numpy as np
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from .conversions import ns_to_time
from .packed import PackedMessage
from ..core.train import axles, Train

WIDTH = 0.5  # m


def _box(cx: float, cy: float, heading: float, back: float, front: float,
         width: float = WIDTH) -> List[Tuple[float, float]]:
    """Return the closed outline of a rectangle from ``back`` behind to ``front`` ahead (m)."""
    c, s = math.cos(heading), math.sin(heading)
    h = 0.5 * width
    corners = [(-back, -h), (front, -h), (front, h), (-back, h), (-back, -h)]
    return [(cx + c * u - s * w, cy + s * u + c * w) for u, w in corners]


def outlines(q: Sequence[float], d: float, train: Optional[Train] = None) -> dict:
    """
    Return polylines ((x, y) lists, m) of the tractor, trailer and hitch at q.

    A ``train``'s: ``trailer`` the last cart's, ``carts`` the others' (tractor first),
    ``hitch`` every drawbar (pairs of points).
    """
    if train is None:
        x, y, phi, theta = (float(v) for v in q)
        px, py = x + d * math.cos(theta), y + d * math.sin(theta)
        return {'tractor': _box(px, py, phi, 0.4 * d + 0.2, 0.8 * d + 0.2),
                'trailer': _box(x, y, theta, 0.3 * d + 0.2, 0.8 * d),
                'hitch': [(x, y), (px, py)], 'carts': []}
    points = axles(q, train)
    headings = [float(h) for h in q[2:]]
    d0 = train.hitch_lengths[0]
    boxes, bars = [], []
    for i in range(1, train.n + 1):
        di, th = train.hitch_lengths[i - 1], headings[i]
        (xi, yi), (xp, yp) = points[i], points[i - 1]
        boxes.append(_box(xi, yi, th, 0.3 * di + 0.2, 0.8 * di))
        hx, hy = xi + di * math.cos(th), yi + di * math.sin(th)  # (its hitch point)
        bars += [(xi, yi), (hx, hy), (hx, hy), (xp, yp)]
    return {'tractor': _box(points[0][0], points[0][1], headings[0], 0.4 * d0 + 0.2,
                            0.8 * d0 + 0.2),
            'trailer': boxes[-1], 'hitch': bars, 'carts': boxes[:-1]}


def _marker(ns: str, kind: int, frame: str, stamp: Time, points: Iterable[Tuple[float, float]],
            rgba: Tuple[float, float, float, float], width: float) -> Marker:
    m = Marker(ns=ns, id=0, type=kind, action=Marker.ADD)
    m.header.frame_id, m.header.stamp = frame, stamp
    m.pose.orientation.w = 1.0
    m.scale.x = width
    m.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
    m.points = [Point(x=float(px), y=float(py), z=0.0) for px, py in points]
    return m


def vehicle_markers(q: Sequence[float], d: float, frame: str, stamp: Time,
                    plan: Sequence[Tuple[float, float]] = (),
                    trail: Sequence[Tuple[float, float]] = (),
                    train: Optional[Train] = None) -> MarkerArray:
    """Return the MarkerArray of the vehicle at q, its planned path and the trail of K."""
    shapes = outlines(q, d, train)
    out = [_marker('tractor', Marker.LINE_STRIP, frame, stamp, shapes['tractor'],
                   (0.1, 0.4, 0.9, 1.0), 0.04),
           _marker('trailer', Marker.LINE_STRIP, frame, stamp, shapes['trailer'],
                   (0.9, 0.5, 0.1, 1.0), 0.04),
           _marker('hitch', Marker.LINE_LIST, frame, stamp, shapes['hitch'],
                   (0.2, 0.2, 0.2, 1.0), 0.03)]
    for i, cart in enumerate(shapes['carts'], start=1):
        m = _marker('trailer', Marker.LINE_STRIP, frame, stamp, cart, (0.9, 0.6, 0.3, 1.0),
                    0.04)
        m.id = i
        out.append(m)
    if len(plan) >= 2:
        out.append(_marker('plan', Marker.LINE_STRIP, frame, stamp, plan,
                           (0.2, 0.8, 0.2, 0.8), 0.02))
    if len(trail) >= 2:
        out.append(_marker('trail', Marker.LINE_STRIP, frame, stamp, trail,
                           (0.9, 0.1, 0.1, 0.8), 0.02))
    return MarkerArray(markers=out)


class VehiclePacker:
    """
    The vehicle's three markers as bytes, packed in place (``nodes/packed``): ``pack(ns, q)``.

    What ``vehicle_markers(q, d, frame, stamp)`` serializes to, without a message object: the
    markers go out at 5 Hz beside a 100 Hz loop, and building 12 Points, 3 Markers and their
    conversion each time costs more than the loop's own step.
    """

    SHAPES = ('tractor', 'trailer', 'hitch')

    def __init__(self, d: float, frame: str, train: Optional[Train] = None) -> None:
        self.d, self.frame, self.train = float(d), frame, train
        q0 = (0.0,) * (4 if train is None else train.n + 3)
        prototype = vehicle_markers(q0, self.d, frame, Time(), train=train)
        fields = [f'markers[{i}].points[{j}].{axis}' for i, m in enumerate(prototype.markers)
                  for j in range(len(m.points)) for axis in 'xy']
        self._packed = PackedMessage(
            prototype, [f'markers[{i}].header.stamp' for i in range(len(prototype.markers))],
            fields)

    def pack(self, stamp_ns: int, q: Sequence[float]) -> bytes:
        """Return the serialized MarkerArray of the vehicle at q, stamped ``stamp_ns`` (ns)."""
        shapes = outlines(q, self.d, self.train)
        polylines = [shapes[name] for name in self.SHAPES] + shapes['carts']
        return self._packed.pack(stamp_ns, *(float(c) for line in polylines
                                             for point in line for c in point))


#: Seconds (steady) between two markers of the plan and the trail (``MarkerPublisher``).
PATHS_PERIOD = 2.0


class MarkerPublisher:
    """
    The controller's MarkerArray on ``visualization`` at ``rate`` Hz (steady clock).

    The measured vehicle every time, as bytes packed in place (``VehiclePacker``: 8 µs, where
    building and serializing its message took 0.1 ms and slowed the control step after it);
    the plan and the trail of K only with a new plan and every ``PATHS_PERIOD`` s (400 and 500
    points: about 2 ms, during which the executor runs no control step); a new plan is sampled
    then, not in the control step that takes it. ``host``: the node whose executor runs the
    timer (the Nav2 server's second node), by default ``node``.
    """

    def __init__(self, node: Any, rate: float, host: Any = None) -> None:
        from rclpy.clock import Clock, ClockType
        self.node = node  # (its estimator, config and parameters are drawn)
        host = host or node  # (the node whose executor runs the timer)
        #: The state is read under the step's lock (the watchdog records commands meanwhile).
        self._lock = getattr(node, '_step_lock', None)
        self.pub = host.create_publisher(MarkerArray, 'visualization', 1)
        self.plan_points: List[Tuple[float, float]] = []
        self._plan: Any = None  # a new plan, sampled at the next markers (not in the step)
        self.trail: Deque[Tuple[float, float]] = deque(maxlen=2000)
        self._paths_sent = -math.inf  # steady time of the last plan and trail markers
        self._packer: Optional[VehiclePacker] = None
        host.create_timer(1.0 / rate, self.publish, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def set_plan(self, reference: Any) -> None:
        """Take a new plan's path (drawn with the next markers, sampled then)."""
        self._plan = reference
        self._paths_sent = -math.inf

    def _sample_plan(self) -> None:
        reference, self._plan = self._plan, None
        n = int(min(400, max(2, reference.duration * 20)))
        z = reference.samples(np.linspace(0.0, reference.duration, n))[0]
        self.plan_points = [(float(x), float(y)) for x, y in z]

    def publish(self) -> None:
        """Publish the markers of the vehicle as the controller measures it now."""
        node = self.node
        now_ns = node.get_clock().now().nanoseconds
        if self._lock is not None:
            with self._lock:
                q = node.estimator.state(now_ns * 1e-9)
        else:
            q = node.estimator.state(now_ns * 1e-9)
        if q is None or not np.all(np.isfinite(q)):
            return
        self.trail.append((float(q[0]), float(q[1])))
        d, frame = node.config.hitch_length, node.p['frame_id']
        steady = time.monotonic()
        if steady - self._paths_sent >= PATHS_PERIOD:
            self._paths_sent = steady
            if self._plan is not None:
                self._sample_plan()
            trail = list(self.trail)[::max(1, len(self.trail) // 500)]
            self.pub.publish(vehicle_markers(q, d, frame, ns_to_time(now_ns), self.plan_points,
                                             trail, node.config.train))
            return
        if self._packer is None or (self._packer.d, self._packer.frame) != (d, frame):
            self._packer = VehiclePacker(d, frame, node.config.train)
        self.pub.publish(self._packer.pack(now_ns, q))
