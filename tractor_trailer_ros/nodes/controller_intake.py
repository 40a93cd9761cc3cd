"""
The controller's inputs: each message decoded, validated and checked for news, then estimated.

Odometry comes as bytes (``cdr.decode_odometry``: no message objects on the control path), the
hitch angle from ``joint_states``, or both poses from ``/tf`` (``pose_source: tf``). Refused
with a (throttled) ERROR that names the input as remapped: an undecodable or invalid message, a
stamp more than ``input_timeout`` before or after the node's clock (a clock out of sync, a stale
source). Not taken, so that the input goes stale: a stamp that does not advance (a frozen
source, or out of order). With ``trigger: odometry`` a step follows as soon as every input has
brought news since the last one, whatever their stamps.
"""

import contextlib
import time
from typing import Any, Callable, Dict, Optional, Sequence

from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
try:  # tf2_msgs is not on PyPI: pose_source 'tf' needs it
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - depends on the install
    TFMessage = None

from ..cdr import CdrError, decode_odometry
from ..core.estimation import HITCH, StateEstimator, TRACTOR, TRAILER
from ..core.supervisor import Supervisor
from ..core.train import joint_names
from ..decoding import InputError, joint_position, odometry_pose, planar_transform, stamp_ns


def input_labels(node: Any, p: Dict[str, Any], required: Sequence[str]) -> Dict[str, str]:
    """Name each input as the log shows it: its topic as remapped, or its TF frames."""
    frames = {TRAILER: p['trailer_frame_id'], TRACTOR: p['base_frame_id']}
    from_tf = p['pose_source'] == 'tf'
    return {name: (f"/tf {p['frame_id']} -> {frames[name]}" if from_tf and name in frames
                   else node.resolve_topic_name(name)) for name in required}


class Intake:
    """The subscriptions of the controller ``node`` and what they take (module docstring)."""

    def __init__(self, node: Any, estimator: StateEstimator, supervisor: Supervisor,
                 labels: Dict[str, str], on_fresh_set: Optional[Callable[[], None]] = None
                 ) -> None:
        self.node, self.estimator, self.supervisor = node, estimator, supervisor
        self.labels = labels
        self.on_fresh_set = on_fresh_set
        #: Held while a measurement is taken: the node's step lock (ControlLoop sets it).
        self.lock: Any = contextlib.nullcontext()
        self._stamps: Dict[str, int] = {}  # the newest stamp taken of each input (ns)
        self._fresh: set = set()  # inputs taken since the last step
        p = node.p
        from_tf = p['pose_source'] == 'tf'
        if from_tf:
            if TFMessage is None:
                raise ValueError('pose_source tf needs tf2_msgs, which is not installed')
            if estimator.required != (TRAILER, TRACTOR):
                raise ValueError('pose_source tf gives both poses: keep trailer_pose_source '
                                 "'trailer_odom' and heading_source 'tractor_odom'")
            node.create_subscription(TFMessage, '/tf', self.on_tf, 100)
        callbacks = {TRAILER: (Odometry, self.on_trailer), TRACTOR: (Odometry, self.on_tractor),
                     HITCH: (JointState, self.on_joints)}
        for name in estimator.required:
            msg_type, cb = callbacks[name]
            if not (from_tf and name in (TRAILER, TRACTOR)):
                node.create_subscription(msg_type, name, cb, 10, raw=msg_type is Odometry)

    def reject(self, name: str, reason: str) -> None:
        """Count and log (throttled) a rejected input."""
        line = self.supervisor.rejected_input(name, reason)
        self.node.get_logger().error(line, throttle_duration_sec=1.0)

    def stepped(self) -> None:
        """Note a control step: what comes next is news for the next one."""
        self._fresh.clear()

    def take(self, name: str, values: tuple, stamp: int) -> None:
        """Take a measurement ``values`` of input ``name`` stamped ``stamp`` (ns), if news."""
        label = self.labels.get(name, name)
        now_ns = self.node.get_clock().now().nanoseconds
        timeout = self.supervisor.limits.input_timeout
        age = (now_ns - stamp) * 1e-9
        if now_ns > 0 and abs(age) > timeout:
            side = 'before' if age > 0 else 'after'
            why = ('delivered late, a stale source, or a clock out of sync' if age > 0
                   else 'a clock out of sync')
            self.reject(label, f"stamped {abs(age):.3f} s {side} the node's clock (more than "
                        f'input_timeout {timeout} s: {why})')
            return
        last = self._stamps.get(name)
        if last is not None and last - timeout * 1e9 <= stamp <= last:
            self.node.get_logger().warning(
                f'{label}: its stamp does not advance (a frozen source, or out of order): not '
                'taken', throttle_duration_sec=5.0)
            return
        self._stamps[name] = stamp
        # (under the step's lock: the watchdog and a server's action threads command too, and
        # a command recorded while the observer integrates the history breaks its iteration)
        with self.lock:
            self.estimator.update(name, values, stamp * 1e-9)
            self.supervisor.received_input(name, time.monotonic())
        if self.on_fresh_set is not None:
            self._fresh.add(name)
            if len(self._fresh) == len(self.estimator.required):
                self.on_fresh_set()

    def on_odometry(self, name: str, raw: bytes) -> None:
        """Take an Odometry as bytes."""
        try:
            odom = decode_odometry(raw)
        except CdrError as exc:
            self.reject(self.labels.get(name, name), f'undecodable Odometry: {exc}')
            return
        try:
            self.take(name, odometry_pose(odom), odom.stamp_ns)
        except InputError as exc:
            self.reject(self.labels.get(name, name), str(exc))

    def on_trailer(self, raw: bytes) -> None:
        """Take ``trailer/odom``."""
        self.on_odometry(TRAILER, raw)

    def on_tractor(self, raw: bytes) -> None:
        """Take ``tractor/odom``."""
        self.on_odometry(TRACTOR, raw)

    def on_tf(self, msg: Any) -> None:
        """Take the trailer's and the tractor's pose from ``/tf``."""
        p = self.node.p
        frames = {p['trailer_frame_id']: TRAILER, p['base_frame_id']: TRACTOR}
        for tr in msg.transforms:
            name = frames.get(tr.child_frame_id)
            if name is None or tr.header.frame_id != p['frame_id']:
                continue
            try:
                self.take(name, planar_transform(tr), stamp_ns(tr))
            except InputError as exc:
                self.reject(self.labels.get(name, name), str(exc))

    def on_joints(self, msg: JointState) -> None:
        """Take the hitch angle (a train's: every hitch angle) from ``joint_states``."""
        train = self.estimator.train
        names = joint_names(self.node.p['hitch_joint'], 1 if train is None else train.n)
        try:
            present = [n for n in names if n in msg.name]
            if not present:
                return  # another joint's message
            if len(present) < len(names):
                missing = ', '.join(n for n in names if n not in present)
                raise InputError(f'has {", ".join(present)} but not {missing}: every hitch '
                                 'joint of the train comes in one message')
            self.take(HITCH, tuple(joint_position(msg, n) for n in names), stamp_ns(msg))
        except InputError as exc:
            self.reject(self.labels.get(HITCH, HITCH), str(exc))
