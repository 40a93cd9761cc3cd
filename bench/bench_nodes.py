"""
Node benchmarks: the demo's sim-time speed-up, and odometry-in to cmd_vel-out latency.

Run: ``python bench/bench_nodes.py``. Ratios are against baselines measured in the same run:
the demo against the pure-core simulation of the same scenario; the controller's latency against
an echo node (odometry in, Twist out from the subscription callback), in-process and across
processes over DDS on loopback.
"""

import os
import subprocess
import sys
import time
from typing import Callable, Dict, Optional

from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.node import Node

from tractor_trailer_ros.apps import demo
from tractor_trailer_ros.core.controllers import ControllerConfig, make_controller
from tractor_trailer_ros.core.planner import paper_reference
from tractor_trailer_ros.core.scenarios import make_scenario
from tractor_trailer_ros.core.simulation import simulate
from tractor_trailer_ros.nodes.common import EXECUTOR_ENV, EXECUTORS, LATCHED_QOS
from tractor_trailer_ros.nodes.common import make_executor
from tractor_trailer_ros.nodes.conversions import make_odometry, ns_to_time, trajectory_to_msg
from tractor_trailer_ros.nodes.system import build_system, spin_until_finished
from trajectory_msgs.msg import MultiDOFJointTrajectory

ECHO = """
import os, rclpy, sys
from nav_msgs.msg import Odometry
from geometry_msgs.msg import Twist
from tractor_trailer_ros.nodes.common import make_executor
rclpy.init()
n = rclpy.create_node("echo")
pub = n.create_publisher(Twist, "cmd_vel", 10)
n.create_subscription(Odometry, "trailer/odom", lambda m: pub.publish(Twist()), 10)
ex = make_executor(os.environ.get("TRACTOR_TRAILER_EXECUTOR", "single"))
ex.add_node(n)
try:
    while rclpy.ok():
        ex.spin_once(timeout_sec=0.1)
except BaseException:
    pass
"""


def odometry_pair(ref: object, t0_ns: int, now_ns: int) -> tuple:
    """Return the (tractor, trailer) Odometry of plan ``ref`` started at t0_ns, at now_ns (ns)."""
    st = ref.state(min(9.0, (now_ns - t0_ns) * 1e-9), 0.5)
    stamp = ns_to_time(now_ns)
    return (make_odometry(stamp, 'odom', 'base_link', 0, 0, st.phi, st.v, 0),
            make_odometry(stamp, 'odom', 'trailer_link', st.x, st.y, st.theta, st.v_trailer, 0))


class Feeder(Node):
    """Publishes the plan and odometry at 100 Hz (wall clock); times each cmd_vel's lag."""

    def __init__(self, context: Context) -> None:
        super().__init__('feeder', context=context)
        self.ref = paper_reference()
        self.t0 = self.get_clock().now().nanoseconds
        self.traj = self.create_publisher(MultiDOFJointTrajectory, 'reference/trajectory',
                                          LATCHED_QOS)
        self.traj.publish(trajectory_to_msg(self.ref, ns_to_time(self.t0), 'odom', 'trailer',
                                            100.0, 0.5))
        self.trailer = self.create_publisher(Odometry, 'trailer/odom', 10)
        self.tractor = self.create_publisher(Odometry, 'tractor/odom', 10)
        self.create_subscription(Twist, 'cmd_vel', self._on_cmd, 10)
        self.last_pub = None
        self.lags = []
        self.create_timer(0.01, self._tick)

    def _tick(self) -> None:
        tractor, trailer = odometry_pair(self.ref, self.t0, self.get_clock().now().nanoseconds)
        self.tractor.publish(tractor)
        self.trailer.publish(trailer)
        self.last_pub = time.perf_counter()

    def _on_cmd(self, msg: Twist) -> None:
        if self.last_pub is not None:
            self.lags.append(time.perf_counter() - self.last_pub)


#: The controller variants measured: its trigger parameter.
TRIGGERS = {'controller': 'timer', 'controller-odometry': 'odometry'}


def latency(target: str, seconds: float = 5.0, kind: str = 'single',
            extra: tuple = (), timed: bool = False) -> tuple:
    """
    Return p50, p99, max (s) and count of odometry-publish to cmd_vel-receipt lags.

    ``target``: 'echo', 'controller' (trigger timer) or 'controller-odometry', then '/in' or
    '/out' (in this process, or as its own process over DDS on loopback). ``kind``: the
    executor of every party (the feeder, the node measured: 'single' or 'events'). ``extra``:
    more ``-p name:=value`` arguments for a controller in its own process; ``timed``: that
    process runs ``TIMED_CONTROLLER``.
    """
    env_domain = str(70 + os.getpid() % 20)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ['ROS_DOMAIN_ID'] = env_domain
    os.environ[EXECUTOR_ENV] = kind
    ctx = Context()
    rclpy.init(context=ctx)
    ex = make_executor(kind, ctx)
    feeder = Feeder(ctx)
    ex.add_node(feeder)
    proc = None
    other = None
    kind, where = target.split('/')
    if where == 'in':
        if kind.startswith('controller'):
            from rclpy.parameter import Parameter
            from tractor_trailer_ros.nodes.flatness_controller import FlatnessControllerNode
            other = FlatnessControllerNode(context=ctx, parameter_overrides=[
                Parameter('trigger', value=TRIGGERS[kind])])
        else:
            other = rclpy.create_node('echo', context=ctx)
            pub = other.create_publisher(Twist, 'cmd_vel', 10)
            other.create_subscription(Odometry, 'trailer/odom', lambda m: pub.publish(Twist()),
                                      10)
        ex.add_node(other)
    else:
        run = ['-c', TIMED_CONTROLLER] if timed else [
            '-m', 'tractor_trailer_ros.nodes.flatness_controller']
        cmd = ([sys.executable, *run, '--ros-args', '-p', f'trigger:={TRIGGERS[kind]}', *extra]
               if kind.startswith('controller') else [sys.executable, '-c', ECHO])
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 20
        while len(feeder.lags) < 20 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.01)
        feeder.lags.clear()
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
        lags = np.array(feeder.lags)
    finally:
        if proc is not None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        ex.shutdown()
        for n in (feeder, other):
            if n is not None:
                n.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return (float(np.percentile(lags, 50)), float(np.percentile(lags, 99)), float(lags.max()),
            len(lags))


def main() -> None:
    """
    Print the benchmark tables.

    ``--latency-only``: skip the demo speed; ``--demo-only``: skip the latency.

    ``--trigger-runs K``: instead, K runs of the issue's latency target alone (``trigger_runs``);
    ``--trigger-inside K``: K runs of it with the controller's share timed inside its process;
    ``--trigger-quiet K``: K pairs of it with and without diagnostics and markers; ``--seconds
    S``: each of their runs S s long (default 5: 500 samples, the p99 their 5th-worst).
    """
    def option(name: str) -> Optional[str]:
        return sys.argv[sys.argv.index(name) + 1] if name in sys.argv else None

    seconds = float(option('--seconds') or 5.0)
    for name, run in (('--trigger-runs', trigger_runs), ('--trigger-inside', trigger_inside),
                      ('--trigger-quiet', trigger_quiet)):
        if option(name) is not None:
            run(int(option(name)), seconds=seconds)
            return
    if '--latency-only' not in sys.argv:
        demo_speed()
    if '--demo-only' not in sys.argv:
        latency_table()


def trigger_runs(runs: int, target: float = 1e-3, seconds: float = 5.0) -> None:
    """
    Print ``runs`` runs of odometry -> cmd_vel across processes on the EventsExecutor.

    Each run measures the echo node, then the controller on ``trigger: odometry``, back to back;
    the last lines give in how many runs the controller's p99 was at most ``target`` (s) and the
    worst run.
    """
    print('| run | echo p50 / p99 (ms) | controller p50 / p99 (ms) | p99 / echo p99 |')
    print('|---:|---|---|---:|')
    p99s = []
    for k in range(1, runs + 1):
        echo = latency('echo/out', seconds, kind='events')
        ctl = latency('controller-odometry/out', seconds, kind='events')
        p99s.append(ctl[1])
        print(f'| {k} | {echo[0] * 1e3:.2f} / {echo[1] * 1e3:.2f} | {ctl[0] * 1e3:.2f} / '
              f'{ctl[1] * 1e3:.2f} | {ctl[1] / echo[1]:.2f} |', flush=True)
    met = sum(p <= target for p in p99s)
    print(f'\np99 <= {target * 1e3:g} ms in {met} of {runs} runs; worst p99 '
          f'{max(p99s) * 1e3:.2f} ms, median {float(np.median(p99s)) * 1e3:.2f} ms')


#: The controller's own process with its trailer/odom callback timed: (arrival - the odometry's
#: stamp, callback start -> its cmd_vel published), in ns, written as JSON to $TIMED_OUT at exit.
TIMED_CONTROLLER = """
import atexit, json, os, sys, time
import tractor_trailer_ros.nodes.flatness_controller as m
from tractor_trailer_ros.cdr import decode_odometry
from tractor_trailer_ros.nodes.controller_intake import Intake
C, rec, sent = m.FlatnessControllerNode, [], [None]
on_trailer, publish = Intake.on_trailer, C.publish
def timed_trailer(self, raw):
    t_in = time.time_ns()
    sent[0] = None
    on_trailer(self, raw)
    if sent[0] is not None:
        rec.append((t_in - decode_odometry(raw).stamp_ns, sent[0] - t_in))
def timed_publish(self, *args, **kwargs):
    publish(self, *args, **kwargs)
    sent[0] = time.time_ns()
Intake.on_trailer, C.publish = timed_trailer, timed_publish
atexit.register(lambda: open(os.environ['TIMED_OUT'], 'w').write(json.dumps(rec)))
sys.exit(m.main())
"""


def hot_path() -> float:
    """
    Return the controller's trailer/odom callback to its command, in µs, in a hot loop (p50).

    One process, no executor: odometry pairs of the paper's plan, stamped now, fed straight to
    the callbacks, the tractor's first, as ``Feeder`` sends them; the trailer's then completes
    the set and publishes the command (``trigger: odometry``).
    """
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message
    from tractor_trailer_ros.nodes.flatness_controller import FlatnessControllerNode
    context = Context()
    rclpy.init(context=context)
    ref = paper_reference()
    node = FlatnessControllerNode(context=context, parameter_overrides=[
        Parameter('trigger', value='odometry'), Parameter('visualization_rate', value=0.0)])
    now = node.get_clock().now().nanoseconds
    node.plans.on_trajectory(trajectory_to_msg(ref, ns_to_time(now), 'odom', 'trailer', 100.0,
                                               0.5))
    lags = []
    for _ in range(600):
        tractor, trailer = (serialize_message(m) for m in odometry_pair(
            ref, now, node.get_clock().now().nanoseconds))
        node.intake.on_tractor(tractor)
        t0 = time.perf_counter()
        node.intake.on_trailer(trailer)
        lags.append(time.perf_counter() - t0)
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    return float(np.median(lags[100:])) * 1e6


def trigger_inside(runs: int, seconds: float = 5.0) -> None:
    """
    Print ``runs`` runs of the latency target with the controller's own share timed inside it.

    The controller (``trigger: odometry``, its own process, EventsExecutor) runs as usual but
    for two clock reads (``TIMED_CONTROLLER``): when its trailer/odom callback starts, and when
    that callback has published the command. Both processes read the same system clock.
    """
    import json
    import tempfile
    print('| run | odometry -> cmd_vel p50 / p99 (ms) | stamp -> trailer/odom callback (the '
          "feeder's two messages built and sent, the tractor's callback) p50 / p99 (ms) | "
          'callback -> command published p50 / p99 (ms) |')
    print('|---:|---|---|---|')
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, 'timed.json')
        os.environ['TIMED_OUT'] = out
        for k in range(1, runs + 1):
            r = latency('controller-odometry/out', seconds, kind='events', timed=True)
            rec = np.array(json.load(open(out))[20:], dtype=float) * 1e-6
            cols = [f'{np.percentile(rec[:, i], 50):.2f} / {np.percentile(rec[:, i], 99):.2f}'
                    for i in range(2)]
            print(f'| {k} | {r[0] * 1e3:.2f} / {r[1] * 1e3:.2f} | {cols[0]} | {cols[1]} |',
                  flush=True)
    print(f'\nThe same callback in a hot loop in one process (hot_path): {hot_path():.0f} µs p50')


#: The controller without its periodic housekeeping: no markers, diagnostics every 100 s.
QUIET = ('-p', 'visualization_rate:=0.0', '-p', 'diagnostics_rate:=0.01')


def trigger_quiet(runs: int, target: float = 1e-3, seconds: float = 5.0) -> None:
    """
    Print ``runs`` pairs: the controller on ``trigger: odometry`` as it is, then ``QUIET``.

    Across processes, EventsExecutor. Tells whether the diagnostics and markers (2 Hz, 5 Hz;
    the plan and the trail up to 2 ms every 2 s) are what puts a p99 over ``target`` (s).
    """
    print('| pair | default p50 / p99 (ms) | quiet p50 / p99 (ms) |')
    print('|---:|---|---|')
    p99s: Dict[str, list] = {'default': [], 'quiet': []}
    for k in range(1, runs + 1):
        row = []
        for name, extra in (('default', ()), ('quiet', QUIET)):
            r = latency('controller-odometry/out', seconds, kind='events', extra=extra)
            p99s[name].append(r[1])
            row.append(f'{r[0] * 1e3:.2f} / {r[1] * 1e3:.2f}')
        print(f'| {k} | {row[0]} | {row[1]} |', flush=True)
    for name, ps in p99s.items():
        print(f'{name}: p99 <= {target * 1e3:g} ms in {sum(p <= target for p in ps)} of {runs}; '
              f'p99 {min(ps) * 1e3:.2f}-{max(ps) * 1e3:.2f} ms')


#: What the demo moves each 10 ms period, counted from its graph: 7 messages, 12 deliveries.
#: (topic, message, subscribers, of them taking bytes, published as bytes): the recorder takes
#: bytes; so do the plant (cmd_vel) and the controller (odometry); every message is published as
#: bytes packed in place (cdr.py, nodes/packed.py); the nodes' clocks take /clock as messages.
DEMO_PERIOD = (('/clock', 'clock', 3, 0, True), ('cmd_vel', 'twist', 2, 2, True),
               ('joint_states', 'joint', 1, 1, True), ('reference/odom', 'odom', 1, 1, True),
               ('tractor/odom', 'odom', 2, 2, True), ('trailer/odom', 'odom', 3, 2, True),
               ('/tf', 'tf', 0, 0, True))
#: The period's causal order: the plant's step publishes the first group at once; the new time
#: fires the controller's and the trajectory publisher's timers, which publish the second; the
#: plant steps on that cmd_vel.
CAUSAL_GROUPS = (('/clock', 'trailer/odom', 'tractor/odom', 'joint_states', '/tf'),
                 ('cmd_vel', 'reference/odom'))


def _period_messages() -> dict:
    """One message of each type the demo publishes every period, filled as the nodes fill it."""
    from geometry_msgs.msg import TransformStamped, TwistStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    msgs = {'clock': Clock(), 'odom': make_odometry(ns_to_time(0), 'odom', 'trailer_link', 1.0,
                                                    2.0, 0.3, 0.5, 0.1),
            'twist': TwistStamped(), 'joint': JointState(name=['hitch_joint'], position=[0.1])}
    try:
        from tf2_msgs.msg import TFMessage
        msgs['tf'] = TFMessage(transforms=[TransformStamped(), TransformStamped()])
    except ImportError:  # without tf2_msgs the plant publishes no /tf either
        pass
    return msgs


def transport_ceiling(periods: int = 2000, kind: str = 'events',
                      as_sent: bool = True) -> float:
    """
    Return the sim s per wall s of moving the demo's messages alone, in lock-step order.

    One process, one executor of ``kind``, the same topics, types and subscriber counts. Each
    period publishes ``CAUSAL_GROUPS`` in turn, a group at once, and the executor spins until
    every subscriber has the group's messages, as the demo's causal chain (plant step ->
    odometry and clock -> control -> plant step) must. No computation at all. (Publishing one
    message at a time instead made the SingleThreadedExecutor wait once per delivery, a ceiling
    half as fast as it is, that the demo itself outran.)
    ``kind``: the executor ('events' or 'single', ``nodes.common.make_executor``).
    ``as_sent``: bytes where the demo sends and takes bytes (``DEMO_PERIOD``); else messages
    everywhere but the recorder (what plain rclpy nodes do).
    """
    from rclpy.serialization import serialize_message
    msgs = _period_messages()
    context = Context()
    rclpy.init(context=context)
    ex = make_executor(kind, context)
    pub_node = Node('ceiling_pub', context=context)
    sub_nodes = [Node(f'ceiling_sub{i}', context=context) for i in range(3)]
    got = [0]

    def count(_msg: object) -> None:
        got[0] += 1

    plan = {}
    for topic, name, subs, raw_subs, packed in DEMO_PERIOD:
        if name not in msgs:
            continue
        msg = msgs[name]
        pub = pub_node.create_publisher(type(msg), topic, 10)
        if not as_sent:  # the recorder alone takes bytes; every message published as one
            raw_subs, packed = min(raw_subs, 1 if topic != '/clock' else 0), False
        for i in range(subs):
            sub_nodes[i].create_subscription(type(msg), topic, count, 10, raw=i < raw_subs)
        plan[topic] = (pub, serialize_message(msg) if packed else msg, subs)
    for n in [pub_node] + sub_nodes:
        ex.add_node(n)
    for pub, _, subs in plan.values():  # every subscription matched before counting
        while pub.get_subscription_count() < subs:
            ex.spin_once(timeout_sec=0.01)
    groups = [[plan[topic] for topic in group if topic in plan] for group in CAUSAL_GROUPS]
    t0 = time.perf_counter()
    for _ in range(periods):
        for group in groups:
            target = got[0] + sum(subs for _, _, subs in group)
            for pub, msg, _ in group:
                pub.publish(msg)
            while got[0] < target:
                ex.spin_once(timeout_sec=1.0)
    wall = time.perf_counter() - t0
    ex.shutdown()
    for n in [pub_node] + sub_nodes:
        n.destroy_node()
    rclpy.try_shutdown(context=context)
    return periods * 0.01 / wall


def period_breakdown(kind: str = 'events') -> tuple:
    """
    Run the demo once with every callback timed; return its µs per 10 ms period, and by node.

    (wall time per period, {node: time inside its subscription and timer callbacks: their
    Python and the publishes they make}), in µs. The rest is the executor taking and
    dispatching. The timing wraps each callback in two ``perf_counter`` calls, about 0.2 µs
    each.
    """
    import collections
    import tempfile
    from tractor_trailer_ros.nodes.common import frozen_heap
    inside: Dict[str, float] = collections.defaultdict(float)

    def timed(fn: Callable, node: str) -> Callable:
        def wrapper(*args: object) -> object:
            t = time.perf_counter()
            try:
                return fn(*args)
            finally:
                inside[node] += time.perf_counter() - t
        return wrapper

    with tempfile.TemporaryDirectory() as tmp:
        context = Context()
        rclpy.init(context=context)
        ex = make_executor(kind, context)
        system = build_system(context, 'paper', {'controller': 'flat'}, output_dir=tmp,
                              parameter_services=False)
        for n in system.nodes:
            for entity in list(n.subscriptions) + list(n.timers):
                entity.callback = timed(entity.callback, n.get_name())
            ex.add_node(n)
        t0 = time.perf_counter()
        with frozen_heap():
            spin_until_finished(ex, [system], 120.0)
        wall = time.perf_counter() - t0
        periods = system.plant.sim_ns * 1e-9 / 0.01
        system.destroy()
        ex.shutdown()
        rclpy.try_shutdown(context=context)
    return wall / periods * 1e6, {k: v / periods * 1e6 for k, v in inside.items()}


def core_speed(runs: int = 3) -> float:
    """
    Return the pure core's sim s per wall s on the demo's computation, the best of ``runs``.

    The demo's law (flat) supervised on the ideal plant, as its nodes run it, in one loop with
    no messages (``core.simulation.simulate`` with a plant and a goal; it also samples the
    reference at every 1 ms plant step for its result).
    """
    from tractor_trailer_ros.core.goal import GoalConfig
    from tractor_trailer_ros.core.plant import PlantConfig
    sc = make_scenario('paper', 0.5)
    best = 0.0
    for _ in range(runs):
        controller = make_controller(ControllerConfig(controller='flat'), sc.reference)
        t0 = time.perf_counter()
        result = simulate(controller, sc.q0, plant=PlantConfig(), goal=GoalConfig())
        best = max(best, float(result.t[-1]) / (time.perf_counter() - t0))
    return best


def demo_speed() -> None:
    """Print the demo's sim-time speed against the transport ceiling and the pure core."""
    core = core_speed()
    ceilings = {kind: transport_ceiling(kind=kind) for kind in EXECUTORS}
    plain = {kind: transport_ceiling(kind=kind, as_sent=False) for kind in EXECUTORS}
    ceiling = max(ceilings.values())
    import tempfile
    speeds = {}
    for kind in EXECUTORS:
        with tempfile.TemporaryDirectory() as tmp:
            report, _ = demo.run('paper', {'controller': 'flat'}, tmp, executor_kind=kind)
        speeds[kind] = (report['sim_time'] / report['wall_time'], report['sim_time'])
    print('| run | sim s per wall s | ratio to the best transport ceiling | ratio to the '
          'ceilings on its executor (bytes / objects) | ratio to the pure core |')
    print('|---|---:|---:|---:|---:|')
    print(f'| core simulate (flat, supervised, 1 ms plant) | {core:.1f} | | | 1.00 |')
    for kind in EXECUTORS:
        print(f"| transport ceiling, {kind} executor: the demo's messages alone, lock-step "
              f'order, as the demo sends them (bytes where it sends bytes) | '
              f'{ceilings[kind]:.2f} | {ceilings[kind] / ceiling:.2f} | | '
              f'{ceilings[kind] / core:.3f} |')
        print(f'| transport ceiling, {kind} executor, as plain rclpy nodes send them (message '
              f'objects but for the recorder) | {plain[kind]:.2f} | {plain[kind] / ceiling:.2f} '
              f'| | {plain[kind] / core:.3f} |')
    for kind in EXECUTORS:
        speed, sim = speeds[kind]
        print(f'| demo over topics, recorded (lock-step, {sim:.1f} sim s), {kind} executor | '
              f'{speed:.2f} | {speed / ceiling:.2f} | {speed / ceilings[kind]:.2f} / '
              f'{speed / plain[kind]:.2f} | {speed / core:.3f} |')
    period, by_node = period_breakdown()
    inside = sum(by_node.values())
    budget = 1e6 * 0.01 / ceiling  # µs: the ceiling's period
    nodes = ', '.join(f'{k} {v:.0f}' for k, v in sorted(by_node.items(), key=lambda kv: -kv[1]))
    print(f"\nWhere the demo's period goes (events executor, one more run, every callback "
          f'timed): {period:.0f} µs per 10 ms period, {inside:.0f} µs of it inside the nodes’ '
          f'callbacks (their Python and their publishes: {nodes}), {period - inside:.0f} µs in '
          f'the executor. The transport ceiling moves a period in {budget:.0f} µs; 0.8 × it '
          f'leaves {0.25 * budget:.0f} µs per period for everything else, '
          f'{inside / (0.25 * budget):.1f} × less than the callbacks take now.')
    print()


def latency_table() -> None:
    """Print odometry -> cmd_vel latency: the echo node, then the controller's triggers."""
    print('| odometry -> cmd_vel | executor | p50 (ms) | p99 (ms) | max (ms) | samples | '
          'p99 / echo p99 (same executor) |')
    print('|---|---|---:|---:|---:|---:|---:|')
    for kind in EXECUTORS:
        for where in ('in', 'out'):
            echo = latency(f'echo/{where}', kind=kind)
            label = 'in-process' if where == 'in' else 'across processes'
            rows = [('echo node', echo)] + [
                (f'flatness_controller, trigger {TRIGGERS[k]}', latency(f'{k}/{where}',
                                                                        kind=kind))
                for k in TRIGGERS]
            for name, r in rows:
                print(f'| {name}, {label} | {kind} | {r[0] * 1e3:.2f} | {r[1] * 1e3:.2f} | '
                      f'{r[2] * 1e3:.2f} | {r[3]} | {r[1] / echo[1]:.2f} |', flush=True)


if __name__ == '__main__':
    main()
