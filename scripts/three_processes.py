#!/usr/bin/env python3
"""
Run trajectory_publisher, flatness_controller and plant_simulator as three processes.

Each with its defaults (or ``--preset realistic|stress``: the plant preset's params files, as
``--ros-args --params-file ...``), on the wall clock, talking over DDS on loopback
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST). A monitor node here waits until the controller's
diagnostics report the end ("goal reached", "goal not reached", "finished"), lets the trailer
settle, and checks it is at the goal. Exit code 0 on success. Executables come from the ament
index (``ros2 run``'s layout) when the package is installed, else from ``python -m``.
It also reports the delay from the plan's start (the trajectory's stamp) to the first non-zero
command received, and the controller's last diagnostics values (``missed_periods``, ``mpc_*``).
Usage: ``python scripts/three_processes.py [--tolerance M] [--preset realistic]
[--controller mpc]``
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor

NODES = ('trajectory_publisher', 'flatness_controller', 'plant_simulator')


def command(name: str) -> list:
    """Return the command line that ``ros2 run tractor_trailer_ros <name>`` would run."""
    try:
        from ament_index_python.packages import get_package_prefix
        exe = os.path.join(get_package_prefix('tractor_trailer_ros'), 'lib',
                           'tractor_trailer_ros', name)
        if os.access(exe, os.X_OK):
            return [sys.executable, exe]
    except Exception:  # noqa: B902 - not installed: run the module
        pass
    return [sys.executable, '-m', f'tractor_trailer_ros.nodes.{name}']


def turn_path(seed: int = 0) -> list:
    """Return a planner's path from K = (0, 0): 3 m east, a 90 deg turn, 3 m north; 5 cm, noisy."""
    import math
    import numpy as np
    rng = np.random.default_rng(seed)
    pts = [(0.05 * i, 0.0) for i in range(1, 60)]
    pts += [(3.0 + math.sin(a), 1.0 - math.cos(a)) for a in np.linspace(0, math.pi / 2, 32)]
    pts += [(4.0, 1.0 + 0.05 * i) for i in range(1, 61)]
    out = [(x + rng.normal(0, 0.01), y + rng.normal(0, 0.01)) for x, y in pts[:-1]]
    return out + [pts[-1]]


def path_msg(points: list) -> object:
    """Return a nav_msgs/Path in odom of (x, y) points."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path as PathMsg
    msg = PathMsg()
    msg.header.frame_id = 'odom'
    for x, y in points:
        ps = PoseStamped()
        ps.header.frame_id = 'odom'
        ps.pose.position.x, ps.pose.position.y = float(x), float(y)
        ps.pose.orientation.w = 1.0
        msg.poses.append(ps)
    return msg


def cross_track(path: list, trail: list) -> float:
    """Largest distance (m) from the trailer's positions to the path (as a dense polyline)."""
    import numpy as np
    from scipy.spatial import cKDTree
    pts = np.array([(0.0, 0.0)] + list(path))
    dense = np.concatenate([np.linspace(a, b, 20, endpoint=False) for a, b in
                            zip(pts[:-1], pts[1:])] + [pts[-1:]])
    return float(cKDTree(dense).query(np.array(trail))[0].max()) if trail else float('nan')


def main() -> int:
    """Start the three processes, watch the trailer, stop them; print a JSON summary."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--tolerance', type=float, default=0.02, help='final error allowed (m)')
    ap.add_argument('--timeout', type=float, default=60.0, help='wall seconds')
    ap.add_argument('--goal', type=float, nargs=2, default=(5.0, 15.0))
    ap.add_argument('--duration', type=float, default=10.0)
    ap.add_argument('--preset', default=None, help='plant preset: realistic | stress')
    ap.add_argument('--controller', default=None, help='tracking law (default: the yaml)')
    ap.add_argument('--start-delay', type=float, default=None,
                    help="trajectory_publisher's start_delay (s; default: the yaml's)")
    ap.add_argument('--hitch-lengths', default=None, metavar='D1,D2,...',
                    help='a tugger train (plant and controller): its hitch_lengths (m)')
    ap.add_argument('--hitch-offsets', default=None, metavar='A1,A2,...',
                    help='... and its hitch_offsets (m)')
    ap.add_argument('--path', action='store_true',
                    help="publish one dense, noisy nav_msgs/Path with a 90 deg turn on 'plan' "
                    "(trajectory_publisher's path_topic) instead of the S-curve")
    args = ap.parse_args()
    ros_args: list = []
    if args.preset:
        from tractor_trailer_ros.config_file import preset_files
        ros_args = ['--ros-args']
        for f in preset_files(args.preset):
            ros_args += ['--params-file', f]
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=os.environ.get('ROS_DOMAIN_ID', str(40 + os.getpid() % 50)))
    os.environ.update(env)
    extra = {n: [] for n in NODES}
    if args.controller:
        extra['flatness_controller'] = ((['--ros-args'] if not ros_args else [])
                                        + ['-p', 'flatness_controller:controller:='
                                           + args.controller])
    if args.start_delay is not None:
        extra['trajectory_publisher'] = ((['--ros-args'] if not ros_args else [])
                                         + ['-p', 'trajectory_publisher:start_delay:='
                                            + str(args.start_delay)])
    if args.path:
        extra['trajectory_publisher'] = ((['--ros-args'] if not ros_args else [])
                                         + ['-p', 'trajectory_publisher:path_topic:=plan'])
        path_xy = turn_path()
        args.goal = tuple(path_xy[-1])
    for name, text in (('hitch_lengths', args.hitch_lengths),
                       ('hitch_offsets', args.hitch_offsets)):
        if text:
            value = '[' + ','.join(str(float(v)) for v in text.split(',')) + ']'
            for n in ('flatness_controller', 'plant_simulator'):
                extra[n] = (extra[n] or (['--ros-args'] if not ros_args else [])) + [
                    '-p', f'{n}:{name}:={value}']
    procs = [subprocess.Popen(command(n) + ros_args + extra[n], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True) for n in NODES]
    rclpy.init()
    node = rclpy.create_node('three_process_monitor')
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from trajectory_msgs.msg import MultiDOFJointTrajectory
    from tractor_trailer_ros.nodes.common import LATCHED_QOS
    state = {'odom': None, 'first': None, 'cmds': 0, 'moving': 0, 'end': None, 'status': '',
             'start_ns': None, 'first_move_ns': None, 'values': {}, 'ready': False,
             'at_end': None}

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            state['status'] = st.message
            state['values'] = {kv.key: kv.value for kv in st.values}
            if st.message == 'waiting for the trajectory start':
                state['ready'] = True  # plan and inputs there before the start
            ended = st.message.startswith(('goal reached', 'goal not reached', 'finished'))
            if ended and state['end'] is None:
                state['end'] = time.monotonic()

    def on_odom(msg: Odometry) -> None:
        state['odom'] = msg
        if state['first'] is None:
            state['first'] = time.monotonic()

    def on_cmd(msg: Twist) -> None:
        state['cmds'] += 1
        state['moving'] += msg.linear.x != 0.0
        if state['first_move_ns'] is None and (msg.linear.x != 0.0 or msg.angular.z != 0.0):
            state['first_move_ns'] = node.get_clock().now().nanoseconds

    def on_plan(msg: MultiDOFJointTrajectory) -> None:
        if state['start_ns'] is None:
            s = msg.header.stamp
            state['start_ns'] = s.sec * 10 ** 9 + s.nanosec

    from sensor_msgs.msg import JointState
    seen = {'joints': [], 'frames': set()}

    def on_joints(msg: JointState) -> None:
        seen['joints'] = list(msg.name)

    node.create_subscription(JointState, 'joint_states', on_joints, 10)
    try:
        from tf2_msgs.msg import TFMessage
        node.create_subscription(TFMessage, '/tf', lambda m: seen['frames'].update(
            (t.header.frame_id, t.child_frame_id) for t in m.transforms), 100)
    except ImportError:  # (tf2_msgs is in ros-extras only)
        pass
    trail = []
    node.create_subscription(Odometry, 'trailer/odom', on_odom, 10)
    node.create_subscription(Odometry, 'trailer/odom', lambda m: trail.append(
        (m.pose.pose.position.x, m.pose.pose.position.y)), 10)
    plan_pub = None
    if args.path:
        from nav_msgs.msg import Path as PathMsg
        plan_pub = node.create_publisher(PathMsg, 'plan', 10)
    sent = False
    node.create_subscription(Twist, 'cmd_vel', on_cmd, 10)
    node.create_subscription(MultiDOFJointTrajectory, 'reference/trajectory', on_plan,
                             LATCHED_QOS)
    node.create_subscription(DiagnosticArray, 'diagnostics', on_diag, 10)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    deadline = time.monotonic() + args.timeout
    result = {'ok': False}
    try:
        while time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
            if any(p.poll() is not None for p in procs):
                result['error'] = 'a node exited early'
                break
            if plan_pub is not None and not sent and state['first'] is not None and (
                    time.monotonic() - state['first'] > 1.0
                    and plan_pub.get_subscription_count() > 0):
                plan_pub.publish(path_msg(path_xy))  # once: the planner's path
                sent = True
            end = state['end']
            if end is not None and state['at_end'] is None:
                state['at_end'] = len(trail)
            if end is not None and time.monotonic() - end > 1.0:
                # at rest after the end: the mean of a second of odometry, not one noisy sample
                # (realistic: 5 mm of noise on x and y)
                rest = trail[state['at_end']:] or trail[-1:]
                px = sum(x for x, _ in rest) / len(rest)
                py = sum(y for _, y in rest) / len(rest)
                err = ((px - args.goal[0]) ** 2 + (py - args.goal[1]) ** 2) ** 0.5
                result = {'ok': err < args.tolerance and state['moving'] > 0,
                          'final_position': [px, py], 'goal': list(args.goal),
                          'final_samples': len(rest),
                          **({'max_cross_track': cross_track(path_xy, trail)}
                             if args.path else {}),
                          'final_error': err, 'cmd_vel_received': state['cmds'],
                          'cmd_vel_nonzero': state['moving'], 'status': state['status'],
                          'first_command_delay': (
                              (state['first_move_ns'] - state['start_ns']) * 1e-9
                              if state['first_move_ns'] and state['start_ns'] else None),
                          'ready_before_start': state['ready'],
                          'joints': seen['joints'],
                          'tf': sorted(f'{a} -> {b}' for a, b in seen['frames']),
                          'diagnostics': state['values']}
                break
        else:
            result['error'] = f'timed out after {args.timeout} s'
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p, n in zip(procs, NODES):
            try:
                out, _ = p.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                out, _ = p.communicate()
            if not result.get('ok'):
                print(f'--- {n} ---\n{out}', file=sys.stderr)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    print(json.dumps(result))
    return 0 if result.get('ok') else 1


if __name__ == '__main__':
    sys.exit(main())
