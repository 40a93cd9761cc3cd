"""
The controller's loop, mixed into a node: inputs -> estimator -> supervisor and law -> cmd_vel.

``ControlLoop`` is what ``flatness_controller`` is, and what the Nav2 drop-in
(``controller_server``) runs inside a lifecycle node: the intake, the plan keeper, the control
step on the ROS clock (a timer, or each fresh set of odometry), the diagnostics on the steady
clock and a watchdog thread (``step_watchdog``) so a stalled ``/clock`` or a callback that blocks
the executor still gives a zero Twist and a WARN that says why.
"""


from collections import deque
import functools
import linecache
import math
import threading
import time
from typing import Any, Deque, Dict, List, Optional

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.parameter import Parameter
try:  # pictures for RViz / Foxglove; without visualization_msgs, no markers (one log line)
    import visualization_msgs.msg  # noqa: F401
    HAVE_MARKERS = True
except ImportError:  # pragma: no cover - depends on the install
    HAVE_MARKERS = False

from .controller_intake import input_labels, Intake
from .controller_plans import PlanKeeper
from .conversions import make_twist, ns_to_time
from .packed import PackedMessage
from .params import validated_update
from .step_watchdog import StepWatchdog
from ..cdr import encode_diagnostics
from ..core.controllers import ControllerConfig, make_controller, warm_up
from ..core.drive import Drive
from ..core.estimation import StateEstimator
from ..core.goal import GoalConfig
from ..core.parameters import CONTROLLER
from ..core.supervisor import Decision, Level, SafetyLimits, Status, Supervisor
from ..core.train import describe


def configs(values: Dict[str, Any]) -> tuple:
    """(ControllerConfig, SafetyLimits) of parameter values; ValueError naming a bad one."""
    cfg = ControllerConfig.from_params(values)
    limits = SafetyLimits(values['input_timeout'], values['jackknife_limit']).check(cfg)
    return cfg, limits


def cmd_packer(stamped: bool, frame: str) -> PackedMessage:
    """Return cmd_vel as bytes packed in place (packed.py): pack(stamp, v, omega)."""
    msg = make_twist(0.0, 0.0, ns_to_time(0) if stamped else None, frame)
    prefix = 'twist.' if stamped else ''
    return PackedMessage(msg, ['header.stamp'] if stamped else [],
                         [f'{prefix}linear.x', f'{prefix}angular.z'])


class ControlLoop:
    """
    The controller's machinery, mixed into a Node (or a LifecycleNode: ``controller_server``).

    ``build_control`` makes it (after the node declared its parameters into ``self.p``):
    estimator, supervisor, intake, plan keeper, command publisher, timers and the watchdog
    thread. Hooks for a node that drives the plan itself: ``_before_step(now_ns)`` and
    ``_after_step(decision, now_ns)`` run inside each control step.
    """

    p: Dict[str, Any]

    def build_control(self, schema_node: str = CONTROLLER, plan_topic: bool = True,
                      stamped: bool = False, host: Any = None) -> None:
        """
        Make the control loop on this node from ``self.p`` (module docstring).

        ``plan_topic``: take plans on ``reference/trajectory``; ``stamped``: TwistStamped even
        without ``cmd_stamped``; ``host``: the node whose executor runs the markers' timer.
        """
        self._schema_node = schema_node
        self.config, limits = configs(self.p)
        p, log = self.p, self.get_logger()
        self.estimator = StateEstimator(
            self.config.hitch_length, p['trailer_pose_source'], p['heading_source'],
            p['predict_latency'], limits.input_timeout, drive=Drive.from_config(self.config),
            filter_time_constant=p['filter_time_constant'], train=self.config.train)
        labels = input_labels(self, p, self.estimator.required)
        self.supervisor = Supervisor(
            self.config, limits, self.estimator.required, goal=GoalConfig.from_params(p),
            fit_plan=p['fit_plan'], late_start_tolerance=p['late_start_tolerance'],
            factory=functools.partial(make_controller, background=p['plan_in_background']),
            labels=labels)
        if self.config.controller == 'mpc' and self.config.mpc_jit:
            log.info('mpc_jit: loading the compiled problem, or compiling it (the first build '
                     'of a vehicle and horizon takes about a minute; then cached)')
        try:
            line = warm_up(self.config)  # (mpc: its problem now, not when the first plan comes)
            if line:
                log.info(line)
        except Exception as exc:  # noqa: B902 - the law then says so and uses its fallback
            log.error(f'{self.config.controller}: cannot build the problem: {exc}')
        self._logged: Optional[Status] = None
        self._status_logged: Dict[str, float] = {}  # status message: steady time logged
        self._steps: Dict[str, Any] = {'last': -math.inf}  # the last step: when, ROS time, took
        #: Control periods missed while tracking: a step more than one period late (steady
        #: clock; meaningful on the wall clock).
        self.missed_periods = 0
        #: The latest misses: (steady time the late step came, its gap since the last step),
        #: both in s, CLOCK_MONOTONIC (so they line up with other processes' stalls).
        self.missed_log: Deque[tuple] = deque(maxlen=1000)
        #: The longest time between two control steps since the last diagnostics (s, steady
        #: clock; whether tracking or not: a zero command is a command too).
        self.longest_step_gap = 0.0
        stamped = stamped or p['cmd_stamped']
        self.cmd_pub = self.create_publisher(  # (cmd_stamped is read-only: the type stays)
            TwistStamped if stamped else Twist, 'cmd_vel', 10)
        self._cmd_bytes = cmd_packer(stamped, p['base_frame_id'])
        self.diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        #: Held by a control step and by whatever commands or reads the state from another
        #: thread (the watchdog, markers, a server's action callbacks, the intake).
        self._step_lock = threading.Lock()
        self.markers = None
        if p['visualization_rate'] > 0.0 and not HAVE_MARKERS:
            log.warning('visualization_msgs is not installed: no markers')
        elif p['visualization_rate'] > 0.0:
            from .markers import MarkerPublisher
            self.markers = MarkerPublisher(self, p['visualization_rate'], host)
        self.intake = Intake(self, self.estimator, self.supervisor, labels, on_fresh_set=(
            functools.partial(self._tick, True) if p['trigger'] == 'odometry' else None))
        self.plans = PlanKeeper(self, self.supervisor, self.estimator, self.intake.reject,
                                on_plan=self.markers.set_plan if self.markers else None,
                                subscribe=plan_topic)
        self._param_handler = self.add_on_set_parameters_callback(self._on_set_parameters)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.timer = self.create_timer(self.config.dt, self._tick)
        self.intake.lock = self._step_lock
        self.watchdog = StepWatchdog(self.config.dt, self._watch)
        self.diag_timer = self.create_timer(1.0 / p['diagnostics_rate'], self._diagnose,
                                            clock=steady)
        warm_log_sources()
        train = self.config.train
        vehicle = (f'a train of {describe(train)}' if train is not None
                   else f'd = {self.config.hitch_length} m')
        log.info(f'{self.config.controller} controller at {self.config.control_rate} Hz, '
                 f'{vehicle}, |omega| <= {self.config.omega_max} rad/s, '
                 f'|v| <= {self.config.v_max} m/s; inputs: {", ".join(labels.values())}')

    def _before_step(self, now_ns: int) -> None:
        """Run at the start of each control step, under its lock (a hook)."""

    def _after_step(self, decision: Decision, now_ns: int) -> None:
        """Run after each control step's command, under its lock (a hook)."""

    def _refuse_parameters(self) -> str:
        """Say why no parameter may change now ('' when they may: a hook)."""
        return ''

    # -- convenience views (tests, demo, fleet) ----------------------------------------------
    @property
    def start_ns(self) -> int:
        """Return the start of the plan tracked, in ns on the node's clock."""
        return self.plans.start_ns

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
        why = self._refuse_parameters()
        if why:
            return SetParametersResult(successful=False, reason=why)
        result, new = validated_update(self.p, params, self._schema_node, configs)
        if result.successful:
            cfg, limits = configs(new)
            try:
                with self._step_lock:
                    self.supervisor.reconfigure(cfg, limits, GoalConfig.from_params(new))
            except (ValueError, ArithmeticError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            self.p, self.config = new, cfg
            self.estimator.reconfigure(cfg.hitch_length, new['predict_latency'],
                                       limits.input_timeout, new['filter_time_constant'],
                                       Drive.from_config(cfg))
            self.get_logger().info('parameters updated: '
                                   + ', '.join(f'{p.name}={p.value}' for p in params))
        return result

    # -- control ------------------------------------------------------------------------------
    def _tick(self, triggered: bool = False) -> None:
        """One control step: on odometry (``trigger: odometry``) or on the timer."""
        steps = self._steps
        if not triggered and self.p['trigger'] == 'odometry' and (
                time.monotonic() - steps['last'] < 1.5 * self.config.dt):
            return  # the odometry drives the loop; the timer covers only its silence
        with self._step_lock:  # (the watchdog thread waits for a step to end)
            steps['began'] = time.monotonic()
            self.intake.stepped()
            self.plans.poll()
            self._before_step(self.get_clock().now().nanoseconds)
            now_m = time.monotonic()
            gap = now_m - steps['last']
            if math.isfinite(gap):
                self.longest_step_gap = max(self.longest_step_gap, gap)
            if self.supervisor.started and math.isfinite(gap) and gap > 2.0 * self.config.dt:
                self.missed_periods += int(gap / self.config.dt) - 1
                self.missed_log.append((now_m, gap))
            steps['last'] = now_m
            now_ns = self.get_clock().now().nanoseconds
            t = self.plans.plan_time(now_ns)
            self.plans.prepare(now_ns, t)
            decision = self.supervisor.decide(now_m, t, self.estimator.state(now_ns * 1e-9))
            self.plans.queue.settle()
            self._apply(decision, now_ns)
            self._after_step(decision, now_ns)
            steps['at'], steps['took'] = now_ns, time.monotonic() - now_m
            steps['began'] = None

    def _watch(self) -> None:
        """Check for the watchdog thread: a zero command if no step ran (or one hangs)."""
        if not self.context.ok():
            return
        if not self._step_lock.acquire(timeout=0.5 * self.config.dt):
            began = self._steps.get('began')
            if began is not None and time.monotonic() - began > (
                    self.supervisor.limits.input_timeout):
                self.publish(0.0, 0.0)  # (a step that hangs: zero without the supervisor)
                self.get_logger().warning('a control step has run for more than input_timeout:'
                                          ' zero command', throttle_duration_sec=5.0)
            return
        try:
            decision = self.supervisor.watchdog(time.monotonic(),
                                                functools.partial(stall_cause, self))
            if decision is not None:
                self._apply(decision)
                self._diagnose()
        finally:
            self._step_lock.release()

    def destroy_node(self) -> None:
        """Stop the watchdog thread and the plan relay, then destroy the node."""
        watchdog = getattr(self, 'watchdog', None)
        if watchdog is not None:
            watchdog.stop()
        plans = getattr(self, 'plans', None)
        if plans is not None:
            plans.stop()
        super().destroy_node()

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
        """
        End the control: the watchdog thread, then a zero command, the node's last.

        With ``wait`` (s), wait that long for every reader's ack. After it the node publishes
        no command (nor diagnostics from the watchdog) while its executor is torn down.
        """
        watchdog = getattr(self, 'watchdog', None)
        if watchdog is not None:
            watchdog.stop()
        self.publish(0.0, 0.0)
        if wait > 0.0:  # on shutdown: the process must not exit before the zero is delivered
            self.cmd_pub.wait_for_all_acked(Duration(nanoseconds=int(wait * 1e9)))

    def _diagnose(self) -> None:
        """Publish the DiagnosticArray (as bytes: ``cdr.encode_diagnostics``)."""
        status, law, cfg = self.supervisor.status, self.supervisor.controller, self.config
        values = [(k, str(v)) for k, v in self.counts.items()]
        values += [('missed_periods', str(self.missed_periods)),
                   ('longest_step_gap', f'{self.longest_step_gap:.4f}'),  # (then reset)
                   ('controller', law.name if law else cfg.controller),
                   ('v_max', str(cfg.v_max)), ('omega_max', str(cfg.omega_max))]
        values.extend((law.diagnostics() if law is not None else {}).items())
        self.longest_step_gap = 0.0
        self.diag_pub.publish(encode_diagnostics(
            self.get_clock().now().nanoseconds,
            [(int(status.level), f'{self.get_fully_qualified_name()}: controller', status.message,
              'tractor_trailer', values)]))


def warm_log_sources() -> None:
    """
    Read this package's node modules into ``linecache`` now, not in a control step.

    rclpy's logger finds each call's source line (``inspect.getframeinfo``): the first line
    logged from a module read its file, 9 ms of the control step that took the first plan.
    """
    from pathlib import Path
    for path in Path(__file__).parent.glob('*.py'):
        linecache.getlines(str(path))


def stall_cause(node: Any) -> str:
    """Say what is known of why the control timer has not run (the watchdog's status)."""
    clock = node.get_clock()
    now_ns = clock.now().nanoseconds
    if clock.ros_time_is_active:
        if now_ns == 0:
            return 'use_sim_time: no /clock received yet'
        if now_ns == node._steps.get('at'):
            return 'use_sim_time: the ROS clock (/clock) stands still'
    if node._steps.get('took', 0.0) > node.supervisor.limits.input_timeout:
        return f"the last control step took {node._steps['took']:.2f} s"
    return 'the executor did not run the control timer'
