"""
``demo``: the whole closed loop in one process on one executor, in sim time, recorded.

Trajectory publisher, flatness controller, plant simulator (owning ``/clock``, lock-step) and
recorder run on one executor (rclpy's EventsExecutor; ``--executor single`` for the
SingleThreadedExecutor); at the end the bag is analysed offline and the
Table-3 report printed (``--json``: the same JSON as ``simulate --json``).
"""

import argparse
import math
from pathlib import Path
import sys
import time
from typing import Any, Dict, List, Optional, Tuple

import numpy as np
import rclpy
from rclpy.context import Context

from .analyze import report_of
from ..analysis.bag_analysis import Analysis, analyze
from ..analysis.report import markdown_table, to_json
from ..config_file import add_plant_arguments, ConfigError, layer_files, node_values
from ..core.controllers import CONTROLLERS
from ..core.parameters import default, NODES
from ..nodes.common import EXECUTORS, frozen_heap, make_executor
# (the in-process system lives in nodes.system; these names stay importable from here)
from ..nodes.system import build_system, SCENARIOS, spin_until_finished, System  # noqa: F401


def run(scenario: str = 'paper', params: Optional[dict] = None, output_dir: str = 'bags',
        wall_timeout: float = 300.0, route: Optional[str] = None, executor_kind: str = 'events'
        ) -> Tuple[Dict[str, Any], Analysis]:
    """
    Run the scenario (or ``route``) in a fresh context; return the report and analysis.

    ``executor_kind``: 'events' (rclpy's EventsExecutor, the default) or 'single'.
    """
    context = Context()
    rclpy.init(context=context)
    executor = make_executor(executor_kind, context)
    system = None
    try:
        system = build_system(context, scenario, params, output_dir=output_dir, route=route,
                              parameter_services=False)
        for n in system.nodes:
            executor.add_node(n)
        t0 = time.monotonic()
        with frozen_heap():  # no full collection walks the nodes mid-run
            finished = spin_until_finished(executor, [system], wall_timeout)
        if not finished:
            raise RuntimeError(f'scenario did not finish within {wall_timeout} s wall time')
        wall = time.monotonic() - t0
        system.controller.stop()
        executor.spin_once(timeout_sec=0.01)
        bag = str(system.recorder.path)
        cfg = system.controller.config
        plan = system.trajectory.reference
        end = plan.sample(plan.duration).z
        q = system.plant.q
        outcome = {'goal_error': float(math.hypot(q[0] - end[0], q[1] - end[1])),
                   'status': system.controller.supervisor.status.message,
                   'sim_time': system.plant.sim_ns * 1e-9}
        if route is not None:
            outcome.update(plan.report())
            outcome['final_heading_error'] = abs(math.remainder(
                float(q[3]) - plan.rest_heading(plan.duration), 2.0 * math.pi))
            route_plan = plan
        system.destroy()
        system = None
        a = analyze(bag, hitch_length=cfg.hitch_length)
        report = report_of(a, 'route' if route else scenario, cfg.controller, cfg.control_rate)
        if route is not None:
            from .simulate import max_cross_track
            outcome['max_cross_track'] = max_cross_track(
                route_plan, np.stack([a.series.x, a.series.y], axis=1))
        report.update(outcome)
        report.update({'bag': bag, 'wall_time': wall})
        return report, a
    finally:
        if system is not None:
            system.destroy()
        executor.shutdown()
        rclpy.try_shutdown(context=context)


def build_parser() -> argparse.ArgumentParser:
    """Build the command-line parser."""
    p = argparse.ArgumentParser(prog='demo', description=__doc__.splitlines()[0])
    p.add_argument('--scenario', default='paper', choices=SCENARIOS)
    p.add_argument('--route', metavar='FILE', default=None,
                   help="follow a route file (or one of the package's config/routes, e.g. dock)")
    p.add_argument('--controller', choices=CONTROLLERS, default=None)
    add_plant_arguments(p, 'plant preset: its params files after the default one')
    p.add_argument('--output', default='bags', help='directory for the bag (default ./bags)')
    p.add_argument('--json', action='store_true', help='print one JSON object (SI units)')
    p.add_argument('--executor', choices=EXECUTORS, default='events',
                   help="rclpy executor: 'events' (EventsExecutor, default) or 'single'")
    p.add_argument('--plots', metavar='DIR', help='also write the figures into DIR')
    p.add_argument('--plots-in-bag', action='store_true',
                   help='also write the figures into <bag>/plots')
    return p


def main(argv: Optional[List[str]] = None) -> int:
    """Entry point of ``ros2 run tractor_trailer_ros demo``."""
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    try:
        params = node_values(layer_files(args.plant, args.params_file), NODES)
        if args.seed is not None:
            params['noise_seed'] = args.seed
        if args.controller:
            params['controller'] = args.controller
        report, analysis = run(args.scenario, params, args.output, route=args.route,
                               executor_kind=args.executor)
    except (ConfigError, ValueError, RuntimeError) as exc:
        print(f'demo: error: {exc}'.splitlines()[0], file=sys.stderr)
        return 1
    plots = args.plots or (str(Path(report['bag']) / 'plots') if args.plots_in_bag else None)
    if plots:
        from ..analysis.plots import write_plots  # matplotlib only when asked for
        write_plots(analysis, plots, params.get('omega_max', default('omega_max')),
                    params.get('v_max', default('v_max')))
        report['plots'] = plots
    print(to_json(report) if args.json else
          markdown_table(report)
          + f"\n\nBag: {report['bag']} (wall time {report['wall_time']:.1f} s)"
          + (f', figures: {plots}' if plots else ''))
    return 0


if __name__ == '__main__':
    sys.exit(main())
