"""Model (1), eq. (3)'s R and its inverse, with the paper's printed rows (erratum 2)."""

import math

import numpy as np
import pytest

from tractor_trailer_ros.core.model import (
    dynamics, hitch_angle, integrate, r_inverse, r_matrix, rk4_step, wrap_angle)
from tractor_trailer_ros.core.paper_fidelity import paper_printed_rows

RNG = np.random.default_rng(20261213)
STATES = [(RNG.uniform(-3, 3), RNG.uniform(-3, 3), RNG.uniform(-3, 3), 0.0) for _ in range(6)]
STATES = [(x, y, th + RNG.uniform(-1.3, 1.3), th) for x, y, th, _ in
          [(x, y, p, 0) for x, y, p, _ in STATES]]
D = 0.7
FD_TOL = 1e-7


@pytest.mark.parametrize('q', STATES)
def test_r_is_the_time_derivative_of_the_model(q):
    """R(phi, theta) [v', v theta', v phi'] equals d/dt of [x', y', theta'] along the motion."""
    q = np.array(q)
    v, v_dot, omega = 0.8, -0.3, 0.4
    qdot = dynamics(q, np.array([v, omega]), D)
    h = 1e-6
    f_plus = dynamics(q + h * qdot, np.array([v + h * v_dot, omega]), D)[[0, 1, 3]]
    f_minus = dynamics(q - h * qdot, np.array([v - h * v_dot, omega]), D)[[0, 1, 3]]
    fd = (f_plus - f_minus) / (2 * h)
    rhs = r_matrix(q[2], q[3], D) @ np.array([v_dot, v * qdot[3], v * omega])
    np.testing.assert_allclose(rhs, fd, atol=FD_TOL)


@pytest.mark.parametrize('q', STATES)
def test_corrected_inverse_and_determinant(q):
    phi, theta = q[2], q[3]
    r = r_matrix(phi, theta, D)
    np.testing.assert_allclose(r_inverse(phi, theta, D) @ r, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(math.cos(phi - theta) / D, rel=1e-12)


@pytest.mark.parametrize('q', STATES)
def test_erratum2_rows_in_trig_sum_form_and_what_the_paper_printed(q):
    """The errata's trig-sum rows equal the simplified inverse; the printed rows do not."""
    phi, theta = q[2], q[3]
    b = phi - theta
    c, s = math.cos, math.sin
    row1 = [(2 * c(theta) + c(2 * phi - 3 * theta) + c(2 * phi - theta)) / (4 * c(b)),
            (2 * s(theta) - s(2 * phi - 3 * theta) + s(2 * phi - theta)) / (4 * c(b)),
            D * s(b)]
    row3 = [-(4 * s(theta) + s(2 * phi - 3 * theta) + s(2 * phi - theta)) / (4 * c(b)),
            (4 * c(theta) - c(2 * phi - 3 * theta) + c(2 * phi - theta)) / (4 * c(b)),
            D * c(b)]
    inv = r_inverse(phi, theta, D)
    np.testing.assert_allclose(inv[0], row1, atol=1e-12)
    np.testing.assert_allclose(inv[2], row3, atol=1e-12)
    lam1, lam2 = paper_printed_rows(phi, theta, D)
    # The paper drops the 1/4, flips lambda_2's first sign, prints d tan(b) as third entries.
    np.testing.assert_allclose(lam1[:2], 4 * inv[0, :2], atol=1e-12)
    np.testing.assert_allclose(lam2[0], -4 * inv[2, 0], atol=1e-12)
    np.testing.assert_allclose(lam2[1], 4 * inv[2, 1], atol=1e-12)
    assert lam1[2] == pytest.approx(D * math.tan(b)) == pytest.approx(lam2[2])
    assert not np.allclose(lam1, inv[0]) and not np.allclose(lam2, inv[2])


def test_wrap_and_hitch_angle_range():
    for a in np.linspace(-10, 10, 101):
        w = wrap_angle(a)
        assert -math.pi < w <= math.pi
        assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-12)
    assert wrap_angle(-math.pi) == math.pi
    assert hitch_angle(3.0, -3.0) == pytest.approx(6.0 - 2 * math.pi)


def test_rk4_is_fourth_order():
    q0 = np.array([0.0, 0.0, 0.5, 0.0])
    u = np.array([1.0, 0.3])
    exact = integrate(q0, u, D, 1e-4, 10000)
    errs = [np.abs(integrate(q0, u, D, 1.0 / n, n) - exact).max() for n in (20, 40)]
    assert errs[0] / errs[1] == pytest.approx(16.0, rel=0.15)


def test_rk4_step_is_classical_rk4_of_dynamics_to_the_bit():
    """The scalar step (rk4_scalar) repeats dynamics' operations on floats, in their order."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        q, u, dt = rng.uniform(-3, 3, 4), rng.uniform(-2, 2, 2), float(rng.uniform(1e-4, 0.1))
        k1 = dynamics(q, u, D)
        k2 = dynamics(q + 0.5 * dt * k1, u, D)
        k3 = dynamics(q + 0.5 * dt * k2, u, D)
        k4 = dynamics(q + dt * k3, u, D)
        arrays = q + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        np.testing.assert_array_equal(rk4_step(q, u, D, dt), arrays)


def test_straight_motion_when_aligned():
    q = rk4_step(np.array([1.0, 2.0, 0.3, 0.3]), np.array([2.0, 0.0]), D, 0.5)
    np.testing.assert_allclose(q, [1.0 + math.cos(0.3), 2.0 + math.sin(0.3), 0.3, 0.3],
                               atol=1e-12)
