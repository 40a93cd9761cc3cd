"""Flat maps both ways, and the open-loop replay of the flat feedforward."""

import math

import numpy as np
import pytest

from tractor_trailer_ros.core.flatness import flat_to_state, state_to_flat
from tractor_trailer_ros.core.planner import CubicSCurve, FigureEight, paper_reference
from tractor_trailer_ros.core.simulation import replay_feedforward

ROUND_TRIP_TOL = 1e-9
REPLAY_TOL = 1e-6
RNG = np.random.default_rng(7)


def _random_case(reverse):
    theta = RNG.uniform(-math.pi, math.pi)
    beta = RNG.uniform(-1.2, 1.2)
    v_k = RNG.uniform(0.2, 2.0) * (-1 if reverse else 1)
    return (np.array([RNG.uniform(-5, 5), RNG.uniform(-5, 5), theta + beta, theta]), v_k,
            RNG.uniform(-1, 1), RNG.uniform(-1, 1), RNG.uniform(-1, 1))


@pytest.mark.parametrize('reverse', [False, True])
@pytest.mark.parametrize('seed', range(8))
def test_state_to_flat_to_state_round_trip(reverse, seed):
    q, v_k, a, j, omega = _random_case(reverse)
    d = 0.5 + 0.1 * seed
    flat = state_to_flat(q, v_k, a, j, omega, d)
    st = flat_to_state(*flat, d, reverse=reverse)
    got = [st.x, st.y, st.phi, st.theta, st.v_trailer, st.accel, st.jerk, st.omega]
    want = [q[0], q[1], q[2], q[3], v_k, a, j, omega]
    # headings compared modulo 2 pi
    got[2] = want[2] + math.remainder(got[2] - want[2], 2 * math.pi)
    got[3] = want[3] + math.remainder(got[3] - want[3], 2 * math.pi)
    np.testing.assert_allclose(got, want, atol=ROUND_TRIP_TOL)
    assert st.v == pytest.approx(v_k / math.cos(q[2] - q[3]), abs=ROUND_TRIP_TOL)


@pytest.mark.parametrize('t', [2.0, 7.7, 12.0, 22.0, 29.0])
def test_flat_to_state_to_flat_round_trip_on_figure_eight(t):
    ref = FigureEight()
    s = ref.sample(t)
    st = ref.state(t, 0.6)
    z, dz, ddz, dddz = state_to_flat(st.q, st.v_trailer, st.accel, st.jerk, st.omega, 0.6)
    for got, want in ((z, s.z), (dz, s.dz), (ddz, s.ddz), (dddz, s.dddz)):
        np.testing.assert_allclose(got, want, atol=ROUND_TRIP_TOL)
    assert abs(st.curvature) > 0.05  # the curvature channel really is exercised


def test_rest_needs_a_heading():
    with pytest.raises(ValueError, match='heading'):
        flat_to_state(np.zeros(2), np.zeros(2), np.ones(2), np.zeros(2), 0.5)


@pytest.mark.parametrize('reference', [paper_reference(), FigureEight(),
                                       CubicSCurve((1, 1), (-2, 0), 8.0, reverse=True)],
                         ids=['paper', 'figure-eight', 'reverse'])
@pytest.mark.parametrize('d', [0.5, 1.0])
def test_open_loop_feedforward_replay_reproduces_the_reference(reference, d):
    q0 = reference.state(0.0, d).q
    t, q = replay_feedforward(reference, d, q0, reference.duration)
    z = np.array([reference.sample(tt).z for tt in t])
    assert np.abs(q[:, :2] - z).max() < REPLAY_TOL


def test_reverse_heading_is_opposite_to_motion():
    ref = CubicSCurve((0, 0), (-3, 0), 5.0, reverse=True)
    st = ref.state(2.5, 0.5)
    assert st.v_trailer < 0 and st.v < 0
    assert math.cos(st.theta) == pytest.approx(1.0)  # facing +x while moving towards -x
