#!/usr/bin/env python3
"""
Routes: planning time, duration against the time-optimal profile, the dock route followed.

The dock route is followed on the realistic and stress plants over many seeds. Planning: a
20-waypoint route (a zigzag through a plant, forward) and a 400-pose Nav2-like path (5 cm
spacing, 1 cm noise, a 90 deg turn), timed over repeats (median and max; target 100 ms).
Duration: the planned trajectory's against the time-optimal profile along the same geometry
under the same limits (the ratio is the price of the margin and of smoothness). Following:
``simulate --route config/routes/dock.yaml --plant P --seed N`` for each law and seed: worst goal
error, final heading error, cross-track error, jackknifes.

    python bench/routes.py [--seeds 10] [--laws flat,paper] [--plants realistic,stress]
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
import itertools
import math
from pathlib import Path
import sys
import time
from typing import Any, Dict, List

import numpy as np
from tractor_trailer_ros.apps.simulate import run_route
from tractor_trailer_ros.config_file import preset_files
from tractor_trailer_ros.core.controllers import ControllerConfig
from tractor_trailer_ros.core.routes import parse_route, plan_route, RouteLimits

ROOT = Path(__file__).resolve().parents[1]
DOCK = str(ROOT / 'config' / 'routes' / 'dock.yaml')


def zigzag(n: int = 20) -> List[List[float]]:
    """Return n waypoints: 4 m legs east, alternately 2 m north and south."""
    return [[4.0 * (i // 2) + (2.0 if i % 2 else 0.0), 2.0 * (i % 2)] for i in range(n)]


def nav2_path(n: int = 400, seed: int = 0) -> List[List[float]]:
    """Return n poses 5 cm apart with 1 cm noise: east, a 90 deg turn of 1 m radius, north."""
    rng = np.random.default_rng(seed)
    spacing, half = 0.05, (n - 32) // 2
    east = [[spacing * i, 0.0] for i in range(half)]
    x0 = spacing * half
    arc = [[x0 + math.sin(a), 1.0 - math.cos(a)] for a in np.linspace(0, math.pi / 2, 32)]
    north = [[x0 + 1.0, 1.0 + spacing * (i + 1)] for i in range(n - half - 32)]
    pts = np.array(east + arc + north)
    pts[1:-1] += rng.normal(0.0, 0.01, (len(pts) - 2, 2))
    return pts.tolist()


def planning(limits: RouteLimits, repeats: int = 7) -> List[Dict[str, Any]]:
    """Time plan_route on the two inputs; return one row per input."""
    rows = []
    for name, pts in (('20 waypoints (zigzag)', zigzag()), ('400-pose Nav2 path', nav2_path())):
        segments = parse_route({'segments': [{'waypoints': pts}]})[1]
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            route = plan_route(segments, limits)
            times.append(time.perf_counter() - t0)
        rep = route.report()
        rows.append({'input': name, 'median_ms': 1e3 * float(np.median(times)),
                     'max_ms': 1e3 * max(times), 'length': rep['segments'][0]['length'],
                     'duration': rep['duration'], 'optimal': rep['optimal_duration']})
    return rows


def _follow(args: tuple) -> Dict[str, Any]:
    plant, law, seed = args
    r = run_route(DOCK, preset_files(plant), law, seed)
    return {'plant': plant, 'law': law, 'seed': seed, 'goal_error': r['goal_error'],
            'heading_error': r['final_heading_error'], 'cross_track': r['max_cross_track'],
            'jackknifed': r['jackknifed'], 'reached': r['goal_reached'],
            'non_finite': r['non_finite_commands']}


def main() -> int:
    """Print the tables; exit 1 if a dock run jackknifed or missed 0.05 m / 0.05 rad."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--seeds', type=int, default=10)
    ap.add_argument('--laws', default='flat,paper')
    ap.add_argument('--plants', default='realistic,stress')
    ap.add_argument('--workers', type=int, default=2)
    args = ap.parse_args()
    limits = RouteLimits.from_config(ControllerConfig(hitch_length=0.5))
    print('| input | length (m) | plan median (ms) | plan max (ms) | planned duration (s) | '
          'time-optimal (s) | ratio |')
    print('|---|---:|---:|---:|---:|---:|---:|')
    for r in planning(limits):
        print(f"| {r['input']} | {r['length']:.1f} | {r['median_ms']:.1f} | {r['max_ms']:.1f} | "
              f"{r['duration']:.1f} | {r['optimal']:.1f} | {r['duration'] / r['optimal']:.2f} |")
    runs = list(itertools.product(args.plants.split(','), args.laws.split(','),
                                  range(args.seeds)))
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as ex:
        results = list(ex.map(_follow, runs))
    print(f'\ndock route, {args.seeds} seeds per plant and law ({time.perf_counter() - t0:.0f} s '
          f'wall):\n')
    print('| plant | law | runs | jackknifes | non-finite | goal reached | goal error max (mm) | '
          'heading error max (rad) | cross-track max (m) |')
    print('|---|---|---:|---:|---:|---:|---:|---:|---:|')
    ok = True
    for plant, law in itertools.product(args.plants.split(','), args.laws.split(',')):
        rs = [r for r in results if r['plant'] == plant and r['law'] == law]
        ge = max(r['goal_error'] for r in rs)
        he = max(r['heading_error'] for r in rs)
        jk = sum(r['jackknifed'] for r in rs)
        ok = ok and jk == 0 and ge <= 0.05 and he <= 0.05
        print(f"| {plant} | {law} | {len(rs)} | {jk} | {sum(r['non_finite'] for r in rs)} | "
              f"{sum(r['reached'] for r in rs)} | {1e3 * ge:.1f} | {he:.4f} | "
              f"{max(r['cross_track'] for r in rs):.3f} |")
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
