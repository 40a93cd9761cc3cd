#!/usr/bin/env python3
"""
Faults across processes: what the package does, how fast the tractor gets a zero Twist.

Each case starts the node under test as its own process (``python -m``, as ``ros2 run`` would),
on the wall clock and DDS loopback. A probe here plays the vehicle in closed loop (model (1) at
100 Hz on the steady clock, from the commands it receives), the plan and, for sim-time cases,
``/clock``. Two seconds into tracking the fault is injected; the probe then records every
command, diagnostic and the hitch angle. Printed per case: the fault, what the package did (its
status or log line), time from the fault to the zero Twist that lasts (steady clock), the
largest |phi - theta| after the fault, the exit code and tracebacks after SIGINT, and for the
recorder the messages sent / received / written. ``--json`` prints the rows as JSON.

Usage: ``python bench/faults.py [--json] [--rounds N]``
"""

import argparse
import json
import math
import os
from pathlib import Path
import resource
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any, Callable, Dict, List, Optional

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from tractor_trailer_ros.core.model import hitch_angle
from tractor_trailer_ros.core.planner import CubicSCurve, paper_reference
from tractor_trailer_ros.core.plant import Plant
from tractor_trailer_ros.nodes.common import LATCHED_QOS
from tractor_trailer_ros.nodes.conversions import make_odometry, ns_to_time
from tractor_trailer_ros.nodes.conversions import trajectory_to_msg
from trajectory_msgs.msg import MultiDOFJointTrajectory

D = 0.5
INPUT_TIMEOUT = 0.2
PERIOD = 0.01


def node_process(name: str, *params: str) -> subprocess.Popen:
    """Start ``tractor_trailer_ros.nodes.<name>`` with ``-p`` parameters; output captured."""
    cmd = [sys.executable, '-m', f'tractor_trailer_ros.nodes.{name}', '--ros-args']
    for p in params:
        cmd += ['-p', p]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def stop(proc: subprocess.Popen) -> Dict[str, Any]:
    """SIGINT the process; return its exit code, whether it printed a traceback, its output."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return {'exit': proc.returncode, 'traceback': 'Traceback' in out, 'output': out}


class Vehicle:
    """The probe: model (1) in closed loop with cmd_vel, its odometry, the plan, /clock."""

    def __init__(self, sim_time: bool) -> None:
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node('fault_probe', context=self.ctx)
        n = self.node
        self.sim_time = sim_time
        self.clock_pub = n.create_publisher(ClockMsg, '/clock', 10)
        self.trailer_pub = n.create_publisher(Odometry, 'trailer/odom', 10)
        self.tractor_pub = n.create_publisher(Odometry, 'tractor/odom', 10)
        self.plan_pub = n.create_publisher(MultiDOFJointTrajectory, 'reference/trajectory',
                                           LATCHED_QOS)
        self.cmd_sub = n.create_subscription(Twist, 'cmd_vel', self._on_cmd, 100)
        n.create_subscription(DiagnosticArray, 'diagnostics', self._on_diag, 100)
        self.ref = paper_reference()
        st = self.ref.state(0.0, D)
        self.plant = Plant(np.array([st.x, st.y, st.phi, st.theta]), D)
        self.u = np.zeros(2)
        self.cmds: List[tuple] = []      # (monotonic s, v, omega)
        self.diags: List[tuple] = []     # (monotonic s, level, message)
        self.hitch: List[tuple] = []     # (monotonic s, |phi - theta|)
        self.feeding = True
        self.clock_running = True
        self.odometry: Callable[[Odometry], Odometry] = lambda m: m
        self.flood = 0                   # extra trailer odometry messages per tick
        self.param_result: Optional[str] = None
        self._last = time.monotonic()
        n.create_timer(PERIOD, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(n)

    def _on_cmd(self, msg: Twist) -> None:
        self.u = np.array([msg.linear.x, msg.angular.z])
        self.cmds.append((time.monotonic(), msg.linear.x, msg.angular.z))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            self.diags.append((time.monotonic(), st.level[0], st.message))

    def _tick(self) -> None:
        now = time.monotonic()
        self.plant.advance(self.u if np.all(np.isfinite(self.u)) else np.zeros(2),
                           min(now - self._last, 0.05))
        self._last = now
        q = self.plant.q
        self.hitch.append((now, abs(hitch_angle(q[2], q[3]))))
        stamp = ns_to_time(time.time_ns())
        if self.sim_time and self.clock_running:
            self.clock_pub.publish(ClockMsg(clock=stamp))
        if not self.feeding:
            return
        m = self.plant.true_measurement(0.0)
        trailer = make_odometry(stamp, 'odom', 'trailer_link', *m.trailer, m.trailer_speed,
                                m.trailer_rate)
        for _ in range(1 + self.flood):
            self.trailer_pub.publish(self.odometry(trailer))
        self.tractor_pub.publish(make_odometry(stamp, 'odom', 'base_link', *m.tractor,
                                               *m.tractor_twist))

    def spin_for(self, seconds: float, until: Optional[Callable[[], bool]] = None) -> bool:
        """Spin ``seconds`` (or until ``until()``); return whether ``until`` became true."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.005)
            if until is not None and until():
                return True
        return until is None

    def send_plan(self, reference: Any, delay: float = 0.5, scale: float = 1.0) -> None:
        """Publish ``reference`` starting ``delay`` s from now (wall clock), times ``scale``."""
        start = ns_to_time(time.time_ns() + int(delay * 1e9))
        msg = trajectory_to_msg(reference, start, 'odom', 'trailer', 100.0, D)
        for point in msg.points:
            for vec in ([tr.translation for tr in point.transforms]
                        + [tw.linear for tw in point.velocities]
                        + [tw.linear for tw in point.accelerations]):
                vec.x, vec.y = vec.x * scale, vec.y * scale
        self.plan_pub.publish(msg)

    def close(self) -> None:
        """Destroy the probe and its Context."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def zero_after(cmds: List[tuple], t_fault: float) -> Optional[float]:
    """Time (s) from t_fault to the first zero command from which every later one is zero."""
    after = [c for c in cmds if c[0] >= t_fault]
    if not after or after[-1][1:] != (0.0, 0.0):
        return None
    k = len(after) - 1
    while k > 0 and after[k - 1][1:] == (0.0, 0.0):
        k -= 1
    return after[k][0] - t_fault


def controller_case(name: str, inject: Callable[[Vehicle, Any], str], sim_time: bool = False,
                    observe: float = 1.5, params: tuple = ()) -> Dict[str, Any]:
    """Run one fault against a flatness_controller process; return its table row."""
    proc = node_process('flatness_controller', f'hitch_length:={D}',
                        f'input_timeout:={INPUT_TIMEOUT}', f'use_sim_time:={sim_time}',
                        'diagnostics_rate:=20.0', *params)
    veh = Vehicle(sim_time)
    row: Dict[str, Any] = {'fault': name}
    try:
        if not veh.spin_for(30.0, lambda: veh.cmd_sub.get_publisher_count() > 0
                            and veh.plan_pub.get_subscription_count() > 0):
            return dict(row, did='controller never came up', ok=False)
        veh.send_plan(veh.ref)
        veh.spin_for(30.0, lambda: bool(veh.cmds) and veh.cmds[-1][1] > 0.3)
        veh.spin_for(1.0)
        t_fault = time.monotonic()
        expected = inject(veh, proc)
        veh.spin_for(observe)
        row['zero_after_s'] = zero_after(veh.cmds, t_fault)
        after = [d for d in veh.diags if d[0] >= t_fault]
        worst = max(after, key=lambda d: d[1]) if after else (0, 0, 'no diagnostics')
        row['did'] = f'{"OK WARN ERROR STALE".split()[min(worst[1], 3)]}: {worst[2]}'
        row['max_hitch_deg'] = math.degrees(max(h for t, h in veh.hitch if t >= t_fault))
        row['expected'] = expected
    finally:
        veh.close()
        res = stop(proc)
        row.update({k: v for k, v in res.items() if k != 'output'})
        errors = [ln.split(']: ', 1)[-1] for ln in res['output'].splitlines()
                  if ln.startswith('[ERROR]') and 'rejected' in ln]
        if errors:
            row['did'] = f"{row.get('did', '')}; logged ERROR: {errors[0]}"
        if getattr(veh, 'param_result', None) is not None:
            row['did'] = f"{row.get('did', '')}; set_parameters: {veh.param_result}"
    bound = INPUT_TIMEOUT + PERIOD
    if row.get('expected') == 'zero':
        row['ok'] = row['zero_after_s'] is not None and row['zero_after_s'] <= bound + 0.05
    elif row.get('expected') == 'zero at exit':
        row['ok'] = row['zero_after_s'] is not None
    else:
        row['ok'] = row['zero_after_s'] is None
    row['ok'] = row['ok'] and row['max_hitch_deg'] < 85.0 and not row['traceback'] \
        and row['exit'] == 0
    return row


def _set_param(veh: Vehicle, name: str, value: Any) -> bool:
    from rclpy.parameter_client import AsyncParameterClient
    client = AsyncParameterClient(veh.node, 'flatness_controller')
    client.wait_for_services(5.0)
    future = client.set_parameters([Parameter(name, value=value)])
    veh.spin_for(5.0, future.done)
    result = future.result().results[0] if future.done() else None
    veh.param_result = ('no answer' if result is None else 'accepted' if result.successful
                        else f'refused ({result.reason})')
    return bool(result is not None and result.successful)


def _stop_odometry(veh: Vehicle, proc: Any) -> str:
    veh.feeding = False
    return 'zero'


def _nan(veh: Vehicle, proc: Any) -> str:
    def bad(m: Odometry) -> Odometry:
        m.pose.pose.position.x = float('nan')
        return m
    veh.odometry = bad
    return 'zero'


def _zero_quaternion(veh: Vehicle, proc: Any) -> str:
    def bad(m: Odometry) -> Odometry:
        o = m.pose.pose.orientation
        o.x = o.y = o.z = o.w = 0.0
        return m
    veh.odometry = bad
    return 'zero'


def _stall_clock(veh: Vehicle, proc: Any) -> str:
    veh.clock_running = False
    return 'zero'


def _sim_time_on(veh: Vehicle, proc: Any) -> str:
    _set_param(veh, 'use_sim_time', True)
    return 'zero'


def _huge_plan(veh: Vehicle, proc: Any) -> str:
    veh.send_plan(veh.ref, delay=0.0, scale=1e103)
    return 'keeps tracking'


def _plan_behind(veh: Vehicle, proc: Any) -> str:
    x, y, _, theta = veh.plant.q
    back = (x - 3.0 * math.cos(theta), y - 3.0 * math.sin(theta))
    side = (back[0] + 6.0 * math.sin(theta), back[1] - 6.0 * math.cos(theta))
    veh.send_plan(CubicSCurve(back, side, 8.0), delay=0.0)
    return 'keeps tracking'


def _absurd_poles(veh: Vehicle, proc: Any) -> str:
    _set_param(veh, 'flat_poles', [-1e300, -1e300, -1e300])
    return 'keeps tracking'


def _good_poles(veh: Vehicle, proc: Any) -> str:
    _set_param(veh, 'flat_poles', [-3.0, -3.0, -3.0])
    return 'keeps tracking'


def _sigint_under_flood(veh: Vehicle, proc: Any) -> str:
    veh.flood = 10  # about 1 kHz of trailer odometry
    veh.spin_for(0.3)
    proc.send_signal(signal.SIGINT)
    return 'zero at exit'


def plant_case() -> Dict[str, Any]:
    """cmd_vel of 1e308 into plant_simulator: it must saturate, keep publishing finite odometry."""
    proc = node_process('plant_simulator', f'hitch_length:={D}')
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('plant_probe', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    odoms: List[Odometry] = []
    node.create_subscription(Odometry, 'trailer/odom', odoms.append, 10)
    pub = node.create_publisher(Twist, 'cmd_vel', 10)
    end = time.monotonic() + 30.0
    while (pub.get_subscription_count() == 0 or not odoms) and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.01)
    t0 = time.monotonic()
    n0 = len(odoms)
    while time.monotonic() < t0 + 1.0:
        msg = Twist()
        msg.linear.x, msg.angular.z = 1e308, -1e308
        pub.publish(msg)
        ex.spin_once(timeout_sec=0.01)
    later = odoms[n0:]
    finite = all(math.isfinite(m.pose.pose.position.x) for m in later)
    speed = max((abs(m.twist.twist.linear.x) for m in later), default=float('nan'))
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    res = stop(proc)
    return {'fault': 'plant: cmd_vel of 1e308 m/s', 'zero_after_s': None,
            'did': f'{len(later)} odometry messages in 1 s, all finite: {finite}, '
                   f'trailer speed <= {speed:.2f} m/s', 'max_hitch_deg': float('nan'),
            'exit': res['exit'], 'traceback': res['traceback'],
            'ok': finite and len(later) > 50 and res['exit'] == 0 and not res['traceback']}


def recorder_case(rate: float, file_limit: int = 0) -> Dict[str, Any]:
    """Flood the recorder at ``rate`` Hz, then SIGINT; compare sent, received, written."""
    from tractor_trailer_ros.bag.reader import read_bag
    out = tempfile.mkdtemp(prefix='faults_')
    cmd = [sys.executable, '-m', 'tractor_trailer_ros.nodes.recorder', '--ros-args',
           '-p', f'output_dir:={out}', '-p', 'topics:=[flood]', '-p', 'bag_name:=flood',
           '-p', "topic_types:=['flood:nav_msgs/msg/Odometry']", '-p', 'queue_size:=10000',
           '-p', f'flush_period:={0.05 if file_limit else 1.0}']

    def limit() -> None:
        if file_limit:
            resource.setrlimit(resource.RLIMIT_FSIZE, (file_limit, file_limit))
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            preexec_fn=limit)
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('flood_probe', context=ctx)
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    pub = node.create_publisher(Odometry, 'flood', QoSProfile(
        depth=10000, reliability=ReliabilityPolicy.RELIABLE))
    end = time.monotonic() + 30.0
    while pub.get_subscription_count() == 0 and time.monotonic() < end:
        time.sleep(0.01)
    sent = 0
    t0 = time.monotonic()
    while time.monotonic() < t0 + 2.0:
        pub.publish(make_odometry(ns_to_time(sent), 'odom', 'x', sent, 0.0, 0.0, 0.0, 0.0))
        sent += 1
        time.sleep(max(0.0, t0 + sent / rate - time.monotonic()))
    time.sleep(0.5)  # let the last messages arrive before the signal
    res = stop(proc)
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    received = written = None
    for line in res['output'].splitlines():
        if '/flood: received' in line:
            parts = line.replace(',', '').split()
            received, written = int(parts[2]), int(parts[4])
    try:
        bag = next(Path(out).glob('flood*'))
        in_bag = len(read_bag(str(bag), ['/flood']).messages['/flood'])
        if not (bag / 'metadata.yaml').is_file():
            in_bag = f'{in_bag} (no metadata.yaml)'
    except Exception as exc:  # noqa: B902 - reported in the table
        in_bag = f'unreadable: {exc}'
    name = (f'recorder: SIGINT under a {rate / 1000:g} kHz flood' if not file_limit
            else f'recorder: disk full after {file_limit // 1024} KiB')
    lost = None if received is None else received - written
    explained = lost == 0 or (file_limit and 'cannot write' in res['output'])
    return {'fault': name, 'zero_after_s': None, 'max_hitch_deg': float('nan'),
            'did': f'sent {sent}, received {received}, written {written}, in the bag {in_bag}'
                   + (', the loss logged with its reason' if lost and explained else ''),
            'exit': res['exit'], 'traceback': res['traceback'],
            'ok': bool(explained) and in_bag == written and not res['traceback']
            and res['exit'] == 0}


CASES = [
    ('odometry stops', _stop_odometry, False),
    ('odometry x = NaN', _nan, False),
    ('odometry quaternion all zero', _zero_quaternion, False),
    ('/clock stalls (use_sim_time)', _stall_clock, True),
    ('use_sim_time := true, no /clock', _sim_time_on, False),
    ('plan at 1e103 m/s, mid-run', _huge_plan, False),
    ('plan 3 m behind the trailer, to its right, mid-run', _plan_behind, False),
    ('flat_poles := [-1e300] * 3 (parameter service)', _absurd_poles, False),
    ('flat_poles := [-3, -3, -3] (parameter service)', _good_poles, False),
    ('SIGINT under a 1 kHz odometry flood', _sigint_under_flood, False),
]


def main() -> int:
    """Run every case; print the table (or JSON); exit 1 if a case did not hold."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--json', action='store_true')
    ap.add_argument('--rounds', type=int, default=1, help='repeat the SIGINT-flood case')
    args = ap.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(60 + os.getpid() % 40))
    rows = []
    for name, inject, sim_time in CASES:
        for _ in range(args.rounds if inject is _sigint_under_flood else 1):
            rows.append(controller_case(name, inject, sim_time))
    rows.append(plant_case())
    rows.append(recorder_case(5000.0))
    rows.append(recorder_case(2000.0, file_limit=256 * 1024))
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        print(f'zero Twist expected within input_timeout + one period = '
              f'{INPUT_TIMEOUT + PERIOD:.2f} s (steady clock)\n')
        print('| fault | what the package did | zero Twist after (s) | max |phi-theta| (deg) '
              '| exit, traceback | held |')
        print('|---|---|---|---|---|---|')
        for r in rows:
            z = r.get('zero_after_s')
            print(f"| {r['fault']} | {r.get('did', '')} | {'—' if z is None else f'{z:.3f}'} | "
                  f"{r.get('max_hitch_deg', float('nan')):.1f} | {r.get('exit')}, "
                  f"{'yes' if r.get('traceback') else 'no'} | {'yes' if r.get('ok') else 'NO'} |")
    return 0 if all(r.get('ok') for r in rows) else 1


if __name__ == '__main__':
    sys.exit(main())
