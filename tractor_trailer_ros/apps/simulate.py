"""
``simulate``: run a scenario closed loop in the pure core and print the Table-3 report.

Usage: ``ros2 run tractor_trailer_ros simulate --scenario paper --controller paper [--json]``
or ``python -m tractor_trailer_ros.apps.simulate ...`` without a ROS install.
"""

import argparse
import sys
from typing import Any, Dict, List, Optional

from ..analysis.report import markdown_table, report_dict, to_json
from ..config_file import ConfigError, default_params_file, load_params
from ..core.controllers import ControllerConfig, CONTROLLERS, make_controller
from ..core.metrics import tracking_errors
from ..core.parameters import CONTROLLER
from ..core.scenarios import make_scenario, SCENARIOS
from ..core.simulation import simulate


def build_parser() -> argparse.ArgumentParser:
    """Build the command-line parser."""
    p = argparse.ArgumentParser(prog='simulate', description=__doc__.splitlines()[0])
    p.add_argument('--scenario', default='paper', choices=sorted(SCENARIOS))
    p.add_argument('--controller', choices=CONTROLLERS, default=None,
                   help='tracking law (default: from the params file)')
    p.add_argument('--params-file', default=None,
                   help='ROS 2 params file (default: config/tractor_trailer.yaml)')
    p.add_argument('--hitch-length', type=float, default=None, help='d (m)')
    p.add_argument('--control-rate', type=float, default=None, help='Hz')
    p.add_argument('--omega-max', type=float, default=None, help='rad/s')
    p.add_argument('--v-max', type=float, default=None, help='m/s')
    p.add_argument('--initial-speed', type=float, default=None,
                   help="controller's initial v (m/s; default: the reference's, 0 at rest)")
    p.add_argument('--t-end', type=float, default=None, help='s (default: trajectory duration)')
    p.add_argument('--plant-dt', type=float, default=1e-3, help='RK4 step (s)')
    p.add_argument('--json', action='store_true', help='print one JSON object (SI units)')
    return p


def run(args: argparse.Namespace) -> Dict[str, Any]:
    """Run the simulation described by parsed ``args``; return the JSON report."""
    params = load_params(args.params_file or str(default_params_file()), CONTROLLER)
    cfg = ControllerConfig.from_params(params, controller=args.controller,
                                       hitch_length=args.hitch_length,
                                       control_rate=args.control_rate,
                                       omega_max=args.omega_max, v_max=args.v_max,
                                       initial_speed=args.initial_speed)
    scenario = make_scenario(args.scenario, cfg.hitch_length)
    result = simulate(make_controller(cfg, scenario.reference), scenario.q0, args.t_end,
                      args.plant_dt)
    return report_dict(scenario.name, cfg.controller, cfg.hitch_length, cfg.control_rate,
                       len(result.t), tracking_errors(result.series()),
                       {'saturated_fraction': float(result.saturated.mean())})


def main(argv: Optional[List[str]] = None) -> int:
    """Entry point; a user's mistake gives one line on stderr and exit code 1."""
    args = build_parser().parse_args(argv)
    try:
        report = run(args)
    except (ConfigError, ValueError, TypeError) as exc:
        print(f'simulate: error: {exc}', file=sys.stderr)
        return 1
    print(to_json(report) if args.json else markdown_table(report))
    return 0


if __name__ == '__main__':
    sys.exit(main())
