"""
The Nav2 side of ``controller_server``: a node and thread for its interfaces, and the bond.

``NavSide`` is a plain node beside the lifecycle node, in its namespace, spun by a thread of its
own: the action server and the topics Nav2 uses live there, so rclpy's Python work per goal
never delays the control step. ``make_bond`` / ``close_bond``: the bond Nav2's
lifecycle_manager forms with each server it activates (bondpy), closed without bondpy 4.0.0's
crash.
"""

import threading
from typing import Any

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
try:  # tf2_msgs is not on PyPI: without it, paths only in frame_id
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - depends on the install
    TFMessage = None

from .common import LATCHED_QOS
from ..core.path_following import FrameGraph
from ..decoding import InputError, planar_transform


class NavSide:
    """A node beside the server for Nav2's interfaces, spun by a thread of its own."""

    def __init__(self, server: Any) -> None:
        # (no global arguments: a launch file's ``-r __node:=controller_server`` renames every
        # node of the process, which would give two nodes the server's name)
        self.node = Node(f'{server.get_name()}_nav', namespace=server.get_namespace(),
                         context=server.context, start_parameter_services=False,
                         use_global_arguments=False)
        self.executor = SingleThreadedExecutor(context=server.context)
        self.executor.add_node(self.node)
        #: The fixed frames' transforms on /tf: a path in Nav2's map comes to the odometry's.
        self.frames = FrameGraph()
        if TFMessage is not None:
            for topic, qos in (('/tf', 100), ('/tf_static', LATCHED_QOS)):
                self.node.create_subscription(TFMessage, topic, self._on_tf, qos)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, name='nav-side', daemon=True)

    def _on_tf(self, msg: Any) -> None:
        for tr in msg.transforms:
            try:
                self.frames.take(tr.header.frame_id, tr.child_frame_id, *planar_transform(tr))
            except InputError:
                continue

    def start(self) -> None:
        """Start spinning."""
        self.thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.node.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: B902 - the context shut down under it
                if self._stop.is_set() or not self.node.context.ok():
                    return
                raise

    def stop(self) -> None:
        """Stop spinning (joins the thread)."""
        self._stop.set()
        if self.thread.is_alive() and self.thread is not threading.current_thread():
            self.executor.wake()
            self.thread.join(2.0)
        self.executor.remove_node(self.node)


def make_bond(node: Any) -> Any:
    """Start the bond Nav2's lifecycle_manager forms with each server (None without bondpy)."""
    try:
        from bondpy.bondpy import Bond
    except ImportError:  # pragma: no cover - depends on the install
        node.get_logger().warning('bondpy is not installed: no bond with a lifecycle manager')
        return None
    bond = Bond(node, 'bond', node.get_name())
    bond.heartbeat_period = 0.1
    bond.heartbeat_timeout = 4.0
    bond.start()
    return bond


def close_bond(node: Any, bond: Any) -> None:
    """
    Break ``bond`` and destroy its publisher and subscription through the node.

    bondpy 4.0.0's ``Bond.shutdown`` destroys them behind the node's back (``sub.destroy()``)
    while the node's executor still waits on them: the next spin raises InvalidHandle. Here the
    bond's thread is told to stop first, then the node destroys both, so the executor forgets
    them.
    """
    if bond is None:
        return
    with bond.lock:
        bond.is_shutdown = True  # (its publishing thread leaves its loops)
        if bond.sm.getState().getName() != 'SM.Dead':
            bond.sm.Die()
            bond._publish(False)
        for timer in (bond.connect_timer, bond.heartbeat_timer, bond.disconnect_timer):
            timer.cancel()
        bond.condition.notify_all()
    bond.pending_callbacks = []
    thread = getattr(bond, 'thread', None)
    if thread is not None:
        thread.join(1.0)
    node.destroy_subscription(bond.sub)
    node.destroy_publisher(bond.pub)
