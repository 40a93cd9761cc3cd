"""
``flatness_controller``: makes the trailer track ``reference/trajectory`` through ``cmd_vel``.

A thin adapter: intake (decode and validate each message) -> ``core.estimation`` (the measured
state, predicted to now) -> ``core.supervisor`` (plan, law and safety rules) -> publish.
Inputs: ``trailer/odom`` (K and theta), the tractor heading phi from ``tractor/odom`` or the
hitch angle from ``joint_states`` (``heading_source``), or without trailer odometry the tractor
pose and the hitch angle (``trailer_pose_source: tractor_and_hitch``); the plan on
``reference/trajectory``. Output: ``cmd_vel`` (Twist; TwistStamped with ``cmd_stamped``, as
ros2_control's diff_drive_controller takes in Jazzy) at ``control_rate``, ``diagnostics``,
``reference/active`` (latched: the plan as tracked, started on arrival when it came later than
``late_start_tolerance``, slowed by ``fit_plan``; ``analyze`` prefers it), and ``visualization``
(MarkerArray: tractor, trailer, hitch, plan, trail of K; ``nodes/markers``).

The control step runs on the ROS clock (sim time if ``use_sim_time``); a watchdog and the
diagnostics run on the steady clock, so a stalled ``/clock`` still gives a zero Twist and a WARN.
"""

from collections import deque
import math
import threading
import time
from typing import Any, Deque, Dict, List, Optional

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
try:  # tf2_msgs is not on PyPI: pose_source 'tf' needs it
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - depends on the install
    TFMessage = None
from trajectory_msgs.msg import MultiDOFJointTrajectory
try:  # pictures for RViz / Foxglove; without visualization_msgs, no markers (one log line)
    from visualization_msgs.msg import MarkerArray
except ImportError:  # pragma: no cover - depends on the install
    MarkerArray = None

from .common import LATCHED_QOS, run_node
from .conversions import make_twist, ns_to_time, retimed_trajectory, warm_up_plan_messages
from .packed import PackedMessage
from .params import declare_parameters, validated_update
from ..cdr import CdrError, decode_odometry, encode_diagnostics
from ..core.controllers import Controller, ControllerConfig, make_controller, MpcController
from ..core.controllers.mpc import POOL, settings_of
from ..core.estimation import HITCH, StateEstimator, TRACTOR, TRAILER
from ..core.goal import GoalConfig
from ..core.parameters import CONTROLLER
from ..core.plant import Drive
from ..core.supervisor import Decision, Level, SafetyLimits, Status, Supervisor
from ..core.timescale import TimeScaled
from ..decoding import InputError, joint_position, odometry_pose, planar_transform, stamp_ns
from ..decoding import trajectory_from_msg


#: Seconds (steady) between two markers of the plan and the trail (``_visualize``).
PATHS_PERIOD = 2.0


def directions(reference: Any) -> str:
    """Say which way a plan drives: 'forward', 'reverse', or a route's segments in order."""
    segments = getattr(reference, 'segments', None)
    if not segments:
        return 'reverse' if reference.reverse else 'forward'
    ways = ['reverse' if seg.reverse else 'forward' for seg in segments]
    return ways[0] if len(set(ways)) == 1 else f"{len(ways)} segments: {', '.join(ways)}"


def configs(values: Dict[str, Any]) -> tuple:
    """(ControllerConfig, SafetyLimits) of parameter values; ValueError naming a bad one."""
    cfg = ControllerConfig.from_params(values)
    limits = SafetyLimits(values['input_timeout'], values['jackknife_limit']).check(cfg)
    return cfg, limits


class FlatnessControllerNode(Node):
    """Measured state + plan -> supervisor and law -> cmd_vel (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('flatness_controller', **kwargs)
        self.p: Dict[str, Any] = declare_parameters(self, CONTROLLER)
        self.config, limits = configs(self.p)
        self.estimator = StateEstimator(
            self.config.hitch_length, self.p['trailer_pose_source'], self.p['heading_source'],
            self.p['predict_latency'], limits.input_timeout, drive=self._drive(self.config),
            filter_time_constant=self.p['filter_time_constant'])
        from_tf = self.p['pose_source'] == 'tf'
        frame = self.p['frame_id']
        tf_frames = {TRAILER: self.p['trailer_frame_id'], TRACTOR: self.p['base_frame_id']}
        #: Each input as the log names it: its topic as remapped, or its TF frames.
        self.labels = {name: (f'/tf {frame} -> {tf_frames[name]}' if from_tf and name in tf_frames
                              else self.resolve_topic_name(name))
                       for name in self.estimator.required}
        self.supervisor = Supervisor(self.config, limits, self.estimator.required,
                                     goal=GoalConfig.from_params(self.p),
                                     fit_plan=self.p['fit_plan'], factory=self._make_law,
                                     late_start_tolerance=self.p['late_start_tolerance'],
                                     labels=self.labels)
        self._stamps: Dict[str, int] = {}  # the newest stamp taken of each input (ns)
        self._fresh: set = set()  # inputs taken since the last step (trigger: odometry)
        self._status_logged: Dict[str, float] = {}  # status message: steady time logged
        self._steps: Dict[str, Any] = {}  # the ROS time of the last step, and what it took
        if self.config.controller == MpcController.name:
            t0 = time.monotonic()
            try:
                POOL.warm(settings_of(self.config))  # not when the first plan comes
                self.get_logger().info(f'mpc problem built in {time.monotonic() - t0:.2f} s')
            except Exception as exc:  # noqa: B902 - the law then says so and uses its fallback
                self.get_logger().error('mpc: cannot build the problem with solver '
                                        f'{self.config.mpc_solver!r}: {exc}')
        self.start_ns = 0
        self._planner: Optional[threading.Thread] = None
        self._planner_law: Any = None
        self._plan_done_ns = 0
        self._logged: Optional[Status] = None
        self._last_step = -float('inf')
        #: Control periods missed while tracking: a step more than one period late (steady
        #: clock; meaningful on the wall clock).
        self.missed_periods = 0
        #: The latest misses: (steady time the late step came, its gap since the last step),
        #: both in s, CLOCK_MONOTONIC (so they line up with other processes' stalls).
        self.missed_log: Deque[tuple] = deque(maxlen=1000)
        self.cmd_pub = self.create_publisher(  # (cmd_stamped is read-only: the type stays)
            TwistStamped if self.p['cmd_stamped'] else Twist, 'cmd_vel', 10)
        self._cmd_bytes = self._cmd_packer()
        self.diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        #: The plan as tracked: its start after a late arrival, its times after fit_plan.
        self.active_pub = self.create_publisher(MultiDOFJointTrajectory, 'reference/active',
                                                LATCHED_QOS)
        warm_up_plan_messages()
        callbacks = {TRAILER: (Odometry, self._on_trailer), TRACTOR: (Odometry, self._on_tractor),
                     HITCH: (JointState, self._on_joints)}
        if from_tf:
            if TFMessage is None:
                raise ValueError('pose_source tf needs tf2_msgs, which is not installed')
            if self.estimator.required != (TRAILER, TRACTOR):
                raise ValueError('pose_source tf gives both poses: keep trailer_pose_source '
                                 "'trailer_odom' and heading_source 'tractor_odom'")
            self.create_subscription(TFMessage, '/tf', self._on_tf, 100)
        for name in self.estimator.required:
            msg_type, cb = callbacks[name]
            if not (from_tf and name in (TRAILER, TRACTOR)):  # odometry as bytes (_on_odometry)
                self.create_subscription(msg_type, name, cb, 10, raw=msg_type is Odometry)
        self.create_subscription(MultiDOFJointTrajectory, 'reference/trajectory',
                                 self._on_trajectory, LATCHED_QOS)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.timer = self.create_timer(self.config.dt, self._tick)
        self.watchdog_timer = self.create_timer(self.config.dt, self._watch, clock=steady)
        self.diag_timer = self.create_timer(1.0 / self.p['diagnostics_rate'], self._diagnose,
                                            clock=steady)
        self.plan_points: List[tuple] = []
        self._paths_sent = -math.inf  # steady time of the last plan and trail markers
        self._vehicle_packer: Any = None  # (markers.VehiclePacker, built on the first markers)
        self.trail: Deque[tuple] = deque(maxlen=2000)
        self.viz_pub = None
        if self.p['visualization_rate'] > 0.0:
            if MarkerArray is None:
                self.get_logger().warning('visualization_msgs is not installed: no markers')
            else:
                self.viz_pub = self.create_publisher(MarkerArray, 'visualization', 1)
                self.create_timer(1.0 / self.p['visualization_rate'], self._visualize,
                                  clock=steady)
        self.get_logger().info(
            f'{self.config.controller} controller at {self.config.control_rate} Hz, '
            f'd = {self.config.hitch_length} m, |omega| <= {self.config.omega_max} rad/s, '
            f'|v| <= {self.config.v_max} m/s; inputs: {", ".join(self.labels.values())}')

    def _cmd_packer(self) -> PackedMessage:
        """cmd_vel as bytes packed in place (packed.py): pack(stamp, v, omega)."""
        stamped = self.p['cmd_stamped']
        msg = make_twist(0.0, 0.0, ns_to_time(0) if stamped else None, self.p['base_frame_id'])
        prefix = 'twist.' if stamped else ''
        return PackedMessage(msg, ['header.stamp'] if stamped else [],
                             [f'{prefix}linear.x', f'{prefix}angular.z'])

    @staticmethod
    def _drive(cfg: ControllerConfig) -> Drive:
        return Drive(cfg.accel_limit, cfg.angular_accel_limit, cfg.drive_lag)

    # -- convenience views (tests, demo) -----------------------------------------------------
    @property
    def status(self) -> tuple:
        """(level, message) of the supervisor's current status."""
        st = self.supervisor.status
        return (bytes([int(st.level)]), st.message)

    @property
    def counts(self) -> Dict[str, int]:
        """Return the supervisor's counters."""
        return self.supervisor.counts

    @property
    def controller(self) -> Any:
        """Return the active tracking law (None before the first plan)."""
        return self.supervisor.controller

    # -- parameters ------------------------------------------------------------------------
    def _on_set_parameters(self, params: List[Parameter]) -> SetParametersResult:
        result, new = validated_update(self.p, params, CONTROLLER, configs)
        if result.successful:
            cfg, limits = configs(new)
            try:
                self.supervisor.reconfigure(cfg, limits, GoalConfig.from_params(new))
            except (ValueError, ArithmeticError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            self.p, self.config = new, cfg
            est = self.estimator
            est.d = cfg.hitch_length
            est.predict_latency = new['predict_latency']
            est.max_prediction = limits.input_timeout
            est.filter_time_constant = new['filter_time_constant']
            est.drive.limits = self._drive(cfg).limits
            est.drive.lag = cfg.drive_lag
            self.get_logger().info('parameters updated: '
                                   + ', '.join(f'{p.name}={p.value}' for p in params))
        return result

    # -- intake ------------------------------------------------------------------------------
    def _reject(self, name: str, reason: str) -> None:
        line = self.supervisor.rejected_input(name, reason)
        self.get_logger().error(line, throttle_duration_sec=1.0)

    def _take(self, name: str, values: tuple, stamp: int) -> None:
        """
        Take a measurement ``values`` of input ``name`` stamped ``stamp`` (ns), if it is news.

        Refused with a (throttled) ERROR: a stamp more than ``input_timeout`` before or after
        the node's clock (a clock out of sync, a stale source). Not taken, so the input goes
        stale: a stamp that does not advance (a frozen source; out of order). With ``trigger:
        odometry`` a step follows as soon as every input has brought news since the last one,
        whatever their stamps.
        """
        now_ns = self.get_clock().now().nanoseconds
        timeout = self.supervisor.limits.input_timeout
        age = (now_ns - stamp) * 1e-9
        if now_ns > 0 and abs(age) > timeout:
            side = 'before' if age > 0 else 'after'
            self._reject(self.labels.get(name, name), f'stamped {abs(age):.3f} s {side} the '
                         f"node's clock (more than input_timeout {timeout} s: a clock out of "
                         'sync, or a stale source)')
            return
        last = self._stamps.get(name)
        if last is not None and last - timeout * 1e9 <= stamp <= last:
            self.get_logger().warning(
                f'{self.labels.get(name, name)}: its stamp does not advance (a frozen source, '
                'or out of order): not taken', throttle_duration_sec=5.0)
            return
        self._stamps[name] = stamp
        self.estimator.update(name, values, stamp * 1e-9)
        self.supervisor.received_input(name, time.monotonic())
        if self.p['trigger'] == 'odometry':
            self._fresh.add(name)
            if len(self._fresh) == len(self.estimator.required):
                self._tick(triggered=True)

    def _on_odometry(self, name: str, raw: bytes) -> None:
        """Take an Odometry as bytes (cdr.py: no message objects on the control path)."""
        try:
            odom = decode_odometry(raw)
        except CdrError as exc:
            self._reject(name, f'undecodable Odometry: {exc}')
            return
        try:
            self._take(name, odometry_pose(odom), odom.stamp_ns)
        except InputError as exc:
            self._reject(name, str(exc))

    def _on_trailer(self, raw: bytes) -> None:
        self._on_odometry(TRAILER, raw)

    def _on_tractor(self, raw: bytes) -> None:
        self._on_odometry(TRACTOR, raw)

    def _on_tf(self, msg: Any) -> None:
        frames = {self.p['trailer_frame_id']: TRAILER, self.p['base_frame_id']: TRACTOR}
        for tr in msg.transforms:
            name = frames.get(tr.child_frame_id)
            if name is None or tr.header.frame_id != self.p['frame_id']:
                continue
            try:
                self._take(name, planar_transform(tr), stamp_ns(tr))
            except InputError as exc:
                self._reject(f'/tf {tr.child_frame_id}', str(exc))

    def _on_joints(self, msg: JointState) -> None:
        try:
            self._take(HITCH, (joint_position(msg, self.p['hitch_joint']),), stamp_ns(msg))
        except KeyError:
            return  # another joint's message
        except InputError as exc:
            self._reject(HITCH, str(exc))

    def _on_trajectory(self, msg: MultiDOFJointTrajectory) -> None:
        frame = msg.header.frame_id
        if frame and frame != self.p['frame_id']:
            self._reject('reference/trajectory', f"plan in frame '{frame}', odometry in "
                         f"'{self.p['frame_id']}'; keeping the previous plan")
            return
        try:
            reference, start_ns = trajectory_from_msg(msg)
        except InputError as exc:
            self._reject('reference/trajectory', f'{exc}; keeping the previous plan')
            return
        now_ns = self.get_clock().now().nanoseconds
        shift = self.supervisor.late_start((now_ns - start_ns) * 1e-9)  # (before set_plan)
        self.supervisor.set_plan(reference)
        if shift > 0.0:
            start_ns = now_ns
        self.start_ns = start_ns
        tracked = self.supervisor.reference
        self.active_pub.publish(retimed_trajectory(
            msg, start_ns, tracked.rate if isinstance(tracked, TimeScaled) else 1.0))
        n = int(min(400, max(2, reference.duration * 20)))
        self.plan_points = [tuple(reference.sample(float(t)).z)
                            for t in np.linspace(0.0, reference.duration, n)]
        self._paths_sent = -math.inf  # (the new plan with the next markers)
        self.get_logger().info(
            f'new trajectory: {len(msg.points)} points, {reference.duration:.3f} s, '
            f'{directions(reference)}, starts at '
            f'{start_ns * 1e-9:.3f} s')

    def _make_law(self, cfg: ControllerConfig, reference: Any) -> Controller:
        """Build a law; 'mpc' solves in a thread with plan_in_background (never blocking)."""
        if cfg.controller == MpcController.name:
            return MpcController(cfg, reference, asynchronous=self.p['plan_in_background'])
        return make_controller(cfg, reference)

    # -- the law's preparation (slow, once per plan) ----------------------------------------
    def _prepare(self, now_ns: int, t: float) -> None:
        if self._planner is not None and not self._planner.is_alive():
            self._planner = None
            if self._planner_law is self.supervisor.controller:  # not replaced by a new plan
                self.supervisor.preparation_finished((self._plan_done_ns - self.start_ns) * 1e-9)
        if not self.supervisor.preparation_due(t):
            return
        q = self.estimator.state(now_ns * 1e-9)
        if q is None:
            return  # prepared as soon as the state is known
        law = self.supervisor.controller
        self.supervisor.preparation_started()

        def work() -> None:
            t0 = time.monotonic()
            law.prepare(0.0, q)
            self._plan_done_ns = self.get_clock().now().nanoseconds
            self.get_logger().info(f'{law.name} plan from the measured state in '
                                   f'{time.monotonic() - t0:.1f} s')

        self._planner_law = law
        if self.p['plan_in_background']:
            self._planner = threading.Thread(target=work, name='prepare', daemon=True)
            self._planner.start()
        else:
            work()
            self.supervisor.preparation_finished((self._plan_done_ns - self.start_ns) * 1e-9)

    # -- control ------------------------------------------------------------------------------
    def measured_state(self, now_ns: int) -> Any:
        """[x, y, phi, theta] at now_ns (predicted from the odometry stamp if enabled)."""
        return self.estimator.state(now_ns * 1e-9)

    def _tick(self, triggered: bool = False) -> None:
        """One control step: on odometry (``trigger: odometry``) or on the timer."""
        if not triggered and self.p['trigger'] == 'odometry' and (
                time.monotonic() - self._last_step < 1.5 * self.config.dt):
            return  # the odometry drives the loop; the timer covers only its silence
        self._fresh.clear()
        now_m = time.monotonic()
        gap = now_m - self._last_step
        if self.supervisor.started and math.isfinite(gap) and gap > 2.0 * self.config.dt:
            self.missed_periods += int(gap / self.config.dt) - 1
            self.missed_log.append((now_m, gap))
        self._last_step = now_m
        now_ns = self.get_clock().now().nanoseconds
        t = (now_ns - self.start_ns) * 1e-9
        self._prepare(now_ns, t)
        decision = self.supervisor.decide(now_m, t, self.measured_state(now_ns))
        self._apply(decision, now_ns)
        self._steps['at_step'] = now_ns
        self._steps['step_took'] = time.monotonic() - now_m

    def _stall_cause(self) -> str:
        """Say what is known of why the control timer has not run (the watchdog's status)."""
        clock = self.get_clock()
        now_ns = clock.now().nanoseconds
        if clock.ros_time_is_active:
            if now_ns == 0:
                return 'use_sim_time: no /clock received yet'
            if now_ns == self._steps.get('at_step'):
                return 'use_sim_time: the ROS clock (/clock) stands still'
        if self._steps.get('step_took', 0.0) > self.supervisor.limits.input_timeout:
            return f"the last control step took {self._steps['step_took']:.2f} s"
        return 'the executor did not run the control timer'

    def _watch(self) -> None:
        decision = self.supervisor.watchdog(time.monotonic(), self._stall_cause)
        if decision is not None:
            self._apply(decision)
            self._diagnose()

    def _apply(self, decision: Decision, now_ns: Optional[int] = None) -> None:
        self.publish(decision.v, decision.omega, now_ns)
        for level, line in self.supervisor.take_events():
            self._log(level, line)
        st = decision.status
        if st != self._logged:
            # a status that comes back within 5 s (a law at its limits flips between tracking
            # and saturated every few periods; inputs that come and go) is not logged again
            steady = time.monotonic()
            if steady - self._status_logged.get(st.message, -math.inf) >= 5.0:
                again = st.message in self._status_logged
                self._log(st.level, f'status: {st.message}' + (
                    ' (it comes and goes: logged at most every 5 s)' if again else ''))
                self._status_logged[st.message] = steady
            self._logged = st

    def _log(self, level: Level, line: str) -> None:
        # (rclpy wants one severity per call site)
        if level == Level.ERROR:
            self.get_logger().error(line)
        elif level == Level.WARN:
            self.get_logger().warning(line)
        else:
            self.get_logger().info(line)

    def publish(self, v: float, omega: float, now_ns: Optional[int] = None) -> None:
        """Publish a command on cmd_vel (at ``now_ns``, default now) for the prediction too."""
        if now_ns is None:
            now_ns = self.get_clock().now().nanoseconds
        self.estimator.applied(v, omega, now_ns * 1e-9)
        self.cmd_pub.publish(self._cmd_bytes.pack(now_ns, float(v), float(omega)))

    def stop(self, wait: float = 0.0) -> None:
        """Publish a zero command; with ``wait`` (s), wait that long for every reader's ack."""
        self.publish(0.0, 0.0)
        if wait > 0.0:  # on shutdown: the process must not exit before the zero is delivered
            self.cmd_pub.wait_for_all_acked(Duration(nanoseconds=int(wait * 1e9)))

    def _visualize(self) -> None:
        """
        Publish the MarkerArray of the measured vehicle; with it the plan and the trail of K.

        Those two only with a new plan and every ``PATHS_PERIOD`` s: with 400 and 500 points
        they take about 2 ms to build and serialize, and the executor runs no control step
        meanwhile (with ``trigger: odometry``, a late command). The vehicle alone goes out as
        bytes packed in place (``markers.VehiclePacker``): 8 µs, where building and serializing
        its message took 0.1 ms and touched far more code, which slowed the control step after
        it (README: the fleet's ``trigger: odometry``).
        """
        now_ns = self.get_clock().now().nanoseconds
        q = self.estimator.state(now_ns * 1e-9)
        if q is None or not np.all(np.isfinite(q)):
            return
        from .markers import VehiclePacker, vehicle_markers
        self.trail.append((float(q[0]), float(q[1])))
        d, frame = self.config.hitch_length, self.p['frame_id']
        steady = time.monotonic()
        if steady - self._paths_sent >= PATHS_PERIOD:
            self._paths_sent = steady
            trail = list(self.trail)[::max(1, len(self.trail) // 500)]
            self.viz_pub.publish(vehicle_markers(q, d, frame, ns_to_time(now_ns),
                                                 self.plan_points, trail))
            return
        packer = self._vehicle_packer
        if packer is None or (packer.d, packer.frame) != (d, frame):
            self._vehicle_packer = VehiclePacker(d, frame)
        self.viz_pub.publish(self._vehicle_packer.pack(now_ns, q))

    def _diagnose(self) -> None:
        """Publish the DiagnosticArray (as bytes: ``cdr.encode_diagnostics``)."""
        status = self.supervisor.status
        values = [(k, str(v)) for k, v in self.counts.items()]
        values.append(('missed_periods', str(self.missed_periods)))
        law = self.supervisor.controller
        values.append(('controller', law.name if law else self.config.controller))
        values += [('v_max', str(self.config.v_max)), ('omega_max', str(self.config.omega_max))]
        values.extend((law.diagnostics() if law is not None else {}).items())
        self.diag_pub.publish(encode_diagnostics(
            self.get_clock().now().nanoseconds,
            [(int(status.level), f'{self.get_fully_qualified_name()}: controller', status.message,
              'tractor_trailer', values)]))


def main(args: Optional[list] = None) -> int:
    """Entry point of ``ros2 run tractor_trailer_ros flatness_controller``."""
    return run_node(FlatnessControllerNode, args, on_shutdown=lambda n: n.stop(wait=0.5),
                    node_name=CONTROLLER)


if __name__ == '__main__':
    import sys
    sys.exit(main())
