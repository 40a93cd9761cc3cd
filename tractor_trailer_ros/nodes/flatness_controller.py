"""
``flatness_controller``: makes the trailer track ``reference/trajectory`` through ``cmd_vel``.

Inputs: ``trailer/odom`` (K and theta), the tractor heading phi from ``tractor/odom`` or the hitch
angle from ``joint_states`` (``heading_source``), and the plan on ``reference/trajectory``. A
tractor without trailer odometry sets ``trailer_pose_source: tractor_and_hitch``: K and theta are
then computed from ``tractor/odom`` and the hitch angle in ``joint_states`` (theta = phi - beta,
K = P - d (cos theta, sin theta)).
Output: ``cmd_vel`` (Twist; TwistStamped with ``cmd_stamped``, as ros2_control's
diff_drive_controller takes in Jazzy) at ``control_rate``, and ``diagnostics``.

The command is zero whenever the inputs cannot be trusted: no plan yet, before its start or after
its end, an input older than ``input_timeout`` on the steady clock (so a stalled ``/clock`` cannot
hide it), a non-finite input or result, or a hitch angle beyond ``jackknife_limit``.
"""

import math
import threading
import time
from typing import Any, Dict, List, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from .common import LATCHED_QOS, run_node
from .conversions import make_twist, msg_to_trajectory, ns_to_time, odometry_is_finite
from .conversions import odometry_values, quaternion_to_yaw, time_to_ns
from .params import controller_config, CONTROLLER_KEYS, declare, Spec, validated_update
from ..core.controllers import Command, make_controller
from ..core.model import hitch_angle, rk4_step

EXTRA = {
    'heading_source': Spec('tractor_odom', "tractor heading from 'tractor_odom' or "
                           "'joint_states' (hitch angle)"),
    'trailer_pose_source': Spec('trailer_odom', "trailer pose from 'trailer_odom', or from "
                                "'tractor_and_hitch' (tractor/odom + joint_states)"),
    'hitch_joint': Spec('hitch_joint', 'joint name of the hitch angle in joint_states'),
    'cmd_stamped': Spec(False, 'publish geometry_msgs/TwistStamped instead of Twist'),
    'predict_latency': Spec(True, 'predict the state from its stamp to now with model (1) and '
                            'the last command'),
    'diagnostics_rate': Spec(2.0, 'rate of diagnostics (Hz)', (0.01, 100.0)),
    'plan_in_background': Spec(True, "controller 'optimal': solve the plan in a thread, zero "
                               'Twist meanwhile (false: block the executor, for lock-step sim)'),
}
RUNTIME = CONTROLLER_KEYS + ('input_timeout', 'jackknife_limit', 'predict_latency')
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


class FlatnessControllerNode(Node):
    """Thin adapter: measured state + plan -> core controller -> cmd_vel (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('flatness_controller', **kwargs)
        names = list(CONTROLLER_KEYS) + ['input_timeout', 'jackknife_limit', 'frame_id']
        self.p: Dict[str, Any] = declare(self, names + list(EXTRA), EXTRA)
        self._check(self.p)
        self.config = controller_config(self.p)
        if self.p['heading_source'] not in ('tractor_odom', 'joint_states'):
            raise ValueError("heading_source must be 'tractor_odom' or 'joint_states', got "
                             f"{self.p['heading_source']!r}")
        if self.p['trailer_pose_source'] not in ('trailer_odom', 'tractor_and_hitch'):
            raise ValueError("trailer_pose_source must be 'trailer_odom' or "
                             f"'tractor_and_hitch', got {self.p['trailer_pose_source']!r}")
        if self.p['trailer_pose_source'] == 'tractor_and_hitch':
            self.required = ('tractor/odom', 'joint_states')
        else:
            self.required = ('trailer/odom', 'tractor/odom' if self.p['heading_source'] ==
                             'tractor_odom' else 'joint_states')
        # latest value and steady-clock receipt time of each input:
        # trailer/odom (x, y, theta, stamp_ns), tractor/odom (x, y, phi, stamp_ns),
        # joint_states (beta, stamp_ns)
        self.inputs: Dict[str, Optional[tuple]] = dict.fromkeys(self.required)
        self.received: Dict[str, float] = dict.fromkeys(self.required, -math.inf)
        self.reference = None
        self.start_ns = 0
        self.controller = None
        self.started = False
        self.last_u = np.zeros(2)
        self._planner: Optional[threading.Thread] = None
        self._plan_done_ns = 0
        self.status = (OK, 'waiting for reference/trajectory')
        self.counts = {'commands': 0, 'saturated': 0, 'rejected_inputs': 0, 'stale': 0,
                       'non_finite_commands': 0}
        self.cmd_pub = self.create_publisher(
            TwistStamped if self.p['cmd_stamped'] else Twist, 'cmd_vel', 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        callbacks = {'trailer/odom': (Odometry, self._on_trailer),
                     'tractor/odom': (Odometry, self._on_tractor),
                     'joint_states': (JointState, self._on_joints)}
        for name in self.required:
            msg_type, cb = callbacks[name]
            self.create_subscription(msg_type, name, cb, 10)
        self.create_subscription(MultiDOFJointTrajectory, 'reference/trajectory',
                                 self._on_trajectory, LATCHED_QOS)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.timer = self.create_timer(1.0 / self.config.control_rate, self._tick)
        self.diag_timer = self.create_timer(1.0 / self.p['diagnostics_rate'], self._diagnose)
        self.get_logger().info(
            f'{self.config.controller} controller at {self.config.control_rate} Hz, '
            f'd = {self.config.hitch_length} m, |omega| <= {self.config.omega_max} rad/s, '
            f'|v| <= {self.config.v_max} m/s')

    # -- parameters ---------------------------------------------------------------------
    @staticmethod
    def _check(values: Dict[str, Any]) -> None:
        cfg = controller_config(values)
        if values['jackknife_limit'] <= cfg.hitch_limit:
            raise ValueError(f"jackknife_limit ({values['jackknife_limit']} rad) must exceed "
                             f'hitch_limit ({cfg.hitch_limit} rad)')

    def _on_set_parameters(self, params: List[Parameter]) -> SetParametersResult:
        fixed = [p.name for p in params if p.name in ('control_rate', 'heading_source',
                                                      'trailer_pose_source', 'cmd_stamped',
                                                      'controller')
                 and p.value != self.p.get(p.name)]
        if fixed:
            return SetParametersResult(successful=False,
                                       reason=f'{fixed[0]} can only be set at start')
        result, new = validated_update(self.p, params, self._check)
        if result.successful:
            self.p = new
            self.config = controller_config(new)
            if self.controller is not None:
                self.controller.reconfigure(self.config)
            self.get_logger().info('parameters updated: '
                                   + ', '.join(f'{p.name}={p.value}' for p in params))
        return result

    # -- inputs -------------------------------------------------------------------------
    def _reject(self, what: str) -> None:
        self.counts['rejected_inputs'] += 1
        self.get_logger().error(f'non-finite {what} dropped', throttle_duration_sec=1.0)

    def _store(self, name: str, value: tuple) -> None:
        self.inputs[name] = value
        self.received[name] = time.monotonic()

    def _on_trailer(self, msg: Odometry) -> None:
        if not odometry_is_finite(msg):
            return self._reject('trailer/odom')
        x, y, theta, _ = odometry_values(msg)
        stamp = time_to_ns(msg.header.stamp)
        self._store('trailer/odom', (x, y, theta, stamp))

    def _on_tractor(self, msg: Odometry) -> None:
        if not odometry_is_finite(msg):
            return self._reject('tractor/odom')
        stamp = time_to_ns(msg.header.stamp)
        p = msg.pose.pose.position
        self._store('tractor/odom', (p.x, p.y, quaternion_to_yaw(msg.pose.pose.orientation),
                                     stamp))

    def _on_joints(self, msg: JointState) -> None:
        if self.p['hitch_joint'] not in msg.name:
            return
        i = list(msg.name).index(self.p['hitch_joint'])
        if i >= len(msg.position) or not math.isfinite(msg.position[i]):
            return self._reject('joint_states hitch angle')
        stamp = time_to_ns(msg.header.stamp)
        self._store('joint_states', (msg.position[i], stamp))

    def _on_trajectory(self, msg: MultiDOFJointTrajectory) -> None:
        try:
            self.reference, self.start_ns = msg_to_trajectory(msg)
        except ValueError as exc:
            self.get_logger().error(f'reference/trajectory rejected: {exc}')
            return
        self.controller = make_controller(self.config, self.reference)
        self.started = False
        if self.config.controller == 'optimal':
            self._plan_ahead()
        self.get_logger().info(
            f'new trajectory: {len(msg.points)} points, {self.reference.duration:.3f} s, '
            f"{'reverse' if self.reference.reverse else 'forward'}, starts at "
            f'{self.start_ns * 1e-9:.3f} s')

    def _plan_ahead(self) -> None:
        """
        Solve the optimal controller's plan before the start, from the state at rest.

        In a thread (``plan_in_background``) the node keeps publishing zero Twists and serving
        its watchdogs meanwhile; a plan that is only ready after the start is discarded for the
        flat tracker (the vehicle has not followed it).
        """
        now = self.get_clock().now().nanoseconds
        q = self.measured_state(now)
        if q is None or now >= self.start_ns:
            return  # planned at the first control tick instead
        ctl = self.controller

        def work() -> None:
            t0 = time.monotonic()
            ctl.reset(0.0, q)
            self._plan_done_ns = self.get_clock().now().nanoseconds
            self.get_logger().info(
                f'optimal plan from the measured state in {time.monotonic() - t0:.1f} s'
                + (f'; falling back to the flat tracker: {ctl.reason}' if ctl.use_fallback
                   else ''))

        self.started = True
        if self.p['plan_in_background']:
            self._planner = threading.Thread(target=work, name='optimal_plan', daemon=True)
            self._planner.start()
        else:
            work()

    def _planning(self, t: float) -> bool:
        """Tell whether a background plan is still being solved; handle a late one."""
        if self._planner is None:
            return False
        if self._planner.is_alive():
            if t >= 0.0:
                self._set_status(WARN, 'planning: the plan is late for the start')
            else:
                self._set_status(OK, 'planning')
            return True
        self._planner = None
        if self._plan_done_ns > self.start_ns:
            self.get_logger().warning('the optimal plan was ready only after the start: '
                                      'tracking with the flat tracker instead (raise '
                                      'start_delay above the planning time)')
            self.controller = make_controller(self.config.with_controller('flat'),
                                              self.reference)
            self.started = False
        return False

    # -- control ------------------------------------------------------------------------
    def measured_state(self, now_ns: int) -> Optional[np.ndarray]:
        """[x, y, phi, theta] at now_ns, predicted from the odometry stamp if enabled."""
        if any(v is None for v in self.inputs.values()):
            return None
        d = self.config.hitch_length
        if 'trailer/odom' in self.inputs:
            x, y, theta, stamp = self.inputs['trailer/odom']
            if 'tractor/odom' in self.inputs:
                phi = self.inputs['tractor/odom'][2]
            else:
                phi = theta + self.inputs['joint_states'][0]
        else:  # tractor_and_hitch: K behind P along the trailer's heading
            px, py, phi, stamp = self.inputs['tractor/odom']
            theta = phi - self.inputs['joint_states'][0]
            x, y = px - d * math.cos(theta), py - d * math.sin(theta)
        q = np.array([x, y, theta + hitch_angle(phi, theta), theta])
        lag = (now_ns - stamp) * 1e-9
        if self.p['predict_latency'] and 0.0 < lag <= self.p['input_timeout']:
            n = max(1, int(math.ceil(lag / 1e-3)))
            for _ in range(n):
                q = rk4_step(q, self.last_u, d, lag / n)
        return q

    def _set_status(self, level: int, message: str, log: bool = True) -> None:
        if (level, message) != self.status and log:
            text = f'status: {message}'
            if level == ERROR:
                self.get_logger().error(text)
            elif level == WARN:
                self.get_logger().warning(text, throttle_duration_sec=1.0)
            else:
                self.get_logger().info(text)
        self.status = (level, message)

    def publish(self, v: float, omega: float) -> None:
        """Publish a command on cmd_vel and remember it for latency prediction."""
        self.last_u = np.array([v, omega])
        stamp = ns_to_time(self.get_clock().now().nanoseconds) if self.p['cmd_stamped'] else None
        self.cmd_pub.publish(make_twist(v, omega, stamp, 'base_link'))

    def stop(self) -> None:
        """Publish a zero command (on shutdown, and whenever inputs cannot be trusted)."""
        self.publish(0.0, 0.0)

    def _tick(self) -> None:
        cmd = self.compute(self.get_clock().now().nanoseconds)
        if cmd is None:
            self.stop()
        else:
            self.publish(cmd.v, cmd.omega)

    def compute(self, now_ns: int) -> Optional[Command]:
        """Return the command for now_ns, or None for a zero Twist (with the status saying why)."""
        if self.reference is None:
            self._set_status(OK, 'waiting for reference/trajectory')
            return None
        wall = time.monotonic()
        timeout = self.p['input_timeout']
        stale = [name for name, rx in self.received.items() if wall - rx > timeout]
        if stale:
            self.counts['stale'] += 1
            never = [n for n, v in self.inputs.items() if v is None]
            if never and not self.started:
                self._set_status(OK, 'waiting for ' + ', '.join(never))
            else:
                self._set_status(WARN, f"stale input: {', '.join(stale)} older than {timeout} s")
            return None
        t = (now_ns - self.start_ns) * 1e-9
        if self._planning(t):
            return None
        if t < 0.0:
            self._set_status(OK, f'waiting for the trajectory start in {-t:.2f} s')
            return None
        if t > self.reference.duration:
            self._set_status(OK, 'finished')
            return None
        q = self.measured_state(now_ns)
        beta = hitch_angle(q[2], q[3])
        if abs(beta) > self.p['jackknife_limit']:
            self._set_status(ERROR, f'jackknife: |phi - theta| = {abs(beta):.3f} rad > '
                             f"jackknife_limit {self.p['jackknife_limit']:.3f} rad")
            return None
        if not self.started:
            self.controller.reset(t, q)
            self.started = True
        cmd = self.controller.step(t, q, self.reference.sample(t))
        if cmd.invalid:  # the core never returns a non-finite command; it flags it
            self.counts['non_finite_commands'] += 1
            self._set_status(ERROR, 'controller produced a non-finite command')
            return None
        self.counts['commands'] += 1
        if cmd.limited:
            self.counts['saturated'] += 1
            self._set_status(WARN, 'saturated', log=False)
            self.get_logger().warning(
                f"command limited ({self.counts['saturated']} of {self.counts['commands']})",
                throttle_duration_sec=2.0)
        else:
            self._set_status(OK, 'tracking')
        return cmd

    def _diagnose(self) -> None:
        level, message = self.status
        st = DiagnosticStatus(level=level, name=f'{self.get_fully_qualified_name()}: tracking',
                              message=message, hardware_id='tractor_trailer')
        st.values = [KeyValue(key=k, value=str(v)) for k, v in self.counts.items()]
        st.values.append(KeyValue(key='controller', value=self.config.controller))
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(arr)


def main(args: Optional[list] = None) -> int:
    """Entry point of ``ros2 run tractor_trailer_ros flatness_controller``."""
    return run_node(FlatnessControllerNode, args, on_shutdown=lambda n: n.stop())


if __name__ == '__main__':
    import sys
    sys.exit(main())
