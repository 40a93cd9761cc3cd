"""Named scenarios: a reference and an initial state, for ``simulate``, the demo and tests."""

from dataclasses import dataclass
from typing import Callable, Dict

import numpy as np

from .planner import CubicSCurve, FigureEight, paper_reference, Reference


@dataclass(frozen=True)
class Scenario:
    """A reference trajectory and the vehicle's initial state q0 = [x, y, phi, theta]."""

    name: str
    reference: Reference
    q0: np.ndarray
    description: str


def _consistent(reference: Reference, d: float) -> np.ndarray:
    return reference.state(0.0, d).q


def _paper(d: float) -> Scenario:
    return Scenario('paper', paper_reference(), np.zeros(4),
                    "The paper's S-curve from q(0) = 0 (trailer heading 0, path heading atan 3)")


def _paper_consistent(d: float) -> Scenario:
    ref = paper_reference()
    return Scenario('paper-consistent', ref, _consistent(ref, d),
                    "The paper's S-curve, trailer at rest on the path with the path's heading")


def _offset(d: float) -> Scenario:
    ref = paper_reference()
    q0 = _consistent(ref, d) + np.array([0.2, -0.1, 0.0, 0.0])
    return Scenario('offset', ref, q0, "The paper's S-curve from 0.2 m / -0.1 m off the start")


def _reverse(d: float) -> Scenario:
    ref = CubicSCurve((0.0, 0.0), (-3.0, -1.0), 10.0, reverse=True)
    return Scenario('reverse', ref, _consistent(ref, d), 'Backing the trailer 3.2 m in 10 s')


def _figure_eight(d: float) -> Scenario:
    ref = FigureEight(amplitude=2.0, frequency=0.2, ramp=3.0)
    return Scenario('figure-eight', ref, _consistent(ref, d),
                    'One lap of a 4 m x 2 m figure-eight, rest to rest, from a consistent start')


#: The dock route (as config/routes/dock.yaml): past the dock, stop, back the trailer in.
DOCK = {'frame_id': 'odom', 'segments': [
    {'direction': 'forward', 'waypoints': [[0.0, 0.0], [6.0, 0.0], [9.0, 3.0], [9.0, 7.0]]},
    {'direction': 'reverse', 'waypoints': [[9.0, 7.0], [9.0, 3.5]], 'final_heading': 1.5708},
]}


def _dock(d: float) -> Scenario:
    from .controllers import ControllerConfig
    from .routes import parse_route, plan_route, RouteLimits
    route = plan_route(parse_route(DOCK)[1],
                       RouteLimits.from_config(ControllerConfig(hitch_length=d)))
    return Scenario('dock', route, route.state(0.0, d).q,
                    'Drive past a dock, stop, back the trailer in (a route with a cusp)')


SCENARIOS: Dict[str, Callable[[float], Scenario]] = {
    'paper': _paper, 'paper-consistent': _paper_consistent, 'offset': _offset,
    'reverse': _reverse, 'figure-eight': _figure_eight, 'dock': _dock,
}


def make_scenario(name: str, hitch_length: float) -> Scenario:
    """Build the scenario ``name`` for hitch length ``hitch_length`` (m)."""
    if name not in SCENARIOS:
        raise ValueError(f'scenario must be one of {sorted(SCENARIOS)}, got {name!r}')
    return SCENARIOS[name](hitch_length)
