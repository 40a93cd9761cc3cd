#!/usr/bin/env python3
"""
Fleet: how many tractor-trailers fit in real time on this machine (``fleet``, wall clock).

For N = 1, 2, 5, 10 (``--sizes``): ``fleet --vehicles N --json`` (workers: one per CPU). Printed
per N: vehicles that reached their goal, worst goal error and worst position RMS against the
same vehicle run alone (N = 1 is the solo run of /agv1; every vehicle has the same plan,
shifted), control periods missed in total and by the worst vehicle (a period is missed when a
control step comes more than one period late), CPU seconds per vehicle per second of driving;
then the largest N with no missed period. Target (issue): 10 vehicles, each within 1 mm of its
solo position RMS, no missed period.

    python bench/bench_fleet.py [--sizes 1,2,5,10] [--plant realistic] [--executor single]
"""

import argparse
import json
import subprocess
import sys
from typing import Any, Dict


def run(n: int, plant: str, executor: str = 'events') -> Dict[str, Any]:
    """Run a fleet of n; return its JSON summary."""
    cmd = [sys.executable, '-m', 'tractor_trailer_ros.apps.fleet', '--vehicles', str(n),
           '--json', '--timeout', '180', '--executor', executor] + (
               ['--plant', plant] if plant else [])
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=400)
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith('{')]
    if not lines:
        raise RuntimeError(f'fleet of {n} printed no result: {out.stderr[-500:]}')
    return json.loads(lines[-1])


def main() -> int:
    """Print the table; exit 0."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--sizes', default='1,2,5,10')
    ap.add_argument('--plant', default='')
    ap.add_argument('--executor', default='events', help="workers' executor: events | single")
    args = ap.parse_args()
    sizes = [int(v) for v in args.sizes.split(',')]
    solo = None
    print('| N | processes | reached | worst goal error (mm) | worst position RMS (mm) | '
          'worst RMS - solo (mm) | periods missed (total / worst vehicle) | CPU s per vehicle '
          'per s |')
    print('|---:|---:|---:|---:|---:|---:|---|---:|')
    largest = 0
    for n in sizes:
        r = run(n, args.plant, args.executor)
        vs = r['vehicles']
        rms = [v['position_rms'] or float('nan') for v in vs]
        if solo is None:
            solo = rms[0]
        missed = [v['missed_periods'] for v in vs]
        if sum(missed) == 0 and len(vs) == n:
            largest = max(largest, n)
        cpu = r['cpu_time'] / max(r['wall_time'], 1e-9) / n
        print(f"| {n} | {r['processes']} | {sum(v['reached'] for v in vs)} / {n} | "
              f"{1e3 * max(v['goal_error'] for v in vs):.1f} | {1e3 * max(rms):.1f} | "
              f'{1e3 * (max(rms) - solo):+.1f} | {sum(missed)} / {max(missed)} | {cpu:.2f} |')
    print(f'\nlargest N with no missed period: {largest or "none"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
