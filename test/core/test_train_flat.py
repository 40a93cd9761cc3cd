"""The exact flat tracker of an on-axle tugger train (issue #26): N trailers, the last axle."""

import math

import numpy as np
import pytest

from tractor_trailer_ros.core.controllers import ControllerConfig
from tractor_trailer_ros.core.controllers.flat import FlatTracker
from tractor_trailer_ros.core.controllers.train_flat import TrainFlatTracker
from tractor_trailer_ros.core.model import rk4_step as rk4_single
from tractor_trailer_ros.core.planner import CubicSCurve, FigureEight, paper_reference
from tractor_trailer_ros.core.scenarios import make_scenario
from tractor_trailer_ros.core.train import flat_inverse, hitch_angles, rk4_step, Train


def _start(reference, train):
    """Return the train at rest on the reference's start, or on its flat inverse in motion."""
    r = reference.derivatives(0.0, train.n + 2)
    if math.hypot(*r[1]) < 1e-6:
        h = reference.rest_heading(0.0)
        return np.array([r[0][0], r[0][1]] + [h] * (train.n + 1))
    return flat_inverse(r, train, reference.reverse)[0]


def _run(train, reference, t_end, offset=None, **cfg):
    """Track from the start (plus ``offset``): the last axle's errors (m), the largest |beta|."""
    cfg = {'train_pole': -2.0, **cfg}  # (the law's own tests: the ideal loop's poles)
    config = ControllerConfig(controller='flat', hitch_length=train.hitch_lengths[-1], **cfg)
    law = TrainFlatTracker(config, train, reference)
    q = _start(reference, train) + (0.0 if offset is None else np.asarray(offset))
    law.reset(0.0, q)
    errors, beta = [], 0.0
    for k in range(int(round(t_end / config.dt))):
        cmd = law.step(k * config.dt, q)
        for _ in range(10):  # (the plant at 1 ms, the command held for the period)
            q = rk4_step(q, (cmd.v, cmd.omega), train, config.dt / 10)
        z = reference.sample((k + 1) * config.dt).z
        errors.append(math.hypot(q[0] - z[0], q[1] - z[1]))
        beta = max(beta, float(np.abs(hitch_angles(q)).max()))
    return np.array(errors), beta


def _rms(e):
    return float(np.sqrt(np.mean(e ** 2)))


def test_two_trailers_on_the_papers_s_curve_from_a_consistent_start():
    """The issue's target: position RMS <= 0.1 mm with two on-axle trailers (d = 0.5 m)."""
    scenario = make_scenario('paper-consistent', 0.5)
    errors, _ = _run(Train((0.5, 0.5)), scenario.reference, scenario.reference.duration)
    assert _rms(errors) <= 1e-4


@pytest.mark.parametrize('n', [2, 3])
def test_trains_track_a_figure_eight_in_motion_and_converge_from_an_offset(n):
    """Curvature throughout (omega up to 10 rad/s here: the law, not the limit, is tested)."""
    train = Train((0.5,) * n)
    errors, _ = _run(train, FigureEight(), 12.0, omega_max=10.0)
    assert _rms(errors) < 1e-3
    offset = [0.1, -0.1] + [0.0] * (n + 1)
    errors, _ = _run(train, FigureEight(), 12.0, offset=offset, omega_max=10.0)
    assert errors[0] > 0.1 and errors[-500:].max() < 2e-3


@pytest.mark.parametrize('n', [1, 2, 3])
def test_trains_back_along_a_line_exactly(n):
    """Backing up, open-loop unstable: from a consistent start the law holds every trailer."""
    reference = CubicSCurve((0.0, 0.0), (-4.0, -1.0), 12.0, reverse=True)
    errors, beta = _run(Train((0.5,) * n), reference, 12.0)
    assert _rms(errors) < 1e-6 and beta < 1e-3


def test_one_trailer_tracks_as_the_flat_law_does():
    """N = 1 is model (1): on the figure-eight both laws stay within 0.6 mm of the plan."""
    reference, config = FigureEight(), ControllerConfig(controller='flat', omega_max=10.0)
    errors, _ = _run(Train((0.5,)), reference, 10.0, omega_max=10.0)
    law = FlatTracker(config, reference)
    q = reference.state(0.0, 0.5).q
    law.reset(0.0, q)
    single = []
    for k in range(1000):
        cmd = law.step(k * config.dt, q, reference.sample(k * config.dt))
        for _ in range(10):
            q = rk4_single(q, np.array([cmd.v, cmd.omega]), 0.5, config.dt / 10)
        z = reference.sample((k + 1) * config.dt).z
        single.append(math.hypot(q[0] - z[0], q[1] - z[1]))
    assert errors.max() < 6e-4 and max(single) < 6e-4


def test_a_clamp_at_zero_on_a_forward_plan_does_not_freeze_the_train():
    """The anti-windup stops only the direction the clamp held (as flat's)."""
    train = Train((0.5, 0.5))
    reference = paper_reference()
    config = ControllerConfig(controller='flat', hitch_length=0.5)
    law = TrainFlatTracker(config, train, reference)
    q = _start(reference, train)
    law.reset(0.0, q)
    law.xi = np.array([0.02, -0.5, 0.0])  # (v_N, v_N', v_N'': decelerating at rest)
    speeds = []
    for k in range(300):
        cmd = law.step(k * config.dt, q)
        speeds.append(cmd.v)
        q = rk4_step(q, (cmd.v, cmd.omega), train, config.dt)
    assert min(speeds) >= 0.0 and max(speeds[:150]) > 0.05


def test_off_axle_trains_and_wrong_poles_are_refused_by_name():
    with pytest.raises(ValueError, match='mpc'):
        TrainFlatTracker(ControllerConfig(), Train((0.5,), (0.2,)), paper_reference())
    with pytest.raises(ValueError, match='4 poles'):
        TrainFlatTracker(ControllerConfig(), Train((0.5, 0.5)), paper_reference(), [-2.0] * 3)


def test_the_first_joint_stays_within_hitch_limit_where_the_plan_asks_for_more():
    """The figure-eight needs 49 deg at joint 1 of two carts; hitch_limit 0.5 rad holds it."""
    _, beta_free = _run(Train((0.5, 0.5)), FigureEight(), 12.0, omega_max=10.0)
    assert beta_free > 0.6
    train = Train((0.5, 0.5))
    law = TrainFlatTracker(ControllerConfig(controller='flat', omega_max=10.0, hitch_limit=0.5),
                           train, FigureEight())
    q = _start(FigureEight(), train)
    law.reset(0.0, q)
    worst = 0.0
    for k in range(1200):
        cmd = law.step(k * 0.01, q)
        for _ in range(10):
            q = rk4_step(q, (cmd.v, cmd.omega), train, 1e-3)
            worst = max(worst, abs(float(hitch_angles(q)[0])))
    assert worst <= 0.5 + 1e-3


@pytest.mark.parametrize('n', [2, 3])
def test_every_joint_stays_within_hitch_limit_where_the_plan_would_fold_it(n):
    """The figure-eight folds the joints to 50 deg; at a 40 deg limit the law holds them."""
    train = Train((0.5,) * n)
    _, free = _run(train, FigureEight(), 12.0, omega_max=10.0)
    assert math.degrees(free) > 45.0  # (the plan needs more than the limit below)
    _, held = _run(train, FigureEight(), 12.0, omega_max=10.0, accel_limit=1.0,
                   hitch_limit=math.radians(40.0))
    assert math.degrees(held) <= 40.1


def test_joint_rates_per_speed_are_the_models_and_the_speed_guard_acts_only_outwards():
    from tractor_trailer_ros.core.controllers.train_flat import joint_rates_per_speed
    from tractor_trailer_ros.core.controllers.train_flat import limit_speed_for_joints
    train = Train((0.5, 0.7, 0.6))
    q = np.array([0.0, 0.0, 0.3, 0.1, -0.2, 0.25])
    v, h = 0.8, 1e-6
    moved = rk4_step(q, (v, 0.0), train, h)  # (omega 0: joint 1 moves too, not tested)
    numeric = (hitch_angles(moved) - hitch_angles(q))[1:] / h
    assert np.allclose(joint_rates_per_speed(hitch_angles(q), train) * v, numeric, atol=1e-5)
    cfg = ControllerConfig(hitch_length=0.6, hitch_limit=0.5, accel_limit=1.0)
    beta = hitch_angles(q)
    g = joint_rates_per_speed(beta, train)
    assert limit_speed_for_joints(0.8, beta, train, cfg) == (0.8, False)  # (far from 0.5)
    assert g[0] != 0.0
    near = np.array(beta)
    near[1] = 0.499  # joint 2 just inside the limit: reversing folds it, driving on not
    g_near = joint_rates_per_speed(near, train)[0]
    assert -0.8 * g_near * near[1] > 0.0
    v_held, held = limit_speed_for_joints(-0.8, near, train, cfg)
    assert held and -0.8 < v_held <= 0.0
    travel = abs(v_held * g_near) * (abs(v_held) / (2 * cfg.accel_limit) + cfg.dt / 2)
    assert travel <= 0.001 + 1e-9  # (the braking travel fits the room to the limit)
    assert limit_speed_for_joints(0.8, near, train, cfg) == (0.8, False)  # (straightens it)


@pytest.mark.parametrize('n', [1, 2, 3])
def test_backing_from_an_offset_at_rest_never_folds_a_joint_past_hitch_limit(n):
    """Reversing pushes joint 1 out at |v| sin(beta_1) / d_1: past omega_max, v is held."""
    reference = CubicSCurve((0.0, 0.0), (-4.0, -1.0), 12.0, reverse=True)
    _, beta = _run(Train((0.5,) * n), reference, 12.0, offset=[0.05, -0.1] + [0.0] * (n + 1),
                   accel_limit=1.0, angular_accel_limit=2.0)
    assert math.degrees(beta) <= 85.0 + 0.1  # (it folded to 91-93 deg unguarded)


@pytest.mark.parametrize('lengths', [(0.5,), (0.5, 0.5), (0.5, 0.4, 0.3),
                                     (0.7, 0.3, 0.5, 0.4, 0.6)])
def test_omegas_gain_in_closed_form_is_what_one_more_series_measures(lengths):
    """dz^(N+2)/domega = v_N prod v_i / (d_i cos^2 beta_i) n(theta_N): the law's one series."""
    from tractor_trailer_ros.core.controllers.train_flat import omega_gain, train_series
    train, rng = Train(lengths), np.random.default_rng(len(lengths))
    top = train.n + 2
    for _ in range(20):
        q = np.concatenate([[0.1, -0.2], rng.uniform(-0.4, 0.4, train.n + 1)])
        xi = rng.uniform(-1.0, 1.0, train.n + 1)
        z0, z1 = (np.array([math.factorial(top) * s.c[top]
                            for s in train_series(q, xi, 0.0, w, train)]) for w in (0.0, 1.0))
        normal = np.array([-math.sin(q[-1]), math.cos(q[-1])])
        np.testing.assert_allclose(z1 - z0, omega_gain(q, xi[0], train) * normal,
                                   rtol=1e-7, atol=1e-12)


def test_a_late_step_advances_the_speed_chain_over_the_missed_time_in_one_call():
    """catch_up(h): the chain's exact Taylor step with the last mu, as h / dt steps of it."""
    from tractor_trailer_ros.core.controllers.train_flat import _advanced
    cfg = ControllerConfig(controller='flat', hitch_lengths=(0.5, 0.5))
    law = TrainFlatTracker(cfg, cfg.train, paper_reference())
    law.xi, law._mu = np.array([1.0, 0.3, -0.2]), 0.4
    stepped = law.xi.copy()
    for _ in range(3):
        stepped = _advanced(stepped, 0.4, cfg.dt)
    law.catch_up(3 * cfg.dt)
    np.testing.assert_allclose(law.xi, stepped, atol=1e-15)
    assert law._late == pytest.approx(3 * cfg.dt)


@pytest.mark.parametrize('offsets', [(0.0, 0.0), (0.2, 0.1)])
def test_the_float_rk4_of_a_train_is_the_models_rates_stepped(offsets):
    """rk4_step on floats: the same numbers as classical RK4 on ``rates`` (bit for bit)."""
    from tractor_trailer_ros.core.train import rates
    train, q, u, h = Train((0.5, 0.4), offsets), [0.3, -0.1, 0.4, 0.1, -0.3], (1.2, -0.5), 0.01
    k1 = rates(q, u, train)
    k2 = rates([a + 0.5 * h * b for a, b in zip(q, k1)], u, train)
    k3 = rates([a + 0.5 * h * b for a, b in zip(q, k2)], u, train)
    k4 = rates([a + h * b for a, b in zip(q, k3)], u, train)
    want = [a + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
            for a, b1, b2, b3, b4 in zip(q, k1, k2, k3, k4)]
    assert list(rk4_step(np.array(q), u, train, h)) == want
