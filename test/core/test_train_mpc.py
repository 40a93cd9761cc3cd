"""The receding-horizon law of a tugger train (issue #26): its problem, its bound ratio, faults."""

import math

import numpy as np
import pytest

from tractor_trailer_ros.core import model
from tractor_trailer_ros.core.controllers import ControllerConfig
from tractor_trailer_ros.core.controllers.mpc import MAX_AGE_PERIODS, settings_of
from tractor_trailer_ros.core.controllers.train_mpc import train_settings, TrainMpcTracker
from tractor_trailer_ros.core.drive import Drive
from tractor_trailer_ros.core.mpc_problem import MpcProblem
from tractor_trailer_ros.core.ocp import solve_tracking_ocp
from tractor_trailer_ros.core.scenarios import make_scenario
from tractor_trailer_ros.core.train import rk4_step, simulate_train, start_state, Train

LIMITS = {'accel_limit': 1.0, 'angular_accel_limit': 2.0}
#: The vehicles of issue #26's table: two on-axle carts, one off-axle hitch.
VEHICLES = {'two-carts': Train((0.5, 0.5)), 'off-axle': Train((0.5,), (0.2,))}


@pytest.mark.parametrize('name', sorted(VEHICLES))
def test_the_solution_is_the_command_sequence_it_sends_for_any_train(name):
    """Replayed with the train's RK4 per period, the held commands reach the solved nodes."""
    train = VEHICLES[name]
    sc = make_scenario('paper', 0.5)
    cfg = ControllerConfig(controller='mpc', **LIMITS)
    s = train_settings(cfg, train)
    problem = MpcProblem(s)
    zr = np.array([sc.reference.sample(float(t)).z for t in problem.reference_times(0.0)])
    q = start_state(sc.q0, train)
    sol = problem.solve(0.0, np.concatenate([q, [0.0, 0.0]]), zr)
    assert sol.success, sol.status
    assert sol.X.shape == (s.intervals + 1, train.n + 5) and sol.nq == train.n + 3
    u_prev = np.zeros(2)
    for j in range(s.exact_intervals * s.holds):
        u = sol.command(j * cfg.dt, cfg.dt)
        assert abs(u[0] - u_prev[0]) <= cfg.accel_limit * cfg.dt + 1e-9
        assert abs(u[1] - u_prev[1]) <= cfg.angular_accel_limit * cfg.dt + 1e-9
        q = rk4_step(q, u, train, cfg.dt)
        u_prev = u
        if (j + 1) % s.holds == 0:
            k = (j + 1) // s.holds
            np.testing.assert_allclose(q, sol.X[k, :train.n + 3], atol=1e-9)
    headings = sol.X[1:, 2:train.n + 3]
    assert np.all(np.abs(headings[:, :-1] - headings[:, 1:]) <= s.hitch_limit + 1e-6)


def test_one_on_axle_trailer_as_a_train_is_the_problem_of_model_1():
    """The same solve, to 1e-9, from the train description and from hitch_length alone."""
    sc = make_scenario('paper', 0.5)
    cfg = ControllerConfig(controller='mpc', hitch_length=0.5, **LIMITS)
    plain, train = MpcProblem(settings_of(cfg)), MpcProblem(train_settings(cfg, Train((0.5,))))
    zr = np.array([sc.reference.sample(float(t)).z for t in plain.reference_times(0.0)])
    a, b = (p.solve(0.0, np.zeros(6), zr) for p in (plain, train))
    np.testing.assert_allclose(a.X, b.X, atol=1e-9)
    q, u = np.array([1.0, 2.0, 0.3, -0.2]), np.array([0.7, -0.4])
    np.testing.assert_allclose(rk4_step(q, u, Train((0.5,)), 0.01),
                               model.rk4_step(q, u, 0.5, 0.01), atol=1e-15)


@pytest.mark.slow
@pytest.mark.parametrize('name', sorted(VEHICLES))
def test_on_the_paper_scenario_it_comes_within_1_10_of_the_drive_limited_bound(name):
    """J <= 1.10 J*_acc, the bound solved here for the same train (every |beta_i| <= 85 deg)."""
    train = VEHICLES[name]
    sc = make_scenario('paper', 0.5)
    cfg = ControllerConfig(controller='mpc', hitch_length=0.5, **LIMITS)
    q0 = start_state(sc.q0, train)
    j_acc = solve_tracking_ocp(sc.reference, q0, cfg, beta_max=cfg.hitch_limit, train=train).J
    law = TrainMpcTracker(cfg, train, sc.reference)
    law.reset(0.0, q0)
    r = simulate_train(law, train, q0, sc.reference.duration, drive=Drive(**LIMITS))
    law.close()
    assert r['J'] <= 1.10 * j_acc, (r['J'], j_acc)
    assert law.stats['failed'] == 0 and law.stats['fallback_steps'] == 0
    assert np.abs(r['hitch']).max() <= cfg.hitch_limit
    assert r['error'][-1] < 0.01  # (the goal)


@pytest.mark.parametrize('name', sorted(VEHICLES))
def test_when_the_solves_fail_an_on_axle_train_falls_back_and_an_off_axle_one_brakes(name):
    """After MAX_AGE_PERIODS failed mpc periods: flat drives an on-axle train, off-axle stops."""
    train = VEHICLES[name]
    sc = make_scenario('paper', 0.5)
    # (the fallback's poles as in the ideal loop of the paper: -2)
    cfg = ControllerConfig(controller='mpc', hitch_length=0.5, train_pole=-2.0, **LIMITS)
    law = TrainMpcTracker(cfg, train, sc.reference)
    q0 = start_state(sc.q0, train)
    law.reset(0.0, q0)
    solve = law.problem.solve

    def failing(t0, *args, **kw):
        sol = solve(t0, *args, **kw)
        return sol if t0 < 3.0 else type(sol)(**{**sol.__dict__, 'success': False})

    law.problem.solve = failing
    try:
        r = simulate_train(law, train, q0, sc.reference.duration, drive=Drive(**LIMITS))
    finally:
        law.problem.solve = solve
        law.close()
    notes = [line for _, line in law.take_notes()]
    assert law.stats['failed'] > 0 and law.stats['fallback_steps'] > 0
    lost = 3.0 + MAX_AGE_PERIODS * cfg.mpc_period
    after = r['t'] > lost + 0.05
    assert np.abs(r['hitch']).max() <= cfg.hitch_limit
    if train.on_axle:
        assert any('the flat tracker drives' in n for n in notes), notes
        assert r['error'][-1] < 0.01 and np.abs(r['v'][after]).max() > 0.5  # (to the goal)
    else:
        assert any('braking' in n for n in notes), notes
        speeds = np.abs(r['v'][after])
        assert speeds[-1] == 0.0 and np.all(np.diff(speeds) <= 1e-12)  # (to rest, no restart)
        stop = r['t'][after][np.argmax(speeds == 0.0)]
        assert stop - lost <= 3.0 / LIMITS['accel_limit'] + 0.1  # (at the drive's limit)
    assert all(math.isfinite(v) for v in r['v'])


@pytest.mark.parametrize('name', sorted(VEHICLES))
def test_the_node_law_of_a_train_is_the_mpc_controller_with_the_trains_fallback(name):
    """make_controller: MpcController on the train's problem; without solves, its fallback."""
    from tractor_trailer_ros.core.controllers import make_controller, MpcController
    from tractor_trailer_ros.core.controllers.mpc import BrakeController
    train = VEHICLES[name]
    cfg = ControllerConfig(controller='mpc', hitch_lengths=train.hitch_lengths,
                           hitch_offsets=train.hitch_offsets, **LIMITS)
    sc = make_scenario('paper', 0.5)
    law = make_controller(cfg, sc.reference)
    assert isinstance(law, MpcController) and law.settings.train == train
    assert isinstance(law.fallback, BrakeController) == (not train.on_axle)
    q = start_state(sc.q0, train)
    law.problem = None  # (no solves: the fallback drives from the command in force)
    law.start_from((1.0, 0.5))
    law.reset(2.0, q)
    cmd = law.step(2.0, q, sc.reference.sample(2.0))
    if train.on_axle:  # (the exact flat law of the train: it moves)
        assert law.fallback.name == 'flat' and abs(cmd.v) > 0.0
    else:  # (braking at the drive's limits: one period's worth less)
        assert cmd.v == pytest.approx(1.0 - LIMITS['accel_limit'] * cfg.dt)
        assert cmd.omega == pytest.approx(0.5 - LIMITS['angular_accel_limit'] * cfg.dt)
    assert any(('braking' in n) != train.on_axle for _, n in law.take_notes())


@pytest.mark.parametrize('name', sorted(VEHICLES))
def test_slow_solves_hand_over_to_the_flat_law_but_never_to_braking(name):
    """A busy machine: an on-axle train's flat law drives; an off-axle one keeps its solutions."""
    from types import SimpleNamespace
    from tractor_trailer_ros.core.controllers import make_controller
    from tractor_trailer_ros.core.controllers.mpc import SLOW_ABOVE, SLOW_SOLVES
    train = VEHICLES[name]
    cfg = ControllerConfig(controller='mpc', hitch_lengths=train.hitch_lengths,
                           hitch_offsets=train.hitch_offsets, **LIMITS)
    law = make_controller(cfg, make_scenario('paper', 0.5).reference)
    law.asynchronous = True  # (the node's: slow solves are judged there)
    for _ in range(SLOW_SOLVES):  # (every solve past the slow mark)
        law._accept(SimpleNamespace(success=True, solve_time=1.5 * SLOW_ABOVE * cfg.mpc_period))
    assert law.slow == train.on_axle


def test_a_train_drives_in_its_plans_direction_and_from_beyond_it_comes_back_at_the_drives_rate():
    """On a forward plan v >= 0 at every node (an off-axle trailer backed at 2.5 m/s, #26)."""
    from tractor_trailer_ros.core.controllers import make_controller
    from tractor_trailer_ros.core.controllers.mpc import TRAIN_REVERSE_ALLOWANCE
    cfg = ControllerConfig(controller='mpc', hitch_lengths=(0.5,), hitch_offsets=(0.2,),
                           accel_limit=0.5, angular_accel_limit=1.0)
    sc = make_scenario('paper', 0.5)
    law = make_controller(cfg, sc.reference)
    p = law.problem
    zr = np.array([sc.reference.sample(float(t)).z for t in p.reference_times(0.0)])
    x0 = np.array(law._job(0.0, np.zeros(4))[1])
    x0[p.nq] = -1.0  # (backing at 1 m/s as the plan starts)
    sol = p.solve(0.0, x0, zr, None, p.direction_bounds(-1.0, 1.0, TRAIN_REVERSE_ALLOWANCE))
    v = sol.X[:, p.nq]
    assert sol.success and v[0] == pytest.approx(-1.0)
    ramp = -1.0 + cfg.accel_limit * p.settings.step * np.arange(len(v))
    assert np.all(v >= np.minimum(ramp, -TRAIN_REVERSE_ALLOWANCE) - 1e-7)
    assert v[-1] >= -1e-7  # (forward once the drive could have come back)
    lo, hi = p.direction_bounds(0.5, -1.0, 0.0)  # a reverse plan, from 0.5 m/s forward
    idx = np.arange(p.n + 1) * p._stride + p.nq
    assert hi[idx][0] == pytest.approx(0.5) and hi[idx][-1] == pytest.approx(0.0)
    assert np.array_equal(lo, p._lbw)


def test_an_off_axle_trailer_on_the_stress_preset_reaches_the_papers_goal(capsys):
    """The paper start, 71.6 deg off, with 0.15 s of lag: it jackknifed backing (10 of 10)."""
    import json
    from tractor_trailer_ros.apps.simulate import main
    assert main(['--scenario', 'paper', '--hitch-lengths', '0.5', '--hitch-offsets', '0.2',
                 '--plant', 'stress', '--seed', '0', '--json']) == 0
    r = json.loads(capsys.readouterr().out)
    assert r['controller'] == 'mpc' and not r['jackknifed'] and r['goal_reached'], r['status']
