"""The optimal-control lower bound and the 'optimal' controller built on it."""

import json
import math

import numpy as np
import pytest

from tractor_trailer_ros.apps.simulate import main as simulate_main
from tractor_trailer_ros.core import ocp
from tractor_trailer_ros.core.controllers import CommandReplay, ControllerConfig, make_controller
from tractor_trailer_ros.core.controllers import optimal
from tractor_trailer_ros.core.metrics import tracking_errors
from tractor_trailer_ros.core.paper_fidelity import PAPER_TABLE3
from tractor_trailer_ros.core.scenarios import make_scenario
from tractor_trailer_ros.core.simulation import simulate

RESTART_TOL = 0.01   # the bound must be stable under restarts to 1 %
REPLAY_TOL = 0.01


def _guess(name, sc, d):
    if name == 'rest':
        return None, None
    r = simulate(make_controller(ControllerConfig(controller=name, hitch_length=d),
                                 sc.reference), sc.q0)
    return np.stack([r.v[:-1:10], r.omega[:-1:10]], 1), r.q[::10]


@pytest.fixture(scope='module')
def bound_05():
    sc = make_scenario('paper', 0.5)
    cfg = ControllerConfig()
    runs = {n: ocp.solve_tracking_ocp(sc.reference, sc.q0, cfg, guess_u=gu, guess_x=gx)
            for n in ('flat', 'paper', 'rest') for gu, gx in [_guess(n, sc, 0.5)]}
    return sc, cfg, runs


def _simulate_json(capsys, *argv):
    assert simulate_main(list(argv) + ['--json']) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.slow
def test_bound_is_stable_under_restarts_and_replays_exactly(bound_05):
    sc, cfg, runs = bound_05
    js = [r.J for r in runs.values()]
    assert all(r.success for r in runs.values())
    assert (max(js) - min(js)) / min(js) < RESTART_TOL
    best = min(runs.values(), key=lambda r: r.J)
    assert np.abs(best.U[:, 1]).max() <= cfg.omega_max + 1e-7
    assert np.abs(best.U[:, 0]).max() <= cfg.v_max + 1e-7
    replay = simulate(CommandReplay(cfg, sc.reference, best.U), sc.q0)
    j_replay = tracking_errors(replay.series())['position']['integral_sq']
    assert abs(j_replay - best.J) / best.J < REPLAY_TOL


@pytest.mark.slow
def test_table3_is_below_the_physical_limit(bound_05):
    """Table 3's x and y RMS over 10 s imply a J far below what any admissible command reaches."""
    _, _, runs = bound_05
    j_table3 = (PAPER_TABLE3['x']['rms'] ** 2 + PAPER_TABLE3['y']['rms'] ** 2) * 10.0
    assert min(r.J for r in runs.values()) > 10 * j_table3


@pytest.mark.slow
def test_optimal_controller_within_1_25_of_the_bound(bound_05, capsys):
    _, _, runs = bound_05
    j_star = min(r.J for r in runs.values())
    r = _simulate_json(capsys, '--scenario', 'paper', '--controller', 'optimal')
    assert r['controller'] == 'optimal'
    assert r['errors']['position']['integral_sq'] <= 1.25 * j_star
    flat = _simulate_json(capsys, '--scenario', 'paper', '--controller', 'flat')
    assert flat['errors']['position']['integral_sq'] > 1.25 * j_star  # the gap is real


def test_optimal_controller_respects_the_limits_at_every_step():
    sc = make_scenario('paper', 0.5)
    cfg = ControllerConfig(controller='optimal')
    ctl = make_controller(cfg, sc.reference)
    r = simulate(ctl, sc.q0)
    assert not ctl.use_fallback
    assert np.abs(r.omega).max() <= cfg.omega_max + 1e-12
    assert np.abs(r.v).max() <= cfg.v_max + 1e-12
    assert np.abs(r.q[:, 2] - r.q[:, 3]).max() <= cfg.hitch_limit + 1e-3


@pytest.mark.slow
def test_optimal_within_1_5_of_the_bound_at_one_metre():
    sc = make_scenario('paper', 1.0)
    cfg = ControllerConfig(hitch_length=1.0)
    gu, gx = _guess('flat', sc, 1.0)
    j_star = ocp.solve_tracking_ocp(sc.reference, sc.q0, cfg, guess_u=gu, guess_x=gx).J
    r = simulate(make_controller(ControllerConfig(controller='optimal', hitch_length=1.0),
                                 sc.reference), sc.q0)
    assert tracking_errors(r.series())['position']['integral_sq'] <= 1.5 * j_star


def test_consistent_start_matches_the_exact_tracker():
    res = {}
    for name in ('optimal', 'flat'):
        sc = make_scenario('paper-consistent', 0.5)
        r = simulate(make_controller(ControllerConfig(controller=name), sc.reference), sc.q0)
        res[name] = r
        assert tracking_errors(r.series())['position']['rms'] < 1e-3
    diff = np.hypot(*(res['optimal'].q[:, :2] - res['flat'].q[:, :2]).T)
    assert diff.max() < 1e-3


@pytest.mark.parametrize('failure', ['timeout', 'exception'])
def test_solver_failure_falls_back_to_the_exact_tracker(monkeypatch, failure):
    sc = make_scenario('paper', 0.5)
    cfg = ControllerConfig(controller='optimal')
    ctl = make_controller(cfg, sc.reference)
    if failure == 'timeout':
        ctl.max_plan_time = 1e-3
    else:
        def boom(*a, **k):
            raise RuntimeError('solver crashed')
        monkeypatch.setattr(optimal, 'solve_tracking_ocp', boom)
    r = simulate(ctl, sc.q0)
    assert ctl.use_fallback and ctl.reason
    assert np.all(np.isfinite(r.v)) and np.all(np.isfinite(r.omega))
    flat = simulate(make_controller(ControllerConfig(controller='flat'), sc.reference), sc.q0)
    np.testing.assert_allclose(r.q, flat.q, atol=1e-9)
    assert math.isfinite(tracking_errors(r.series())['position']['integral_sq'])


def test_a_plan_longer_than_the_horizon_is_planned_for_the_horizon_then_tracked_by_flat():
    """The OCP's cost follows ``horizon``, not the plan's length (a figure eight timed out)."""
    sc = make_scenario('paper', 0.5)
    ctl = make_controller(ControllerConfig(controller='optimal'), sc.reference)
    ctl.horizon = 2.0
    r = simulate(ctl, sc.q0)
    assert not ctl.use_fallback and ctl.plan is not None
    assert ctl.plan.t[-1] - ctl.plan.t[0] == pytest.approx(2.0)
    e = np.hypot(*(r.q[:, :2] - r.ref_z).T)
    assert np.all(np.isfinite(r.v)) and np.all(np.isfinite(r.omega))
    assert e[-1] < 0.01  # flat took it on, to the end


def test_a_plan_a_little_longer_than_the_horizon_is_planned_whole_and_reaches_its_goal():
    """Fitted to the realistic drive, the offset plan is 10.9 s: cut at 10 s it overshot 0.1 m."""
    from tractor_trailer_ros.apps.simulate import run_scenario
    from tractor_trailer_ros.config_file import preset_files
    r = run_scenario('offset', preset_files('realistic'), True, 'optimal', 140)
    assert r['goal_reached'] and r['goal_error'] < 0.05 and not r['jackknifed']
