"""
``plan_receiver: process``: ``reference/trajectory`` taken in a process of its own.

rclpy takes a message in one C call that holds the interpreter's lock: a 100 001-knot plan
(18.4 MB) holds it for about 63 ms, six control periods in which the control step cannot run,
whatever thread the subscription is in. Here a child process (``python -m`` this module, with
its own rclpy context and node ``<node>_plan_relay``, no global arguments) subscribes to the
topic as the node resolved it (remaps and namespace applied) with the same QoS, and writes each
plan's bytes to a pipe; a thread of the node reads them (the kernel copies them, the lock
released) and hands them to ``PlanKeeper.on_raw`` as if the node had taken them. The child also
publishes ``reference/active`` for the node (``publish``): the plan as tracked is as big as the
plan. The child runs in a session of its own, so a terminal's Ctrl-C (sent to the whole
foreground group) reaches the node only, never the child in the middle of its imports; it
exits when the node stops it or dies (it polls its parent). If it dies, the node says so and
subscribes itself.
"""

import json
from multiprocessing.connection import Connection
import os
import signal
import struct
import subprocess
import sys
import threading
from typing import Any, Callable, Optional

import numpy as np

from .latest_worker import LatestWorker

#: How often the child checks that its parent lives (s).
POLL = 0.2
#: Bytes per read of the pipe.
CHUNK = 1 << 20
#: The child's node name: the controller's with this suffix.
RELAY_SUFFIX = '_plan_relay'


def _serve(topic: str, active: str, domain_id: int, name: str, namespace: str, parent: int,
           conn: Any, requests: Any) -> None:  # pragma: no cover - runs in the child process
    """
    Relay ``topic``'s messages as bytes to ``conn`` until the parent goes.

    What the parent sends on ``requests`` is published on ``active`` (reference/active: the
    plan as tracked, as big as the plan; rclpy's publish of 18 MB holds the lock 23-37 ms).
    """
    signal.signal(signal.SIGINT, lambda signum, frame: None)  # (the node stops this process)
    from .common import ignore_stop_signals, LATCHED_QOS
    ignore_stop_signals((signal.SIGINT,))
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from trajectory_msgs.msg import MultiDOFJointTrajectory
    ctx = Context()
    rclpy.init(args=[], context=ctx, domain_id=domain_id,
               signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(name, namespace=namespace, context=ctx,
                             use_global_arguments=False, start_parameter_services=False)
    broken = []

    def relay(raw: bytes) -> None:
        try:
            conn.send_bytes(raw)
        except OSError:
            broken.append(True)

    node.create_subscription(MultiDOFJointTrajectory, topic, relay, LATCHED_QOS, raw=True)
    active_pub = node.create_publisher(MultiDOFJointTrajectory, active, LATCHED_QOS)

    def publish_requests() -> None:
        while True:
            try:
                raw = requests.recv_bytes()
            except (EOFError, OSError):
                broken.append(True)
                return
            active_pub.publish(raw)

    threading.Thread(target=publish_requests, name='active-publisher', daemon=True).start()
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    conn.send_bytes(b'')  # (ready: subscribed)
    try:
        while os.getppid() == parent and not broken and ctx.ok():
            ex.spin_once(timeout_sec=POLL)
    finally:
        ex.shutdown()
        node.destroy_node()
        ctx.try_shutdown()
        conn.close()


class PlanRelay:
    """The child process and the node's reading thread (module docstring)."""

    def __init__(self, node: Any, topic: str, active: str, on_raw: Callable[[bytes], None],
                 on_death: Callable[[], None]) -> None:
        self.node, self.on_raw, self.on_death = node, on_raw, on_death
        self.topic = node.resolve_topic_name(topic)
        #: Where ``publish`` sends (the child publishes it): reference/active, resolved.
        self.active = node.resolve_topic_name(active)
        out_r, out_w = os.pipe()  # the child's plans, to the node
        in_r, in_w = os.pipe()  # the node's reference/active, to the child
        spec = json.dumps([self.topic, self.active, node.context.get_domain_id(),
                           node.get_name() + RELAY_SUFFIX, node.get_namespace(), os.getpid(),
                           out_w, in_r])
        try:
            self.process = subprocess.Popen(
                [sys.executable, '-m', __name__, spec], pass_fds=(out_w, in_r),
                start_new_session=True, stdin=subprocess.DEVNULL)
        except OSError:
            os.close(out_r)  # (no child: the node's ends go too)
            os.close(in_w)
            raise
        finally:
            os.close(out_w)
            os.close(in_r)
        self._conn = Connection(out_r, writable=False)
        self._requests = Connection(in_w, readable=False)
        self._stopping = False
        self.ready = threading.Event()
        #: The bytes to publish, written to the child by a thread of their own (a write of 18
        #: MB waits for the child to read it; the lock is free meanwhile).
        self._sender = LatestWorker(self._send, 'plan-relay-sender')
        self.thread = threading.Thread(target=self._read, name='plan-relay-reader', daemon=True)
        self.thread.start()

    def _recv(self) -> memoryview:
        """
        Read one message of the child's ``send_bytes`` straight into a buffer of its own.

        (``recv_bytes`` collects it in a BytesIO and copies it out: two copies of 18 MB with
        the lock held; here the kernel copies, in reads that release it. The buffer is not
        zeroed first: ``bytearray(18.4 MB)`` held the lock 2-18 ms.) The node may change it
        (``cdr.restamp_in_place``).
        """
        fd = self._conn.fileno()
        (size,) = struct.unpack('!i', self._exactly(fd, 4))
        if size == -1:  # (multiprocessing's header of a message over 2 GiB)
            (size,) = struct.unpack('!Q', self._exactly(fd, 8))
        return self._exactly(fd, size)

    @staticmethod
    def _exactly(fd: int, size: int) -> memoryview:
        view, got = memoryview(np.empty(size, dtype=np.uint8)), 0
        while got < size:
            n = os.readv(fd, [view[got:got + CHUNK]])
            if n == 0:
                raise EOFError('the plan relay closed its pipe')
            got += n
        return view

    def _read(self) -> None:
        while True:
            try:
                raw = self._recv()
            except (EOFError, OSError):
                break
            if not raw:
                self.ready.set()
                continue
            self.on_raw(raw)
        if not self._stopping:
            self.on_death()

    def publish(self, raw: bytes) -> None:
        """Have the child publish ``raw`` on ``active`` (a newer one replaces one waiting)."""
        self._sender.submit(raw)

    def _send(self, raw: bytes) -> None:
        try:
            self._requests.send_bytes(raw)
        except OSError:
            pass  # (the child is gone: the reading thread says so)

    def stop(self, timeout: float = 1.0) -> None:
        """Stop the child and the reading thread."""
        self._stopping = True
        proc: Optional[Any] = self.process
        if proc is not None and proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout)
        self._conn.close()
        self._requests.close()


def main(argv: Optional[list] = None) -> None:  # pragma: no cover - runs in the child process
    """Serve as ``PlanRelay``'s child: argv[1] is its JSON spec (``PlanRelay.__init__``)."""
    topic, active, domain_id, name, namespace, parent, out_fd, in_fd = json.loads(
        (argv or sys.argv)[1])
    _serve(topic, active, domain_id, name, namespace, parent,
           Connection(out_fd, readable=False), Connection(in_fd, writable=False))


if __name__ == '__main__':
    main()
