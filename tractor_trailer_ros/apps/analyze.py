"""``analyze BAG``: Table 3 of a recorded run, as Markdown or JSON, with optional plots and CSV."""

import argparse
import csv
import math
from pathlib import Path
import sys
from typing import Any, Dict, List, Optional

from ..analysis.bag_analysis import Analysis, analyze, DEFAULT_TOPICS, vehicle_namespaces
from ..analysis.report import markdown_table, report_dict, to_json
from ..bag.reader import bag_topics, BagError
from ..core.parameters import default as schema_default


def build_parser() -> argparse.ArgumentParser:
    """Build the command-line parser."""
    p = argparse.ArgumentParser(prog='analyze', description=__doc__.splitlines()[0])
    p.add_argument('bag', help='rosbag2 directory (or .mcap file)')
    p.add_argument('--json', action='store_true', help='print one JSON object (SI units)')
    p.add_argument('--plots', metavar='DIR', help='write PNG figures into DIR')
    p.add_argument('--csv', metavar='FILE', help='write the aligned series')
    p.add_argument('--t-start', type=float, help='window start (s from the trajectory start)')
    p.add_argument('--t-end', type=float, help='window end (s from the trajectory start)')
    p.add_argument('--hitch-length', type=float, help='d (m); default: measured in the bag')
    p.add_argument('--scenario', default='recorded', help='label for the report')
    p.add_argument('--controller', default=None,
                   help="label for the report (default: the law the bag's diagnostics name)")
    p.add_argument('--control-rate', type=float, default=None, help='label (Hz)')
    p.add_argument('--omega-max', type=float, default=None,
                   help="limit drawn in the plots (rad/s; default: the bag's diagnostics, "
                   'as it was in force, else the schema default)')
    p.add_argument('--v-max', type=float, default=None,
                   help='limit drawn in the plots (m/s; default as --omega-max)')
    for key, default in DEFAULT_TOPICS.items():
        p.add_argument(f'--{key}-topic', default=default, help=f'(default {default})')
    p.add_argument('--namespace', action='append', default=None,
                   help="a vehicle's namespace (e.g. /agv2): its topics under it; repeat for a "
                   "fleet's bag: one report per vehicle ('--json': a list). Default: every "
                   'namespace with a trailer/odom in the bag')
    return p


def report_of(a: Analysis, scenario: str, controller: str,
              control_rate: Optional[float]) -> Dict[str, Any]:
    """Build the JSON report of an Analysis (same shape as ``simulate --json``)."""
    extra: Dict[str, Any] = {'complete': a.complete, 'notes': a.notes}
    if a.max_hitch_angles:  # (joint_states recorded: every hitch of a train)
        extra['max_hitch_angles'] = dict(a.max_hitch_angles)
    return report_dict(scenario, controller, a.hitch_length, control_rate, len(a.series.t),
                       a.errors, extra)


def write_csv(a: Analysis, path: str) -> None:
    """Write the aligned series, one row per sample (SI units)."""
    s = a.series
    cols = list(s.__dataclass_fields__)
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(cols)
        for row in zip(*(getattr(s, c) for c in cols)):
            w.writerow([f'{v:.9g}' for v in row])


def found_namespaces(bag: str, trailer: str) -> List[str]:
    """
    Return the vehicles' namespaces of ``bag`` ('' if its trailer topic is at the root).

    With several (a fleet's bag) each gets its report; ``--namespace`` picks one.
    """
    if trailer.startswith('/'):
        return ['']
    spaces = vehicle_namespaces(bag_topics(bag), trailer)
    if not spaces or '' in spaces:
        return ['']
    print(f"analyze: note: {trailer} found under {', '.join(spaces)}"
          + (' (--namespace picks one)' if len(spaces) > 1 else ''), file=sys.stderr)
    return spaces


def main(argv: Optional[List[str]] = None) -> int:
    """Entry point; a user's mistake gives one line on stderr and exit code 1."""
    args = build_parser().parse_args(argv)
    if args.hitch_length is not None and not (math.isfinite(args.hitch_length)
                                              and args.hitch_length > 0.0):
        print(f'analyze: error: --hitch-length must be a finite number > 0 m, got '
              f'{args.hitch_length!r}', file=sys.stderr)
        return 1
    topics = {k: getattr(args, f'{k}_topic') for k in DEFAULT_TOPICS}
    reports = []
    try:
        spaces = args.namespace or found_namespaces(args.bag, topics['trailer'])
        for ns in spaces:
            prefix = '/' + ns.strip('/') if ns.strip('/') else ''
            mine = {k: f'{prefix}/{v}' if prefix and not v.startswith('/') else v
                    for k, v in topics.items()}
            a = analyze(args.bag, mine, args.t_start, args.t_end, args.hitch_length)
            report = report_of(a, args.scenario, args.controller or a.controller or 'unknown',
                               args.control_rate)
            if prefix:
                report['namespace'] = prefix
            reports.append(report)
            if args.csv:
                write_csv(a, args.csv if len(spaces) == 1 else f'{args.csv}.{ns.strip("/")}')
            if args.plots:
                from ..analysis.plots import write_plots
                out = args.plots if len(spaces) == 1 else str(Path(args.plots) / ns.strip('/'))
                write_plots(a, out, *(given if given is not None or key in a.limits
                                      else schema_default(key)
                                      for key, given in (('omega_max', args.omega_max),
                                                         ('v_max', args.v_max))))
            for note in a.notes:
                print(f'analyze: note: {prefix or "bag"}: {note}', file=sys.stderr)
    except (BagError, ValueError, OSError) as exc:
        print(f'analyze: error: {exc}', file=sys.stderr)
        return 1
    if args.json:
        print(to_json(reports[0]) if len(reports) == 1 else
              '[' + ', '.join(to_json(r) for r in reports) + ']')
    else:
        for r in reports:
            if 'namespace' in r:
                print(f"\n{r['namespace']}:")
            print(markdown_table(r))
    return 0


if __name__ == '__main__':
    sys.exit(main())
