"""
The physical limit on a scenario: the optimal-control lower bound on J, beside the controllers.

J = integral |p_K - p_r|^2 dt (m^2 s) over the trajectory, minimised over every command held for
one control period (100 Hz) subject to model (1), |omega| <= omega_max, |v| <= v_max,
|phi - theta| <= pi/2, from the scenario's initial state (``core/ocp.py``). The bound is
solved from three initial guesses (the flat tracker's run, the paper law's run, and rest), and
its commands are replayed with the package's RK4 at 1 ms, measured exactly like the controllers.

With drive limits (|dv/dt| <= 1.0 m/s^2, |domega/dt| <= 2.0 rad/s^2 on the command sequence,
|phi - theta| <= 85 deg) the same problem gives J*_acc, printed first beside each law on a plant
with those limits.

Tugger trains (issue #26; ``--vehicle D1,D2[/A1,A2]``, default the issue's two: two on-axle
carts of 0.5 m, one trailer of 0.5 m hitched 0.2 m behind the tractor's axle): the same
problem on the train's model (``core.train``, the last axle tracked, every |beta_i| <= 85 deg),
J* and J*_acc on the paper scenario from every body at rest along x, and the ``mpc`` law
(and the exact ``flat`` law of an on-axle train) in the ideal loop beside them, each on a plant
with the limits it was bounded with.

Run: ``python bench/limit.py [--scenario paper] [--hitch-length 0.5 1.0] [--figure PNG]
[--drive-limits-only] [--trains-only] [--vehicle 0.5,0.5 --vehicle 0.5/0.2]``.
"""

import argparse
import json
import statistics
import time
from typing import Dict, List

import numpy as np

from tractor_trailer_ros.core.controllers import CommandReplay, ControllerConfig, make_controller
from tractor_trailer_ros.core.metrics import tracking_errors
from tractor_trailer_ros.core.ocp import solve_tracking_ocp
from tractor_trailer_ros.core.paper_fidelity import PAPER_TABLE3
from tractor_trailer_ros.core.scenarios import make_scenario
from tractor_trailer_ros.core.simulation import simulate
from tractor_trailer_ros.core.train import simulate_train, start_state, Train


def bound(scenario: str, d: float) -> Dict:
    """Solve the bound from three guesses; replay the best; return numbers and traces."""
    sc = make_scenario(scenario, d)
    cfg = ControllerConfig(hitch_length=d)
    runs = {}
    for name in ('flat', 'paper', 'rest'):
        gu = gx = None
        if name != 'rest':
            r = simulate(make_controller(ControllerConfig(controller=name, hitch_length=d),
                                         sc.reference), sc.q0)
            gu, gx = np.stack([r.v[:-1:10], r.omega[:-1:10]], 1), r.q[::10]
        runs[name] = solve_tracking_ocp(sc.reference, sc.q0, cfg, guess_u=gu, guess_x=gx)
    best = min(runs.values(), key=lambda r: r.J)
    replay = simulate(CommandReplay(cfg, sc.reference, best.U), sc.q0)
    return {'scenario': scenario, 'hitch_length': d,
            'J_by_guess': {k: v.J for k, v in runs.items()},
            'success': {k: v.success for k, v in runs.items()},
            'solve_time': {k: v.solve_time for k, v in runs.items()},
            'J_opt': best.J, 'replay': tracking_errors(replay.series()),
            'replay_result': replay}


def controller_run(name: str, scenario: str, d: float) -> Dict:
    """Closed-loop run of one controller, with per-step compute times (s)."""
    sc = make_scenario(scenario, d)
    ctl = make_controller(ControllerConfig(controller=name, hitch_length=d), sc.reference)
    times: List[float] = []
    original = ctl.command

    def timed(q, sample):
        t0 = time.perf_counter()
        out = original(q, sample)
        times.append(time.perf_counter() - t0)
        return out

    ctl.command = timed
    t0 = time.perf_counter()
    r = simulate(ctl, sc.q0)
    wall = time.perf_counter() - t0
    return {'errors': tracking_errors(r.series()), 'result': r, 'step_times': times,
            'plan_time': getattr(ctl, 'plan_time', 0.0), 'wall': wall,
            'fallback': getattr(ctl, 'use_fallback', None) if name != 'mpc'
            else ctl.stats['fallback_steps']}


#: The drive limits of the realistic preset (config/realistic.yaml).
ACCEL, ANGULAR_ACCEL = 1.0, 2.0


def drive_limited_bound(d: float = 0.5) -> float:
    """
    Return J*_acc, the bound on the paper scenario with drive limits 1.0 m/s^2, 2.0 rad/s^2.

    Command sequences at 100 Hz whose steps respect the rate limits (from rest), |phi - theta|
    <= hitch_limit (85 deg), as the optimal law plans.
    """
    sc = make_scenario('paper', d)
    cfg = ControllerConfig(hitch_length=d, accel_limit=ACCEL, angular_accel_limit=ANGULAR_ACCEL)
    return solve_tracking_ocp(sc.reference, sc.q0, cfg, beta_max=cfg.hitch_limit).J


def drive_limited(d: float = 0.5) -> None:
    """Print J*_acc beside each law on the plant with the drive limits alone (ideal sensing)."""
    from tractor_trailer_ros.core.plant import PlantConfig
    t0 = time.perf_counter()
    j_acc = drive_limited_bound(d)
    solve = time.perf_counter() - t0
    sc = make_scenario('paper', d)
    plant = PlantConfig(accel_limit=ACCEL, angular_accel_limit=ANGULAR_ACCEL)
    print(f'## paper, d = {d} m, drive limits {ACCEL} m/s^2, {ANGULAR_ACCEL} rad/s^2 '
          '(plant limiter at 1 kHz), ideal sensing')
    print(f'bound J*_acc = {j_acc:.6g} m^2 s (solved in {solve:.1f} s)')
    print('| law (knowing the limits) | J (m^2 s) | ratio to J*_acc | position RMS (mm) |')
    print('|---|---:|---:|---:|')
    for name in ('paper', 'flat', 'optimal', 'mpc'):
        for tuning, poles in (('poles as the ideal', None), ('realistic poles -2', -2.0)):
            if name in ('optimal', 'mpc') and poles is not None:
                continue
            kw = {} if poles is None else {'paper_poles': (poles,) * 2,
                                           'flat_poles': (poles,) * 3}
            cfg = ControllerConfig(controller=name, hitch_length=d, accel_limit=ACCEL,
                                   angular_accel_limit=ANGULAR_ACCEL, **kw)
            r = simulate(make_controller(cfg, sc.reference), sc.q0, t_end=sc.reference.duration,
                         plant=plant)
            e = tracking_errors(r.series())['position']
            label = name if name in ('optimal', 'mpc') else f'{name} ({tuning})'
            print(f"| {label} | {e['integral_sq']:.4g} | {e['integral_sq'] / j_acc:.3f} | "
                  f"{e['rms'] * 1e3:.1f} |")
    print()


#: The vehicles of issue #26's table.
VEHICLES = ('0.5,0.5', '0.5/0.2')


def parse_vehicle(text: str) -> Train:
    """Return the train of ``D1,D2[/A1,A2]`` (hitch lengths, then offsets; m)."""
    lengths, _, offsets = text.partition('/')
    return Train(tuple(float(v) for v in lengths.split(',')),
                 tuple(float(v) for v in offsets.split(',')) if offsets else ())


def train_law(name: str, train: Train, cfg: ControllerConfig, reference, q0, drive) -> Dict:
    """Run one law on the train in the ideal loop; J (m^2 s), max |beta_i|, solve times."""
    from tractor_trailer_ros.core.controllers.train_flat import TrainFlatTracker
    from tractor_trailer_ros.core.controllers.train_mpc import TrainMpcTracker
    law = (TrainMpcTracker if name == 'mpc' else TrainFlatTracker)(
        cfg.with_controller(name), train, reference)
    law.reset(0.0, q0)
    r = simulate_train(law, train, q0, reference.duration, drive=drive)
    out = {'J': r['J'], 'goal_error': float(r['error'][-1]),
           'max_hitch_deg': [float(b) for b in np.degrees(np.abs(r['hitch']).max(axis=0))]}
    if name == 'mpc':
        out['solve_times'] = list(law.solve_times)
        out['stats'] = dict(law.stats)
        law.close()
    return out


def trains(vehicles: List[str]) -> List[Dict]:
    """Print J* and J*_acc of each train and the laws' ratios to them; return the numbers."""
    from tractor_trailer_ros.core.drive import Drive
    sc = make_scenario('paper', 0.5)
    out = []
    print('## tugger trains, paper scenario, 100 Hz, |omega| <= 1 rad/s, |v| <= 3 m/s, '
          '|beta_i| <= 85 deg (J*_acc: 1.0 m/s^2, 2.0 rad/s^2 too)')
    print('| vehicle (d_i / a_i, m) | bound | J* (m^2 s) | solved in (s) | law | J (m^2 s) | '
          'ratio | goal (mm) | max abs(beta_i) (deg) |')
    print('|---|---|---:|---:|---|---:|---:|---:|---|')
    for text in vehicles:
        train = parse_vehicle(text)
        q0 = start_state(sc.q0, train)
        label = (', '.join(f'{d:g}' for d in train.hitch_lengths) + ' / '
                 + ', '.join(f'{a:g}' for a in train.hitch_offsets))
        for bound_name, limits in (('J*', {}), ('J*_acc', {'accel_limit': ACCEL,
                                                           'angular_accel_limit': ANGULAR_ACCEL})):
            cfg = ControllerConfig(hitch_length=train.hitch_lengths[-1], **limits)
            t0 = time.perf_counter()
            res = solve_tracking_ocp(sc.reference, q0, cfg, beta_max=cfg.hitch_limit,
                                     train=train)
            solve = time.perf_counter() - t0
            drive = Drive(**limits) if limits else None
            laws = ('mpc', 'flat') if train.on_axle else ('mpc',)
            for name in laws:
                r = train_law(name, train, cfg, sc.reference, q0, drive)
                print(f'| {label} | {bound_name} | {res.J:.5g} | {solve:.1f} | {name} | '
                      f"{r['J']:.5g} | {r['J'] / res.J:.3f} | {1e3 * r['goal_error']:.1f} | "
                      + ', '.join(f'{b:.1f}' for b in r['max_hitch_deg']) + ' |')
                out.append({'vehicle': text, 'bound': bound_name, 'J_opt': res.J,
                            'success': res.success, 'law': name,
                            **{k: v for k, v in r.items() if k != 'solve_times'}})
    print()
    return out


def main() -> None:
    """Print the bound and the controllers against it; optionally draw the error traces."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--scenario', default='paper')
    ap.add_argument('--hitch-length', type=float, nargs='+', default=[0.5, 1.0])
    ap.add_argument('--figure', default=None, help='PNG of the x/y error traces (first d)')
    ap.add_argument('--json', default=None, help='also write the numbers to this file')
    ap.add_argument('--drive-limits-only', action='store_true',
                    help='only the drive-limited bound J*_acc beside the laws')
    ap.add_argument('--vehicle', action='append', default=None, metavar='D1,D2[/A1,A2]',
                    help=f'a tugger train to bound (repeat; default {" and ".join(VEHICLES)})')
    ap.add_argument('--trains-only', action='store_true', help='only the tugger trains')
    args = ap.parse_args()
    if args.trains_only or args.vehicle:
        rows = trains(args.vehicle or list(VEHICLES))
        if args.json:
            with open(args.json, 'w') as f:
                json.dump(rows, f, indent=1)
        return
    drive_limited()
    if args.drive_limits_only:
        return
    table3_j = (PAPER_TABLE3['x']['rms'] ** 2 + PAPER_TABLE3['y']['rms'] ** 2) * 10.0
    out = []
    for i, d in enumerate(args.hitch_length):
        b = bound(args.scenario, d)
        spread = (max(b['J_by_guess'].values()) - min(b['J_by_guess'].values())) / b['J_opt']
        print(f'## {args.scenario}, d = {d} m, 100 Hz, |omega| <= 1 rad/s, |v| <= 3 m/s')
        print(f"bound J* = {b['J_opt']:.6g} m^2 s from guesses "
              + ', '.join(f'{k}: {v:.6g} ({b["solve_time"][k]:.1f} s)'
                          for k, v in b['J_by_guess'].items())
              + f'; spread {spread:.2e}; replay J = {b["replay"]["position"]["integral_sq"]:.6g}'
              f' (ratio {b["replay"]["position"]["integral_sq"] / b["J_opt"]:.6f})')
        print('| | J (m^2 s) | ratio to bound | x RMS | x max | y RMS | y max | position RMS | '
              'position max | step p50 (us) | step p99 (us) |')
        print('|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|')
        rows = {}
        for name in ('paper', 'flat', 'optimal', 'mpc'):
            rows[name] = controller_run(name, args.scenario, d)
        rows['bound (replayed)'] = {'errors': b['replay'], 'step_times': [],
                                    'result': b['replay_result']}
        for name, r in rows.items():
            e = r['errors']
            st = np.array(r['step_times']) * 1e6
            p50 = f'{np.percentile(st, 50):.0f}' if len(st) else ''
            p99 = f'{np.percentile(st, 99):.0f}' if len(st) else ''
            print(f"| {name} | {e['position']['integral_sq']:.4g} | "
                  f"{e['position']['integral_sq'] / b['J_opt']:.3f} | "
                  f"{e['x']['rms'] * 1e3:.1f} | {e['x']['max'] * 1e3:.1f} | "
                  f"{e['y']['rms'] * 1e3:.1f} | {e['y']['max'] * 1e3:.1f} | "
                  f"{e['position']['rms'] * 1e3:.1f} | {e['position']['max'] * 1e3:.1f} | "
                  f'{p50} | {p99} |')
        print(f"| paper's Table 3 (J from its x, y RMS over 10 s) | {table3_j:.4g} | "
              f"{table3_j / b['J_opt']:.3f} | 23.6 | 103.8 | 13.1 | 52.7 | "
              f'{(table3_j / 10) ** 0.5 * 1e3:.1f} | | | |')
        opt = rows['optimal']
        print(f"optimal: plan {opt['plan_time']:.1f} s once at start; per step p99 "
              f"{np.percentile(np.array(opt['step_times']) * 1e6, 99):.0f} us = "
              f"{np.percentile(opt['step_times'], 99) / 0.01 * 100:.2f} % of the 10 ms period;"
              f" fallback used: {opt['fallback']}")
        mpc = rows['mpc']
        print(f"mpc: step p99 {np.percentile(np.array(mpc['step_times']) * 1e3, 99):.1f} ms "
              '(a solve every 5th step, inline here; the node solves in a thread), fallback '
              f"steps {mpc['fallback']}")
        print()
        out.append({'hitch_length': d, 'J_opt': b['J_opt'], 'J_by_guess': b['J_by_guess'],
                    'spread': spread, 'replay_J': b['replay']['position']['integral_sq'],
                    'controllers': {k: v['errors'] for k, v in rows.items()},
                    'optimal_step_p50': statistics.median(opt['step_times']),
                    'optimal_step_p99': float(np.percentile(opt['step_times'], 99)),
                    'optimal_plan_time': opt['plan_time']})
        if args.figure and i == 0:
            import matplotlib
            matplotlib.use('Agg')
            import matplotlib.pyplot as plt
            fig, axs = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
            for name, r in rows.items():
                ser = r['result'].series()
                axs[0].plot(ser.t, 1e3 * (ser.x - ser.x_ref), label=name)
                axs[1].plot(ser.t, 1e3 * (ser.y - ser.y_ref), label=name)
            axs[0].set(ylabel='x - x_r (mm)',
                       title=f'{args.scenario} scenario, d = {d} m: tracking errors')
            axs[1].set(ylabel='y - y_r (mm)', xlabel='t (s)')
            axs[0].legend()
            for a in axs:
                a.grid(alpha=0.3)
            fig.tight_layout()
            fig.savefig(args.figure, dpi=100)
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(out, f, indent=1)


if __name__ == '__main__':
    main()
