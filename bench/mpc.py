#!/usr/bin/env python3
"""
The receding-horizon law (``controller: mpc``): solvers side by side, solve times, the bound.

For each solver of ``core.mpc_problem.SOLVERS`` (Fatrop, IPOPT, SQP with qrqp, one-iteration
RTI with qrqp), the default horizon (3 s, 0.05 s decisions, re-solved every 0.05 s), in the
core loop (each solve inline, timed alone): the paper scenario from q(0) = 0 with the realistic
drive limits (1.0 m/s^2, 2.0 rad/s^2) and without, and the figure-eight with the drive limits. It
prints solve time p50 / p99 / max, failed solves, steps on the flat fallback, J and its ratio to
the bound solved in the same run (J*_acc with the limits, |phi - theta| <= 85 deg; J* without,
<= 90 deg, as ``bench/limit.py``), and the per-step cost of the 100 Hz loop between solves.
``--ros N`` adds N runs over ROS (three processes on the wall clock, ``scripts/three_processes.py
--controller mpc --start-delay 1``): delay of the first non-zero command after the plan's
start, control periods missed, the node's solve times, the goal error. ``--trains`` (or
``--trains-only``): the same solve times and J for the tugger trains of issue #26 (two on-axle
carts of 0.5 m; one trailer of 0.5 m hitched 0.2 m behind the axle), the default solver at
20 Hz on the paper scenario, with the drive limits and without (``core.controllers.train_mpc``;
their bounds: ``bench/limit.py --trains-only``).

    python bench/mpc.py [--solvers fatrop,ipopt] [--ros 3] [--trains] [--json FILE]
"""

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import time
from typing import Dict, List

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tractor_trailer_ros.core.controllers import ControllerConfig, make_controller  # noqa: E402
from tractor_trailer_ros.core.metrics import tracking_errors  # noqa: E402
from tractor_trailer_ros.core.mpc_problem import SOLVERS  # noqa: E402
from tractor_trailer_ros.core.ocp import solve_tracking_ocp  # noqa: E402
from tractor_trailer_ros.core.plant import PlantConfig  # noqa: E402
from tractor_trailer_ros.core.scenarios import make_scenario  # noqa: E402
from tractor_trailer_ros.core.simulation import simulate  # noqa: E402

LIMITS = {'accel_limit': 1.0, 'angular_accel_limit': 2.0}
CASES = (('paper', True), ('paper', False), ('figure-eight', True))


def bounds() -> Dict[str, float]:
    """J*_acc and J* of the paper scenario (s to solve them too)."""
    sc = make_scenario('paper', 0.5)
    out = {}
    t0 = time.perf_counter()
    cfg = ControllerConfig(**LIMITS)
    out['paper+limits'] = solve_tracking_ocp(sc.reference, sc.q0, cfg,
                                             beta_max=cfg.hitch_limit).J
    out['paper'] = solve_tracking_ocp(sc.reference, sc.q0, ControllerConfig(), max_iter=300,
                                      tol=1e-8).J
    out['solve_s'] = time.perf_counter() - t0
    return out


def run(solver: str, scenario: str, limits: bool) -> Dict:
    """One closed-loop run of the mpc law in the core loop; solve and step times in ms."""
    sc = make_scenario(scenario, 0.5)
    kw = LIMITS if limits else {}
    cfg = ControllerConfig(controller='mpc', mpc_solver=solver, **kw)
    law = make_controller(cfg, sc.reference)
    steps: List[float] = []
    original = law.command

    def timed(q, sample):
        n = law.stats['solves'] + law.stats['failed']
        t0 = time.perf_counter()
        out = original(q, sample)
        if law.stats['solves'] + law.stats['failed'] == n:  # no solve in this step
            steps.append(time.perf_counter() - t0)
        return out

    law.command = timed
    r = simulate(law, sc.q0, t_end=sc.reference.duration,
                 plant=PlantConfig(**kw) if limits else None)
    e = tracking_errors(r.series())['position']
    st = np.array(law.solve_times) * 1e3
    sp = np.array(steps) * 1e6
    return {'solver': solver, 'scenario': scenario + (' + limits' if limits else ''),
            'J': e['integral_sq'], 'rms_mm': e['rms'] * 1e3,
            'solves': law.stats['solves'], 'failed': law.stats['failed'],
            'fallback_steps': law.stats['fallback_steps'],
            'solve_p50': float(np.percentile(st, 50)) if len(st) else float('nan'),
            'solve_p99': float(np.percentile(st, 99)) if len(st) else float('nan'),
            'solve_max': float(st.max()) if len(st) else float('nan'),
            'step_p50_us': float(np.percentile(sp, 50)), 'step_p99_us': float(np.percentile(sp,
                                                                                            99))}


def ros_runs(n: int, preset: str = '', controller: str = 'mpc') -> List[Dict]:
    """N runs of three processes with ``controller`` on the wall clock."""
    out = []
    for i in range(n):
        cmd = [sys.executable, str(ROOT / 'scripts' / 'three_processes.py'), '--controller',
               controller, '--start-delay', '1.0', '--tolerance', '0.05']
        if preset:
            cmd += ['--preset', preset]
        env = dict(os.environ, ROS_DOMAIN_ID=str(60 + i))
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
        try:
            res = json.loads(p.stdout.strip().splitlines()[-1])
        except (IndexError, json.JSONDecodeError):
            res = {'ok': False, 'error': p.stdout[-500:] + p.stderr[-500:]}
        res['preset'] = preset or 'ideal'
        res['controller'] = controller
        out.append(res)
    return out


def main() -> None:
    """Print the tables (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--solvers', default=','.join(SOLVERS))
    ap.add_argument('--ros', type=int, default=0, help='runs over ROS per preset (0: none)')
    ap.add_argument('--json', default=None)
    ap.add_argument('--ros-only', action='store_true', help='only the runs over ROS')
    ap.add_argument('--trains', action='store_true', help='the tugger trains too')
    ap.add_argument('--trains-only', action='store_true', help='only the tugger trains')
    ap.add_argument('--jit', action='store_true',
                    help='the trains with mpc_jit (compiled; the first build of each vehicle '
                    'takes about a minute, then cached)')
    args = ap.parse_args()
    rows: List[Dict] = []
    b: Dict = {}
    if not (args.ros_only or args.trains_only):
        b, rows = core_table(args.solvers.split(','))
    ros = []
    if args.ros and not args.trains_only:
        ros = ros_table(args.ros)
    train_rows = train_table(args.jit) if args.trains or args.trains_only else []
    if args.json:
        with open(args.json, 'w') as f:
            json.dump({'bounds': b, 'rows': rows, 'ros': ros, 'trains': train_rows}, f,
                      indent=1)


def train_table(jit: bool = False) -> List[Dict]:
    """Print and return the train law's solve times (ms) and J on the paper scenario."""
    from tractor_trailer_ros.core.controllers.train_mpc import TrainMpcTracker
    from tractor_trailer_ros.core.drive import Drive
    from tractor_trailer_ros.core.train import simulate_train, start_state, Train
    print()
    print(f'mpc_jit: {str(jit).lower()}')
    print('| tugger train (d_i / a_i, m) | drive limits | solves | failed | solve p50 (ms) | '
          'solve p99 (ms) | solve max (ms) | p99 / 25 ms | p99 / one trailer p99 | J (m^2 s) |')
    print('|---|---|---:|---:|---:|---:|---:|---:|---:|---:|')
    sc = make_scenario('paper', 0.5)
    out = []
    peer: Dict[bool, float] = {}  # (one on-axle trailer, the same law and run: the peer)
    for train in (Train((0.5,)), Train((0.5, 0.5)), Train((0.5,), (0.2,))):
        for limits in (True, False):
            kw = LIMITS if limits else {}
            cfg = ControllerConfig(controller='mpc', hitch_length=0.5, mpc_jit=jit, **kw)
            law = TrainMpcTracker(cfg, train, sc.reference)
            q0 = start_state(sc.q0, train)
            law.reset(0.0, q0)
            law.solve_times.clear()  # (the cold start before the run is not a 20 Hz solve)
            r = simulate_train(law, train, q0, sc.reference.duration,
                               drive=Drive(**kw) if limits else None)
            law.close()
            st = np.array(law.solve_times) * 1e3
            label = (', '.join(f'{d:g}' for d in train.hitch_lengths) + ' / '
                     + ', '.join(f'{a:g}' for a in train.hitch_offsets))
            row = {'vehicle': label, 'limits': limits, 'jit': jit, 'J': r['J'], **law.stats,
                   'solve_p50': float(np.percentile(st, 50)),
                   'solve_p99': float(np.percentile(st, 99)), 'solve_max': float(st.max())}
            out.append(row)
            peer.setdefault(limits, row['solve_p99'])
            print(f"| {label} | {'yes' if limits else 'no'} | {row['solves']} | "
                  f"{row['failed']} | {row['solve_p50']:.1f} | {row['solve_p99']:.1f} | "
                  f"{row['solve_max']:.1f} | {row['solve_p99'] / 25.0:.2f} | "
                  f"{row['solve_p99'] / peer[limits]:.2f} | {r['J']:.4g} |", flush=True)
    return out


def core_table(solvers: List[str]) -> tuple:
    """Print and return the bounds and the solver rows."""
    b = bounds()
    print(f"bounds (solved in {b['solve_s']:.1f} s): J*_acc = {b['paper+limits']:.4f} m^2 s, "
          f"J* = {b['paper']:.4f} m^2 s")
    print('| solver | scenario | J (m^2 s) | ratio to bound | solves | failed | fallback steps '
          '| solve p50 (ms) | solve p99 (ms) | solve max (ms) | step p50 (us) | step p99 (us) |')
    print('|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|')
    rows = []
    for solver in solvers:
        for scenario, limits in CASES:
            r = run(solver, scenario, limits)
            key = 'paper+limits' if (scenario == 'paper' and limits) else (
                'paper' if scenario == 'paper' else None)
            r['ratio'] = r['J'] / b[key] if key else None
            rows.append(r)
            ratio = f"{r['ratio']:.3f}" if r['ratio'] is not None else ''
            print(f"| {solver} | {r['scenario']} | {r['J']:.4g} | {ratio} | {r['solves']} | "
                  f"{r['failed']} | {r['fallback_steps']} | {r['solve_p50']:.1f} | "
                  f"{r['solve_p99']:.1f} | {r['solve_max']:.1f} | {r['step_p50_us']:.0f} | "
                  f"{r['step_p99_us']:.0f} |", flush=True)
    return b, rows


def ros_table(n: int) -> List[Dict]:
    """Print and return n runs per preset over ROS, the mpc law and the flat law beside it."""
    print()
    print('| over ROS (3 processes, wall clock) | law | goal error (mm) | first command after '
          'the start (ms) | missed periods | node solve p50 / p99 (ms) | mpc failed | '
          'fallback steps |')
    print('|---|---|---:|---:|---:|---:|---:|---:|')
    ros = []
    for preset in ('', 'realistic'):
        for controller in ('mpc', 'flat'):
            for r in ros_runs(n, preset, controller):
                ros.append(r)
                dg = r.get('diagnostics', {})
                fcd = r.get('first_command_delay')
                fcd = f'{fcd * 1e3:.1f}' if fcd else '-'
                if not r.get('ready_before_start', True):
                    fcd += ' (inputs came after the start)'
                print(f"| {r['preset']} | {controller} | "
                      f"{r.get('final_error', float('nan')) * 1e3:.1f} | {fcd} | "
                      f"{dg.get('missed_periods', '?')} | {dg.get('mpc_solve_ms_p50', '-')} / "
                      f"{dg.get('mpc_solve_ms_p99', '-')} | {dg.get('mpc_failed', '-')} | "
                      f"{dg.get('mpc_fallback_steps', '-')} |", flush=True)
    return ros


if __name__ == '__main__':
    main()
