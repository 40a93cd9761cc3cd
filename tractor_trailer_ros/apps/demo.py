"""
``demo``: the whole closed loop in one process on one executor, in sim time, recorded.

Trajectory publisher, flatness controller, plant simulator (owning ``/clock``, lock-step) and
recorder run on one executor (rclpy's EventsExecutor; ``--executor single`` for the
SingleThreadedExecutor); at the end the bag is analysed offline and the
Table-3 report printed (``--json``: the same JSON as ``simulate --json``).
"""

import argparse
from dataclasses import dataclass
import math
from pathlib import Path
import sys
import time
from typing import Any, Dict, List, Optional, Tuple

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.task import Future

from .analyze import report_of
from ..analysis.analyze import Analysis, analyze
from ..analysis.report import markdown_table, to_json
from ..config_file import add_plant_arguments, ConfigError, layer_files, node_values
from ..core.controllers import CONTROLLERS
from ..core.parameters import CONTROLLER, default, node_params, NODES, PLANT, RECORDER
from ..core.parameters import TRAJECTORY
from ..core.planner import CubicSCurve
from ..core.scenarios import make_scenario
from ..core.supervisor import Level
from ..nodes.common import EXECUTORS, frozen_heap, make_executor
from ..nodes.flatness_controller import FlatnessControllerNode
from ..nodes.plant_simulator import PlantSimulatorNode
from ..nodes.recorder import RecorderNode
from ..nodes.trajectory_publisher import TrajectoryPublisherNode

SCENARIOS = ('paper', 'paper-consistent', 'offset', 'reverse')
#: What the demo decides for each node itself (the scenario, sim time, lock-step).
OWN = frozenset({'start', 'goal', 'duration', 'reverse', 'start_on_odom', 'start_delay',
                 'initial_state', 'publish_clock', 'real_time_factor', 'cmd_stamped',
                 'plan_in_background', 'output_dir', 'prefix'})


def _for(node: str, params: Dict[str, Any]) -> Dict[str, Any]:
    """Return the values of ``params`` that ``node`` declares and the demo does not set."""
    table = node_params(node)
    return {k: v for k, v in params.items() if k in table and k not in OWN}


def _params(values: Dict[str, Any]) -> List[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


@dataclass
class System:
    """The nodes of one tractor-trailer, built on one context."""

    trajectory: TrajectoryPublisherNode
    controller: FlatnessControllerNode
    plant: PlantSimulatorNode
    recorder: Optional[RecorderNode]

    @property
    def nodes(self) -> list:
        """All nodes of the system."""
        return [n for n in (self.trajectory, self.controller, self.plant, self.recorder) if n]

    def destroy(self) -> None:
        """Close the bag and destroy the nodes."""
        if self.recorder is not None:
            self.recorder.close()
        for n in self.nodes:
            n.destroy_node()


def build_system(context: Context, scenario: str = 'paper', params: Optional[dict] = None,
                 namespace: str = '', output_dir: Optional[str] = None,
                 publish_clock: bool = True, real_time_factor: float = 0.0,
                 start_delay: float = 0.5, route: Optional[str] = None,
                 offset: Tuple[float, float] = (0.0, 0.0), sim_time: bool = True,
                 parameter_services: bool = True) -> System:
    """
    Create the nodes for ``scenario``; each takes the ``params`` (ROS values) it declares.

    The plant owns the clock when ``publish_clock``; every other node uses sim time.
    ``output_dir`` None records nothing. With ``route`` (a route file) the trajectory publisher
    plans it and the trailer starts at rest at its start, along its first leg. The plan starts
    ``start_delay`` s (sim time) after the first odometry, so that every subscription has
    matched before it does. ``offset`` (m) shifts a scenario's start, goal and initial state (a
    fleet); ``sim_time`` False runs every node on the wall clock (the plant in real time).
    ``parameter_services`` False: the nodes serve no parameter services (``ros2 param``), which
    leaves the executor 24 services fewer to wait on every step (the lock-step demo).
    """
    if scenario not in SCENARIOS and route is None:
        raise ValueError(f'scenario must be one of {SCENARIOS}, got {scenario!r}')
    params = dict(params or {})
    d = float(params.get('hitch_length', default('hitch_length', PLANT)))
    kw = {'context': context, 'namespace': namespace,
          'start_parameter_services': parameter_services}
    sim = {'use_sim_time': sim_time}
    dx, dy = (float(v) for v in offset)
    if route is not None:
        from ..config_file import route_path
        from ..core.routes import load_route
        route = route_path(route)
        segment = load_route(route)[1][0]
        (x0, y0), (x1, y1) = segment.waypoints[:2]
        heading = math.atan2(y1 - y0, x1 - x0) + (math.pi if segment.sign < 0 else 0.0)
        q0 = [float(x0), float(y0), heading, heading]
        plan = {'route_file': route}
    else:
        sc = make_scenario(scenario, d)
        ref = sc.reference
        assert isinstance(ref, CubicSCurve)
        q0 = [float(v) for v in sc.q0]
        q0[0] += dx
        q0[1] += dy
        plan = {'start': (ref.start + (dx, dy)).tolist(), 'goal': (ref.goal + (dx, dy)).tolist(),
                'duration': ref.duration, 'reverse': ref.reverse}
    traj = TrajectoryPublisherNode(**kw, parameter_overrides=_params({
        **_for(TRAJECTORY, params), **sim, **plan, 'start_on_odom': True,
        'start_delay': start_delay}))
    stamped = {'cmd_stamped': True}  # exact lock-step (plant_simulator docstring)
    # lock-step sim time stands still while the optimal plan or an mpc solve runs in the foreground
    ctl = FlatnessControllerNode(**kw, parameter_overrides=_params({
        **_for(CONTROLLER, params), **sim, **stamped, 'plan_in_background': False}))
    plant = PlantSimulatorNode(**kw, parameter_overrides=_params({
        **_for(PLANT, params), **stamped, 'initial_state': q0,
        'publish_clock': publish_clock and sim_time,
        'real_time_factor': real_time_factor if sim_time else 1.0,
        'use_sim_time': sim_time and not publish_clock}))
    rec = None
    if output_dir is not None:
        rec = RecorderNode(**kw, parameter_overrides=_params({
            **_for(RECORDER, params), **sim, 'output_dir': output_dir,
            'prefix': f"{'route' if route else scenario}_"
                      f"{params.get('controller', default('controller'))}"}))
    return System(traj, ctl, plant, rec)


def _ended(system: System) -> bool:
    """Tell whether the controller is done: at the goal, given up, finished, or in ERROR."""
    status = system.controller.supervisor.status
    return status.level == Level.ERROR or status.message.startswith(
        ('goal reached', 'goal not reached', 'finished'))


def _finished(system: System, tail: float) -> bool:
    """Tell whether the plant is ``tail`` s past the trajectory's end and the controller done."""
    t = system.trajectory
    return t.start_ns is not None and system.plant.sim_ns >= (
        t.start_ns + int((t.reference.duration + tail) * 1e9)) and _ended(system)


def spin_until_finished(executor: Any, systems: List[System],
                        wall_timeout: float = 120.0, tail: float = 0.05) -> bool:
    """
    Spin until every system's trajectory has ended (plus ``tail`` s of sim time).

    And until the controller is done (``_ended``): with ``goal_tolerance`` it drives on after
    the plan until it has reached the goal or given up; ``fit_plan`` may have slowed the plan.
    The check runs after each plant step (in the lock-step causal chain, so at the same step on
    every executor) and the executor spins in C++ between checks.
    """
    done = Future()

    def check() -> None:
        if not done.done() and all(_finished(s, tail) for s in systems):
            done.set_result(True)

    for s in systems:
        s.plant.step_listeners.append(check)
    try:
        executor.spin_until_future_complete(done, timeout_sec=wall_timeout)
    finally:
        for s in systems:
            s.plant.step_listeners.remove(check)
    return done.done()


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
