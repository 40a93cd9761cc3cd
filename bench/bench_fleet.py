#!/usr/bin/env python3
"""
Fleet: how many tractor-trailers fit in real time on this machine (``fleet``, wall clock).

For N = 1, 2, 5, 10, 20 (``--sizes``), ``--repeats`` runs each of ``fleet --vehicles N --json``
(workers: one per CPU). Printed per N, the worst over its runs: vehicles that reached their
goal, goal error, position RMS and its excess over the best solo run (N = 1 is /agv1 alone;
every vehicle has the same plan, shifted), control periods missed in each run (total / worst
vehicle; a period is missed when a control step comes more than one period late), each run's
worst position RMS, CPU seconds per vehicle per second of driving; then the largest N whose
every run missed no period.
Target (issue): 10 vehicles, each within 1 mm of its solo position RMS, no missed period.

Beside each fleet run a probe per CPU: a process pinned to that CPU doing nothing but 4 ms
sleeps, which records every wake-up over 8 ms late (a sleeper that wakes preempts the fleet, so
only a CPU that stopped -- this VM's host -- delays it). Each missed period is also counted
apart when it overlaps a probe's stall.

    python bench/bench_fleet.py [--sizes 1,2,5,10,20] [--repeats 3] [--plant realistic]
        [--executor single] [--params-file F]   (F: e.g. trigger: timer for all vehicles)
"""

import argparse
import json
import os
import subprocess
import sys
from typing import Any, Dict, List, Optional


#: The probe: 1 ms sleeps until its stdin closes; prints its late wake-ups [end, gap] (s).
PROBE = """
import json, os, select, sys, time
os.sched_setaffinity(0, {int(sys.argv[1])})
gaps, last = [], time.monotonic()
while not select.select([sys.stdin], [], [], 0.004)[0]:
    now = time.monotonic()
    if now - last > 0.012:
        gaps.append([now, now - last])
    last = now
print(json.dumps(gaps))
"""


def overlaps(miss: List[float], stalls: List[List[float]]) -> bool:
    """Whether the missed step ``[end, gap]`` overlaps a probe stall ``[end, gap]`` (s)."""
    m_end, m_gap = miss
    return any(s_end > m_end - m_gap and s_end - s_gap < m_end for s_end, s_gap in stalls)


def run(n: int, plant: str, executor: str = 'events',
        params_file: Optional[str] = None) -> Dict[str, Any]:
    """Run a fleet of n beside the probe; return its JSON summary and the probe's stalls."""
    cmd = [sys.executable, '-m', 'tractor_trailer_ros.apps.fleet', '--vehicles', str(n),
           '--json', '--timeout', '180', '--executor', executor] + (
               ['--plant', plant] if plant else []) + (
               ['--params-file', params_file] if params_file else [])
    probes = [subprocess.Popen([sys.executable, '-c', PROBE, str(cpu)], stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, text=True)
              for cpu in sorted(os.sched_getaffinity(0))]
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=400)
    finally:
        stalls = sorted(s for p in probes for s in json.loads(p.communicate('', timeout=30)[0]))
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith('{')]
    if not lines:
        raise RuntimeError(f'fleet of {n} printed no result: {out.stderr[-500:]}')
    result = json.loads(lines[-1])
    result['probe_stalls'] = stalls
    return result


def main() -> int:
    """Print the table; exit 0."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--sizes', default='1,2,5,10,20')
    ap.add_argument('--repeats', type=int, default=3, help='runs of each N')
    ap.add_argument('--plant', default='')
    ap.add_argument('--executor', default='events', help="workers' executor: events | single")
    ap.add_argument('--params-file', default=None, help='passed on to every fleet')
    args = ap.parse_args()
    sizes = [int(v) for v in args.sizes.split(',')]
    solo = None
    print(f'{args.repeats} runs of each N; worst of the runs, missed periods of each run')
    print('| N | processes | reached | worst goal error (mm) | worst position RMS (mm) | '
          'worst RMS - best solo (mm) | periods missed per run (total / worst vehicle) | '
          'of them in a machine stall | probe stalls per run (longest, ms) | '
          'worst position RMS per run (mm) | CPU s per vehicle per s |')
    print('|---:|---:|---:|---:|---:|---:|---|---|---|---|---:|')
    largest = 0
    for n in sizes:
        runs = [run(n, args.plant, args.executor, args.params_file)
                for _ in range(args.repeats)]
        vs = [v for r in runs for v in r['vehicles']]
        rms = [v['position_rms'] or float('nan') for v in vs]
        if solo is None:
            solo = min(rms)
        missed = [[v['missed_periods'] for v in r['vehicles']] for r in runs]
        if all(sum(m) == 0 and len(r['vehicles']) == n for m, r in zip(missed, runs)):
            largest = max(largest, n)
        cpu = max(r['cpu_time'] / max(r['wall_time'], 1e-9) / n for r in runs)
        per_run = ', '.join(f'{sum(m)} / {max(m)}' for m in missed)
        in_stall = ', '.join(str(sum(
            int(gap / 0.01) - 1 for v in r['vehicles'] for end, gap in v['missed_at']
            if overlaps([end, gap], r['probe_stalls']))) for r in runs)
        probe = ', '.join(f"{len(r['probe_stalls'])} ("
                          f"{1e3 * max([g for _, g in r['probe_stalls']] or [0.0]):.0f})"
                          for r in runs)
        worst = ', '.join(
            f"{1e3 * max(v['position_rms'] or float('nan') for v in r['vehicles']):.1f}"
            for r in runs)
        print(f"| {n} | {runs[0]['processes']} | {sum(v['reached'] for v in vs)} / {len(vs)} | "
              f"{1e3 * max(v['goal_error'] for v in vs):.1f} | {1e3 * max(rms):.1f} | "
              f'{1e3 * (max(rms) - solo):+.1f} | {per_run} | {in_stall} | {probe} | '
              f'{worst} | {cpu:.2f} |')
    print(f'\nlargest N with no missed period: {largest or "none"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
