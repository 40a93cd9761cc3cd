"""
``trailer_controller_server``: a drop-in for Nav2's ``controller_server`` that drives the trailer.

A lifecycle node (default name ``controller_server``, as Nav2's launch files and
lifecycle_manager expect) serving ``follow_path`` (nav2_msgs/action/FollowPath) with Nav2
Jazzy's semantics, the path being the **trailer's** (K, the axle midpoint):

- configure: subscriptions, publishers and the action server (it rejects goals until active);
  activate: goals accepted, a bond with the lifecycle manager (``bond``, heartbeat 0.1 s);
  deactivate: a running goal aborted, one zero command, the bond broken; cleanup: all of it
  destroyed (configure again builds it anew).
- A goal's path is planned from the trailer's pose as ``trajectory_publisher`` plans a path
  (``path_planning``: forward or ``path_direction`` reverse, in a thread) and tracked by the
  controller's laws and safety rules (``control_loop.ControlLoop``). A path in another frame
  (Nav2's ``map``) is brought into ``frame_id`` through /tf (TF_ERROR, 102, if no transform
  comes within 1 s). The goal rules themselves are pure: ``core.path_following``. An empty path
  aborts with INVALID_PATH (103), so does one it cannot plan; an unknown ``controller_id`` with
  INVALID_CONTROLLER (101), an unknown goal or progress checker with UNKNOWN (100).
- A new goal while one runs pre-empts it in place (the old one aborted with an empty result,
  as Nav2's SimpleActionServer does): its path is joined onto the running plan ``replan_lead``
  s ahead, without a stop. Cancel: a zero command at once, CANCELED at the next step.
- Ends: goal reached (``goal_tolerance`` on the trailer) -> SUCCEEDED; the trailer not moving
  ``required_movement_radius`` in ``movement_time_allowance`` while the plan runs, or the goal
  approach not within ``finish_timeout`` after it -> FAILED_TO_MAKE_PROGRESS (105);
  a jackknife stop or a fault of the law -> NO_VALID_CONTROL (106) or, with
  ``failure_tolerance``, PATIENCE_EXCEEDED (104) once it lasted that long; the inputs missing
  or stale for more than ``STALE_PATIENCE`` (1 s) -> TF_ERROR (102). Every end publishes a zero
  command (``publish_zero_velocity``). Feedback: ``distance_to_goal`` along the path, ``speed``.
- ``speed_limit`` (nav2_msgs/SpeedLimit) caps |v| at once (the command scaled, its curvature
  kept, the plan's clock slowed alike) and re-plans the path within the cap.
- It publishes the articulated footprint (``core.footprint``) as geometry_msgs/Polygon in the
  tractor's frame on each of ``footprint_topics`` (what Nav2's costmaps read) and as a
  PolygonStamped in ``frame_id`` on ``footprint``. Idle, it publishes no command: Nav2's
  behaviour server and teleop share ``cmd_vel``.

Nav2's interfaces live on a second node (``nav2_side``: ``<name>_nav``), spun by a thread of its
own, so that rclpy's work per goal never holds up the control step. Without nav2_msgs the
executable exits 1 with one line saying what to install.
"""

import gc
import math
import sys
import time
from typing import Any, Dict, Optional

from geometry_msgs.msg import Point32, Polygon, PolygonStamped
import numpy as np
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.serialization import serialize_message
from rclpy.task import Future

from .common import realtime_priority, run_node, SWITCH_INTERVAL
from .control_loop import ControlLoop
from .conversions import ns_to_time
from .nav2_side import close_bond, make_bond, NavSide
from .params import declare_parameters
from .path_planning import Job, PathPlanner
from ..cdr import encode_path
from ..core import path_following as codes
from ..core.footprint import footprint
from ..core.parameters import SERVER
from ..core.path_following import distance_to_goal, GoalMonitor, scale_to_cap, speed_cap
from ..core.supervisor import Decision, Level, Status
from ..core.timescale import fit_rate, TimeScaled

try:
    from nav2_msgs.action import FollowPath
    from nav2_msgs.msg import SpeedLimit
except ImportError:  # pragma: no cover - depends on the install
    FollowPath = SpeedLimit = None

#: Seconds a finished goal's result is kept for its client (Nav2's action_server_result_timeout).
RESULT_TIMEOUT = 10
#: The status between goals.
IDLE = Status(Level.OK, 'waiting for a follow_path goal')
#: A plan from rest slower than this rate of its own (fit_plan) is stretched to the drive.
FIT_BELOW = 0.99
#: Feedback at most this often (s): Nav2's controller_frequency, 20 Hz.
FEEDBACK_PERIOD = 0.05
INSTALL_HINT = ('nav2_msgs is not installed: install ros-jazzy-nav2-msgs (rosdep key '
                'nav2_msgs), or its wheel from ros-extras, to run the controller server')


class GoalRun:
    """One follow_path goal: its handle, its path (n, 2) in m, and how it ends (a Future)."""

    def __init__(self, handle: Any, xy: Optional[np.ndarray], raw: bytes, executor: Any
                 ) -> None:
        self.handle, self.xy, self.raw = handle, xy, raw
        self.done = Future(executor=executor)  # (outcome, error_code, error_msg)
        self.done.add_done_callback(lambda _: None)  # (so that its end wakes the executor)
        self.job: Optional[Job] = None
        self.monitor: Optional[GoalMonitor] = None  # how it ends (kept through pre-emption)
        self.feedback_at = -math.inf
        self.planned = False
        self.accepted = time.monotonic()  # steady s
        self.given: tuple = ('', xy)  # (frame, poses) as the goal gave them


class TrailerControllerServer(ControlLoop, LifecycleNode):
    """Nav2's controller_server for a trailer (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(SERVER, **kwargs)
        self.p: Dict[str, Any] = declare_parameters(self, SERVER)
        if self.p['use_realtime_priority']:
            why = realtime_priority()
            if why:
                self.get_logger().warning(f'use_realtime_priority: {why}')
        self.goal: Optional[GoalRun] = None
        self.active = False
        self.bond: Any = None
        self.action_server: Optional[ActionServer] = None
        self._made: list = []  # what configure created (destroyed by cleanup)
        self._runs: Dict[int, GoalRun] = {}  # id(handle): its run, until it is executed
        self._cap = math.inf  # |v| limit of speed_limit (m/s)
        self._scale = 1.0  # the factor the last command was scaled by
        self.get_logger().info('unconfigured: configure and activate it (Nav2 lifecycle_manager'
                               ', or ros2 lifecycle set)')

    # -- lifecycle -------------------------------------------------------------------------
    def _entities(self) -> list:
        return ([('publisher', e) for e in self.publishers]
                + [('subscription', e) for e in self.subscriptions]
                + [('timer', e) for e in self.timers])

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Build the loop, the planner, the action server (rejecting until active)."""
        before = {id(e) for _, e in self._entities()}
        p = self.p
        self.nav = NavSide(self)  # (first: the markers' timer is on its node)
        try:
            self.build_control(SERVER, plan_topic=False,
                               stamped=p['enable_stamped_cmd_vel'], host=self.nav.node)
        except ValueError as exc:
            self.get_logger().error(f'cannot configure: {exc}')
            return TransitionCallbackReturn.FAILURE
        self.supervisor.idle = self.supervisor.status = IDLE
        self.path_planner = PathPlanner(self, post=self._fit)
        self.path_planner.warm_up()
        # Nav2's side (goals, cancels, the speed limit, footprints) on a node of its own in the
        # same namespace, spun by a thread of its own: rclpy's action server (a goal's path
        # deserialized, its status, the previous goal's result) takes 20-50 ms of Python per
        # goal, which in the control step's executor held up cmd_vel as long
        nav = self.nav.node
        nav.create_subscription(SpeedLimit, p['speed_limit_topic'], self._on_speed_limit, 10)
        self.footprint_pubs = [nav.create_publisher(Polygon, name, 10)
                               for name in p['footprint_topics']]
        self.footprint_stamped = nav.create_publisher(PolygonStamped, 'footprint', 10)
        if p['footprint_rate'] > 0.0:
            nav.create_timer(1.0 / p['footprint_rate'], self._publish_footprint)
        self.action_server = ActionServer(
            nav, FollowPath, 'follow_path', self._execute, goal_callback=self._on_goal,
            handle_accepted_callback=self._on_accepted, cancel_callback=self._on_cancel,
            result_timeout=RESULT_TIMEOUT)
        self.nav.start()
        # what configure built lives until cleanup: out of the collector's walks (a full
        # collection over it took 30-50 ms, holding the GIL, so a missed control step)
        gc.collect()
        gc.freeze()
        self._made = [(k, e) for k, e in self._entities() if id(e) not in before]
        self.get_logger().info(f"configured: follow_path for {', '.join(p['controller_plugins'])}"
                               f' with the {self.config.controller} law; activate to accept '
                               'goals')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Accept goals; form the bond with the lifecycle manager."""
        self.active = True
        self.bond = make_bond(self)
        self.get_logger().info('active: accepting follow_path goals')
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Abort a running goal (one zero command); break the bond."""
        self.active = False
        with self._step_lock:
            if self.goal is not None:  # (Nav2 publishes one zero on deactivate, always)
                self._finish('abort', 0, 'the controller server was deactivated', zero=True)
            else:
                self._zero_once()
        close_bond(self, self.bond)
        self.bond = None
        self.get_logger().info('inactive: goals rejected')
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Destroy what configure built."""
        self._teardown()
        self.get_logger().info('cleaned up: unconfigured')
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop, then destroy what configure built."""
        self.shutdown_zero()
        close_bond(self, self.bond)
        self.bond = None
        self._teardown()
        return TransitionCallbackReturn.SUCCESS

    def _teardown(self) -> None:
        nav = getattr(self, 'nav', None)
        if nav is not None:
            nav.stop()
        if self.action_server is not None:
            self.action_server.destroy()
            self.action_server = None
        if nav is not None:
            nav.node.destroy_node()
            self.nav = None
        watchdog = getattr(self, 'watchdog', None)
        if watchdog is not None:
            watchdog.stop()
            self.watchdog = None
        handler = getattr(self, '_param_handler', None)
        if handler is not None:
            self.remove_on_set_parameters_callback(handler)
            self._param_handler = None
        for kind, entity in self._made:
            getattr(self, f'destroy_{kind}')(entity)
        self._made = []

    def destroy_node(self) -> None:
        """Stop the Nav2 side's thread and the bond, then destroy the node."""
        close_bond(self, self.bond)
        self.bond = None
        nav = getattr(self, 'nav', None)
        if nav is not None:
            nav.stop()
            nav.node.destroy_node()
            self.nav = None
        super().destroy_node()

    def shutdown_zero(self) -> None:
        """End a running goal (aborted) with a zero command: on SIGINT or shutdown."""
        lock = getattr(self, '_step_lock', None)
        if lock is None:
            return
        with lock:
            if self.goal is not None:
                self._finish('abort', 0, 'the controller server shut down')

    # -- the action ------------------------------------------------------------------------
    def _on_goal(self, request: Any) -> GoalResponse:
        if not self.active:
            self.get_logger().info('follow_path: the server is inactive, goal rejected')
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _on_cancel(self, handle: Any) -> CancelResponse:
        """Accept a cancel of an active goal; the running one stops at once (a zero now)."""
        if not handle.is_active:
            return CancelResponse.REJECT
        with self._step_lock:
            if self.goal is not None and self.goal.handle is handle:
                self.supervisor.clear_plan()  # (CANCELED at the next step, as Nav2's loop does)
                self._zero_once()
        return CancelResponse.ACCEPT

    def _on_accepted(self, handle: Any) -> None:
        """Take a goal: it runs now, pre-empting the one that runs (in place)."""
        path = handle.request.path
        xy = np.array([(ps.pose.position.x, ps.pose.position.y) for ps in path.poses],
                      dtype=float).reshape(-1, 2)
        frame = path.header.frame_id or self.p['frame_id']
        mine = frame == self.p['frame_id']
        run = GoalRun(handle, xy if mine else None, serialize_message(path) if mine else b'',
                      self.nav.executor)
        run.given = (frame, xy)  # (a path in map: brought to frame_id once /tf has it)
        self._runs[id(handle)] = run
        handle.execute()
        with self._step_lock:
            previous, self.goal = self.goal, run
            if previous is not None:  # pre-empted: Nav2 aborts it with an empty result
                previous.done.set_result(('abort', 0, 'pre-empted by a new goal'))
            why = self._goal_problem(handle.request)
            if why is not None:
                self._finish('abort', *why)
                return
            # (Nav2 resets its goal checker on every goal, its progress checker on a new goal,
            # not on a pre-empting one)
            run.monitor = previous.monitor if previous is not None else GoalMonitor(
                self.p['required_movement_radius'], self.p['movement_time_allowance'],
                self.p['failure_tolerance'])
            self._submit(run)
        # (logged outside the step's lock: rclpy's logger takes a millisecond)
        self.get_logger().info(f'follow_path: {len(xy)} poses'
                               + (' (pre-empts the running goal)' if previous else ''))

    def _goal_problem(self, request: Any) -> Optional[tuple]:
        """Return (error_code, error_msg) of a goal the server cannot take, or None."""
        p = self.p
        for field, ids, code in (('controller_id', p['controller_plugins'],
                                  codes.INVALID_CONTROLLER),
                                 ('goal_checker_id', p['goal_checker_plugins'], codes.UNKNOWN),
                                 ('progress_checker_id', p['progress_checker_plugins'],
                                  codes.UNKNOWN)):
            value = getattr(request, field)
            if value not in ids and not (value == '' and len(ids) == 1):
                return code, (f"{field} '{value}' is not one of {', '.join(ids) or 'none'}")
        if not request.path.poses:
            return codes.INVALID_PATH, 'the path is empty'
        return None

    def _in_frame(self, run: GoalRun) -> bool:
        """
        Bring a path given in another frame into ``frame_id`` through /tf (Nav2's map).

        False while the transform has not come; STALE_PATIENCE s after the goal, TF_ERROR.
        """
        if run.xy is not None:
            return True
        frame, xy = run.given
        mine = self.p['frame_id']
        moved = self.nav.frames.points_in(mine, frame, xy)
        if moved is None:
            if time.monotonic() - run.accepted > codes.STALE_PATIENCE:
                self._finish('abort', codes.TF_ERROR, f"no transform from the path's frame "
                             f"'{frame}' to '{mine}' on /tf (map -> odom: AMCL or a SLAM "
                             'node) within 1 s')
            return False
        run.xy = moved
        run.raw = encode_path(0, mine, [0] * len(moved), np.column_stack(
            (moved, np.zeros((len(moved), 4)), np.ones(len(moved)))))
        return True

    def _submit(self, run: GoalRun, attempt: int = 0) -> None:
        """
        Plan the goal's path: onto the running plan (pre-emption) or from the trailer.

        ``attempt``: a join planned too late is tried again with the lead doubled, twice.
        """
        q = self.estimator.state(self.get_clock().now().nanoseconds * 1e-9)
        if not self._in_frame(run):
            run.job = None
            return
        if q is None:
            run.job = None  # planned as soon as the trailer's pose is known (_before_step)
            return
        sup, start = self.supervisor, self.plans.start_ns
        now_ns = self.get_clock().now().nanoseconds
        running = sup.reference is not None and sup.running((now_ns - start) * 1e-9)
        plan = self.plans.queue.pending or (sup.reference, start)  # (join the newest plan)
        cap = self._cap if math.isfinite(self._cap) else 0.0
        run.job = Job(run.raw, (float(q[0]), float(q[1]), float(q[3])),
                      plan if running else None,
                      self.p['replan_lead'] * 2 ** attempt if running else 0.0,
                      attempt=attempt, v_max=cap)
        self.path_planner.submit(run.job)

    async def _execute(self, handle: Any) -> Any:
        """Wait for the goal's end (the control step decides it); set its state and result."""
        run = self._runs.pop(id(handle), None)
        result = FollowPath.Result()
        if run is None:
            handle.abort()
            return result
        outcome, code, msg = await run.done
        result.error_code, result.error_msg = int(code), msg
        if outcome == 'succeed':
            handle.succeed()
        elif outcome == 'cancel':
            handle.canceled()
        else:
            handle.abort()
        return result

    def _finish(self, outcome: str, code: int, msg: str, zero: Optional[bool] = None) -> None:
        """End the running goal: zero command, plan dropped, its result (under the lock)."""
        run, self.goal = self.goal, None
        if self.p['publish_zero_velocity'] if zero is None else zero:
            self._zero_once()
        self.supervisor.clear_plan()
        self.plans.queue.pending = None
        log = self.get_logger()
        if outcome == 'succeed':
            log.info(f'follow_path succeeded: {msg}')
        elif outcome == 'cancel':
            log.info('follow_path canceled: zero command')
        elif code == 0:  # (deactivated, shut down: the server's doing, not a failure)
            log.warning(f'follow_path aborted: {msg}')
        else:
            log.error(f'follow_path aborted ({code}): {msg}')
        if run is not None and not run.done.done():
            run.done.set_result((outcome, code, msg))

    def _fit(self, out: Any) -> Any:
        """
        Stretch a plan from rest to the drive (``fit_plan``) in the planner's thread.

        The supervisor's own fit took 11 ms of the control step; a joined plan keeps the
        running plan's speed, so it is never stretched. The planner plans within the same
        limits, so a plan is at most a little over them (by the fit's margin): within 1 % it
        runs as planned (a stretched plan's knots are encoded again for reference/active).
        """
        if out.kind == 'rest' and self.p['fit_plan']:
            rate = fit_rate(out.sampled, self.config)
            if rate < FIT_BELOW:
                out.sampled = TimeScaled(out.sampled, rate)
                out.line += f' (run {1 / rate:.2f} times slower: fit_plan)'
        out.sampled.fitted = True
        return out

    def _zero_once(self) -> None:
        """Publish one zero command, whatever the state."""
        now_ns = self.get_clock().now().nanoseconds
        self.estimator.applied(0.0, 0.0, now_ns * 1e-9)
        self.cmd_pub.publish(self._cmd_bytes.pack(now_ns, 0.0, 0.0))

    # -- the control step's hooks ----------------------------------------------------------
    def _before_step(self, now_ns: int) -> None:
        run = self.goal
        if run is None:
            return
        if run.handle.is_cancel_requested:
            self._finish('cancel', 0, 'canceled')
            return
        if run.job is None:
            self._submit(run)
        for out in self.path_planner.take():
            if out.job is not run.job:
                continue  # (a pre-empted goal's path)
            if out.kind == 'error' and self._ends_as_running(run):
                self.get_logger().info(f'{out.line}: it ends where the running plan ends, '
                                       'which goes on')
                continue
            if out.kind == 'error':
                self._finish('abort', codes.INVALID_PATH, out.line)
                return
            start = now_ns if out.kind == 'rest' else out.start_ns
            if out.kind == 'joined' and now_ns > out.start_ns - 5_000_000:
                if out.job.attempt >= 2:  # (as trajectory_publisher)
                    self._finish('abort', codes.INVALID_PATH, 'planning the join took longer '
                                 f'than {out.job.lead:.2f} s (replan_lead, doubled twice)')
                    return
                self._submit(run, out.job.attempt + 1)  # too late: again, further ahead
                continue
            self.plans.take(out.sampled, start, (out.encoded.knots, out.encoded.trajectory))
            self.get_logger().info(out.line)
            run.planned = True

    def _ends_as_running(self, run: GoalRun) -> bool:
        """Tell whether a path that cannot be joined (too short) ends where the plan ends."""
        ref = self.supervisor.reference
        if run.job is None or run.job.running is None or ref is None or run.xy is None:
            return False
        end = ref.sample(ref.duration).z
        near = max(self.p['goal_tolerance'], self.p['path_tolerance'])
        return bool(np.hypot(*(run.xy[-1] - end)) <= near)

    def _after_step(self, decision: Decision, now_ns: int) -> None:
        run = self.goal
        if run is None:
            return
        st, steady, sup = decision.status, time.monotonic(), self.supervisor
        stale = [sup.labels.get(n, n) for n, rx in sup.received.items()
                 if steady - rx > sup.limits.input_timeout]
        q = self.estimator.state(now_ns * 1e-9)
        ref = sup.reference
        in_plan = ref is not None and (now_ns - self.plans.start_ns) * 1e-9 <= ref.duration
        end = run.monitor.step(steady, st.level == Level.ERROR, st.message, stale,
                               None if q is None else (float(q[0]), float(q[1])), in_plan,
                               run.planned)
        if end is not None:
            self._finish(end.outcome, end.code, end.message)
            return
        if q is None:
            return
        if self._scale < 1.0 and self.supervisor.started:  # capped: the plan's clock slows alike
            self.plans.queue.start += int((1.0 - self._scale) * self.config.dt * 1e9)
        if steady - run.feedback_at >= FEEDBACK_PERIOD and run.xy is not None:
            run.feedback_at = steady
            fb = FollowPath.Feedback()
            fb.distance_to_goal = distance_to_goal(run.xy, float(q[0]), float(q[1]))
            fb.speed = abs(self.supervisor.u_last[0] * self._scale)
            run.handle.publish_feedback(fb)

    def publish(self, v: float, omega: float, now_ns: Optional[int] = None) -> None:
        """Publish a command while a goal runs (the speed limit applied); idle: nothing."""
        if now_ns is None:
            now_ns = self.get_clock().now().nanoseconds
        v, omega, self._scale = scale_to_cap(v, omega, self._cap)
        self.estimator.applied(v, omega, now_ns * 1e-9)
        if self.goal is not None and self.active:
            self.cmd_pub.publish(self._cmd_bytes.pack(now_ns, float(v), float(omega)))

    def _refuse_parameters(self) -> str:
        return 'a follow_path goal is running' if self.goal is not None else ''

    # -- speed limit, footprint ------------------------------------------------------------
    def _on_speed_limit(self, msg: Any) -> None:
        cap = speed_cap(float(msg.speed_limit), bool(msg.percentage), self.config.v_max)
        with self._step_lock:
            old, self._cap = self._cap, (cap if cap < self.config.v_max else math.inf)
            if self._cap != old:
                self.get_logger().info('speed limit: ' + (f'|v| <= {cap:.2f} m/s' if
                                                          math.isfinite(self._cap) else 'none'))
                if self.goal is not None and self.goal.job is not None:
                    self._submit(self.goal)  # re-planned within the cap, joined

    def _publish_footprint(self) -> None:
        if not self.active:
            return
        now_ns = self.get_clock().now().nanoseconds
        with self._step_lock:  # (this thread is the Nav2 side's)
            q = self.estimator.state(now_ns * 1e-9)
        if q is None:
            return
        p, d = self.p, self.config.hitch_length
        local = footprint(q, d, p['tractor_outline'], p['trailer_outline'])
        poly = Polygon(points=[Point32(x=float(x), y=float(y)) for x, y in local])
        for pub in self.footprint_pubs:
            pub.publish(poly)
        world = footprint(q, d, p['tractor_outline'], p['trailer_outline'],
                          in_tractor_frame=False)
        stamped = PolygonStamped(polygon=Polygon(
            points=[Point32(x=float(x), y=float(y)) for x, y in world]))
        stamped.header.frame_id, stamped.header.stamp = p['frame_id'], ns_to_time(now_ns)
        self.footprint_stamped.publish(stamped)


def main(args: Optional[list] = None) -> int:
    """Entry point of ``ros2 run tractor_trailer_ros trailer_controller_server``."""
    if FollowPath is None:
        print(f'[ERROR] {INSTALL_HINT}', file=sys.stderr)
        return 1
    sys.setswitchinterval(SWITCH_INTERVAL)  # (paths are planned in a thread of this process)
    return run_node(TrailerControllerServer, args,
                    on_shutdown=lambda n: n.shutdown_zero(), node_name=SERVER)


if __name__ == '__main__':
    sys.exit(main())
