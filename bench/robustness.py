"""
Robustness on a real tractor: scenarios x plants x seeds x laws, in the supervised core loop.

Each run is ``simulate --plant ...`` (apps.simulate.run_scenario): the plant's drive and sensors,
the controller node's estimator and supervisor, the goal approach after the plan. Plants: the
ideal model (supervised), each effect of the realistic preset alone (with the realistic
controller tuning), the realistic and the stress presets. Printed per plant and law: runs,
jackknifes, non-finite commands, goals reached, goal error median / max (the worst case), and
the paper scenario's J = integral |p_K - p_r|^2 over the plan (median), with J / J*_acc when
``--bound`` computes the drive-limited lower bound (bench/limit.py) in the same run.

    python bench/robustness.py [--seeds 20] [--first-seed 100] [--plants realistic,stress]
        [--laws paper,flat] [--vehicle 0.5,0.5[/0.2,0]]
                               [--json FILE] [--figure doc/realistic_run.png] [--bound]

``--vehicle``: a tugger train (``hitch_lengths`` / ``hitch_offsets``); the hitch angle columns
are then the largest |beta_i| over every joint.
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
import json
import os
from pathlib import Path
import sys
import tempfile
import time
from typing import Any, Dict, List, Optional

import numpy as np
from tractor_trailer_ros.apps.simulate import run_scenario
from tractor_trailer_ros.config_file import preset_files
import yaml

SCENARIOS = ('paper', 'offset', 'figure-eight', 'reverse')
#: Each effect of the realistic preset alone: the plant_simulator keys it keeps.
EFFECTS = {'drive-limits': ('accel_limit', 'angular_accel_limit'), 'lag': ('drive_lag',),
           'noise': ('odom_noise_xy', 'odom_noise_yaw', 'hitch_noise'),
           'delay': ('odom_delay',), 'hitch-5%': ('true_hitch_length',)}
DRIVE = ('accel_limit', 'angular_accel_limit', 'drive_lag')


def _effect_file(name: str, tmp: str) -> List[str]:
    """Write the realistic preset reduced to one effect; return its params files."""
    base, real = preset_files('realistic')
    data = yaml.safe_load(Path(real).read_text())
    keep = EFFECTS[name]
    shared = data['/**']['ros__parameters']
    plant = data['/**/plant_simulator']['ros__parameters']
    out = {'/**': {'ros__parameters': {k: v for k, v in shared.items()
                                       if k not in DRIVE or k in keep}},
           '/**/plant_simulator': {'ros__parameters': {k: v for k, v in plant.items()
                                                       if k in keep}},
           '/**/flatness_controller': data['/**/flatness_controller']}
    path = Path(tmp) / f'{name}.yaml'
    path.write_text(yaml.safe_dump(out))
    return [base, str(path)]


def plant_files(plant: str, tmp: str) -> List[str]:
    """Params files of a plant of the benchmark (a preset or one realistic effect)."""
    return _effect_file(plant, tmp) if plant in EFFECTS else preset_files(plant)


def vehicle(text: str) -> Dict[str, Any]:
    """Parse ``--vehicle D1,D2[/A1,A2]``: a train's hitch_lengths (and hitch_offsets), m."""
    lengths, _, offsets = text.partition('/')
    try:
        out = {'hitch_lengths': tuple(float(v) for v in lengths.split(','))}
        if offsets:
            out['hitch_offsets'] = tuple(float(v) for v in offsets.split(','))
    except ValueError:
        raise argparse.ArgumentTypeError(f'D1,D2[/A1,A2] expected, got {text!r}') from None
    return out


def _one(job: tuple) -> Dict[str, Any]:
    plant, files, scenario, law, seed, train = job
    t0 = time.perf_counter()
    r = run_scenario(scenario, files, True, law, seed, dict(train))
    return {'plant': plant, 'scenario': scenario, 'law': law, 'seed': seed,
            'goal_error': r['goal_error'], 'jackknifed': r['jackknifed'],
            'goal_reached': r['goal_reached'], 'non_finite': r['non_finite_commands'],
            'max_hitch_angle': r['max_hitch_angle'], 'status': r['status'],
            'max_hitch_angles': r.get('max_hitch_angles', [r['max_hitch_angle']]),
            'J': r['errors']['position']['integral_sq'], 'wall': time.perf_counter() - t0}


def summarise(rows: List[Dict[str, Any]], j_bound: Optional[float]) -> List[Dict[str, Any]]:
    """Return one line per (plant, law): counts, goal error median / max, paper J."""
    out = []
    order = {name: i for i, name in enumerate(PLANTS)}
    keys = sorted({(r['plant'], r['law']) for r in rows},
                  key=lambda k: (order.get(k[0], len(PLANTS)), k[1]))
    for plant, law in keys:
        rs = [r for r in rows if r['plant'] == plant and r['law'] == law]
        ge = np.array([r['goal_error'] for r in rs])
        paper_j = [r['J'] for r in rs if r['scenario'] == 'paper']
        worst = max(rs, key=lambda r: r['goal_error'])
        line = {'plant': plant, 'law': law, 'runs': len(rs),
                'jackknifes': sum(r['jackknifed'] for r in rs),
                'non_finite': sum(r['non_finite'] for r in rs),
                'reached': sum(r['goal_reached'] for r in rs),
                'goal_error_median': float(np.median(ge)), 'goal_error_max': float(ge.max()),
                'worst': f"{worst['scenario']} seed {worst['seed']}",
                'max_hitch_deg': float(np.degrees(max(r['max_hitch_angle'] for r in rs))),
                'paper_J_median': float(np.median(paper_j)) if paper_j else None}
        if j_bound and paper_j:
            line['paper_J_ratio'] = line['paper_J_median'] / j_bound
        out.append(line)
    return out


def markdown(summary: List[Dict[str, Any]]) -> str:
    """Format the summary as a Markdown table."""
    head = ('| plant | law | runs | jackknifes | non-finite | goal reached | goal error median '
            '(mm) | goal error max (mm) | worst run | max abs(phi - theta) (deg) | paper J '
            '(m^2 s) |')
    lines = [head, '|' + '---|' * 11]
    for s in summary:
        j = '' if s['paper_J_median'] is None else f"{s['paper_J_median']:.3g}"
        if s.get('paper_J_ratio'):
            j += f" ({s['paper_J_ratio']:.2f} x J*_acc)"
        lines.append(f"| {s['plant']} | {s['law']} | {s['runs']} | {s['jackknifes']} | "
                     f"{s['non_finite']} | {s['reached']} | {s['goal_error_median'] * 1e3:.1f} | "
                     f"{s['goal_error_max'] * 1e3:.1f} | {s['worst']} | "
                     f"{s['max_hitch_deg']:.1f} | {j} |")
    return '\n'.join(lines)


PLANTS = ['ideal', 'drive-limits', 'lag', 'noise', 'delay', 'hitch-5%', 'realistic', 'stress',
          'sensors']


def figure(path: str, files: List[str]) -> None:
    """Draw one realistic run of each scenario (flat law, seed 0): paths and hitch angle."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from tractor_trailer_ros.config_file import load_layers
    from tractor_trailer_ros.core.controllers import ControllerConfig, make_controller
    from tractor_trailer_ros.core.goal import GoalConfig
    from tractor_trailer_ros.core.plant import PlantConfig
    from tractor_trailer_ros.core.scenarios import make_scenario
    from tractor_trailer_ros.core.simulation import simulate
    ctl = load_layers(files, 'flatness_controller')
    plant = PlantConfig.from_params(load_layers(files, 'plant_simulator'))
    fig, axes = plt.subplots(2, 4, figsize=(16, 7))
    for i, name in enumerate(SCENARIOS):
        cfg = ControllerConfig.from_params(ctl, controller='flat')
        sc = make_scenario(name, cfg.hitch_length)
        r = simulate(make_controller(cfg, sc.reference), sc.q0, plant=plant,
                     goal=GoalConfig.from_params(ctl),
                     filter_time_constant=ctl.get('filter_time_constant', 0.0))
        ax = axes[0, i]
        ax.plot(r.ref_z[:, 0], r.ref_z[:, 1], 'k--', lw=1, label='plan (K)')
        ax.plot(r.q[:, 0], r.q[:, 1], 'C0', lw=1.2, label='trailer K')
        ax.set_title(f'{name}: goal error {r.outcome.goal_error * 1e3:.1f} mm')
        ax.set_aspect('equal')
        ax.legend(fontsize=7)
        ax = axes[1, i]
        ax.plot(r.t, np.degrees(r.q[:, 2] - r.q[:, 3]), 'C1', lw=1)
        ax.axhline(np.degrees(cfg.hitch_limit), color='r', lw=0.8)
        ax.axhline(-np.degrees(cfg.hitch_limit), color='r', lw=0.8)
        ax.set_xlabel('t (s)')
        ax.set_ylabel('phi - theta (deg)')
    fig.suptitle('realistic preset (drive limits, lag, noise, 30 ms delay, d +5 %), flat law')
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def main(argv: Optional[List[str]] = None) -> int:
    """Run the benchmark; print the table (and write JSON / a figure if asked)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    p.add_argument('--seeds', type=int, default=20, help='how many noise seeds per run')
    p.add_argument('--first-seed', type=int, default=0,
                   help='the first of them (tuning used 0-19: report on 100 and up)')
    p.add_argument('--plants', default=','.join(PLANTS))
    p.add_argument('--laws', default='paper,flat')
    p.add_argument('--scenarios', default=','.join(SCENARIOS))
    p.add_argument('--workers', type=int, default=os.cpu_count() or 1)
    p.add_argument('--json', help='write every run and the summary here (and each run as it '
                   'ends to JSON.runs.jsonl)')
    p.add_argument('--figure', help='draw one realistic run of each scenario into this PNG')
    p.add_argument('--vehicle', type=vehicle, default={},
                   help='a tugger train D1,D2[/A1,A2]: its hitch_lengths [/hitch_offsets] (m)')
    p.add_argument('--bound', action='store_true',
                   help='compute J*_acc (bench/limit.py) for the J ratio (about a minute)')
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        jobs = []
        for plant in args.plants.split(','):
            files = plant_files(plant, tmp)
            for law in args.laws.split(','):
                for scenario in args.scenarios.split(','):
                    noisy = plant not in ('ideal', 'drive-limits', 'lag', 'delay', 'hitch-5%')
                    seeds = (range(args.first_seed, args.first_seed + args.seeds) if noisy
                             else [args.first_seed])
                    jobs += [(plant, files, scenario, law, s, tuple(args.vehicle.items()))
                             for s in seeds]
        t0 = time.perf_counter()
        rows = []
        # (each run as it ends, one JSON line: a run stopped after an hour keeps its hour)
        partial = Path(args.json + '.runs.jsonl') if args.json else None
        if partial is not None:
            partial.write_text('')
        with ProcessPoolExecutor(args.workers) as pool:
            for row in pool.map(_one, jobs, chunksize=2):
                rows.append(row)
                if partial is not None:
                    with partial.open('a') as out:
                        out.write(json.dumps(row) + '\n')
                if len(rows) % max(1, len(jobs) // 20) == 0:
                    print(f'{len(rows)} of {len(jobs)} runs, {time.perf_counter() - t0:.0f} s',
                          file=sys.stderr, flush=True)
        wall = time.perf_counter() - t0
        if args.figure:
            figure(args.figure, preset_files('realistic'))
    j_bound = None
    if args.bound:
        from limit import drive_limited_bound
        j_bound = drive_limited_bound()
        print(f'J*_acc = {j_bound:.4f} m^2 s (paper scenario, 1.0 m/s^2, 2.0 rad/s^2)')
    summary = summarise(rows, j_bound)
    print(markdown(summary))
    print(f'\n{len(rows)} runs in {wall:.0f} s wall ({args.workers} workers); deterministic '
          'seeds: the noise of run (plant, seed) is the same on every machine.')
    fails = [r for r in rows if r['plant'] == 'realistic' and (
        r['jackknifed'] or r['non_finite'] or r['goal_error'] > 0.05)]
    for r in fails:
        print(f"realistic failure: {r['scenario']} {r['law']} seed {r['seed']}: {r['status']}")
    if args.json:
        Path(args.json).write_text(json.dumps({'runs': rows, 'summary': summary}, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
