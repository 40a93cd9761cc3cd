"""
The nodes of a tractor-trailer in one process: ``demo``, ``fleet`` and the benchmarks share it.

``build_system`` creates the trajectory publisher, the controller, the plant simulator (owning
``/clock``, lock-step by default) and optionally the recorder on one Context; each takes the
parameters it declares. ``spin_until_finished`` spins them until every plan has ended and every
controller is done (``ended``).
"""

from dataclasses import dataclass
import math
from typing import Any, Dict, List, Optional, Tuple

from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.task import Future

from .flatness_controller import FlatnessControllerNode
from .plant_simulator import PlantSimulatorNode
from .recorder import RecorderNode
from .trajectory_publisher import TrajectoryPublisherNode
from ..core.parameters import CONTROLLER, default, node_params, PLANT, RECORDER, TRAJECTORY
from ..core.planner import CubicSCurve
from ..core.scenarios import make_scenario
from ..core.supervisor import Level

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
    # (an empty list is its parameter's default, unset: rclpy would type it BYTE_ARRAY)
    return [Parameter(k, value=v) for k, v in values.items() if not (isinstance(
        v, (list, tuple)) and not v)]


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
        **_for(CONTROLLER, params), **sim, **stamped, 'plan_in_background': False,
        'plan_receiver': 'node'}))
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


def ended(system: System) -> bool:
    """Tell whether the controller is done: at the goal, given up, finished, or in ERROR."""
    status = system.controller.supervisor.status
    return status.level == Level.ERROR or status.message.startswith(
        ('goal reached', 'goal not reached', 'finished'))


def _finished(system: System, tail: float) -> bool:
    """Tell whether the plant is ``tail`` s past the trajectory's end and the controller done."""
    t = system.trajectory
    return t.start_ns is not None and system.plant.sim_ns >= (
        t.start_ns + int((t.reference.duration + tail) * 1e9)) and ended(system)


def spin_until_finished(executor: Any, systems: List[System],
                        wall_timeout: float = 120.0, tail: float = 0.05) -> bool:
    """
    Spin until every system's trajectory has ended (plus ``tail`` s of sim time).

    And until the controller is done (``ended``): with ``goal_tolerance`` it drives on after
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
