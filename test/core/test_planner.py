"""The cubic S-curve planner and erratum 1 (the paper's trajectory lasts 10 s, not 5 s)."""

import numpy as np
import pytest

from tractor_trailer_ros.core.planner import CubicSCurve, paper_reference, solve_cubic


def _poly(c, t):
    return c[0] + c[1] * t + c[2] * t ** 2 + c[3] * t ** 3, c[1] + 2 * c[2] * t + 3 * c[3] * t ** 2


def test_erratum1_paper_coefficients_belong_to_ten_seconds():
    paper = [0.0, 0.0, 0.15, -0.01]
    assert _poly(paper, 5.0) == pytest.approx((2.5, 0.75))    # not 5 m at rest as stated
    assert _poly(paper, 10.0) == pytest.approx((5.0, 0.0))
    np.testing.assert_allclose(solve_cubic(0, 0, 5, 0, 10.0), paper, atol=1e-12)
    np.testing.assert_allclose(solve_cubic(0, 0, 5, 0, 5.0), [0, 0, 0.6, -0.08], atol=1e-12)
    ref = paper_reference()
    np.testing.assert_allclose(ref.coefficients[0], paper, atol=1e-12)
    np.testing.assert_allclose(ref.coefficients[1], 3 * np.array(paper), atol=1e-12)


@pytest.mark.parametrize('start,goal,tf', [((0, 0), (5, 15), 10.0), ((1, -2), (-3, 4), 3.0),
                                           ((0.5, 0.5), (0.6, 0.4), 0.7)])
def test_boundary_conditions_and_derivatives(start, goal, tf):
    ref = CubicSCurve(start, goal, tf)
    s0, s1 = ref.sample(0.0), ref.sample(tf)
    np.testing.assert_allclose(s0.z, start, atol=1e-12)
    np.testing.assert_allclose(s1.z, goal, atol=1e-12)
    np.testing.assert_allclose(s0.dz, 0, atol=1e-12)
    np.testing.assert_allclose(s1.dz, 0, atol=1e-12)
    h = 1e-6
    for t in np.linspace(0.1, tf - 0.1, 5):
        a, b = ref.sample(t - h), ref.sample(t + h)
        s = ref.sample(t)
        np.testing.assert_allclose((b.z - a.z) / (2 * h), s.dz, atol=1e-6)
        np.testing.assert_allclose((b.dz - a.dz) / (2 * h), s.ddz, atol=1e-6)
        np.testing.assert_allclose((b.ddz - a.ddz) / (2 * h), s.dddz, atol=1e-6)
    after = ref.sample(tf + 1.0)
    np.testing.assert_allclose(after.z, goal)
    assert not after.dz.any() and not after.ddz.any()


@pytest.mark.parametrize('tf', [0.0, -1.0, float('nan'), float('inf')])
def test_bad_duration_names_the_parameter(tf):
    with pytest.raises(ValueError, match='duration'):
        CubicSCurve((0, 0), (1, 1), tf)


def test_goal_equal_to_start_rejected():
    with pytest.raises(ValueError, match='goal'):
        CubicSCurve((1, 1), (1, 1), 2.0)


def test_sampled_trajectory_reproduces_the_cubic_exactly():
    from tractor_trailer_ros.core.planner import sample_reference
    ref = paper_reference()
    knots = sample_reference(ref, 7.3)
    assert knots.duration == pytest.approx(ref.duration)
    for t in np.linspace(-1.0, 11.0, 97):
        a, b = ref.sample(t), knots.sample(t)
        for x, y in ((a.z, b.z), (a.dz, b.dz), (a.ddz, b.ddz), (a.dddz, b.dddz)):
            np.testing.assert_allclose(y, x, atol=1e-9)


def test_sampled_trajectory_approximates_a_curve_and_validates():
    from tractor_trailer_ros.core.planner import FigureEight, sample_reference, SampledTrajectory
    ref = FigureEight()
    knots = sample_reference(ref, 20.0)
    for t in np.linspace(0.0, ref.duration, 41):
        np.testing.assert_allclose(knots.sample(t).z, ref.sample(t).z, atol=1e-8)
        np.testing.assert_allclose(knots.sample(t).dddz, ref.sample(t).dddz, atol=1e-4)
    z = np.zeros((3, 2))
    with pytest.raises(ValueError, match='increasing'):
        SampledTrajectory(np.array([0.0, 1.0, 1.0]), z, z, z)
    with pytest.raises(ValueError, match='finite'):
        SampledTrajectory(np.array([0.0, 1.0, np.nan]), z, z, z)


def test_sampled_route_starts_and_stops_without_a_jerk_spike():
    """
    Knots at rest carry the acceleration the plan leaves rest with (at a cusp, both sides').

    Not the 0 of the plan held at rest: the quintic of the first period then swung through
    +-600 m/s^3 (a flat law's first step saw it).
    """
    from tractor_trailer_ros.core.planner import sample_reference
    from tractor_trailer_ros.core.routes import parse_route, plan_route, RouteLimits
    limits = RouteLimits(0.5, 1.0, 1.0, 1.0, 2.0, 1.2)
    route = plan_route(parse_route({'segments': [
        {'direction': 'forward', 'waypoints': [[0, 0], [3, 0], [5, 1]]},
        {'direction': 'reverse', 'waypoints': [[5, 1], [3, 0]]}]})[1], limits)
    knots = sample_reference(route, 100.0)
    jerk = max(np.hypot(*route.sample(t).dddz) for t in np.linspace(0.0, route.duration, 5001))
    for t in np.concatenate([np.linspace(0.0, 0.02, 41),
                             np.linspace(route.duration - 0.02, route.duration, 41)]):
        assert np.hypot(*knots.sample(float(t)).dddz) < 10.0 * jerk + 1e-6, t
    start = route.sample(1e-9).ddz
    assert np.hypot(*start) > 0.03 and np.allclose(knots.sample(0.0).ddz, start)
    cusp = int(np.argmin(np.abs(knots.times - route.offsets[1])))
    sides = [route.sample(route.offsets[1] + e).ddz for e in (-1e-6, 1e-6)]
    assert np.allclose(knots.ddz[cusp], np.mean(sides, axis=0), atol=1e-6)
