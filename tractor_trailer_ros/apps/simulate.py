"""
``simulate``: run a scenario closed loop in the pure core and print the Table-3 report.

Usage: ``ros2 run tractor_trailer_ros simulate --scenario paper --controller paper [--json]``
or ``python -m tractor_trailer_ros.apps.simulate ...`` without a ROS install.

Without ``--plant`` the loop is the ideal one of the paper (the law sees the true state, its
command acts at once, the run ends with the plan). With ``--plant ideal|realistic|stress`` it is
the loop a robot runs: the plant preset's drive and sensors (``config/<preset>.yaml`` over
``config/tractor_trailer.yaml``, then any ``--params-file``), the controller node's estimator
and supervisor, and the goal approach after the plan; the parameters are read as the nodes
would read them (``/**`` and ``plant_simulator`` for the plant, ``/**`` and
``flatness_controller`` for the controller).
"""

import argparse
import dataclasses
import math
import sys
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from ..analysis.report import markdown_table, report_dict, to_json
from ..config_file import add_plant_arguments, ConfigError, layer_files, load_layers
from ..config_file import route_path
from ..core.controllers import ControllerConfig, CONTROLLERS, make_controller
from ..core.goal import GoalConfig
from ..core.metrics import tracking_errors
from ..core.model import hitch_angle
from ..core.parameters import CONTROLLER, default, PLANT
from ..core.plant import PlantConfig
from ..core.scenarios import make_scenario, SCENARIOS
from ..core.simulation import SimResult, simulate
from ..core.supervisor import SafetyLimits


def build_parser() -> argparse.ArgumentParser:
    """Build the command-line parser."""
    p = argparse.ArgumentParser(prog='simulate', description=__doc__.splitlines()[1])
    p.add_argument('--scenario', default='paper', choices=sorted(SCENARIOS))
    p.add_argument('--route', metavar='FILE', default=None,
                   help='follow this route file (YAML, README: routes; or the name of one in '
                        "the package's config/routes, e.g. dock) instead of a scenario")
    p.add_argument('--controller', choices=CONTROLLERS, default=None,
                   help='tracking law (default: from the params file)')
    add_plant_arguments(p, 'run the supervised loop of a robot on this plant preset')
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


def run_scenario(scenario: str, files: Sequence[str], supervised: bool,
                 controller: Optional[str] = None, seed: Optional[int] = None,
                 overrides: Optional[Dict[str, Any]] = None, t_end: Optional[float] = None,
                 plant_dt: float = 1e-3) -> Dict[str, Any]:
    """
    Run ``scenario`` with the parameters of ``files`` (in order); return the JSON report.

    ``overrides`` (controller parameters) and ``controller`` win over the files.
    """
    ctl = load_layers(files, CONTROLLER)
    cfg = ControllerConfig.from_params(ctl, controller=controller, **(overrides or {}))
    sc = make_scenario(scenario, cfg.hitch_length)
    law = make_controller(cfg, sc.reference)
    extra: Dict[str, Any] = {}
    if supervised:
        plant_values = load_layers(files, PLANT)
        plant = PlantConfig.from_params(plant_values, noise_seed=seed)
        limits = SafetyLimits(ctl.get('input_timeout', default('input_timeout')),
                              ctl.get('jackknife_limit', default('jackknife_limit')))
        result = simulate(law, sc.q0, t_end, plant_dt, plant=plant,
                          goal=GoalConfig.from_params(ctl),
                          filter_time_constant=ctl.get('filter_time_constant', 0.0),
                          limits=limits.check(cfg), fit_plan=ctl.get('fit_plan', False))
        o = result.outcome
        extra = {'plant': dataclasses.asdict(plant), 'goal_error': o.goal_error,
                 'max_hitch_angle': o.max_hitch_angle, 'jackknifed': o.jackknifed,
                 'goal_reached': o.goal_reached, 'non_finite_commands': o.non_finite_commands,
                 'status': o.status, 'duration': float(result.t[-1])}
        window = result.t <= sc.reference.duration + 1e-9
    else:
        result = simulate(law, sc.q0, t_end, plant_dt)
        window = np.ones(len(result.t), dtype=bool)
        extra = _ideal_outcome(result, sc.reference.sample(sc.reference.duration).z, ctl)
    errors = tracking_errors(_window(result, window).series())
    extra['saturated_fraction'] = float(result.saturated[window].mean())
    return report_dict(sc.name, cfg.controller, cfg.hitch_length, cfg.control_rate,
                       int(window.sum()), errors, extra)


def _window(r: SimResult, m: np.ndarray) -> SimResult:
    return dataclasses.replace(r, t=r.t[m], q=r.q[m], v=r.v[m], omega=r.omega[m],
                               ref_z=r.ref_z[m], ref_v_trailer=r.ref_v_trailer[m],
                               ref_v=r.ref_v[m], saturated=r.saturated[m])


def _ideal_outcome(r: SimResult, goal: np.ndarray, ctl: Dict[str, Any]) -> Dict[str, Any]:
    beta = max(abs(hitch_angle(q[2], q[3])) for q in r.q)
    err = float(math.hypot(*(r.q[-1, :2] - goal)))
    return {'goal_error': err, 'max_hitch_angle': beta,
            'jackknifed': bool(beta >= ctl.get('jackknife_limit', default('jackknife_limit'))),
            'goal_reached': bool(err <= ctl.get('goal_tolerance', default('goal_tolerance')))}


def run(args: argparse.Namespace) -> Dict[str, Any]:
    """Run the simulation described by parsed ``args``; return the JSON report."""
    files = layer_files(args.plant, args.params_file)
    over = {k: v for k, v in (('hitch_length', args.hitch_length),
                              ('control_rate', args.control_rate),
                              ('omega_max', args.omega_max), ('v_max', args.v_max),
                              ('initial_speed', args.initial_speed)) if v is not None}
    if args.route:
        return run_route(args.route, files, args.controller, args.seed, over, args.t_end,
                         args.plant_dt, plant=args.plant is not None)
    return run_scenario(args.scenario, files, args.plant is not None, args.controller,
                        args.seed, over, args.t_end, args.plant_dt)


def run_route(path: str, files: Sequence[str], controller: Optional[str] = None,
              seed: Optional[int] = None, overrides: Optional[Dict[str, Any]] = None,
              t_end: Optional[float] = None, plant_dt: float = 1e-3, plant: bool = True
              ) -> Dict[str, Any]:
    """
    Plan the route of ``path`` within the controller's limits and follow it (supervised).

    The trailer starts at rest at the route's start with its heading. The report adds
    ``goal_error`` (m), ``final_heading_error`` (rad), ``max_cross_track`` (m, largest distance
    from K to the planned path), ``duration`` (s, planned) and ``optimal_duration`` (s, the
    time-optimal profile along the same geometry).
    """
    from ..core.routes import load_route, plan_route, RouteError, RouteLimits
    ctl = load_layers(files, CONTROLLER)
    cfg = ControllerConfig.from_params(ctl, controller=controller, **(overrides or {}))
    path = route_path(path)
    frame, segments = load_route(path)
    try:
        route = plan_route(segments, RouteLimits.from_config(cfg), frame_id=frame)
    except RouteError as exc:
        raise RouteError(f'route file {path}: {exc}') from None
    q0 = route.state(0.0, cfg.hitch_length).q
    plant_cfg = (PlantConfig.from_params(load_layers(files, PLANT), noise_seed=seed) if plant
                 else PlantConfig())
    limits = SafetyLimits(ctl.get('input_timeout', default('input_timeout')),
                          ctl.get('jackknife_limit', default('jackknife_limit')))
    result = simulate(make_controller(cfg, route), q0, t_end, plant_dt, plant=plant_cfg,
                      goal=GoalConfig.from_params(ctl),
                      filter_time_constant=ctl.get('filter_time_constant', 0.0),
                      limits=limits.check(cfg))
    o = result.outcome
    qf = result.q[-1]
    heading_error = math.remainder(float(qf[3]) - route.rest_heading(route.duration),
                                   2.0 * math.pi)
    extra = {'route': path, 'plant': dataclasses.asdict(plant_cfg), 'goal_error': o.goal_error,
             'final_heading_error': abs(heading_error),
             'max_cross_track': max_cross_track(route, result.q[:, :2]),
             'max_hitch_angle': o.max_hitch_angle, 'jackknifed': o.jackknifed,
             'goal_reached': o.goal_reached, 'non_finite_commands': o.non_finite_commands,
             'status': o.status, **route.report(), 'run_time': float(result.t[-1])}
    window = result.t <= route.duration + 1e-9
    errors = tracking_errors(_window(result, window).series())
    extra['saturated_fraction'] = float(result.saturated[window].mean())
    return report_dict('route', cfg.controller, cfg.hitch_length, cfg.control_rate,
                       int(window.sum()), errors, extra)


def max_cross_track(route: Any, xy: np.ndarray) -> float:
    """Largest distance (m) from the points ``xy`` to the route's planned path."""
    from scipy.spatial import cKDTree
    return float(cKDTree(route.path_points()).query(xy)[0].max())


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
