"""
``trajectory_publisher``: the S-curve plan for the trailer axle midpoint K.

Publishes the whole plan on ``reference/trajectory`` (MultiDOFJointTrajectory, latched), the
path on ``reference/path`` (nav_msgs/Path, latched) and the current reference sample on
``reference/odom`` (nav_msgs/Odometry). Starts after ``start_delay`` s, or on the first
``trailer/odom`` when ``start_on_odom``; ``~/restart`` (std_srvs/Trigger) starts it again now.
"""

import math
from typing import Any, Optional

from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from std_srvs.srv import Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory

from .common import LATCHED_QOS, run_node
from .conversions import make_odometry, ns_to_time, trajectory_to_msg, trajectory_to_path
from .params import declare_parameters
from ..core.parameters import TRAJECTORY
from ..core.planner import CubicSCurve
from ..decoding import trajectory_from_msg


class TrajectoryPublisherNode(Node):
    """Plans the cubic S-curve and publishes it (see module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('trajectory_publisher', **kwargs)
        self.p = declare_parameters(self, TRAJECTORY)
        self.reference = CubicSCurve(self.p['start'], self.p['goal'], self.p['duration'],
                                     self.p['reverse'])
        self.traj_pub = self.create_publisher(MultiDOFJointTrajectory, 'reference/trajectory',
                                              LATCHED_QOS)
        self.path_pub = self.create_publisher(Path, 'reference/path', LATCHED_QOS)
        self.odom_pub = self.create_publisher(Odometry, 'reference/odom', 10)
        self.start_ns: Optional[int] = None
        self.sampled = None
        self.odom_sub = None
        if self.p['start_on_odom']:
            self.odom_sub = self.create_subscription(Odometry, self.p['start_topic'],
                                                     self._on_odom, 10)
        else:
            self._start(self.get_clock().now().nanoseconds)
        self.srv = self.create_service(Trigger, '~/restart', self._on_restart)
        self.timer = self.create_timer(1.0 / self.p['reference_rate'], self._tick)
        self.get_logger().info(
            f"S-curve {list(self.p['start'])} -> {list(self.p['goal'])} m in "
            f"{self.p['duration']} s; "
            + (f"waiting for {self.p['start_topic']}" if self.odom_sub else 'started'))

    def _start(self, now_ns: int) -> None:
        self.start_ns = now_ns + int(round(self.p['start_delay'] * 1e9))
        msg = trajectory_to_msg(self.reference, ns_to_time(self.start_ns), self.p['frame_id'],
                                'trailer', self.p['sample_rate'], self.p['hitch_length'])
        self.sampled, _ = trajectory_from_msg(msg)
        self.traj_pub.publish(msg)
        self.path_pub.publish(trajectory_to_path(msg))
        self.get_logger().info(f'trajectory starts at t = {self.start_ns * 1e-9:.3f} s')

    def _on_odom(self, msg: Odometry) -> None:
        if self.start_ns is None:
            self._start(self.get_clock().now().nanoseconds)

    def _on_restart(self, request: Trigger.Request, response: Trigger.Response
                    ) -> Trigger.Response:
        self._start(self.get_clock().now().nanoseconds)
        response.success = True
        response.message = f'restarted at t = {self.start_ns * 1e-9:.3f} s'
        return response

    def _tick(self) -> None:
        if self.start_ns is None:
            return
        now = self.get_clock().now().nanoseconds
        t = (now - self.start_ns) * 1e-9
        st = self.sampled.state(t, self.p['hitch_length'])
        self.odom_pub.publish(make_odometry(ns_to_time(now), self.p['frame_id'],
                                            self.p['child_frame_id'], st.x, st.y, st.theta,
                                            st.v_trailer, st.theta_dot))

    @property
    def finished(self) -> bool:
        """Tell whether the trajectory's end time has passed."""
        if self.start_ns is None:
            return False
        return self.get_clock().now().nanoseconds > self.start_ns + int(
            math.ceil(self.reference.duration * 1e9))


def main(args: Optional[list] = None) -> int:
    """Entry point of ``ros2 run tractor_trailer_ros trajectory_publisher``."""
    return run_node(TrajectoryPublisherNode, args)


if __name__ == '__main__':
    import sys
    sys.exit(main())
