"""
The controller's one owner of the plan: taking it, publishing it as tracked, preparing the law.

It takes ``reference/trajectory``, publishes the plan as tracked on ``reference/active``, and
prepares the law (``optimal``'s plan from the measured state: seconds, in a thread with
``plan_in_background``).

A plan in another frame, or one that does not decode, is refused with a line and the previous
plan stays. A plan that arrives after its start with the tractor at rest starts on arrival
(``late_start_tolerance``); ``reference/active`` carries the start and the times tracked, so
``analyze`` measures against them.
"""

import threading
import time
from typing import Any, Callable, Optional

from trajectory_msgs.msg import MultiDOFJointTrajectory

from .common import LATCHED_QOS
from .conversions import retimed_trajectory
from ..core.estimation import StateEstimator
from ..core.supervisor import Supervisor
from ..core.timescale import TimeScaled
from ..decoding import InputError, trajectory_from_msg


def directions(reference: Any) -> str:
    """Say which way a plan drives: 'forward', 'reverse', or a route's segments in order."""
    segments = getattr(reference, 'segments', None)
    if not segments:
        return 'reverse' if reference.reverse else 'forward'
    ways = ['reverse' if seg.reverse else 'forward' for seg in segments]
    return ways[0] if len(set(ways)) == 1 else f"{len(ways)} segments: {', '.join(ways)}"


class PlanKeeper:
    """The plan of the controller ``node`` (module docstring); ``start_ns`` its start (ns)."""

    def __init__(self, node: Any, supervisor: Supervisor, estimator: StateEstimator,
                 reject: Callable[[str, str], None],
                 on_plan: Optional[Callable[[Any], None]] = None) -> None:
        self.node, self.supervisor, self.estimator = node, supervisor, estimator
        self.reject, self.on_plan = reject, on_plan
        self.start_ns = 0
        self.planner: Optional[threading.Thread] = None  # the law's preparation, when running
        self._law: Any = None  # the law it prepares
        self._done_ns = 0
        #: The plan as tracked: its start after a late arrival, its times after fit_plan.
        self.active_pub = node.create_publisher(MultiDOFJointTrajectory, 'reference/active',
                                                LATCHED_QOS)
        node.create_subscription(MultiDOFJointTrajectory, 'reference/trajectory',
                                 self.on_trajectory, LATCHED_QOS)

    def on_trajectory(self, msg: MultiDOFJointTrajectory) -> None:
        """Take a new plan (or refuse it, keeping the previous one)."""
        frame, mine = msg.header.frame_id, self.node.p['frame_id']
        if frame and frame != mine:
            self.reject('reference/trajectory', f"plan in frame '{frame}', odometry in "
                        f"'{mine}'; keeping the previous plan")
            return
        try:
            reference, start_ns = trajectory_from_msg(msg)
        except InputError as exc:
            self.reject('reference/trajectory', f'{exc}; keeping the previous plan')
            return
        now_ns = self.node.get_clock().now().nanoseconds
        shift = self.supervisor.late_start((now_ns - start_ns) * 1e-9)  # (before set_plan)
        self.supervisor.set_plan(reference)
        if shift > 0.0:
            start_ns = now_ns
        self.start_ns = start_ns
        tracked = self.supervisor.reference
        self.active_pub.publish(retimed_trajectory(
            msg, start_ns, tracked.rate if isinstance(tracked, TimeScaled) else 1.0))
        if self.on_plan is not None:
            self.on_plan(reference)
        self.node.get_logger().info(
            f'new trajectory: {len(msg.points)} points, {reference.duration:.3f} s, '
            f'{directions(reference)}, starts at {start_ns * 1e-9:.3f} s')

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
