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
from typing import Any, Dict, List, Optional, Sequence, Tuple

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
    p.add_argument('--goal', type=_pair, default=None, metavar='X,Y',
                   help='the S-curve of the paper and paper-consistent scenarios ends here (m)')
    p.add_argument('--duration', type=float, default=None,
                   help="... in this many seconds (default the paper's 10 s)")
    p.add_argument('--hitch-lengths', type=_floats, default=None, metavar='D1,D2,...',
                   help='a tugger train: d_i of each trailer (m), tractor first; the last '
                        'axle is tracked (flat for on-axle hitches, or mpc; with --plant the '
                        "supervised loop of a robot, else the paper's ideal loop)")
    p.add_argument('--hitch-offsets', type=_floats, default=None, metavar='A1,A2,...',
                   help="each trailer's hitch this far behind the previous axle (m; default 0)")
    p.add_argument('--json', action='store_true', help='print one JSON object (SI units)')
    return p


def _floats(text: str) -> List[float]:
    try:
        return [float(v) for v in text.split(',') if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a list of numbers: {text!r}') from None


def _pair(text: str) -> Tuple[float, float]:
    values = _floats(text)
    if len(values) != 2:
        raise argparse.ArgumentTypeError(f'X,Y expected, got {text!r}')
    return values[0], values[1]


def scenario_for(name: str, d: float, goal: Optional[Tuple[float, float]] = None,
                 duration: Optional[float] = None) -> Any:
    """Return the scenario ``name``; ``goal`` / ``duration`` move the paper S-curve's end."""
    sc = make_scenario(name, d)
    if goal is None and duration is None:
        return sc
    if name not in ('paper', 'paper-consistent'):
        raise ValueError(f'--goal and --duration set the S-curve of the paper and '
                         f'paper-consistent scenarios, not of {name!r}')
    from ..core.planner import CubicSCurve
    paper = sc.reference
    ref = CubicSCurve(paper.start, goal if goal is not None else paper.goal,
                      duration if duration is not None else paper.duration)
    q0 = sc.q0 if name == 'paper' else ref.state(0.0, d).q
    return dataclasses.replace(sc, reference=ref, q0=q0)


def run_scenario(scenario: str, files: Sequence[str], supervised: bool,
                 controller: Optional[str] = None, seed: Optional[int] = None,
                 overrides: Optional[Dict[str, Any]] = None, t_end: Optional[float] = None,
                 plant_dt: float = 1e-3, goal: Optional[Tuple[float, float]] = None,
                 duration: Optional[float] = None) -> Dict[str, Any]:
    """
    Run ``scenario`` with the parameters of ``files`` (in order); return the JSON report.

    ``overrides`` (controller parameters) and ``controller`` win over the files.
    """
    ctl = load_layers(files, CONTROLLER)
    cfg = ControllerConfig.from_params(ctl, controller=controller, **(overrides or {}))
    sc = scenario_for(scenario, cfg.hitch_length, goal, duration)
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
        if cfg.train is not None:
            extra.update(hitch_lengths=list(cfg.train.hitch_lengths),
                         hitch_offsets=list(cfg.train.hitch_offsets),
                         max_hitch_angles=list(o.max_hitch_angles))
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
    if args.hitch_lengths is not None or args.hitch_offsets is not None:
        if args.route:
            raise ValueError('a train follows a scenario so far, not a --route (routes are '
                             'planned for one trailer)')
        if args.plant is None:
            return run_train(args, files, over)
        # (the supervised loop of a robot: the train in the controller's parameters)
        over = dict(over, hitch_lengths=tuple(args.hitch_lengths or ()),
                    hitch_offsets=tuple(args.hitch_offsets or ()))
        if args.controller is None and any(over['hitch_offsets']):
            args.controller = 'mpc'
    if args.route:
        return run_route(args.route, files, args.controller, args.seed, over, args.t_end,
                         args.plant_dt, plant=args.plant is not None)
    return run_scenario(args.scenario, files, args.plant is not None, args.controller,
                        args.seed, over, args.t_end, args.plant_dt, args.goal, args.duration)


def run_train(args: argparse.Namespace, files: Sequence[str], over: Dict[str, Any]
              ) -> Dict[str, Any]:
    """
    Run a tugger train (``--hitch-lengths``) through the scenario; return its JSON report.

    The ideal loop of the paper, the last axle tracked, with the exact flat law of an on-axle
    train (``--controller flat``, the default for on-axle) or the mpc law (any train; the only
    one for off-axle hitches); the drive's rate limits of the params act on the plant too.
    The report: ``position_rms`` / ``position_max`` (m, the last axle from the plan), ``J``
    (m^2 s), ``goal_error`` (m), ``max_hitch_angles`` (rad, one per joint), ``jackknifed``,
    ``goal_reached``.
    """
    from ..core.controllers.train_flat import TrainFlatTracker
    from ..core.controllers.train_mpc import TrainMpcTracker
    from ..core.drive import Drive
    from ..core.train import simulate_train, start_state, Train
    lengths = args.hitch_lengths or [over.get('hitch_length', default('hitch_length'))]
    train = Train(tuple(lengths), tuple(args.hitch_offsets or ()))
    ctl = load_layers(files, CONTROLLER)
    name = args.controller or ('flat' if train.on_axle else 'mpc')
    if name not in ('flat', 'mpc') or (name == 'flat' and not train.on_axle):
        raise ValueError(f'the {name} law drives ' + (
            'one trailer; a train: --controller mpc, or flat for on-axle hitches'
            if name != 'flat' else 'on-axle trains only (an off-axle hitch is not flat): '
            '--controller mpc'))
    over = dict(over, hitch_length=train.hitch_lengths[-1])
    cfg = ControllerConfig.from_params(ctl, controller=name, **over)
    sc = scenario_for(args.scenario, cfg.hitch_length, args.goal, args.duration)
    q0 = start_state(sc.q0, train)
    law = (TrainFlatTracker if name == 'flat' else TrainMpcTracker)(cfg, train, sc.reference)
    law.reset(0.0, q0)
    t_end = args.t_end if args.t_end is not None else sc.reference.duration
    drive = Drive.from_config(cfg)
    r = simulate_train(law, train, q0, t_end, args.plant_dt,
                       None if drive.passthrough else drive)
    goal = sc.reference.sample(sc.reference.duration).z
    error = float(math.hypot(*(r['q'][-1, :2] - goal)))
    hitch = np.abs(r['hitch']).max(axis=0)
    limit = ctl.get('jackknife_limit', default('jackknife_limit'))
    return {'scenario': sc.name, 'controller': name, 'hitch_lengths': list(train.hitch_lengths),
            'hitch_offsets': list(train.hitch_offsets), 'control_rate': cfg.control_rate,
            'samples': int(len(r['t'])), 'position_rms': float(np.sqrt(np.mean(r['error'] ** 2))),
            'position_max': float(r['error'].max()), 'J': r['J'], 'goal_error': error,
            'max_hitch_angles': [float(b) for b in hitch],
            'jackknifed': bool((hitch >= limit).any()),
            'goal_reached': bool(error <= ctl.get('goal_tolerance', default('goal_tolerance')))}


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
    if args.json:
        print(to_json(report))
    elif 'hitch_lengths' in report:
        print(f"Scenario `{report['scenario']}`, {report['controller']} law, trailers "
              f"{', '.join(f'{d:g}' for d in report['hitch_lengths'])} m: last axle RMS "
              f"{1e3 * report['position_rms']:.3g} mm, max {1e3 * report['position_max']:.3g} "
              f"mm, goal {1e3 * report['goal_error']:.3g} mm off; max |beta_i| "
              f"{', '.join(f'{math.degrees(b):.1f}' for b in report['max_hitch_angles'])} deg")
    else:
        print(markdown_table(report))
    return 0


if __name__ == '__main__':
    sys.exit(main())
