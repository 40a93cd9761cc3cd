"""The receding-horizon law: its model, its bound ratio, exactness, fallback and asynchrony."""

import dataclasses
import math
import shutil
import threading

import numpy as np
import pytest

from tractor_trailer_ros.core.controllers import ControllerConfig, make_controller, MpcController
from tractor_trailer_ros.core.controllers.mpc import MAX_AGE_PERIODS, settings_of
from tractor_trailer_ros.core.metrics import tracking_errors
from tractor_trailer_ros.core.model import rk4_step
from tractor_trailer_ros.core.mpc_problem import cache_dir, MpcProblem
from tractor_trailer_ros.core.ocp import solve_tracking_ocp
from tractor_trailer_ros.core.plant import PlantConfig
from tractor_trailer_ros.core.scenarios import make_scenario
from tractor_trailer_ros.core.simulation import simulate

LIMITS = {'accel_limit': 1.0, 'angular_accel_limit': 2.0}


def _j(law, q0, **kw) -> float:
    r = simulate(law, q0, t_end=law.reference.duration, **kw)
    return tracking_errors(r.series())['position']['integral_sq']


def test_the_solution_is_the_command_sequence_it_sends_and_keeps_the_rate_limits():
    """Replayed with the package's RK4 per period, the held commands reach the solved nodes."""
    sc = make_scenario('paper', 0.5)
    cfg = ControllerConfig(controller='mpc', **LIMITS)
    s = settings_of(cfg)
    problem = MpcProblem(s)
    zr = np.array([sc.reference.sample(float(t)).z for t in problem.reference_times(0.0)])
    sol = problem.solve(0.0, np.zeros(6), zr)
    assert sol.success, sol.status
    q = np.zeros(4)
    u_prev = np.zeros(2)
    for j in range(s.exact_intervals * s.holds):
        u = sol.command(j * cfg.dt, cfg.dt)
        assert abs(u[0] - u_prev[0]) <= cfg.accel_limit * cfg.dt + 1e-9
        assert abs(u[1] - u_prev[1]) <= cfg.angular_accel_limit * cfg.dt + 1e-9
        q = rk4_step(q, u, 0.5, cfg.dt)
        u_prev = u
        if (j + 1) % s.holds == 0:
            k = (j + 1) // s.holds
            np.testing.assert_allclose(q, sol.X[k, :4], atol=1e-9)
            np.testing.assert_allclose(u, sol.X[k, 4:6], atol=1e-9)
    beta = sol.X[1:, 2] - sol.X[1:, 3]
    assert np.all(np.abs(beta) <= cfg.hitch_limit + 1e-6)
    assert np.all(np.abs(sol.X[:, 4]) <= cfg.v_max + 1e-9)
    assert np.all(np.abs(sol.X[:, 5]) <= cfg.omega_max + 1e-9)


def test_with_drive_limits_it_comes_within_1_10_of_the_drive_limited_bound():
    """Paper scenario from q(0) = 0, d = 0.5 m, 1 m/s^2 and 2 rad/s^2: J <= 1.10 J*_acc."""
    sc = make_scenario('paper', 0.5)
    cfg = ControllerConfig(controller='mpc', **LIMITS)
    j_acc = solve_tracking_ocp(sc.reference, sc.q0, cfg, beta_max=cfg.hitch_limit).J
    law = make_controller(cfg, sc.reference)
    j = _j(law, sc.q0, plant=PlantConfig(**LIMITS))
    assert j <= 1.10 * j_acc, (j, j_acc)
    assert law.stats['failed'] == 0 and law.stats['fallback_steps'] == 0


@pytest.mark.slow
def test_without_drive_limits_it_comes_within_1_10_of_the_bound():
    """The same without the rate limits, against J* (|phi - theta| <= 90 deg, as the bound)."""
    sc = make_scenario('paper', 0.5)
    cfg = ControllerConfig(controller='mpc')
    j_star = solve_tracking_ocp(sc.reference, sc.q0, cfg, max_iter=300, tol=1e-8).J
    j = _j(make_controller(cfg, sc.reference), sc.q0)
    assert j <= 1.10 * j_star, (j, j_star)


def test_a_consistent_start_stays_exact():
    """paper-consistent: position RMS <= 0.1 mm."""
    sc = make_scenario('paper-consistent', 0.5)
    law = make_controller(ControllerConfig(controller='mpc'), sc.reference)
    r = simulate(law, sc.q0)
    assert tracking_errors(r.series())['position']['rms'] < 1e-4


def _failing_from_2_to_3_s(moved=None):
    """Return (scenario, the mpc law) on paper whose solves fail 2-3 s (x0 ``moved`` else)."""
    sc = make_scenario('paper', 0.5)
    law = make_controller(ControllerConfig(controller='mpc'), sc.reference)
    real = law.problem.solve

    def flaky(t0, x0, zr, warm=None):
        if 2.0 <= t0 < 3.0:
            raise RuntimeError('injected solver failure')
        return real(t0, x0 if moved is None else moved(t0, x0), zr, warm)

    law.problem.solve = flaky
    return sc, law


def test_a_failing_solver_keeps_the_last_solution_then_the_flat_tracker_drives_then_mpc_again():
    """Solves fail for 1 s from t = 2 s: the law says so, falls back, and comes back."""
    sc, law = _failing_from_2_to_3_s()
    r = simulate(law, sc.q0)  # (no supervisor: the law's notes stay queued)
    text = ' | '.join(line for _, line in law.take_notes())
    assert 'injected solver failure' in text and 'keeping the last good solution' in text
    assert 'the flat tracker drives' in text and 'the mpc law drives' in text
    assert law.stats['failed'] >= 10 and law.stats['fallback_steps'] > 0
    held = MAX_AGE_PERIODS * law.config.mpc_period
    assert law.stats['fallback_steps'] <= round((1.0 - held) / law.config.dt) + 10
    assert np.all(np.isfinite(r.q)) and np.all(np.isfinite(r.v))
    assert tracking_errors(r.series())['position']['rms'] < 0.5


def test_after_the_fallback_a_solution_for_where_the_vehicle_was_does_not_take_over():
    """Solves fail 2-3 s; then for 0.5 s they come for a vehicle 0.3 rad off: flat drives on."""
    def off(t0, x0):  # (as one solved from a state the flat tracker drove away from)
        x0 = np.array(x0, dtype=float)
        x0[3] += 0.3 if 3.0 <= t0 < 3.5 else 0.0
        return x0

    sc, law = _failing_from_2_to_3_s(off)
    handed_back = []
    command = law.command

    def watched(q, sample):
        was = law.using_fallback
        cmd = command(q, sample)
        if was and not law.using_fallback:
            handed_back.append(sample.t)
        return cmd

    law.command = watched
    r = simulate(law, sc.q0)
    assert law.stats['handbacks_refused'] > 0
    assert handed_back and min(handed_back) >= 3.5  # (not to the solutions 0.3 rad off)
    assert np.all(np.isfinite(r.q)) and tracking_errors(r.series())['position']['rms'] < 0.5


def _started_asynchronous():
    """Return (scenario, config, law): an asynchronous mpc law prepared and reset at 0."""
    sc = make_scenario('paper', 0.5)
    cfg = ControllerConfig(controller='mpc')
    law = MpcController(cfg, sc.reference, asynchronous=True)
    law.prepare(0.0, sc.q0)
    law.reset(0.0, sc.q0)
    return sc, cfg, law


def test_asynchronous_solves_never_block_the_step():
    """A solve that hangs: steps return at once (late counted), the result is taken later."""
    sc, cfg, law = _started_asynchronous()
    gate, started, finished = threading.Event(), threading.Event(), threading.Event()
    real = law.problem.solve

    def slow(t0, x0, zr, warm=None):
        started.set()
        assert gate.wait(30.0)
        try:
            return real(t0, x0, zr, warm)
        finally:
            finished.set()

    law.problem.solve = slow
    q = sc.q0.copy()
    cmds = []
    for k in range(30):  # 0.3 s: the hanging solve was asked for at t = 0.05 s
        t = k * cfg.dt
        cmds.append(law.step(t, q, sc.reference.sample(t)))
        q = rk4_step(q, np.array([cmds[-1].v, cmds[-1].omega]), 0.5, cfg.dt)
    assert started.wait(30.0) and not finished.is_set()
    assert law.stats['late'] >= 4 and law.stats['solves'] == 1  # only the prepared one
    assert all(math.isfinite(c.v) for c in cmds) and any(c.v != 0.0 for c in cmds)
    gate.set()
    assert finished.wait(30.0) and law.worker.idle.wait(30.0)
    t = 30 * cfg.dt
    law.step(t, q, sc.reference.sample(t))
    assert law.stats['solves'] == 2
    assert law.solution.t0 == pytest.approx(0.05)


def test_the_drive_lag_is_in_the_model_and_the_realistic_plant_reaches_the_goal():
    """With drive_lag the stage state has the wheels' speeds; realistic seed 3 reaches its goal."""
    from tractor_trailer_ros.config_file import load_layers, preset_files
    from tractor_trailer_ros.core.goal import GoalConfig
    files = preset_files('realistic')
    ctl = load_layers(files, 'flatness_controller')
    cfg = ControllerConfig.from_params(ctl, controller='mpc')
    assert cfg.drive_lag > 0.0 and settings_of(cfg).nx == 8
    sc = make_scenario('offset', 0.5)
    plant = PlantConfig.from_params(load_layers(files, 'plant_simulator'), noise_seed=3)
    law = make_controller(cfg, sc.reference)
    r = simulate(law, sc.q0, plant=plant, goal=GoalConfig(tolerance=0.05),
                 filter_time_constant=ctl['filter_time_constant'])
    assert r.outcome.goal_reached and not r.outcome.jackknifed, r.outcome
    assert law.stats['failed'] == 0


def test_a_solver_that_cannot_be_built_leaves_the_flat_tracker_driving(monkeypatch):
    """E.g. a CasADi without Fatrop: one note, the flat fallback, finite commands."""
    from tractor_trailer_ros.core.controllers import mpc as law_module

    def broken(settings):
        raise RuntimeError('Plugin fatrop is not available')

    monkeypatch.setattr(law_module.POOL, 'acquire', broken)
    sc = make_scenario('paper-consistent', 0.5)
    law = make_controller(ControllerConfig(controller='mpc'), sc.reference)
    r = simulate(law, sc.q0)
    lines = [line for _, line in law.take_notes()]
    assert any('Plugin fatrop is not available' in line for line in lines)
    assert law.stats['fallback_steps'] > 900
    assert tracking_errors(r.series())['position']['rms'] < 1e-4


def test_limits_change_at_run_time_in_place_and_the_vehicle_model_rebuilds():
    """omega_max (a bound) is taken by the same problem; hitch_length builds a new one."""
    import dataclasses
    sc = make_scenario('paper', 0.5)
    cfg = ControllerConfig(controller='mpc')
    law = make_controller(cfg, sc.reference)
    first = law.problem
    q = sc.q0.copy()
    for k in range(50):
        t = k * cfg.dt
        c = law.step(t, q, sc.reference.sample(t))
        q = rk4_step(q, np.array([c.v, c.omega]), 0.5, cfg.dt)
    law.reconfigure(dataclasses.replace(cfg, omega_max=0.4))
    assert law.problem is first and law.settings.omega_max == 0.4
    for k in range(50, 120):
        t = k * cfg.dt
        c = law.step(t, q, sc.reference.sample(t))
        q = rk4_step(q, np.array([c.v, c.omega]), 0.5, cfg.dt)
        assert abs(c.omega) <= 0.4 + 1e-9
    assert np.all(np.abs(law.solution.X[:, 5]) <= 0.4 + 1e-6)  # the plan itself, not a clamp
    law.reconfigure(dataclasses.replace(cfg, omega_max=0.4, hitch_length=0.6))
    assert law.problem is not first and law.settings.hitch_length == 0.6
    lines = [line for _, line in law.take_notes()]
    assert 'mpc: new limits taken by the problem' in lines
    assert 'mpc: problem rebuilt for the new vehicle or drive model' in lines
    t = 120 * cfg.dt
    assert math.isfinite(law.step(t, q, sc.reference.sample(t)).v)
    assert law.solution is not None and law.solution.t0 == pytest.approx(t)


def test_the_pool_hands_a_built_problem_out_for_other_limits_with_their_bounds():
    """A goal approach's tighter hitch limit takes the warm problem: no build mid-run."""
    from tractor_trailer_ros.core.controllers.mpc import _Pool
    pool = _Pool()
    cfg = ControllerConfig(controller='mpc')
    built = pool.acquire(settings_of(cfg))
    pool.release(built)
    tight = settings_of(dataclasses.replace(cfg, hitch_limit=0.5, v_max=1.0))
    again = pool.acquire(tight)
    assert again is built and again.settings == tight
    assert again._ubg.max() == pytest.approx(tight.hitch_limit)
    pool.release(again)
    other = pool.acquire(settings_of(dataclasses.replace(cfg, hitch_length=0.6)))
    assert other is not built  # (the vehicle: a problem of its own)


def test_unprepared_and_asynchronous_the_flat_tracker_bridges_the_first_solve():
    """A plan that came after its start: INFO (not a fault), flat until the first solution."""
    sc = make_scenario('paper', 0.5)
    cfg = ControllerConfig(controller='mpc')
    law = MpcController(cfg, sc.reference, asynchronous=True)
    law.reset(0.0, sc.q0)
    first = law.step(0.0, sc.q0, sc.reference.sample(0.0))
    assert math.isfinite(first.v) and law.using_fallback
    notes = law.take_notes()
    assert notes == [(False, 'mpc: the first solve is running; the flat tracker drives '
                      'meanwhile')]
    assert law.worker.idle.wait(30.0)  # the first solve done
    law.step(cfg.dt, sc.q0, sc.reference.sample(cfg.dt))
    assert not law.using_fallback and law.stats['solves'] == 1
    assert law.take_notes() == [(False, 'mpc: solving again, the mpc law drives')]


def test_the_hitch_stays_within_hitch_limit_at_every_plant_step_not_only_at_the_nodes():
    """The paper scenario from rest on the ideal plant: main reached 85.6 deg (limit 85)."""
    from tractor_trailer_ros.apps.simulate import run_scenario
    from tractor_trailer_ros.config_file import preset_files
    r = run_scenario('paper', preset_files('ideal'), True, 'mpc')
    assert r['goal_reached'] and r['max_hitch_angle'] <= ControllerConfig().hitch_limit


def test_solves_too_slow_for_mpc_period_leave_flat_driving_until_they_recover():
    """Asynchronous only: a median solve over 2 mpc periods hands over; under 1.5 back."""
    import dataclasses
    sc, cfg, law = _started_asynchronous()
    law.worker.stop()  # (no real solve comes meanwhile: the results are given below)
    good = law.solution

    def solved(seconds):
        law._accept(dataclasses.replace(good, solve_time=seconds))

    def step():
        before = law.stats['fallback_steps']
        law.step(0.0, sc.q0, sc.reference.sample(0.0))
        return law.stats['fallback_steps'] > before

    assert not step()  # (the prepared solution drives)
    for _ in range(5):
        solved(4.0 * cfg.mpc_period)
    assert law.slow and step()
    lines = [line for warn, line in law.take_notes() if warn]
    assert any('median of the last 5' in line and 'flat tracker drives' in line
               for line in lines)
    for _ in range(2):
        solved(0.1 * cfg.mpc_period)
    assert law.slow and step()  # (the median of the last 5 is still slow)
    solved(0.1 * cfg.mpc_period)
    assert not law.slow and not step()
    assert law.diagnostics()['mpc_too_slow'] == 'false'
    sync = MpcController(cfg, sc.reference)
    sync.prepare(0.0, sc.q0)
    for _ in range(5):
        sync._accept(dataclasses.replace(sync.solution, solve_time=1.0))
    assert not sync.slow  # (lock-step or the core: wall time is not the plan's)


@pytest.mark.skipif(shutil.which('gcc') is None, reason='mpc_jit compiles with gcc')
def test_a_compiled_problem_is_cached_and_solves_as_the_interpreted_one(tmp_path, monkeypatch):
    """mpc_jit: the first build compiles and caches; the second loads it; the same solution."""
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path))
    monkeypatch.chdir(tmp_path)  # (nothing of the build is left in the working directory)
    sc = make_scenario('paper', 0.5)
    cfg = ControllerConfig(controller='mpc', mpc_horizon=0.2, **LIMITS)
    plain = MpcProblem(settings_of(cfg))
    compiled = MpcProblem(settings_of(dataclasses.replace(cfg, mpc_jit=True)))
    files = list(cache_dir().glob('*.casadi'))
    assert len(files) == 1 and cache_dir().is_relative_to(tmp_path)
    assert [p.name for p in tmp_path.iterdir()] == [cache_dir().relative_to(tmp_path).parts[0]]
    stamp = files[0].stat().st_mtime_ns
    again = MpcProblem(settings_of(dataclasses.replace(cfg, mpc_jit=True)))
    assert files[0].stat().st_mtime_ns == stamp  # (loaded, not built again)
    # (nor of the load: CasADi's loader left an empty jit_tmp*.c there each time)
    assert [p.name for p in tmp_path.iterdir()] == [cache_dir().relative_to(tmp_path).parts[0]]
    zr = np.array([sc.reference.sample(float(t)).z for t in plain.reference_times(0.0)])
    a, b, c = (p.solve(0.0, np.zeros(6), zr) for p in (plain, compiled, again))
    assert a.success and b.success and c.success
    np.testing.assert_allclose(b.X, a.X, atol=1e-9)
    np.testing.assert_allclose(c.X, a.X, atol=1e-9)
