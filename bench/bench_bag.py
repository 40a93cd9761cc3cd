"""
Recorder throughput and offline-analysis speed, as ratios to peers measured in the same run.

1. The ``recorder`` node receiving N Odometry messages over DDS (in-process publisher, reliable)
   and writing them, against the rosbags Writer writing the same serialized messages directly;
   the recorder's written count must equal N (zero drops).
2. ``analyze`` on a synthetic 1-hour, 100 Hz bag (trailer/odom and reference/odom, 360 000
   messages each) against ``evo_ape bag2`` on the same bag and topics (pip install evo).

Run: ``python bench/bench_bag.py [--messages 20000] [--hours 1.0]``.
"""

import argparse
import math
from pathlib import Path
import re
import shutil
import subprocess
import tempfile
import time

from nav_msgs.msg import Odometry
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

from tractor_trailer_ros.analysis.bag_analysis import analyze
from tractor_trailer_ros.nodes.conversions import make_odometry, ns_to_time
from tractor_trailer_ros.nodes.recorder import RecorderNode


def recorder_throughput(n: int, tmp: Path) -> tuple:
    """Messages per second through the recorder node and through rosbags' Writer directly."""
    msgs = [make_odometry(ns_to_time(i * 10_000_000), 'odom', 'trailer_link', 0.001 * i, 0.0,
                          0.0, 1.0, 0.0) for i in range(n)]
    ctx = Context()
    rclpy.init(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    pub_node = rclpy.create_node('bench_pub', context=ctx)
    pub = pub_node.create_publisher(Odometry, 'trailer/odom',
                                    QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    rec = RecorderNode(context=ctx, parameter_overrides=[
        Parameter('output_dir', value=str(tmp)), Parameter('topics', value=['trailer/odom']),
        Parameter('bag_name', value='rec')])
    ex.add_node(pub_node)
    ex.add_node(rec)
    while not rec.subs or pub.get_subscription_count() == 0:
        ex.spin_once(timeout_sec=0.05)
    t0 = time.perf_counter()
    batch = 200
    for start in range(0, n, batch):
        for m in msgs[start:start + batch]:
            pub.publish(m)
        stall = time.monotonic() + 5.0
        while rec.received['/trailer/odom'] < min(n, start + batch) and \
                time.monotonic() < stall:
            ex.spin_once(timeout_sec=0.01)
    written = rec.close()['/trailer/odom']
    rec_rate = n / (time.perf_counter() - t0)
    ex.shutdown()
    rec.destroy_node()
    pub_node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    raw = [serialize_message(m) for m in msgs]
    store = get_typestore(Stores.ROS2_JAZZY)
    t0 = time.perf_counter()
    with Writer(tmp / 'direct', version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection('/trailer/odom', 'nav_msgs/msg/Odometry', typestore=store)
        for i, data in enumerate(raw):
            w.write(c, i * 10_000_000, data)
    direct_rate = n / (time.perf_counter() - t0)
    return rec_rate, direct_rate, written


def synthetic_bag(path: Path, hours: float) -> int:
    """Write trailer/odom and reference/odom at 100 Hz for ``hours``; return messages per topic."""
    import math
    n = int(hours * 3600 * 100)
    store = get_typestore(Stores.ROS2_JAZZY)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        ct = w.add_connection('/trailer/odom', 'nav_msgs/msg/Odometry', typestore=store)
        cr = w.add_connection('/reference/odom', 'nav_msgs/msg/Odometry', typestore=store)
        for i in range(n):
            t = i * 10_000_000
            s = i * 0.01
            x, y = 10 * math.cos(0.01 * s), 10 * math.sin(0.01 * s)
            w.write(cr, t, serialize_message(make_odometry(ns_to_time(t), 'odom', 'ref', x, y,
                                                           0.01 * s, 0.1, 0.01)))
            w.write(ct, t, serialize_message(make_odometry(
                ns_to_time(t), 'odom', 'trailer_link', x + 0.01 * math.sin(s), y, 0.01 * s,
                0.1, 0.01)))
    return n


def main() -> None:
    """Print both comparisons."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--messages', type=int, default=20000)
    ap.add_argument('--hours', type=float, default=1.0)
    ap.add_argument('--analysis-only', action='store_true', help='only analyze vs evo_ape')
    ap.add_argument('--rounds', type=int, default=3, help='timed rounds of each (best kept)')
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        if not args.analysis_only:
            rec, direct, written = recorder_throughput(args.messages, tmp)
            print('| writer | messages/s | ratio to rosbags Writer | written / sent |')
            print('|---|---:|---:|---:|')
            print(f'| rosbags Writer, direct | {direct:.0f} | 1.00 | |')
            print(f'| recorder node over DDS | {rec:.0f} | {rec / direct:.3f} | '
                  f'{written} / {args.messages} |')
        bag = tmp / 'hour'
        n = synthetic_bag(bag, args.hours)
        ours, a = math.inf, None
        for _ in range(args.rounds):  # alternating with evo below, best of each
            t0 = time.perf_counter()
            a = analyze(str(bag), hitch_length=0.5)
            ours = min(ours, time.perf_counter() - t0)
        print()
        print(f'| analysis of a {args.hours:g} h, 100 Hz bag ({n} + {n} messages) | wall (s, '
              f'best of {args.rounds}) | position RMS (mm) | ratio to evo_ape |')
        print('|---|---:|---:|---:|')
        rms = a.errors['position']['rms']
        evo = shutil.which('evo_ape')
        if evo:
            theirs, out = math.inf, ''
            for _ in range(args.rounds):
                t0 = time.perf_counter()
                out = subprocess.run([evo, 'bag2', str(bag), '/reference/odom', '/trailer/odom',
                                      '--no_warnings'], check=True, capture_output=True,
                                     text=True).stdout
                theirs = min(theirs, time.perf_counter() - t0)
            evo_rmse = float(re.search(r'rmse\s+([0-9.eE+-]+)', out).group(1))
            print(f'| evo_ape bag2 (APE, translation) | {theirs:.2f} | {evo_rmse * 1e3:.4f} | '
                  '1.00 |')
            print(f'| analyze (Table 3 + position norm) | {ours:.2f} | {rms * 1e3:.4f} | '
                  f'{ours / theirs:.2f} (analyze {theirs / ours:.1f} x faster; RMS differs by '
                  f'{abs(rms / evo_rmse - 1) * 100:.3f} %) |')
        else:
            print(f'| analyze (Table 3 + position norm) | {ours:.2f} | {rms * 1e3:.4f} | '
                  'evo not installed (pip install -r bench/requirements.txt) |')


if __name__ == '__main__':
    main()
