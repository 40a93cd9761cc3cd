"""
Re-plans in motion: each law while a planner sends a new path every 0.3 s or 1.0 s.

As a robot stack does (Nav2's bt_navigator re-sends its path about once a second): a base path
for K (a 24 m sweep, forward, or backing 12 m for ``reverse``), and at every re-plan the same
path moved 0.2-1 m sideways and ahead (random, per seed). Each new path is joined onto the plan
that runs, ``lead`` s ahead (``core.replan.join_segment``), as ``trajectory_publisher`` does,
and the controller hands over as the node does (``core.replan.PlanQueue``). Core: the supervised
loop on the realistic preset (drive limits, lag, noise, delay); ``--ros``: the three nodes as
processes on the wall clock with the realistic preset, a probe sending the paths
(``ros_run``). Printed per law and period: max |phi - theta| (at the plant step; over ROS on the
plant's ``joint_states``) against hitch_limit, the goal error, plans joined in motion and
braking stops, jackknifes, the largest step of the command between two plant steps (core) and
the largest gap between two ``cmd_vel`` messages (over ROS).

    python bench/replan.py [--laws paper,flat,mpc] [--periods 0.3,1.0] [--seeds 3]
        [--first-seed 100] [--direction forward|reverse|both] [--ros] [--json FILE]
"""

import argparse
import json
import math
import sys
from typing import Any, Dict, List, Optional

import numpy as np
from tractor_trailer_ros.config_file import load_layers, preset_files
from tractor_trailer_ros.core.controllers import ControllerConfig, make_controller
from tractor_trailer_ros.core.goal import GoalConfig
from tractor_trailer_ros.core.parameters import CONTROLLER, PLANT
from tractor_trailer_ros.core.plant import PlantConfig
from tractor_trailer_ros.core.replan import join_segment
from tractor_trailer_ros.core.routes import parse_route, plan_route, RouteError, RouteLimits
from tractor_trailer_ros.core.simulation import simulate
from tractor_trailer_ros.core.supervisor import SafetyLimits


def base_path(direction: str) -> np.ndarray:
    """Return the path of K (m): a 24 m sweep forward, or 12 m backing with a bend."""
    if direction == 'reverse':
        xs = np.linspace(0.0, -12.0, 121)
        return np.stack([xs, 1.5 * (1.0 - np.cos(xs * math.pi / 12.0))], axis=1)
    xs = np.linspace(0.0, 24.0, 241)
    return np.stack([xs, 2.5 * np.sin(xs * math.pi / 12.0)], axis=1)


def start_heading(path: np.ndarray, direction: str) -> float:
    """Return the trailer's heading (rad) at rest at the path's start, straight along it."""
    motion = path[1] - path[0]
    return math.atan2(motion[1], motion[0]) + (math.pi if direction == 'reverse' else 0.0)


class Replanner:
    """Sends a moved copy of the path every ``period`` s, joined ``lead`` s ahead."""

    def __init__(self, path: np.ndarray, limits: RouteLimits, period: float, seed: int,
                 lead: float = 0.2, until: float = 12.0) -> None:
        self.path, self.limits, self.period, self.lead = path, limits, period, lead
        self.rng = np.random.default_rng(seed)
        self.next = period
        self.until = until
        self.plan: Optional[Any] = None
        self.start = 0.0
        self.sent = self.refused = 0

    def __call__(self, t: float, running: Any) -> Optional[tuple]:
        """Return (plan, start) when a re-plan is due at t (s), else None."""
        if self.plan is None:
            self.plan = running
        if t + 1e-9 < self.next or t > self.until:
            return None
        self.next += self.period
        u = self.path[-1] - self.path[0]
        u = u / np.hypot(*u)
        normal = np.array([-u[1], u[0]])
        side = self.rng.uniform(0.2, 1.0) * self.rng.choice([-1.0, 1.0])
        moved = self.path + side * normal + self.rng.uniform(0.0, 0.5) * u
        t_join = t + self.lead
        try:
            plan = join_segment(self.plan, t_join - self.start, moved, self.limits)
        except RouteError:
            self.refused += 1
            return None
        self.plan, self.start = plan, t_join
        self.sent += 1
        return plan, t_join


def run(law: str, period: float, seed: int, direction: str) -> Dict[str, Any]:
    """One run on the realistic preset: the numbers of the module docstring."""
    files = preset_files('realistic')
    ctl = load_layers(files, CONTROLLER)
    cfg = ControllerConfig.from_params(ctl, controller=law)
    limits = RouteLimits.from_config(cfg)
    path = base_path(direction)
    seg = parse_route({'segments': [{'direction': direction, 'waypoints': path.tolist()}]})[1]
    first = plan_route(seg, limits)
    replanner = Replanner(path, limits, period, seed)
    heading = start_heading(path, direction)
    q0 = np.array([path[0][0], path[0][1], heading, heading])
    plant = PlantConfig.from_params(load_layers(files, PLANT), noise_seed=seed)
    safety = SafetyLimits(ctl['input_timeout'], ctl['jackknife_limit'])
    res = simulate(make_controller(cfg, first), q0, 60.0, plant=plant,
                   goal=GoalConfig.from_params(ctl), limits=safety, planner=replanner,
                   filter_time_constant=ctl.get('filter_time_constant', 0.0))
    beta = np.abs(np.angle(np.exp(1j * (res.q[:, 2] - res.q[:, 3]))))
    goal = replanner.plan.sample(replanner.plan.duration).z
    o = res.outcome
    return {'law': law, 'period': period, 'seed': seed, 'direction': direction,
            'max_hitch_deg': math.degrees(float(beta.max())),
            'hitch_limit_deg': math.degrees(cfg.hitch_limit),
            'goal_error': float(np.hypot(*(res.q[-1, :2] - goal))),
            'goal_reached': o.goal_reached, 'jackknifed': o.jackknifed,
            'plans': replanner.sent, 'refused': replanner.refused, 'status': o.status,
            'joined': o.plan_switches['joined'], 'braking': o.plan_switches['braking'],
            'max_dv': float(np.abs(np.diff(res.v)).max()),
            'max_dw': float(np.abs(np.diff(res.omega)).max()), 'largest_cmd_gap_s': cfg.dt}


def ros_run(law: str, period: float, seed: int, direction: str) -> Dict[str, Any]:
    """
    Run the same over ROS: the three nodes as processes, a probe here sending the paths.

    trajectory_publisher (``path_topic``), the controller and the plant on the realistic
    preset, on the wall clock.

    Measured: max |phi - theta| on the plant's ``joint_states`` (the true hitch angle, with its
    noise), the goal error (K on ``trailer/odom`` against the last path's end), the largest gap
    between two ``cmd_vel`` messages, and what the controller said of each plan.
    """
    import subprocess
    import time
    from faults import stop
    from nav_msgs.msg import Odometry, Path as PathMsg
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist
    from tractor_trailer_ros.cdr import encode_path
    files = preset_files('realistic')
    heading = start_heading(base_path(direction), direction)
    args = ['--ros-args'] + [a for f in files for a in ('--params-file', f)]
    extra = {'trajectory_publisher': ['-p', 'path_topic:=plan', '-p',
                                      f'path_direction:={direction}'],
             'flatness_controller': ['-p', f'controller:={law}'],
             'plant_simulator': ['-p', f'initial_state:=[0.0, 0.0, {heading}, {heading}]']}
    procs = [subprocess.Popen([sys.executable, '-m', f'tractor_trailer_ros.nodes.{n}'] + args
                              + extra[n], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True) for n in extra]
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('replan_probe', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    got: Dict[str, Any] = {'cmd': [], 'beta': 0.0, 'pose': None, 'status': ''}
    node.create_subscription(DiagnosticArray, 'diagnostics', lambda m: got.__setitem__(
        'status', m.status[0].message if m.status else ''), 10)
    node.create_subscription(Twist, 'cmd_vel', lambda m: got['cmd'].append(time.monotonic()), 10)
    node.create_subscription(JointState, 'joint_states', lambda m: got.__setitem__(
        'beta', max(got['beta'], abs(m.position[0]) if m.position else 0.0)), 10)
    node.create_subscription(Odometry, 'trailer/odom', lambda m: got.__setitem__(
        'pose', (m.pose.pose.position.x, m.pose.pose.position.y)), 10)
    paths = node.create_publisher(PathMsg, 'plan', 10)
    rng = np.random.default_rng(seed)
    base = base_path(direction)
    u = (base[-1] - base[0]) / np.hypot(*(base[-1] - base[0]))
    normal = np.array([-u[1], u[0]])

    def send(pts: np.ndarray) -> None:
        poses = np.zeros((len(pts), 7))
        poses[:, :2], poses[:, 6] = pts, 1.0
        paths.publish(encode_path(0, 'odom', [0] * len(pts), poses))

    def spin_until(what: Any, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if what():
                return True
            ex.spin_once(timeout_sec=0.01)
        return False

    try:
        if not spin_until(lambda: got['pose'] is not None and paths.get_subscription_count()
                          > 0 and len(got['cmd']) > 20, 60.0):
            raise RuntimeError('the three processes did not come up')
        send(base)
        last = base
        t0 = time.monotonic()
        sent = 0
        while time.monotonic() - t0 < 12.0:
            spin_until(lambda: False, period)
            last = base + rng.uniform(0.2, 1.0) * rng.choice([-1.0, 1.0]) * normal \
                + rng.uniform(0.0, 0.5) * u
            send(last)
            sent += 1
        goal = last[-1]
        spin_until(lambda: got['status'].startswith(('goal', 'jackknife')), 60.0)
        spin_until(lambda: False, 1.0)  # (settled)
        cmds = np.array(got['cmd'])
        gap = float(np.diff(cmds[cmds > t0]).max())
        err = float(np.hypot(*(np.asarray(got['pose']) - goal)))
    finally:
        outs = [stop(p)['output'] for p in procs]
        node.destroy_node()
        ex.shutdown()
        rclpy.shutdown(context=ctx)
    ctl = outs[1]
    return {'law': law, 'period': period, 'seed': seed, 'direction': direction,
            'max_hitch_deg': math.degrees(got['beta']), 'hitch_limit_deg': 85.0,
            'goal_error': err, 'goal_reached': err <= 0.05, 'jackknifed': 'jackknife' in ctl,
            'plans': sent, 'refused': outs[0].count('refused'),
            'joined': ctl.count('joined in motion'), 'braking': ctl.count('braking to rest'),
            'largest_cmd_gap_s': gap, 'status': got['status'], 'max_dv': math.nan,
            'max_dw': math.nan}


def main(argv: Optional[List[str]] = None) -> int:
    """Print the table of the module docstring; exit 1 if a target is missed."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--laws', default='paper,flat,mpc')
    ap.add_argument('--periods', default='0.3,1.0')
    ap.add_argument('--seeds', type=int, default=3)
    ap.add_argument('--first-seed', type=int, default=100)
    ap.add_argument('--direction', default='both', choices=('forward', 'reverse', 'both'))
    ap.add_argument('--json', help='write every run here')
    ap.add_argument('--ros', action='store_true', help='over ROS, three processes (wall clock)')
    a = ap.parse_args(argv)
    dirs = ('forward', 'reverse') if a.direction == 'both' else (a.direction,)
    one = ros_run if a.ros else run
    rows = [one(law, float(p), s, d) for law in a.laws.split(',') for p in a.periods.split(',')
            for d in dirs for s in range(a.first_seed, a.first_seed + a.seeds)]
    print('| law | period s | direction | runs | max abs(phi-theta) deg (limit) | worst goal '
          'error m | goals | jackknifes | plans sent / refused | joined / braked | '
          'max step of v, omega per ms | largest cmd_vel gap s |')
    print('|---|---|---|---|---|---|---|---|---|---|---|---|')
    ok = True
    for law in a.laws.split(','):
        for p in a.periods.split(','):
            for d in dirs:
                rs = [r for r in rows if r['law'] == law and r['period'] == float(p)
                      and r['direction'] == d]
                worst = max(r['max_hitch_deg'] for r in rs)
                goals = sum(r['goal_reached'] for r in rs)
                jk = sum(r['jackknifed'] for r in rs)
                ok &= worst <= rs[0]['hitch_limit_deg'] and goals == len(rs) and jk == 0
                print(f'| {law} | {p} | {d} | {len(rs)} | {worst:.1f} '
                      f"({rs[0]['hitch_limit_deg']:.0f}) | "
                      f"{max(r['goal_error'] for r in rs):.3f} | {goals}/{len(rs)} | {jk} | "
                      f"{sum(r['plans'] for r in rs)} / {sum(r['refused'] for r in rs)} | "
                      f"{sum(r['joined'] for r in rs)} / {sum(r['braking'] for r in rs)} | "
                      f"{max(r['max_dv'] for r in rs):.4f}, {max(r['max_dw'] for r in rs):.4f} | "
                      f"{max(r.get('largest_cmd_gap_s', math.nan) for r in rs):.3f} |")
    if a.json:
        with open(a.json, 'w') as fh:
            json.dump(rows, fh, indent=1)
    print('targets met' if ok else 'TARGETS MISSED')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
