"""The N-trailer train: its model, and the flat inverse of an on-axle train replayed open loop."""

import math

import numpy as np
import pytest

from tractor_trailer_ros.core import model
from tractor_trailer_ros.core.flatness import flat_to_state
from tractor_trailer_ros.core.train import (atan2_jet, axles, dynamics, flat_inverse,
                                            headings_from_joints, hitch_angles, Jet, rk4_step,
                                            Train)

# the last axle's path: a polynomial (every derivative exact), moving from t = 0
CX = [0.2, 1.0, 0.05, 0.004, -0.0003, 0.00001]  # x(t) = sum CX[k] t^k (m)
CY = [0.1, 0.0, 0.3, -0.04, 0.0012, 0.0]


_DERIVS = {}


def _poly_derivatives(coef, t, order):
    key = (tuple(coef), order)
    if key not in _DERIVS:
        p = np.polynomial.Polynomial(coef)
        _DERIVS[key] = [p.deriv(k).coef[::-1] if k else p.coef[::-1] for k in range(order + 1)]
    return [float(np.polyval(c, t)) for c in _DERIVS[key]]


def _z(t, order, sign=1.0):
    """[x, y] and derivatives at t; ``sign`` -1 runs the path backwards in time."""
    xs = _poly_derivatives(CX, sign * t, order)
    ys = _poly_derivatives(CY, sign * t, order)
    return [[x * sign ** k, y * sign ** k] for k, (x, y) in enumerate(zip(xs, ys))]


def test_one_on_axle_trailer_is_model_1():
    train = Train((0.5,))
    q = np.array([1.0, 2.0, 0.7, 0.2])
    u = np.array([0.8, -0.3])
    assert np.allclose(dynamics(q, u, train), model.dynamics(q, u, 0.5), atol=1e-15)
    z = _z(1.3, 3)
    q_flat, u_flat = flat_inverse(z, train)
    st = flat_to_state(*map(np.array, z), 0.5)
    assert np.allclose(q_flat, [st.x, st.y, st.phi, st.theta], atol=1e-12)
    assert np.allclose(u_flat, [st.v, st.omega], atol=1e-12)


def test_jets_differentiate_as_calculus_does():
    t = Jet.of_derivatives([0.7, 1.3, -0.4, 0.9, 0.2])  # f(t) and four derivatives
    s, c = t.sincos()
    # d/dt sin f = cos f f'; d2/dt2 = -sin f f'^2 + cos f f''
    f, f1, f2 = 0.7, 1.3, -0.4
    assert s.derivative().value == pytest.approx(math.cos(f) * f1)
    assert 2.0 * s.c[2] == pytest.approx(-math.sin(f) * f1 ** 2 + math.cos(f) * f2)
    assert (s * s + c * c).c == pytest.approx([1.0, 0.0, 0.0, 0.0, 0.0], abs=1e-12)
    r = (t * t).sqrt()
    assert r.c == pytest.approx(t.c)
    assert ((t / (t + 2.0)) * (t + 2.0)).c == pytest.approx(t.c)
    x, y = Jet.of_derivatives([1.0, 0.2, 0.1]), Jet.of_derivatives([1.0, -0.3, 0.05])
    a = atan2_jet(y, x)
    assert a.value == pytest.approx(math.pi / 4)
    assert a.derivative().value == pytest.approx((1.0 * -0.3 - 1.0 * 0.2) / 2.0)


@pytest.mark.parametrize('lengths,reverse,seconds', [
    ((0.5, 0.5), False, 3.0), ((0.6, 0.4, 0.5), False, 3.0),
    ((0.5, 0.5), True, 1.5), ((0.6, 0.4, 0.5), True, 1.5)])
def test_the_flat_inverse_replayed_open_loop_stays_within_a_micrometre(
        lengths, reverse, seconds):
    """
    RK4 at 1 ms on the flat inverse's (v, omega): the last axle on z to 1e-6 m.

    Backing up, the train is open-loop unstable (each joint diverges at about |v| / d): an
    integration error of 1e-12 m grows e-fold every 0.3 s, so that replay is shorter.
    """
    train = Train(lengths)
    order = train.n + 2
    sign = -1.0 if reverse else 1.0
    dt = 1e-3
    steps = int(round(seconds / dt))
    q, u1 = flat_inverse(_z(0.0, order, sign), train, reverse)
    worst = 0.0
    betas = []
    for k in range(steps):
        t = k * dt
        # (the input at the step's start, middle and end, as RK4 samples it)
        u0 = u1
        um = flat_inverse(_z(t + 0.5 * dt, order, sign), train, reverse)[1]
        u1 = flat_inverse(_z(t + dt, order, sign), train, reverse)[1]
        k1 = dynamics(q, u0, train)
        k2 = dynamics(q + 0.5 * dt * k1, um, train)
        k3 = dynamics(q + 0.5 * dt * k2, um, train)
        k4 = dynamics(q + dt * k3, u1, train)
        q = q + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        zt = _z(t + dt, 0, sign)[0]
        worst = max(worst, math.hypot(q[0] - zt[0], q[1] - zt[1]))
        betas.append(np.abs(hitch_angles(q)).max())
    assert worst <= 1e-6
    assert max(betas) > 0.05  # (the train did bend)
    q_end, _ = flat_inverse(_z(steps * dt, order, sign), train, reverse)
    assert np.allclose(q, q_end, atol=1e-6)  # every heading too


def test_axles_chain_from_the_last_trailer_to_the_tractor():
    train = Train((0.5, 0.4), (0.0, 0.1))
    q = [0.0, 0.0, 0.3, 0.2, 0.1]
    pts = axles(q, train)
    assert np.allclose(pts[-1], [0.0, 0.0])
    hitch = pts[2] + 0.4 * np.array([math.cos(0.1), math.sin(0.1)])
    assert np.allclose(pts[1], hitch + 0.1 * np.array([math.cos(0.2), math.sin(0.2)]))
    assert np.allclose(pts[0], pts[1] + 0.5 * np.array([math.cos(0.2), math.sin(0.2)]))


def test_an_off_axle_hitch_moves_the_trailer_as_its_hitch_point_drags_it():
    """The trailer turns at (v sin b - a omega cos b) / d, a = 0.2 m behind the axle."""
    train = Train((0.5,), (0.2,))
    q = np.array([0.0, 0.0, 0.4, 0.1])
    u = np.array([1.0, 0.5])
    b = 0.3
    assert dynamics(q, u, train)[3] == pytest.approx((math.sin(b) - 0.2 * 0.5 * math.cos(b))
                                                     / 0.5)
    q1 = rk4_step(q, u, train, 1e-3)

    # the hitch point H = P - a e(phi) moves as the trailer's K + d e(theta) does
    def hitch(qq):
        p = axles(qq, train)[0]
        return p - 0.2 * np.array([math.cos(qq[2]), math.sin(qq[2])])

    def k_plus_d(qq):
        return np.array(qq[:2]) + 0.5 * np.array([math.cos(qq[3]), math.sin(qq[3])])
    assert np.allclose(hitch(q1), k_plus_d(q1), atol=1e-12)
    with pytest.raises(ValueError, match='not flat'):
        flat_inverse(_z(0.0, 3), train)


@pytest.mark.parametrize('lengths,offsets,match', [
    ((), (), '1 to 5'), ((0.5,) * 6, (), '1 to 5'), ((0.5, -1.0), (), 'finite number > 0'),
    ((0.5, 0.5), (0.0,), 'need 2 hitch offsets'), ((0.5,), (-0.1,), '>= 0'),
    ((0.5, 0.5), (0.0, 0.6), 'shorter than trailer 1')])
def test_a_train_that_cannot_be_is_refused_in_one_line(lengths, offsets, match):
    with pytest.raises(ValueError, match=match):
        Train(lengths, offsets)


def test_headings_from_joints_are_the_inverse_of_hitch_angles():
    betas = [0.3, -1.2, 2.9]
    headings = headings_from_joints(3.0, betas)
    assert headings[0] == 3.0 and len(headings) == 4
    assert np.allclose(hitch_angles([0.0, 0.0, *headings]), betas)
