#!/usr/bin/env python3
"""
Big inputs across processes: the control loop and the planner keep their pace, SIGINT is heard.

Each case starts the node under test as its own process (as ``ros2 run`` would) on DDS loopback;
a probe here publishes a standing vehicle's odometry at 100 Hz and records, on the steady clock,
every message the node sends at its own rate (``cmd_vel`` of the controller, ``reference/odom``
of ``trajectory_publisher``); the big inputs come from a third process (``Sender``, as from a
planner). Cases:

- ``plan``: a 100 001-knot ``reference/trajectory`` (1000 s at 100 Hz) to the controller, with
  each ``plan_receiver`` of ``--receivers`` (``node``: rclpy takes it in the node's process,
  holding the interpreter's lock about 63 ms; ``process``: a child takes it, ``plan_relay``);
- ``plan-refused``: the same with ``max_plan_knots`` 1000 (one ERROR line expected);
- ``path``: a 100 000-pose ``nav_msgs/Path`` (1 km, every 0.01 m) to ``trajectory_publisher``
  while a plan runs (it is joined onto it); its ``reference/odom`` is measured;
- ``path-chain``: the same with the controller too (the plan of the path, 4 10^4 knots,
  reaches it, with each ``plan_receiver``): its ``cmd_vel`` is measured.

Printed per case: the largest gap between two of the measured messages in the 5 s after the
big input, as a ratio to the node's period (target <= 3 for the commands, every case but
``path``, whose ``reference/odom`` is the planner's own pace), the same in the stamps the
controller gave them and between its control steps (``longest_step_gap`` of its diagnostics),
the same gap in the 3 s before (the
machine's and the transport's own jitter), the controller's own count of control steps more
than two periods late (its diagnostics: what the tractor's drive sees, transport aside), and
the time from SIGINT (sent to the node under test while a second big input is being taken) to
its exit (target <= 1 s).

    python bench/big_inputs.py [--json] [--realtime] [--cases plan,path] [--receivers process]
"""

import argparse
import json
import math
import multiprocessing
from pathlib import Path
import sys
import time
from typing import Any, Dict, List, Optional

from diagnostic_msgs.msg import DiagnosticArray
from faults import node_process, stop  # (bench/faults.py: a node as its own process)
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from tractor_trailer_ros.cdr import encode_path
from tractor_trailer_ros.core.planner import CubicSCurve
from tractor_trailer_ros.nodes.common import LATCHED_QOS
from tractor_trailer_ros.nodes.conversions import make_odometry, ns_to_time, plan_arrays
from tractor_trailer_ros.nodes.conversions import plan_bytes
from trajectory_msgs.msg import MultiDOFJointTrajectory

PERIOD = 0.01
#: The controller's extra parameters without and with ``--realtime``.
RT = {False: (), True: ('use_realtime_priority:=true',)}


class Probe:
    """Odometry of a vehicle at rest at the origin; arrival times of what the node sends."""

    def __init__(self, name: str = 'big_input_probe', stamped: bool = False) -> None:
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node(name, context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.arrivals: List[float] = []
        n = self.node
        self.odom = [n.create_publisher(Odometry, t, 10) for t in ('trailer/odom', 'tractor/odom')]
        self.path = n.create_publisher(PathMsg, 'plan', 10)
        if name == 'flatness_controller':  # (as the controller: trajectory_publisher's plans
            # start once it subscribes)
            n.create_subscription(MultiDOFJointTrajectory, 'reference/trajectory',
                                  lambda m: None, LATCHED_QOS, raw=True)
        self.arrivals_of = ''  # (a topic: only its messages count)
        self.missed = -1  # the controller's own count of late control steps (diagnostics)
        #: (steady time, the controller's longest step gap in the window before it, s)
        self.step_gaps: List[tuple] = []
        n.create_subscription(DiagnosticArray, 'diagnostics', self._diagnostics, 10)
        #: The stamps of cmd_vel (TwistStamped, ``stamped``): when the node sent each (s).
        self.sent: List[float] = []
        for msg_type, topic in ((TwistStamped if stamped else Twist, 'cmd_vel'),
                                (Odometry, 'reference/odom')):
            n.create_subscription(msg_type, topic, lambda m, t=topic: self._arrived(t, m), 10)
        n.create_timer(PERIOD, self._publish)

    def _diagnostics(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            for kv in st.values:
                if kv.key == 'missed_periods':
                    self.missed = int(kv.value)
                elif kv.key == 'longest_step_gap':
                    self.step_gaps.append((time.monotonic(), float(kv.value)))

    def longest_step_gap(self, since: float) -> Optional[float]:
        """Return the controller's longest step gap (s) in its diagnostics after ``since``."""
        gaps = [g for t, g in self.step_gaps if t >= since]
        return max(gaps) if gaps else None

    def _arrived(self, topic: str, msg: Any) -> None:
        if not self.arrivals_of or topic == self.arrivals_of:
            self.arrivals.append(time.monotonic())
        if topic == 'cmd_vel' and hasattr(msg, 'header'):
            self.sent.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)

    def largest_sent_gap(self, since_wall: float) -> Optional[float]:
        """Largest gap (s) between the node's own cmd_vel stamps after ``since_wall`` (s)."""
        t = np.sort([s for s in self.sent if s >= since_wall])  # (a repaired one comes late)
        return float(np.diff(t).max()) if len(t) > 1 else None

    def _publish(self) -> None:
        now = self.node.get_clock().now().nanoseconds
        for i, pub in enumerate(self.odom):
            pub.publish(make_odometry(ns_to_time(now), 'odom',
                                      'trailer_link' if i == 0 else 'base_link',
                                      -0.5 * i, 0.0, 0.0, 0.0, 0.0))

    def spin(self, seconds: float) -> None:
        """Spin for ``seconds`` of steady time."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.005)

    def wait_for(self, what: Any, timeout: float = 20.0) -> bool:
        """Spin until ``what()`` holds (or timeout s)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if what():
                return True
            self.ex.spin_once(timeout_sec=0.01)
        return False

    def largest_gap(self, since: float) -> float:
        """Largest gap (s) between arrivals after ``since`` (steady)."""
        t = np.array([a for a in self.arrivals if a >= since])
        return float(np.diff(t).max()) if len(t) > 1 else math.inf

    def close(self) -> None:
        """Destroy the probe."""
        self.node.destroy_node()
        self.ex.shutdown()
        rclpy.shutdown(context=self.ctx)


def big_plan(now_ns: int) -> bytes:
    """Return a 100 001-knot plan (1000 s, 100 m) starting 1 s after ``now_ns``."""
    ref = CubicSCurve((0.0, 0.0), (100.0, 0.0), 1000.0)
    return plan_bytes(plan_arrays(ref, 100.0, 0.5), now_ns + 1_000_000_000, 'odom')


def big_path(n: int = 100_000) -> bytes:
    """Return an ``n``-pose path along x from the trailer, every 0.01 m."""
    poses = np.zeros((n, 7))
    poses[:, 0] = np.arange(n) * 0.01
    poses[:, 6] = 1.0
    return encode_path(0, 'odom', [0] * n, poses)


def _serve_inputs(conn: Any) -> None:  # runs in the sender's process
    """Publish a big plan or path on each request of ``conn``: ('plan', 0) or ('path', poses)."""
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('big_input_sender', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    pubs = {'plan': node.create_publisher(MultiDOFJointTrajectory, 'reference/trajectory',
                                          LATCHED_QOS),
            'path': node.create_publisher(PathMsg, 'plan', 10)}
    try:
        while True:
            ex.spin_once(timeout_sec=0.01)
            if not conn.poll():
                continue
            request = conn.recv()
            if request is None:
                break
            kind, poses = request
            pub = pubs[kind]
            end = time.monotonic() + 30.0
            while pub.get_subscription_count() == 0 and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)  # (a volatile path needs its reader first)
            pub.publish(big_plan(node.get_clock().now().nanoseconds) if kind == 'plan'
                        else big_path(poses))
            conn.send(kind)
    finally:
        node.destroy_node()
        ex.shutdown()
        rclpy.shutdown(context=ctx)


class Sender:
    """
    The big inputs' publisher: a process of its own, as a planner is.

    (Published from the probe, an 18 MB plan held the probe's own process 30-60 ms: the
    commands it then missed read as the controller's gaps, which the controller's own log of
    its publishing did not have.)
    """

    def __init__(self) -> None:
        mp = multiprocessing.get_context('spawn')
        self.conn, child = mp.Pipe()
        self.process = mp.Process(target=_serve_inputs, args=(child,), daemon=True)
        self.process.start()

    def send(self, probe: Probe, kind: str, poses: int = 100_000) -> None:
        """Publish a big ``kind`` ('plan' or 'path'), the probe spinning meanwhile."""
        self.conn.send((kind, poses))
        end = time.monotonic() + 60.0
        while not self.conn.poll() and time.monotonic() < end:
            probe.ex.spin_once(timeout_sec=0.005)
        if self.conn.recv() != kind:
            raise RuntimeError(f'the sender did not send the {kind}')

    def close(self) -> None:
        """End the sender's process."""
        try:
            self.conn.send(None)
        except OSError:
            pass
        self.process.join(10.0)
        if self.process.is_alive():
            self.process.kill()


def run_case(case: str, realtime: bool = False, receiver: str = 'node') -> Dict[str, Any]:
    """Run one case of the module docstring (the controller's ``plan_receiver``)."""
    # (for trajectory_publisher the probe plays the controller: its plans start once it
    # subscribes, controller_node)
    stamped = case != 'path'  # (the controller's own stamps: its side of a gap)
    probe = Probe('flatness_controller' if case == 'path' else 'big_input_probe', stamped)
    sender = Sender()
    proc = None
    try:
        others = []
        if case.startswith('path'):
            proc = node_process('trajectory_publisher', 'path_topic:=plan')
            if case == 'path-chain':
                others.append(node_process('flatness_controller', 'controller:=flat',
                                           *RT[realtime], 'cmd_stamped:=true',
                                           f'plan_receiver:={receiver}'))
                probe.arrivals_of = 'cmd_vel'
            send = (lambda: sender.send(probe, 'path'))
        else:
            extra = ['max_plan_knots:=1000'] if case == 'plan-refused' else []
            proc = node_process('flatness_controller', 'controller:=flat', *extra,
                                *RT[realtime], 'cmd_stamped:=true',
                                f'plan_receiver:={receiver}')
            send = (lambda: sender.send(probe, 'plan'))
        if case.startswith('path'):  # a first, short path: the plan runs, reference/odom flows
            probe.wait_for(lambda: probe.path.get_subscription_count() > 0, 30.0)
            probe.spin(0.5)  # (its first odometry: the trailer's pose)
            sender.send(probe, 'path', 2_000)
        if not probe.wait_for(lambda: len(probe.arrivals) > 50, 30.0):
            raise RuntimeError(f"{case}: the node sent nothing: {stop(proc)['output']}")
        t_base = time.monotonic()
        probe.spin(3.0)
        base = probe.largest_gap(t_base)  # (the same 3 s before: the machine's own jitter)
        missed0 = probe.missed
        wall0 = time.time()
        send()
        t0 = time.monotonic()  # (after the sender published the big message)
        probe.spin(5.0)
        gap = probe.largest_gap(t0)
        sent_gap = probe.largest_sent_gap(wall0)
        step_gap = probe.longest_step_gap(t0)
        missed = probe.missed - missed0 if missed0 >= 0 else None
        send()  # a second one, and SIGINT while it is being taken
        probe.spin(0.05)
        t_int = time.monotonic()
        stopped = stop(proc)
        exit_s = time.monotonic() - t_int
        proc = None
        out = stopped['output']
        return {'case': case, 'largest_gap_periods': gap / PERIOD,
                'largest_sent_gap_periods': None if sent_gap is None else sent_gap / PERIOD,
                'step_gap_periods': None if step_gap is None else step_gap / PERIOD,
                'baseline_gap_periods': base / PERIOD, 'missed_periods': missed,
                'sigint_exit_s': exit_s, 'exit': stopped['exit'],
                'traceback': stopped['traceback'],
                'took_effect': [ln for ln in out.splitlines()
                                if 'new trajectory' in ln or 'rejected' in ln
                                or 'joined' in ln or 'planned in' in ln][:3]}
    finally:
        for p in others + ([proc] if proc is not None else []):
            stop(p)
        sender.close()
        probe.close()


def main() -> int:
    """Print one row per case; exit 1 if a target is missed."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--json', action='store_true')
    ap.add_argument('--realtime', action='store_true',
                    help='the controller with use_realtime_priority (SCHED_FIFO 90)')
    ap.add_argument('--cases', default='plan,plan-refused,path,path-chain')
    ap.add_argument('--receivers', default='node,process',
                    help="the controller's plan_receiver values (every case with it)")
    args = ap.parse_args()
    rows = []
    for case in args.cases.split(','):
        for receiver in (args.receivers.split(',') if case != 'path' else ['node']):
            rows.append(dict(run_case(case, args.realtime, receiver), receiver=receiver))
    ok = all((r['largest_gap_periods'] <= 3.0 or r['case'] == 'path')
             and r['sigint_exit_s'] <= 1.0 and not r['traceback'] for r in rows)
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        print("| case | plan_receiver | largest gap / period (<= 3) | the same in the node's own "
              "stamps | the controller's longest step gap | the same before the input | "
              "control steps late > 2 periods while tracking (the controller's count) | "
              'SIGINT to exit s (<= 1) | exit | what the node said |')
        print('|---|---|---|---|---|---|---|---|---|---|---|')
        for r in rows:
            sent, step = r['largest_sent_gap_periods'], r['step_gap_periods']
            print(f"| {r['case']} | {r['receiver']} | {r['largest_gap_periods']:.2f} | "
                  f"{'-' if sent is None else f'{sent:.2f}'} | "
                  f"{'-' if step is None else f'{step:.2f}'} | "
                  f"{r['baseline_gap_periods']:.2f} | "
                  f"{'-' if r['missed_periods'] is None else r['missed_periods']} | "
                  f"{r['sigint_exit_s']:.2f} | {r['exit']} | "
                  f"{'; '.join(s.split(']: ')[-1] for s in r['took_effect'])} |")
    print('targets met' if ok else 'TARGETS MISSED')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    sys.exit(main())
