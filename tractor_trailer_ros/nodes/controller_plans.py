"""
The controller's one owner of the plan: taking it, publishing it as tracked, preparing the law.

It takes ``reference/trajectory`` as bytes: the point count is read at once (more than
``max_plan_knots``: refused in one line), the knots are decoded in a thread (``cdr``: 10^5 knots
in about 0.3 s, yielding to the control step), and the plan is taken at the next control step.
It publishes the plan as tracked on ``reference/active`` and prepares the law (``optimal``'s
plan from the measured state: seconds, in a thread with ``plan_in_background``).

A plan that comes while another runs waits for its start, then takes over
(``core.replan.PlanQueue``: joined in motion when it continues the running plan, as
``trajectory_publisher``'s re-plans do). A plan in another frame, or one that does not decode,
is refused with a line and the previous plan stays. A plan that arrives after its start with
the tractor at rest starts on arrival (``late_start_tolerance``); ``reference/active`` carries
the start and the times tracked, so ``analyze`` measures against them.
"""

import threading
import time
from typing import Any, Callable, Optional

from rclpy.serialization import serialize_message
from trajectory_msgs.msg import MultiDOFJointTrajectory

from .common import LATCHED_QOS
from .latest_worker import LatestWorker
from .plan_relay import PlanRelay
from ..cdr import CdrError, decode_trajectory, encode_trajectory, restamp, restamp_in_place
from ..cdr import trajectory_header, writable
from ..core.estimation import StateEstimator
from ..core.replan import PlanQueue
from ..core.supervisor import Supervisor
from ..core.timescale import TimeScaled
from ..decoding import InputError, plan_from_cdr


def directions(reference: Any) -> str:
    """Say which way a plan drives: 'forward', 'reverse', or a route's segments in order."""
    segments = getattr(reference, 'segments', None)
    if not segments:
        return 'reverse' if reference.reverse else 'forward'
    ways = ['reverse' if seg.reverse else 'forward' for seg in segments]
    return ways[0] if len(set(ways)) == 1 else f"{len(ways)} segments: {', '.join(ways)}"


class PlanKeeper:
    """The plan of the controller ``node`` (module docstring); ``start_ns`` its start (ns)."""

    @property
    def start_ns(self) -> int:
        """Return the start of the plan that runs (ns, the node's clock)."""
        return self.queue.start

    def __init__(self, node: Any, supervisor: Supervisor, estimator: StateEstimator,
                 reject: Callable[[str, str], None],
                 on_plan: Optional[Callable[[Any], None]] = None, subscribe: bool = True
                 ) -> None:
        self.node, self.supervisor, self.estimator = node, supervisor, estimator
        self.reject, self.on_plan = reject, on_plan
        self.queue = PlanQueue(supervisor, 1e-9)
        self.planner: Optional[threading.Thread] = None  # the law's preparation, when running
        self._law: Any = None  # the law it prepares
        self._done_ns = 0
        #: The plan as tracked: its start after a late arrival, its times after fit_plan
        #: (published by the relay's child while there is one: ``_active``).
        self.active_pub: Any = None
        self.decoder = LatestWorker(self._decode, 'plan-decoder')
        #: A stretched plan's knots encoded for reference/active (10^3 knots: 17 ms) off the
        #: control step.
        self.encoder = LatestWorker(self._publish_active, 'active-encoder')
        self.relay: Optional[PlanRelay] = None
        if subscribe and node.p.get('plan_receiver') == 'process' and (
                node.p['plan_in_background']):
            self.relay = PlanRelay(node, 'reference/trajectory', 'reference/active',
                                   self._relayed, self._relay_died)
            return
        self._own_active()
        if not subscribe:  # (controller_server plans its paths itself: ``take`` them)
            return
        if node.p.get('plan_receiver') == 'process':
            node.get_logger().info('plan_receiver process needs plan_in_background (plans '
                                   'taken in lock-step are taken in the executor): the node '
                                   'takes reference/trajectory itself')
        self._subscribe()

    def _own_active(self) -> None:
        """Publish reference/active from the node itself (no relay, or the relay ended)."""
        if self.active_pub is None:
            self.active_pub = self.node.create_publisher(
                MultiDOFJointTrajectory, 'reference/active', LATCHED_QOS)

    def _subscribe(self) -> None:
        self.node.create_subscription(MultiDOFJointTrajectory, 'reference/trajectory',
                                      self.on_raw, LATCHED_QOS, raw=True)

    def _active(self, raw: bytes) -> None:
        """Publish the plan as tracked: through the relay's child if there is one."""
        relay = self.relay
        if relay is not None:
            relay.publish(raw)
        elif self.active_pub is not None:
            self.active_pub.publish(raw)

    def _relayed(self, raw: bytes) -> None:
        """Take a plan from the relay's thread (under the step's lock, as the executor's)."""
        with self.node._step_lock:
            self.on_raw(raw)

    def _relay_died(self) -> None:
        self.node.get_logger().error(
            'plan_receiver: the plan relay process ended: reference/trajectory is taken by the '
            'node itself from now on')
        self.relay = None
        self._own_active()
        self._subscribe()

    def stop(self) -> None:
        """Stop the plan relay's process, if any."""
        if self.relay is not None:
            relay, self.relay = self.relay, None
            relay.stop()

    def _refuse(self, why: str) -> None:
        self.reject('reference/trajectory', f'{why}; keeping the previous plan')

    def _frame_ok(self, frame: str) -> bool:
        mine = self.node.p['frame_id']
        if frame and frame != mine:
            self._refuse(f"plan in frame '{frame}', odometry in '{mine}'")
            return False
        return True

    def on_raw(self, raw: bytes, inline: bool = False) -> None:
        """
        Take a plan as bytes: refused at once by its header, or decoded in a thread.

        ``inline`` (or ``plan_in_background`` false: lock-step sim time, deterministic):
        decoded and taken now.
        """
        limit = self.node.p['max_plan_knots']
        try:
            _, frame, _, n, _ = trajectory_header(raw)
        except CdrError as exc:
            self._refuse(f'undecodable: {exc}')
            return
        if not self._frame_ok(frame):
            return
        if n > limit:
            self._refuse(f'{n} points, more than max_plan_knots {limit}')
            return
        if inline or not self.node.p['plan_in_background']:
            self.decoder.put(self._decode(raw))
            self.poll()
        else:
            # (a newer plan replaces one not yet decoded; the relay's buffer is not copied)
            self.decoder.submit(raw if isinstance(raw, (bytes, bytearray, memoryview))
                                else bytes(raw))

    def _decode(self, raw: bytes) -> tuple:
        """Return (reference, start ns, (cdr.Plan, bytes)), or (None, why, None)."""
        try:
            plan = decode_trajectory(raw, self.node.p['max_plan_knots'])
            return plan_from_cdr(plan), plan.stamp_ns, (plan, raw)
        except (CdrError, InputError) as exc:
            return None, str(exc), None

    def poll(self) -> None:
        """Take the plans decoded since the last step (called by the control step)."""
        for reference, start, plan in self.decoder.take():
            if reference is None:
                self._refuse(start)
            else:
                self.take(reference, start, plan)

    def on_trajectory(self, msg: MultiDOFJointTrajectory) -> None:
        """Take a plan given as a message object, at once (tests, tools)."""
        self.on_raw(serialize_message(msg), inline=True)

    def take(self, reference: Any, start_ns: int, source: Any) -> None:
        """
        Take a decoded plan starting at ``start_ns`` (ns).

        ``source``: (its ``cdr.Plan``, its bytes).
        """
        now_ns = self.node.get_clock().now().nanoseconds
        sup = self.supervisor
        if not sup.running((now_ns - self.queue.start) * 1e-9):
            if sup.late_start((now_ns - start_ns) * 1e-9) > 0.0:
                start_ns = now_ns
        how = self.queue.offer(reference, start_ns, now_ns, time.monotonic())
        tracked = sup.reference if how != 'queued' else reference
        rate = tracked.rate if isinstance(tracked, TimeScaled) else 1.0
        plan = source[0]
        n = len(plan.times)
        if rate == 1.0:  # the bytes received (restamped): no encoding on the control path
            raw = source[1]
            if start_ns != plan.stamp_ns:  # (the relay's buffer is ours: stamped in place)
                raw = (restamp_in_place(raw, 4, start_ns) if writable(raw)
                       else restamp(raw, [4], [start_ns]))
            self._active(raw)
        elif self.node.p['plan_in_background']:
            self.encoder.take()  # (nothing to take: what the thread did, it published)
            self.encoder.submit((start_ns, plan, rate))
        else:
            self._publish_active((start_ns, plan, rate))
        if self.on_plan is not None:
            self.on_plan(reference)
        self.node.get_logger().info(
            f'new trajectory: {n} points, {reference.duration:.3f} s, '
            f'{directions(reference)}, starts at {start_ns * 1e-9:.3f} s'
            + (' (it takes over then)' if how == 'queued' else ''))

    def _publish_active(self, job: tuple) -> None:
        """Publish a stretched plan on reference/active: (start ns, its cdr.Plan, rate)."""
        start_ns, plan, rate = job
        self._active(encode_trajectory(
            start_ns, plan.frame_id, (plan.joint_names or ['trailer'])[0],
            plan.times / rate, plan.transforms, plan.velocities * rate,
            plan.accelerations * rate * rate))

    def plan_time(self, now_ns: int) -> float:
        """Time (s) from the running plan's start, after a switch that is due (every step)."""
        return self.queue.plan_time(now_ns, time.monotonic())

    def prepare(self, now_ns: int, t: float) -> None:
        """Prepare the law when the supervisor asks (once per plan), from the measured state."""
        sup = self.supervisor
        if self.planner is not None and not self.planner.is_alive():
            self.planner = None
            if self._law is sup.controller:  # not replaced by a new plan meanwhile
                sup.preparation_finished((self._done_ns - self.start_ns) * 1e-9)
        if not sup.preparation_due(t):
            return
        q = self.estimator.state(now_ns * 1e-9)
        if q is None:
            return  # prepared as soon as the state is known
        law = sup.controller
        sup.preparation_started()
        node = self.node

        def work() -> None:
            t0 = time.monotonic()
            law.prepare(0.0, q)
            self._done_ns = node.get_clock().now().nanoseconds
            node.get_logger().info(f'{law.name} plan from the measured state in '
                                   f'{time.monotonic() - t0:.1f} s')

        self._law = law
        if node.p['plan_in_background']:
            self.planner = threading.Thread(target=work, name='prepare', daemon=True)
            self.planner.start()
        else:
            work()
            sup.preparation_finished((self._done_ns - self.start_ns) * 1e-9)
