"""Closed-loop tracking: convergence, limits, reverse, errata 3-4, bad parameters."""

import math

import numpy as np
import pytest

from tractor_trailer_ros.core.controllers import (
    ControllerConfig, make_controller, reference_heading_rates)
from tractor_trailer_ros.core.metrics import tracking_errors
from tractor_trailer_ros.core.paper_fidelity import PrintedRowsPaperController
from tractor_trailer_ros.core.planner import CubicSCurve, FigureEight
from tractor_trailer_ros.core.scenarios import make_scenario
from tractor_trailer_ros.core.simulation import simulate

EXACT_TOL = 1e-3   # m, position RMS from a consistent start
CONTROLLERS = ['paper', 'flat']


def _run(controller, scenario, d=0.5, t_end=None, **kw):
    s = make_scenario(scenario, d)
    cfg = ControllerConfig(controller=controller, hitch_length=d, **kw)
    r = simulate(make_controller(cfg, s.reference), s.q0, t_end)
    return cfg, r, tracking_errors(r.series())


@pytest.mark.parametrize('controller', CONTROLLERS)
@pytest.mark.parametrize('scenario', ['paper-consistent', 'figure-eight', 'reverse'])
def test_exact_tracking_from_a_consistent_start(controller, scenario):
    _, _, e = _run(controller, scenario)
    assert e['position']['rms'] < EXACT_TOL


@pytest.mark.parametrize('controller', CONTROLLERS)
def test_converges_from_an_offset_start(controller):
    _, r, _ = _run(controller, 'offset')
    err = np.hypot(r.q[:, 0] - r.ref_z[:, 0], r.q[:, 1] - r.ref_z[:, 1])
    assert err[0] > 0.2
    assert err[-1] < 1e-3
    assert err[-2000:].max() < 0.01


def test_flat_tracker_stabilises_reverse_from_an_offset():
    """
    Backing up is open-loop unstable (jackknife); the exact tracker must hold the trailer.

    At 0.47 m/s in reverse with |omega| <= 1 rad/s the default poles (-6) saturate omega into a
    jackknife from this offset; poles at -2 stay within the limits (README: reverse driving).
    """
    ref = CubicSCurve((0, 0), (-3, -1), 10.0, reverse=True)
    cfg = ControllerConfig(controller='flat', flat_poles=(-2.0, -2.0, -2.0))
    q0 = ref.state(0.0, cfg.hitch_length).q + np.array([0.05, -0.05, 0.0, 0.0])
    r = simulate(make_controller(cfg, ref), q0)
    err = np.hypot(r.q[:, 0] - r.ref_z[:, 0], r.q[:, 1] - r.ref_z[:, 1])
    assert err[-1] < 2e-3
    assert r.v.min() < -0.3 and np.mean(r.v > 0.01) < 0.01   # it really drove backwards
    assert np.abs(r.q[:, 2] - r.q[:, 3]).max() < cfg.hitch_limit


@pytest.mark.parametrize('controller', CONTROLLERS)
@pytest.mark.parametrize('scenario', ['paper', 'offset'])
def test_limits_hold_at_every_step(controller, scenario):
    cfg, r, _ = _run(controller, scenario, d=0.5)
    assert np.abs(r.omega).max() <= cfg.omega_max + 1e-12
    assert np.abs(r.v).max() <= cfg.v_max + 1e-12
    assert np.all(np.isfinite(r.q))
    assert r.saturated.any()  # the q(0) = 0 start does saturate omega


def test_omega_limit_is_a_parameter():
    cfg, r, _ = _run('paper', 'paper', omega_max=0.5)
    assert np.abs(r.omega).max() == pytest.approx(0.5)


def test_erratum4_printed_rows_do_not_track():
    """With lambda_1, lambda_2 as printed the loop diverges by metres even from a good start."""
    s = make_scenario('paper-consistent', 0.5)
    ctl = PrintedRowsPaperController(ControllerConfig(controller='paper'), s.reference)
    printed = tracking_errors(simulate(ctl, s.q0).series())
    _, _, corrected = _run('paper', 'paper-consistent')
    assert printed['position']['max'] > 1.0
    assert corrected['position']['max'] < EXACT_TOL


def test_erratum3_theta_rate_numerator():
    """theta_r' = (x' y'' - x'' y') / |z'|^2 matches d/dt atan2; the printed numerator is 0."""
    ref = FigureEight()
    h = 1e-6
    for t in (1.0, 4.0, 9.0):
        s = ref.sample(t)
        fd = (math.atan2(*ref.sample(t + h).dz[::-1]) - math.atan2(*ref.sample(t - h).dz[::-1]))
        th_dot, th_ddot = reference_heading_rates(s)
        assert th_dot == pytest.approx(fd / (2 * h), rel=1e-6)
        printed = s.dz[1] * s.dz[0] - s.ddz[0] * s.dz[1]
        correct = s.dz[0] * s.ddz[1] - s.ddz[0] * s.dz[1]
        assert not math.isclose(printed, correct, rel_tol=1e-3)
        rate_p = reference_heading_rates(ref.sample(t + h))[0]
        rate_m = reference_heading_rates(ref.sample(t - h))[0]
        assert th_ddot == pytest.approx((rate_p - rate_m) / (2 * h), rel=1e-5)


@pytest.mark.parametrize('name,value', [
    ('hitch_length', 0.0), ('hitch_length', -0.5), ('omega_max', 0.0), ('omega_max', -1.0),
    ('control_rate', 0.0), ('v_max', float('nan')), ('v_eps', 0.0),
    ('paper_poles', (-40.0, 0.0)), ('paper_poles', (-40.0, 3.0)), ('flat_poles', (-1, -2, 1)),
    ('flat_poles', (-1, -2)), ('hitch_limit', 2.0), ('controller', 'pid'),
])
def test_invalid_parameters_name_the_parameter(name, value):
    with pytest.raises(ValueError, match=name):
        ControllerConfig(**{name: value})


def test_finished_reference_gives_zero_command():
    s = make_scenario('paper-consistent', 0.5)
    ctl = make_controller(ControllerConfig(), s.reference)
    ctl.reset(0.0, s.q0)
    cmd = ctl.step(11.0, s.reference.state(10.0, 0.5).q, s.reference.sample(11.0))
    assert (cmd.v, cmd.omega) == (0.0, 0.0) and cmd.finished


def test_control_rate_must_divide_the_plant_step():
    s = make_scenario('paper', 0.5)
    with pytest.raises(ValueError, match='control_rate'):
        simulate(make_controller(ControllerConfig(control_rate=30.0), s.reference), s.q0)


@pytest.mark.parametrize('reverse', [False, True])
def test_flat_recovers_from_a_clamp_at_zero_with_its_speed_state_decelerating(reverse):
    """
    A clamp at v = 0 (v would take the plan's other sign) must not freeze the law.

    The state a first step into a reference's jerk spike left (seen on the server: v_K small
    in the plan's sense, a against it, under a drive lag): the old anti-windup stopped the jerk
    that recovers a, by the sign of v_K, and the tractor stood at v = 0 while the plan ran on.
    """
    from tractor_trailer_ros.core.model import rk4_step
    sign = -1.0 if reverse else 1.0
    ref = CubicSCurve((0, 0), (sign * 10.0, 0.5), 12.0, reverse=reverse)
    cfg = ControllerConfig(controller='flat', flat_poles=(-2.0, -2.0, -2.0), drive_lag=0.05,
                           accel_limit=1.0, angular_accel_limit=2.0, v_eps=0.3)
    law = make_controller(cfg, ref)
    q = ref.state(0.0, cfg.hitch_length).q
    law.reset(0.0, q)
    law.v_k, law.a = sign * 0.02, -sign * 0.44
    speeds = []
    for k in range(300):  # 3 s
        t = k * cfg.dt
        cmd = law.step(t, q, ref.sample(t))
        speeds.append(sign * cmd.v)
        q = rk4_step(q, np.array([cmd.v, cmd.omega]), cfg.hitch_length, cfg.dt)
    assert min(speeds) >= 0.0  # never the plan's other sign
    assert max(speeds[:100]) > 0.05  # moving within the first second
    err = math.hypot(q[0] - ref.sample(3.0).z[0], q[1] - ref.sample(3.0).z[1])
    assert err < 0.05
