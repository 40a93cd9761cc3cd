"""The real-tractor plant: each effect does what its parameter says; defaults are model (1)."""

import math

import numpy as np
import pytest

from tractor_trailer_ros.core.controllers import ControllerConfig, make_controller
from tractor_trailer_ros.core.estimation import StateEstimator, TRACTOR, TRAILER
from tractor_trailer_ros.core.goal import GoalConfig
from tractor_trailer_ros.core.model import rk4_step
from tractor_trailer_ros.core.plant import Drive, Plant, PlantConfig
from tractor_trailer_ros.core.scenarios import make_scenario
from tractor_trailer_ros.core.simulation import simulate

D = 0.5
DT = 1e-3


def _drive_step(cfg, command=(2.0, 1.0), seconds=3.0):
    plant = Plant(np.zeros(4), D, cfg)
    v, w = [], []
    for _ in range(int(round(seconds / DT))):
        plant.advance(np.array(command), DT)
        v.append(plant.drive.actual[0])
        w.append(plant.drive.actual[1])
    return plant, np.array(v), np.array(w)


def test_defaults_are_model_1_exactly():
    plant = Plant(np.array([0.1, 0.2, 0.3, 0.2]), D)
    q = plant.q.copy()
    for _ in range(100):
        plant.advance(np.array([1.0, 0.3]), DT)
        q = rk4_step(q, np.array([1.0, 0.3]), D, DT)
    np.testing.assert_array_equal(plant.q, q)
    (m,) = plant.measure(0.1)
    assert m.trailer == tuple(q[[0, 1, 3]]) and m.stamp == 0.1


def test_n_substeps_in_one_call_are_n_calls_to_the_bit():
    """advance(u, h, n), the simulator's period in floats, = n advances of h."""
    cfg = PlantConfig(accel_limit=0.8, angular_accel_limit=1.5, drive_lag=0.1)
    one, many = Plant(np.array([0.1, 0.2, 0.3, 0.2]), D, cfg), Plant(
        np.array([0.1, 0.2, 0.3, 0.2]), D, cfg)
    for k in range(30):
        u = np.array([1.5 * math.sin(0.3 * k), math.cos(0.2 * k)])
        one.advance(u, DT, 10)
        for _ in range(10):
            many.advance(u, DT)
        np.testing.assert_array_equal(one.q, many.q)
        np.testing.assert_array_equal(one.drive.actual, many.drive.actual)
        np.testing.assert_array_equal(one.drive.limited, many.drive.limited)
    twin = one.drive.copy()
    assert twin.advance(2.0, 0.0, DT) == one.drive.advance(2.0, 0.0, DT)


def test_a_velocity_step_is_no_faster_than_the_acceleration_limits():
    _, v, w = _drive_step(PlantConfig(accel_limit=1.0, angular_accel_limit=2.0))
    assert np.diff(v).max() <= 1.0 * DT + 1e-12 and np.diff(w).max() <= 2.0 * DT + 1e-12
    assert v[-1] == pytest.approx(2.0) and w[-1] == pytest.approx(1.0)
    assert v[999] == pytest.approx(1.0, abs=2e-3)  # 1 s at 1 m/s^2
    assert w[249] == pytest.approx(0.5, abs=3e-3)  # 0.25 s at 2 rad/s^2


def test_the_lag_is_first_order_with_its_time_constant():
    _, v, _ = _drive_step(PlantConfig(drive_lag=0.05), seconds=0.5)
    assert v[49] == pytest.approx(2.0 * (1.0 - math.exp(-1.0)), rel=1e-3)  # at t = tau
    assert v[-1] == pytest.approx(2.0, rel=1e-4)


def test_noise_has_the_configured_spread_and_the_seed_reproduces_it():
    cfg = PlantConfig(odom_noise_xy=0.005, odom_noise_yaw=0.005, hitch_noise=0.002,
                      noise_seed=7)
    a, b = Plant(np.zeros(4), D, cfg), Plant(np.zeros(4), D, cfg)
    ms = [a.measure(0.01 * k)[0] for k in range(4000)]
    assert [m.trailer for m in ms[:10]] == [b.measure(0.01 * k)[0].trailer for k in range(10)]
    x = np.array([m.trailer[0] for m in ms])
    yaw = np.array([m.tractor[2] for m in ms])
    hitch = np.array([m.hitch for m in ms])
    assert x.std() == pytest.approx(0.005, rel=0.05)
    assert yaw.std() == pytest.approx(0.005, rel=0.05)
    assert hitch.std() == pytest.approx(0.002, rel=0.05)


def test_a_delayed_measurement_arrives_late_with_the_stamp_of_its_measurement():
    plant = Plant(np.zeros(4), D, PlantConfig(odom_delay=0.03))
    delivered = []
    for k in range(10):
        t = 0.01 * k
        for m in plant.measure(t):
            delivered.append((t, m.stamp))
        plant.advance(np.array([1.0, 0.0]), 0.01)
    assert delivered[0] == pytest.approx((0.03, 0.0))
    assert all(t - s == pytest.approx(0.03) for t, s in delivered)


def test_the_true_hitch_length_drives_the_plant():
    plant = Plant(np.array([0.0, 0.0, 0.5, 0.0]), D, PlantConfig(true_hitch_length=0.525))
    assert plant.d == 0.525
    plant.advance(np.array([1.0, 0.0]), DT)
    assert plant.q[3] == pytest.approx(rk4_step(np.array([0, 0, 0.5, 0.0]),
                                                np.array([1.0, 0.0]), 0.525, DT)[3])


def test_drive_state_and_rate_limit_helpers():
    d = Drive(1.0, 0.0, 0.0)
    d.reset(np.array([0.5, 0.0]))
    assert d.step(np.array([3.0, 1.0]), 0.1).tolist() == pytest.approx([0.6, 1.0])


@pytest.mark.parametrize('bad', [{'accel_limit': -1.0}, {'odom_delay': math.nan},
                                 {'noise_seed': 1.5}])
def test_bad_plant_parameters_are_refused_by_name(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        PlantConfig(**bad)


def test_the_estimator_compensates_the_delay_with_the_commands_sent():
    """A measurement 30 ms old, predicted with the commands of those 30 ms, is the state now."""
    plant = Plant(np.zeros(4), D, PlantConfig(odom_delay=0.03))
    est = StateEstimator(D)
    u = np.array([1.0, 0.5])
    for k in range(50):
        t = 0.01 * k
        for m in plant.measure(t):
            est.update(TRAILER, m.trailer, m.stamp)
            est.update(TRACTOR, m.tractor, m.stamp)
        est.applied(u[0], u[1], t)
        for _ in range(10):
            plant.advance(u, DT)
    t_now = 0.5
    plant.measure(t_now)
    np.testing.assert_allclose(est.state(t_now), plant.q, atol=1e-9)
    assert np.abs(est.measured()[0] - plant.q).max() > 0.01  # the raw measurement is old


def test_an_ideal_drive_skips_its_substeps_to_the_bit():
    """Drive.passthrough: the estimator's drive-only step equals the substep loop, bit for bit."""
    assert Drive().passthrough and not Drive(accel_limit=1e9).passthrough
    rng = np.random.default_rng(4)
    plant = Plant(np.zeros(4), D, PlantConfig(odom_delay=0.03))
    fast, loop = StateEstimator(D), StateEstimator(D, drive=Drive(1e9, 1e9))  # (1e9: exact)
    for k in range(80):
        t = 0.01 * k
        u = rng.uniform(-1.0, 1.0, 2)
        for m in plant.measure(t):
            for est in (fast, loop):
                est.update(TRACTOR, m.tractor, m.stamp)
                est.update(TRAILER, m.trailer, m.stamp)
        for est in (fast, loop):  # two commands a period: one changes inside each span
            est.applied(u[0], u[1], t)
            est.applied(-u[1], u[0], t + 0.005)
        plant.advance(u, DT, 10)
        assert fast.drive.actual.tolist() == loop.drive.actual.tolist()
        q_fast, q_loop = fast.state(t + 0.004), loop.state(t + 0.004)
        assert (q_fast is None and q_loop is None) or q_fast.tolist() == q_loop.tolist()


LAWS = ('paper', 'flat')


@pytest.mark.parametrize('law', LAWS)
def test_every_command_respects_the_drive_limits(law):
    cfg = ControllerConfig(controller=law, accel_limit=1.0, angular_accel_limit=2.0,
                           flat_poles=(-2.0,) * 3, paper_poles=(-2.0,) * 2)
    sc = make_scenario('paper', D)
    ctl = make_controller(cfg, sc.reference)
    ctl.reset(0.0, sc.q0)
    plant = Plant(sc.q0, D, PlantConfig(accel_limit=1.0, angular_accel_limit=2.0))
    u = []
    for k in range(1000):
        t = k * cfg.dt
        cmd = ctl.step(t, plant.q, sc.reference.sample(t))
        u.append((cmd.v, cmd.omega))
        for _ in range(10):
            plant.advance(np.array([cmd.v, cmd.omega]), DT)
    du = np.abs(np.diff(np.array([(0.0, 0.0)] + u), axis=0))
    assert du[:, 0].max() <= 1.0 * cfg.dt + 1e-12
    assert du[:, 1].max() <= 2.0 * cfg.dt + 1e-12


@pytest.mark.parametrize('law', LAWS)
def test_reversing_never_takes_the_hitch_past_its_limit_from_a_bad_start(law):
    """The reverse guard: backing up with the hitch at 60 deg, |phi - theta| stays bounded."""
    sc = make_scenario('reverse', D)
    q0 = sc.q0.copy()
    q0[2] += math.radians(60.0)
    cfg = ControllerConfig(controller=law, flat_poles=(-2.0,) * 3, paper_poles=(-2.0,) * 2)
    r = simulate(make_controller(cfg, sc.reference), q0, goal=GoalConfig(tolerance=0.0))
    beta = np.abs(r.q[:, 2] - r.q[:, 3])
    assert beta.max() <= cfg.hitch_limit + math.radians(1.0)
    assert not r.outcome.jackknifed


@pytest.mark.parametrize('scenario', ['paper', 'offset', 'figure-eight', 'reverse'])
def test_realistic_preset_reaches_every_goal(scenario):
    """One seed per scenario here; bench/robustness.py runs 20 of each and both laws."""
    from tractor_trailer_ros.apps.simulate import run_scenario
    from tractor_trailer_ros.config_file import preset_files
    r = run_scenario(scenario, preset_files('realistic'), True, 'flat', seed=1)
    assert r['goal_reached'] and r['goal_error'] <= 0.05
    assert not r['jackknifed'] and r['non_finite_commands'] == 0
    assert r['max_hitch_angle'] < ControllerConfig().hitch_limit


@pytest.mark.parametrize('reverse', [False, True])
def test_a_trailer_at_rest_beside_its_goal_backs_off_and_drives_in(reverse):
    """At rest 49 mm beside the goal, 20 mm short of it (53 mm off; tolerance 50 mm)."""
    from tractor_trailer_ros.core.goal import GoalApproach, REACHED
    from tractor_trailer_ros.core.planner import CubicSCurve
    from tractor_trailer_ros.core.plant import Plant
    plan = CubicSCurve((0.0, 0.0), (-4.0, 0.0) if reverse else (4.0, 0.0), 8.0, reverse)
    cfg = ControllerConfig(hitch_length=D, flat_poles=(-2.0,) * 3, accel_limit=1.0,
                           angular_accel_limit=2.0, v_eps=0.3, low_speed_fade=True)  # realistic
    goal = GoalConfig(tolerance=0.05)
    approach = GoalApproach(plan, cfg, goal, make_controller)
    short = 0.02 if reverse else -0.02  # the trailer faces +x in both plans
    plant = Plant(np.array([plan.goal[0] + short, 0.049, 0.0, 0.0]), D)
    assert approach.distance(plant.q) > goal.tolerance
    t = plan.duration
    while approach.phase == 'approaching' and t < plan.duration + goal.timeout + 1.0:
        cmd, _ = approach.step(t, plant.q.copy())
        plant.advance(np.zeros(2) if cmd is None else np.array([cmd.v, cmd.omega]), cfg.dt)
        t += cfg.dt
    assert approach.phase == REACHED, approach.reason
    assert approach.distance(plant.q) <= goal.tolerance
    assert approach.segments >= 2  # a back-off (forward plan) or pull-forward (reverse), then in


def test_a_train_at_rest_beside_its_goal_is_driven_in_by_the_mpc_law():
    """Two carts 60 mm beside the goal on a laggy drive (the stress preset's): in within 5 cm."""
    from tractor_trailer_ros.core.goal import GoalApproach, REACHED
    from tractor_trailer_ros.core.planner import CubicSCurve
    drive = {'accel_limit': 0.5, 'angular_accel_limit': 1.0, 'drive_lag': 0.15}
    cfg = ControllerConfig(controller='flat', hitch_lengths=(0.5, 0.5), train_pole=-0.7,
                           v_eps=0.3, low_speed_fade=True, **drive)
    plan = CubicSCurve((0.0, 0.0), (4.0, 0.0), 8.0, False)
    goal = GoalConfig(tolerance=0.05)
    approach = GoalApproach(plan, cfg, goal, make_controller)
    plant = Plant(np.array([plan.goal[0] - 0.02, 0.06, 0.0, 0.0, 0.0]), D, PlantConfig(**drive),
                  cfg.train)
    t, laws = plan.duration, set()
    while approach.phase == 'approaching' and t < plan.duration + goal.timeout + 1.0:
        cmd, _ = approach.step(t, plant.q.copy())
        laws.add(approach.segment.name if approach.segment is not None else None)
        plant.advance(np.zeros(2) if cmd is None else np.array([cmd.v, cmd.omega]), cfg.dt)
        t += cfg.dt
    # (the flat train law's slow poles left it 64 mm off after two back-offs: 8 segments)
    assert approach.phase == REACHED, approach.reason
    assert approach.distance(plant.q) <= goal.tolerance and laws - {None} == {'mpc'}


def test_sensor_imperfections_rate_bias_and_wheel_scale():
    """odom_rate: a measurement only every 1/rate s; heading_bias on theta; speed_scale."""
    cfg = PlantConfig(odom_rate=20.0, heading_bias=0.02, speed_scale=1.01)
    assert not cfg.ideal and PlantConfig().ideal
    plant = Plant(np.zeros(4), 0.5, cfg)
    got = [len(plant.measure(k * 0.01)) for k in range(20)]
    assert got == [1, 0, 0, 0, 0] * 4  # 20 Hz of a 100 Hz loop
    m = Plant(np.array([0.0, 0.0, 0.3, 0.3]), 0.5, cfg).measure(0.0)[0]
    assert m.trailer[2] == pytest.approx(0.3 + 0.02) and m.tractor[2] == pytest.approx(0.3)
    plant.advance(np.array([1.0, 0.0]), 1e-3, 1000)  # 1 s at 1 m/s, straight
    assert plant.q[0] == pytest.approx(1.01, abs=1e-9)
    assert plant.drive.actual[0] == pytest.approx(1.0)  # (what the wheels report)


def test_the_observer_corrects_with_a_consistent_set_of_inputs():
    """A new trailer pose waits for the tractor heading of its time (not the one held)."""
    est = StateEstimator(0.5, filter_time_constant=0.05)
    est.update(TRAILER, (0.0, 0.0, 0.0), 0.0)
    est.update(TRACTOR, (0.5, 0.0, 0.0), 0.0)
    est.update(TRAILER, (0.1, 0.0, 0.2), 0.05)
    assert est.estimate_time == 0.0  # (the tractor's heading of 0.05 s has not come yet)
    est.update(TRACTOR, (0.6, 0.0, 0.3), 0.05)
    assert est.estimate_time == 0.05


def test_backing_up_on_20_hz_odometry_reaches_the_goal(tmp_path):
    """Seed 0 jackknifed (90 deg) when a held tractor heading met each new trailer pose."""
    from tractor_trailer_ros.apps.simulate import run_scenario
    from tractor_trailer_ros.config_file import preset_files
    f = tmp_path / 'rate.yaml'
    f.write_text('/**/plant_simulator:\n  ros__parameters:\n    odom_rate: 20.0\n')
    r = run_scenario('reverse', preset_files('realistic') + [str(f)], True, 'flat', 0)
    assert r['goal_reached'] and not r['jackknifed'] and r['max_hitch_angle'] < 0.2


@pytest.mark.parametrize('pose_source,heading_source', [
    ('trailer_odom', 'tractor_odom'), ('trailer_odom', 'joint_states'),
    ('tractor_and_hitch', 'tractor_odom')])
@pytest.mark.parametrize('offsets', [(), (0.2, 0.1)])
def test_a_trains_estimate_from_what_its_plant_reports_is_its_state(pose_source, heading_source,
                                                                    offsets):
    """Every input combination gives the train's q back (issue #26), and predicts with it."""
    from tractor_trailer_ros.core.estimation import HITCH, StateEstimator, TRACTOR, TRAILER
    from tractor_trailer_ros.core.train import Train
    train = Train((0.5, 0.6), offsets)
    q = np.array([1.0, 2.0, 0.9, 0.5, 0.2])  # (beta_1 = 0.4, beta_2 = 0.3 rad)
    plant = Plant(q, 0.6, PlantConfig(), train)
    plant.advance(np.array([0.8, 0.3]), 0.001, 200)  # (moving: the drive's state is not rest)
    m = plant.true_measurement(0.2)
    assert len(m.hitches) == 2 and m.hitch == m.hitches[0]
    est = StateEstimator(0.6, pose_source, heading_source, predict_latency=True, train=train)
    assert HITCH in est.required
    for name, values in ((TRAILER, m.trailer), (TRACTOR, m.tractor), (HITCH, m.hitches)):
        est.update(name, values, 0.2)
    np.testing.assert_allclose(est.state(0.2), plant.q, atol=1e-12)
    # 50 ms later, under the command in force: the train's model, not model (1)'s
    est.applied(0.8, 0.3, 0.2)
    later = est.state(0.25)
    plant.advance(np.array([0.8, 0.3]), 0.001, 50)
    np.testing.assert_allclose(later, plant.q, atol=1e-6)
