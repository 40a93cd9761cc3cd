"""
``trajectory_publisher``: the plan for the trailer axle midpoint K.

The S-curve from ``start`` to ``goal``, or a route (``route_file``: segments forward and in
reverse, ``core.routes``), or, with ``path_topic``, every nav_msgs/Path received (a planner's,
e.g. Nav2's ``plan``) planned from the trailer's position at once. Publishes the whole plan on
``reference/trajectory`` (MultiDOFJointTrajectory, latched), the path on ``reference/path``
(nav_msgs/Path, latched) and the current reference sample on ``reference/odom``
(nav_msgs/Odometry). Starts after ``start_delay`` s, or on the first ``trailer/odom`` when
``start_on_odom``; ``~/restart`` (std_srvs/Trigger) starts it again now. Routes are planned
within ``v_max``, ``omega_max``, ``accel_limit``, ``angular_accel_limit`` and ``hitch_limit``
(the controller's); a path that cannot be driven is refused with one ERROR line, and the
previous plan stays. So is one that cannot be planned in bounded time and memory: empty, longer
than ``max_path_length`` or ``max_plan_duration``, or farther than ``max_start_offset`` from the
trailer. A path received while a plan runs is joined onto it ``replan_lead`` s ahead
(``core.replan``): the controller takes it over in motion, without a stop (Nav2 re-plans about
once a second). Paths are decoded and planned in a thread (``path_planning``); a plan is
stamped with its start once it is ready to send.
"""

import math
import sys
from typing import Any, Optional

from nav_msgs.msg import Odometry, Path
import numpy as np
from rclpy.node import Node
from std_srvs.srv import Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory

from .common import LATCHED_QOS, run_node, SWITCH_INTERVAL
from .conversions import EncodedPlan
from .packed import odometry_packer
from .params import declare_parameters
from .path_planning import Job, PathPlanner, route_limits
from .plan_relay import RELAY_SUFFIX
from ..config_file import route_path
from ..core.parameters import TRAJECTORY
from ..core.planner import CubicSCurve, Reference
from ..core.routes import load_route, plan_route, RouteError
from ..decoding import InputError, plan_from_cdr, planar_pose


class TrajectoryPublisherNode(Node):
    """Plans the cubic S-curve and publishes it (see module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('trajectory_publisher', **kwargs)
        self.p = declare_parameters(self, TRAJECTORY)
        self.reference: Optional[Reference] = None
        self.pose: Optional[tuple] = None  # the trailer's (x, y, theta), for paths
        self._pending_path: Optional[bytes] = None  # a path that came before the pose
        if self.p['path_topic']:
            what = f"paths on {self.resolve_topic_name(self.p['path_topic'])}"
        elif self.p['route_file']:
            path = route_path(self.p['route_file'])
            frame, segments = load_route(path)
            length = sum(float(np.hypot(*np.diff(s.waypoints, axis=0).T).sum())
                         for s in segments)
            if length > self.p['max_path_length']:
                raise ValueError(f'route file {path}: {length:.0f} m of waypoints > '
                                 f"max_path_length {self.p['max_path_length']:g} m")
            if frame != self.p['frame_id']:
                raise ValueError(f"route file {path}: frame_id '{frame}', the plan's frame_id "
                                 f"is '{self.p['frame_id']}'")
            try:
                self.reference = plan_route(segments, route_limits(self.p),
                                            self.p['corner_radius'], self.p['path_tolerance'])
            except RouteError as exc:
                raise ValueError(f'route file {path}: {exc}') from None
            if self.reference.duration > self.p['max_plan_duration']:
                raise ValueError(f'route file {path}: its plan takes '
                                 f'{self.reference.duration:.0f} s > max_plan_duration '
                                 f"{self.p['max_plan_duration']:g} s")
            what = (f'route {path}: {len(segments)} segments, '
                    f'{self.reference.duration:.2f} s')
        else:
            self.reference = CubicSCurve(self.p['start'], self.p['goal'], self.p['duration'],
                                         self.p['reverse'])
            what = (f"S-curve {list(self.p['start'])} -> {list(self.p['goal'])} m in "
                    f"{self.p['duration']} s")
        self.traj_pub = self.create_publisher(MultiDOFJointTrajectory, 'reference/trajectory',
                                              LATCHED_QOS)
        self.path_pub = self.create_publisher(Path, 'reference/path', LATCHED_QOS)
        self.odom_pub = self.create_publisher(Odometry, 'reference/odom', 10)
        self._odom_bytes = odometry_packer(self.p['frame_id'], self.p['child_frame_id'])
        self.start_ns: Optional[int] = None
        self._start_wanted = False  # a start waiting for the controller (controller_node)
        self.sampled = None
        self._previous: Optional[tuple] = None  # (sampled, start ns) of the plan a join follows
        self._encoded: Optional[tuple] = None  # (reference, its EncodedPlan)
        if self.reference is not None:
            self._encode()  # before the executor runs: a fleet's other vehicles are not held up
        self.odom_sub = None
        if self.p['start_on_odom'] or self.p['path_topic']:
            self.odom_sub = self.create_subscription(Odometry, self.p['start_topic'],
                                                     self._on_odom, 10)
        else:
            self._request_start()
        if self.p['path_topic']:
            self.create_subscription(Path, self.p['path_topic'], self._on_path, 10, raw=True)
        self.planner = PathPlanner(self)
        self.srv = self.create_service(Trigger, '~/restart', self._on_restart)
        self.timer = self.create_timer(1.0 / self.p['reference_rate'], self._tick)
        self.get_logger().info(
            f'{what}; ' + ('waiting for a path' if self.p['path_topic'] else
                           f"waiting for {self.p['start_topic']}" if self.odom_sub
                           else 'started' if self.start_ns is not None
                           else f"waiting for {self.p['controller_node']}"))

    def _encode(self) -> None:
        """Sample the plan's knots now (10^5 in well under a second), so the start only stamps."""
        enc = EncodedPlan.of(self.reference, self.p['sample_rate'], self.p['hitch_length'],
                             self.p['frame_id'])
        self.sampled = plan_from_cdr(enc.knots)
        self._encoded = (self.reference, enc)

    def _controller_ready(self) -> bool:
        """
        Tell whether ``controller_node`` subscribes to the plan (or nothing to wait for).

        With ``plan_receiver: process`` its child ``<controller_node>_plan_relay`` does.
        """
        name = self.p['controller_node']
        return not name or any(info.node_name in (name, name + RELAY_SUFFIX) for info in
                               self.get_subscriptions_info_by_topic(self.traj_pub.topic_name))

    def _request_start(self) -> None:
        """Start now if the controller is there, else as soon as it subscribes (``_tick``)."""
        if self._controller_ready():
            self._start_wanted = False
            self._start(self.get_clock().now().nanoseconds)
        elif not self._start_wanted:
            self._start_wanted = True
            self.get_logger().info(
                f"plan ready; it starts once {self.p['controller_node']} subscribes to "
                f'{self.traj_pub.topic_name} (controller_node)')

    def _start(self, now_ns: int) -> None:
        if self._encoded is None or self._encoded[0] is not self.reference:
            self._encode()
        self._publish_plan(now_ns + int(round(self.p['start_delay'] * 1e9)))
        self.get_logger().info(f'trajectory starts at t = {self.start_ns * 1e-9:.3f} s')

    def _publish_plan(self, start_ns: int) -> None:
        """Send the encoded plan and its path, starting at ``start_ns``."""
        self.start_ns = start_ns
        traj, path = self._encoded[1].stamped(start_ns)
        self.traj_pub.publish(traj)
        self.path_pub.publish(path)

    def _on_odom(self, msg: Odometry) -> None:
        try:
            self.pose = planar_pose(msg)
        except InputError:
            return
        if self._pending_path is not None:
            self._on_path(self._pending_path)
        if self.start_ns is None and self.reference is not None:
            self._request_start()

    def _on_path(self, raw: bytes) -> None:
        """Take a path (bytes): planned in a thread from the trailer or onto the plan running."""
        if self.pose is None:  # the plan starts where the trailer is: at its first odometry
            self._pending_path = raw
            self.get_logger().info(f"path received before any {self.p['start_topic']}: "
                                   "planned as soon as the trailer's pose is known")
            return
        self._pending_path = None
        now = self.get_clock().now().nanoseconds
        running = (self.reference is not None and self.start_ns is not None
                   and now < self.start_ns + int(self.reference.duration * 1e9))
        self.planner.submit(Job(bytes(raw), self.pose,
                                (self.reference, self.start_ns) if running else None,
                                self.p['replan_lead'] if running else 0.0))

    def _take_paths(self) -> None:
        """Take what the path planner finished: stamp and send it, or log why not."""
        log = self.get_logger()
        for out in self.planner.take():
            if out.kind == 'error':
                log.error(out.line)
            elif out.kind == 'rest':
                self.reference, self.sampled = out.plan, out.sampled
                self._encoded = (out.plan, out.encoded)
                log.info(out.line)
                self._request_start()
            elif self.get_clock().now().nanoseconds < out.start_ns - 20_000_000:
                # joined, and ready before its join with room to send: it starts there
                # (reference/odom follows the running plan until then)
                self._previous = (self.sampled, self.start_ns)
                self.reference, self.sampled = out.plan, out.sampled
                self._encoded = (out.plan, out.encoded)
                self._publish_plan(out.start_ns)
                log.info(f'{out.line}, from {out.start_ns * 1e-9:.3f} s')
            elif out.job.attempt < 2:  # too late for its join: again, further ahead
                job = out.job
                job.lead, job.attempt = 2.0 * job.lead, job.attempt + 1
                if self.reference is not None and self.start_ns is not None:
                    job.running = (self.reference, self.start_ns)
                self.planner.submit(job)
            else:
                log.error(f'path refused: planning it took longer than {out.job.lead:.2f} s '
                          '(replan_lead, doubled twice); keeping the previous plan')

    def _on_restart(self, request: Trigger.Request, response: Trigger.Response
                    ) -> Trigger.Response:
        if self.reference is None:
            response.success = False
            response.message = 'no plan yet (waiting for a path)'
            return response
        self._start(self.get_clock().now().nanoseconds)
        response.success = True
        response.message = f'restarted at t = {self.start_ns * 1e-9:.3f} s'
        return response

    def _tick(self) -> None:
        self._take_paths()
        if self._start_wanted:
            self._request_start()
        if self.start_ns is None:
            return
        if self.odom_sub is not None and not self.p['path_topic']:
            # started, and no path will need the pose: stop decoding 100 Hz of odometry
            self.destroy_subscription(self.odom_sub)
            self.odom_sub = None
        now = self.get_clock().now().nanoseconds
        sampled, start = self.sampled, self.start_ns
        if self._previous is not None and now < start:  # (before a joined plan's start)
            sampled, start = self._previous
        else:
            self._previous = None
        st = sampled.state((now - start) * 1e-9, self.p['hitch_length'])
        self.odom_pub.publish(self._odom_bytes.pack(
            now, st.x, st.y, math.sin(0.5 * st.theta), math.cos(0.5 * st.theta), st.v_trailer,
            st.theta_dot))

    @property
    def finished(self) -> bool:
        """Tell whether the trajectory's end time has passed."""
        if self.start_ns is None or self.reference is None:
            return False
        return self.get_clock().now().nanoseconds > self.start_ns + int(
            math.ceil(self.reference.duration * 1e9))


def main(args: Optional[list] = None) -> int:
    """Entry point of ``ros2 run tractor_trailer_ros trajectory_publisher``."""
    sys.setswitchinterval(SWITCH_INTERVAL)  # (paths are planned in a thread of this process)
    return run_node(TrajectoryPublisherNode, args, node_name=TRAJECTORY)


if __name__ == '__main__':
    sys.exit(main())
