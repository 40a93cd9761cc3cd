"""
``flatness_controller``: makes the trailer track ``reference/trajectory`` through ``cmd_vel``.

A thin adapter: ``controller_intake`` (decode, validate and check each input) ->
``core.estimation`` (the measured state, predicted to now) -> ``core.supervisor`` (plan, law and
safety rules) -> publish; ``controller_plans`` owns the plan, ``markers`` the pictures.
Inputs: ``trailer/odom`` (K and theta), the tractor heading phi from ``tractor/odom`` or the
hitch angle from ``joint_states`` (``heading_source``), or without trailer odometry the tractor
pose and the hitch angle (``trailer_pose_source: tractor_and_hitch``); the plan on
``reference/trajectory``. Output: ``cmd_vel`` (Twist; TwistStamped with ``cmd_stamped``, as
ros2_control's diff_drive_controller takes in Jazzy) at ``control_rate``, ``diagnostics``,
``reference/active`` (the plan as tracked) and ``visualization`` (MarkerArray).

The control step runs on the ROS clock (sim time if ``use_sim_time``); the diagnostics run
on the steady clock, and a watchdog in a thread of its own (``step_watchdog``), so a stalled
``/clock`` or a callback that blocks the executor still gives a zero Twist and a WARN that says
why.
"""

import sys
from typing import Any, Optional

from rclpy.node import Node

from .common import realtime_priority, run_node, SWITCH_INTERVAL
from .control_loop import cmd_packer, configs, ControlLoop, HAVE_MARKERS, stall_cause  # noqa: F401
from .controller_plans import directions  # noqa: F401 - re-exported
from .params import declare_parameters
from ..core.parameters import CONTROLLER


class FlatnessControllerNode(ControlLoop, Node):
    """Measured state + plan -> supervisor and law -> cmd_vel (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('flatness_controller', **kwargs)
        self.p = declare_parameters(self, CONTROLLER)
        if self.p['use_realtime_priority']:
            why = realtime_priority()
            if why:
                self.get_logger().warning(f'use_realtime_priority: {why}')
        self.build_control()


def main(args: Optional[list] = None) -> int:
    """Entry point of ``ros2 run tractor_trailer_ros flatness_controller``."""
    sys.setswitchinterval(SWITCH_INTERVAL)  # (plans are decoded in a thread of this process)
    return run_node(FlatnessControllerNode, args, on_shutdown=lambda n: n.stop(wait=0.5),
                    node_name=CONTROLLER)


if __name__ == '__main__':
    sys.exit(main())
