"""Routes: planned within every limit, exact through the flat inverse, bad ones refused."""

import math
from pathlib import Path
import re

import numpy as np
import pytest

from tractor_trailer_ros.core.controllers import ControllerConfig
from tractor_trailer_ros.core.routes import (limit_ratio, load_route, parse_route, plan_route,
                                             RouteError, RouteLimits)
from tractor_trailer_ros.core.simulation import replay_feedforward
from tractor_trailer_ros.core.timescale import profile

ROOT = Path(__file__).resolve().parents[2]
DOCK_PATH = str(ROOT / 'config' / 'routes' / 'dock.yaml')
LIMITS = RouteLimits.from_config(ControllerConfig(hitch_length=0.5))


def _noisy_turn(seed: int = 0, spacing: float = 0.05, noise: float = 0.01) -> np.ndarray:
    """Return a planner's path: 3 m east, a 90 deg turn of 1 m radius, 3 m north; noisy."""
    rng = np.random.default_rng(seed)
    east = np.stack([np.arange(0.0, 3.0, spacing), np.zeros(int(3.0 / spacing))], axis=1)
    ang = np.arange(0.0, math.pi / 2, spacing / 1.0)
    arc = np.stack([3.0 + np.sin(ang), 1.0 - np.cos(ang)], axis=1)
    north = np.stack([np.full(int(3.0 / spacing), 4.0),
                      1.0 + np.arange(0.0, 3.0, spacing)], axis=1)
    pts = np.concatenate([east, arc, north])
    pts[1:-1] += rng.normal(0.0, noise, (len(pts) - 2, 2))
    return pts


def _routes():
    yield 'dock', load_route(DOCK_PATH)[1]
    yield 'nav2', parse_route({'segments': [{'waypoints': _noisy_turn().tolist()}]})[1]
    yield 'zigzag reverse', parse_route({'segments': [
        {'direction': 'reverse', 'waypoints': [[0, 0], [-3, 0], [-5, 2], [-8, 2]]}]})[1]


@pytest.mark.parametrize('name,segments', list(_routes()))
def test_every_sample_is_within_the_five_limits(name, segments):
    route = plan_route(segments, LIMITS)
    for seg in route.segments:
        beta, v, w, dv, dw = profile(seg, LIMITS.hitch_length, 0.0, seg.duration, 4000)
        assert np.abs(v).max() <= LIMITS.v_max + 1e-9
        assert np.abs(w).max() <= LIMITS.omega_max * 1.001
        assert np.abs(dv).max() <= LIMITS.accel_limit * 1.01
        assert np.abs(dw).max() <= LIMITS.angular_accel_limit * 1.01
        assert np.abs(beta).max() <= LIMITS.hitch_limit
        assert limit_ratio(seg, LIMITS) <= 1.0
    assert route.duration >= route.report()['optimal_duration'] > 0.0


@pytest.mark.parametrize('name,segments', list(_routes())[:2] + [('zigzag', parse_route({
    'segments': [{'waypoints': [[0, 0], [3, 0], [5, 2], [8, 2]]}]})[1])])
def test_the_plan_replayed_open_loop_ends_at_the_route_end(name, segments):
    """Forward, and the dock's straight reverse: a curved reverse diverges open loop (e^(s/d))."""
    route = plan_route(segments, LIMITS)
    q0 = route.state(0.0, LIMITS.hitch_length).q
    _, q = replay_feedforward(route, LIMITS.hitch_length, q0, route.duration)
    end = segments[-1].waypoints[-1]
    assert math.hypot(*(q[-1, :2] - end)) <= 1e-3
    if segments[-1].final_heading is not None:
        assert abs(math.remainder(q[-1, 3] - segments[-1].final_heading, 2 * math.pi)) < 1e-3


def test_the_dense_noisy_path_is_smoothed_not_followed_point_by_point():
    pts = _noisy_turn(seed=3)
    route = plan_route(parse_route({'segments': [{'waypoints': pts.tolist()}]})[1], LIMITS)
    seg = route.segments[0]
    c = seg.curve.at(np.linspace(0.0, seg.curve.length, 3000))
    kappa = (c[1][:, 0] * c[2][:, 1] - c[1][:, 1] * c[2][:, 0]) / np.hypot(*c[1].T) ** 3
    assert np.abs(kappa).max() < 2.0  # the 1 m turn, not 1 cm of noise per 5 cm
    from scipy.spatial import cKDTree
    assert cKDTree(c[0]).query(pts)[0].max() < 0.1  # and near every input point


@pytest.mark.parametrize('data,needle', [
    ({}, 'segments must be a non-empty list'),
    ({'segments': []}, 'segments must be a non-empty list'),
    ({'segments': [{'waypoints': [[0, 0]]}]}, 'segment 0: waypoints must be a list of at least'),
    ({'segments': [{'waypoints': [[0, 0], [0, 0]]}]}, 'two distinct waypoints'),
    ({'segments': [{'waypoints': [[0, 0], [float('nan'), 1]]}]}, 'segment 0 waypoint 1'),
    ({'segments': [{'waypoints': [[0, 0], ['a', 1]]}]}, 'segment 0 waypoint 1'),
    ({'segments': [{'direction': 'sideways', 'waypoints': [[0, 0], [1, 0]]}]}, 'direction'),
    ({'segments': [{'waypoints': [[0, 0], [1, 0]]}, {'waypoints': [[2, 0], [3, 0]]}]},
     'segment 1 waypoint 0: starts 1.000 m from where segment 0 ends'),
    ({'segments': [{'waypoints': [[0, 0], [1, 0]], 'final_heading': 'north'}]},
     'final_heading'),
    ('a string', 'a route is a mapping'),
])
def test_malformed_routes_are_refused_in_one_line(data, needle):
    with pytest.raises(RouteError) as exc:
        plan_route(parse_route(data)[1], LIMITS)
    assert needle in str(exc.value) and len(str(exc.value).splitlines()) == 1


@pytest.mark.parametrize('segments,needle', [
    ([{'waypoints': [[0, 0], [3, 0], [0, 0.02]]}], 'segment 0 waypoint 1: a hairpin'),
    ([{'waypoints': [[0, 0], [3, 0], [3.05, 0.3], [0, 0.6]]}],
     'segment 0 waypoint 1: the turn needs |phi - theta|'),
    ([{'waypoints': [[0, 0], [3, 0]]}, {'direction': 'reverse', 'waypoints': [[3, 0], [1, 2]]}],
     'segment 1 waypoint 0: the segments meet at 45.0 deg off one tangent line'),
])
def test_undrivable_routes_are_refused_with_the_reason(segments, needle):
    with pytest.raises(RouteError) as exc:
        plan_route(parse_route({'segments': segments})[1], LIMITS)
    assert needle in str(exc.value) and len(str(exc.value).splitlines()) == 1


def test_a_route_file_that_is_not_yaml_or_not_utf8_is_one_line(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_bytes(b'\xff\xfe segments: [')
    with pytest.raises(RouteError, match='route file') as exc:
        load_route(str(bad))
    assert len(str(exc.value).splitlines()) == 1


def test_the_dock_scenario_is_the_dock_route_file():
    from tractor_trailer_ros.core.scenarios import DOCK, make_scenario
    frame, segments = load_route(DOCK_PATH)
    mine = parse_route(DOCK)[1]
    assert frame == DOCK['frame_id'] and len(mine) == len(segments)
    for a, b in zip(mine, segments):
        assert a.direction == b.direction and a.final_heading == b.final_heading
        np.testing.assert_array_equal(a.waypoints, b.waypoints)
    sc = make_scenario('dock', 0.5)
    assert sc.reference.duration > 0.0 and len(sc.reference.segments) == 2


@pytest.mark.parametrize('data,needle', [
    ({'segments': [{'waypoints': [[0, 0], [1, 0]], 'final_headng': 1.0}]},
     "segment 0: unknown key 'final_headng'"),
    ({'frame': 'odom', 'segments': [{'waypoints': [[0, 0], [1, 0]]}]},
     "the route: unknown key 'frame'"),
    ({'segments': [{'waypoints': [[True, 0], [1, 0]]}]}, 'waypoint 0: must be [x, y] numbers'),
    ({'segments': [{'waypoints': [[0, '1'], [1, 0]]}]}, 'waypoint 0: must be [x, y] numbers')])
def test_a_typo_or_a_non_number_in_a_route_is_refused_by_name(data, needle):
    with pytest.raises(RouteError, match=re.escape(needle)):
        parse_route(data)
