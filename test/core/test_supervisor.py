"""The safety state machine, without ROS and without a wall clock: every time is injected."""

import math

import numpy as np
import pytest

from tractor_trailer_ros.core.controllers import (Command, Controller, ControllerConfig,
                                                  make_controller)
from tractor_trailer_ros.core.planner import paper_reference
from tractor_trailer_ros.core.supervisor import Level, SafetyLimits, Supervisor

D = 0.5
REF = paper_reference()
INPUTS = ('trailer/odom', 'tractor/odom')
TIMEOUT = 0.2
PERIOD = 0.01


def _state(t):
    return REF.state(max(t, 0.0), D).q


def _sup(controller='flat', **kw):
    cfg = ControllerConfig(controller=controller, hitch_length=D)
    return Supervisor(cfg, SafetyLimits(TIMEOUT, math.radians(88.0)), INPUTS, **kw)


def _feed(sup, now):
    for name in INPUTS:
        sup.received_input(name, now)


def test_zero_until_a_plan_then_waits_for_inputs_then_for_the_start():
    sup = _sup()
    d = sup.decide(0.0, -1.0, None)
    assert (d.v, d.omega, d.active) == (0.0, 0.0, False)
    assert d.status.level == Level.OK and d.status.message == 'waiting for reference/trajectory'
    sup.set_plan(REF)
    d = sup.decide(0.01, -1.0, None)
    assert not d.active and d.status.message == 'waiting for trailer/odom, tractor/odom'
    _feed(sup, 0.02)
    d = sup.decide(0.02, -0.5, _state(0.0))
    assert not d.active and d.status.message == 'waiting for the trajectory start'
    d = sup.decide(0.03, 2.0, _state(2.0))
    assert d.active and d.status.message == 'tracking'
    assert d.v == pytest.approx(REF.state(2.0, D).v, abs=0.02)


def test_the_waiting_message_does_not_change_every_tick():
    """One status while waiting (a message with a countdown would flood the log)."""
    sup = _sup()
    sup.set_plan(REF)
    _feed(sup, 0.0)
    messages = {sup.decide(0.0, -t, _state(0.0)).status for t in np.linspace(5.0, 0.01, 50)}
    assert len(messages) == 1


def test_finished_after_the_end():
    sup = _sup()
    sup.set_plan(REF)
    _feed(sup, 0.0)
    d = sup.decide(0.0, REF.duration + 0.01, _state(REF.duration))
    assert not d.active and d.status == sup.status and d.status.message == 'finished'


@pytest.mark.parametrize('silent', [TIMEOUT - PERIOD, TIMEOUT + PERIOD])
def test_stale_input_gives_zero_exactly_after_the_timeout(silent):
    sup = _sup()
    sup.set_plan(REF)
    _feed(sup, 0.0)
    assert sup.decide(0.0, 1.0, _state(1.0)).active
    sup.received_input('trailer/odom', silent)  # tractor/odom stays silent since 0
    d = sup.decide(silent, 1.0 + silent, _state(1.0 + silent))
    if silent <= TIMEOUT:
        assert d.active
    else:
        assert not d.active and d.status.level == Level.WARN
        assert d.status.message == f'stale input: tractor/odom older than {TIMEOUT} s'
        assert sup.counts['stale'] == 1
    _feed(sup, silent + PERIOD)
    assert sup.decide(silent + PERIOD, 1.5, _state(1.5)).active  # resumes when fresh


def test_non_finite_state_is_an_error_and_zero():
    sup = _sup()
    sup.set_plan(REF)
    _feed(sup, 0.0)
    q = _state(1.0)
    q[0] = math.nan
    d = sup.decide(0.0, 1.0, q)
    assert not d.active and d.status.level == Level.ERROR and 'non-finite' in d.status.message


def test_jackknife_is_an_error_and_zero_and_counted():
    sup = _sup()
    sup.set_plan(REF)
    _feed(sup, 0.0)
    q = _state(1.0)
    q[2] = q[3] + math.radians(89.0)
    d = sup.decide(0.0, 1.0, q)
    assert not d.active and d.status.level == Level.ERROR
    assert d.status.message.startswith('jackknife: |phi - theta| = 1.553 rad')
    assert sup.counts['jackknifes'] == 1


class _Broken(Controller):
    name = 'flat'

    def reset(self, t, q):
        pass

    def command(self, q, sample):
        return Command(math.inf, 0.0)


def test_a_non_finite_command_never_leaves_the_supervisor():
    sup = _sup(factory=lambda cfg, ref: _Broken(cfg, ref))
    sup.set_plan(REF)
    _feed(sup, 0.0)
    d = sup.decide(0.0, 1.0, _state(1.0))
    assert (d.v, d.omega, d.active) == (0.0, 0.0, False)
    assert d.status.level == Level.ERROR and sup.counts['non_finite_commands'] == 1


def test_saturation_is_counted_and_a_warning():
    sup = _sup()
    sup.set_plan(REF)
    _feed(sup, 0.0)
    d = sup.decide(0.0, 0.5, np.zeros(4))  # q(0) = 0 against a path at 71.6 deg: omega saturates
    assert d.active and d.command.omega_saturated
    assert d.status.level == Level.WARN and d.status.message == 'saturated'
    assert sup.counts == {**sup.counts, 'commands': 1, 'saturated': 1}


def test_watchdog_covers_a_loop_that_stopped_being_called():
    sup = _sup()
    sup.set_plan(REF)
    _feed(sup, 0.0)
    assert sup.decide(0.0, 1.0, _state(1.0)).active
    assert sup.watchdog(TIMEOUT) is None
    d = sup.watchdog(TIMEOUT + PERIOD)
    fresh = _sup()
    assert fresh.watchdog(5.0) is None and fresh.watchdog(5.0 + TIMEOUT + PERIOD) is not None
    assert not d.active and d.status.level == Level.WARN
    assert 'ROS clock stalled' in d.status.message


class _Slow(Controller):
    """A law that must be prepared, and whose preparation we time by hand."""

    name = 'optimal'
    needs_preparation = True

    def reset(self, t, q):
        self.was_reset = True

    def command(self, q, sample):
        return Command(0.1, 0.0)


def _factory(cfg, ref):
    return _Slow(cfg, ref) if cfg.controller == 'optimal' else make_controller(cfg, ref)


def test_preparation_before_the_start_then_the_law_runs():
    sup = _sup('optimal', factory=_factory)
    sup.set_plan(REF)
    _feed(sup, 0.0)
    assert sup.preparation_due(-1.0)
    sup.preparation_started()
    d = sup.decide(0.0, -0.5, _state(0.0))
    assert not d.active and d.status.message == 'planning' and d.status.level == Level.OK
    d = sup.decide(0.0, 0.1, _state(0.1))
    assert d.status.level == Level.WARN and 'late' in d.status.message
    sup.controller.prepared = True
    sup.preparation_finished(-0.2)
    d = sup.decide(0.0, 0.2, _state(0.2))
    assert d.active and d.v == 0.1 and sup.controller.name == 'optimal'


def test_a_preparation_ready_after_the_start_yields_to_the_flat_law():
    sup = _sup('optimal', factory=_factory)
    sup.set_plan(REF)
    _feed(sup, 0.0)
    sup.preparation_started()
    sup.controller.prepared = True
    sup.preparation_finished(0.3)
    assert sup.controller.name == 'flat'
    (level, line), = sup.take_events()
    assert level == Level.WARN and 'start_delay' in line and sup.take_events() == []


def test_a_plan_arriving_after_its_start_never_blocks_on_preparation():
    sup = _sup('optimal', factory=_factory)
    sup.set_plan(REF)
    _feed(sup, 0.0)
    assert not sup.preparation_due(2.0)
    assert sup.controller.name == 'flat'
    assert sup.decide(0.0, 2.0, _state(2.0)).active


def test_reconfigure_is_all_or_nothing():
    sup = _sup()
    sup.set_plan(REF)
    before = (sup.config, sup.limits)
    with pytest.raises(ValueError, match='jackknife_limit'):
        sup.reconfigure(ControllerConfig(omega_max=0.5), SafetyLimits(TIMEOUT, 0.5))
    assert (sup.config, sup.limits) == before
    sup.reconfigure(ControllerConfig(omega_max=0.5), SafetyLimits(TIMEOUT, math.radians(88)))
    assert sup.controller.config.omega_max == 0.5


@pytest.mark.parametrize('controller', ['paper', 'flat'])
@pytest.mark.parametrize('side', [1.0, -1.0])
@pytest.mark.parametrize('drive', [(0.0, 0.0), (1.0, 2.0)])
def test_a_plan_behind_the_moving_vehicle_never_drives_the_hitch_past_its_limit(
        controller, side, drive):
    """Pre-empted at 1.5 m/s by a plan starting 3 m behind, sideways: the law must back up."""
    from tractor_trailer_ros.core.model import hitch_angle
    from tractor_trailer_ros.core.planner import CubicSCurve
    from tractor_trailer_ros.core.plant import Plant, PlantConfig
    cfg = ControllerConfig(controller=controller, hitch_length=D, accel_limit=drive[0],
                           angular_accel_limit=drive[1])
    sup = Supervisor(cfg, SafetyLimits(TIMEOUT, math.radians(88.0)), INPUTS)
    plant = Plant(_state(0.0), D, PlantConfig(accel_limit=drive[0],
                                              angular_accel_limit=drive[1]))
    sup.set_plan(REF)
    t0, worst = 0.0, 0.0
    for k in range(1000):
        now = k * PERIOD
        _feed(sup, now)
        if k == 350:
            x, y, _, th = plant.q
            back = (x - 3.0 * math.cos(th), y - 3.0 * math.sin(th))
            sup.set_plan(CubicSCurve(back, (back[0] + 6.0 * side * math.sin(th),
                                            back[1] - 6.0 * side * math.cos(th)), 8.0))
            t0 = now
        d = sup.decide(now, now - t0, plant.q.copy())
        plant.advance(np.array([d.v, d.omega]), PERIOD)
        worst = max(worst, abs(hitch_angle(plant.q[2], plant.q[3])))
    assert worst <= cfg.hitch_limit + 1e-3
    assert sup.counts['jackknifes'] == 0


def test_a_late_plan_starts_on_arrival_only_at_rest_and_beyond_the_tolerance():
    """late_start: shift = lateness at rest beyond late_start_tolerance, else 0 (with a line)."""
    sup = _sup(late_start_tolerance=0.5)
    assert sup.late_start(0.4) == 0.0 and not sup.take_events()  # within the tolerance
    assert sup.late_start(2.3) == 2.3
    (level, line), = sup.take_events()
    assert level == Level.WARN and 'arrived 2.30 s after its start' in line and 'now' in line
    sup.set_plan(REF)
    _feed(sup, 0.0)
    d = sup.decide(0.0, 1.0, _state(1.0))
    assert d.active and abs(d.v) > 0.1  # under way: a late replan keeps its own clock
    assert sup.late_start(2.3) == 0.0
    assert 'while the tractor moves' in sup.take_events()[0][1]
    assert _sup(late_start_tolerance=0.0).late_start(30.0) == 0.0  # 0: never shift
    assert _sup().late_start(float('nan')) == 0.0


@pytest.mark.parametrize('controller', ['flat', 'mpc'])
def test_a_plan_that_reaches_the_robot_seconds_late_still_reaches_its_goal(controller):
    """The paper's scenario, realistic preset: 2.3 s late (chased, it overshot) or 30 s."""
    from tractor_trailer_ros.config_file import load_layers, preset_files
    from tractor_trailer_ros.core.goal import GoalConfig
    from tractor_trailer_ros.core.parameters import CONTROLLER, PLANT
    from tractor_trailer_ros.core.plant import PlantConfig
    from tractor_trailer_ros.core.simulation import simulate
    files = preset_files('realistic')
    ctl = load_layers(files, CONTROLLER)
    cfg = ControllerConfig.from_params(ctl, controller=controller)
    kw = {'plant': PlantConfig.from_params(load_layers(files, PLANT), noise_seed=0),
          'goal': GoalConfig.from_params(ctl), 'fit_plan': True,
          'filter_time_constant': ctl['filter_time_constant']}
    for late in (2.3, 30.0):
        r = simulate(make_controller(cfg, REF), np.zeros(4), plan_late=late, **kw)
        assert r.outcome.goal_reached, (late, r.outcome.status)
        assert r.outcome.goal_error < 0.05 and not r.outcome.jackknifed
    if controller == 'flat':  # the rule is what makes the difference: chased, it overshoots
        r = simulate(make_controller(cfg, REF), np.zeros(4), plan_late=2.3,
                     late_start_tolerance=0.0, **kw)
        assert not r.outcome.goal_reached and 'overshot' in r.outcome.status


# (paper: never tuned on, 1.31 m and 1.85 m off once; optimal: the TV-LQR jackknifed, stress)
@pytest.mark.parametrize('law, preset, seed', [('paper', 'realistic', 31),
                                               ('paper', 'realistic', 201),
                                               ('optimal', 'stress', 2)])
def test_a_law_that_cannot_back_up_hands_a_reverse_plan_to_the_flat_tracker(law, preset, seed):
    from tractor_trailer_ros.apps.simulate import run_scenario
    from tractor_trailer_ros.config_file import preset_files
    r = run_scenario('reverse', preset_files(preset), True, law, seed)
    assert r['goal_reached'] and r['goal_error'] < 0.05 and not r['jackknifed']


@pytest.mark.parametrize('law', ['paper', 'optimal'])
def test_the_hand_over_to_the_flat_tracker_is_logged_and_forward_plans_keep_the_law(law):
    from tractor_trailer_ros.core.planner import CubicSCurve
    sup = Supervisor(ControllerConfig(controller=law), SafetyLimits(), ['trailer/odom'])
    got = sup.set_plan(CubicSCurve((0.0, 0.0), (5.0, 0.0), 10.0, reverse=True))
    assert got.name == 'flat'
    assert any(f'the {law} law does not back a trailer' in line
               for _, line in sup.take_events())
    assert sup.set_plan(CubicSCurve((0.0, 0.0), (5.0, 0.0), 10.0)).name == law


def test_backing_up_towards_a_jackknife_stops_and_straightens_the_hitch_first():
    """Rule 7 on a prediction: the tractor stops and turns before beta passes the limit."""
    import math as _m
    from tractor_trailer_ros.core.controllers import ControllerConfig as _C
    from tractor_trailer_ros.core.planner import CubicSCurve
    from tractor_trailer_ros.core.supervisor import (RESUME_HITCH, SafetyLimits as _L,
                                                     Supervisor as _S)
    cfg = _C(controller='flat', accel_limit=1.0, drive_lag=0.05)
    sup = _S(cfg, _L(), ('trailer/odom',))
    sup.set_plan(CubicSCurve((0.0, 0.0), (-3.0, -1.0), 10.0, reverse=True))
    sup.received_input('trailer/odom', 0.0)
    sup.started, sup.u_last = True, (-0.5, 0.0)  # backing at 0.5 m/s
    beta = _m.radians(80.0)  # below jackknife_limit (88 deg), growing at 0.98 rad/s
    d = sup.decide(0.0, 1.0, np.array([0.0, 0.0, beta, 0.0]))
    assert d.v == 0.0 and d.omega < 0.0 and 'straightening' in d.status.message
    assert sup.counts['hitch_stops'] == 1 and sup.counts['jackknifes'] == 0
    d = sup.decide(0.0, 1.01, np.array([0.0, 0.0, RESUME_HITCH + 0.1, 0.0]))
    assert d.v == 0.0 and d.omega < 0.0  # (until below RESUME_HITCH)
    d = sup.decide(0.0, 1.02, np.array([0.0, 0.0, RESUME_HITCH - 0.1, 0.0]))
    assert 'straightening' not in d.status.message and not sup.straightening


def test_the_goal_approach_keeps_the_plans_hitch_and_never_drives_a_miss_wider():
    from tractor_trailer_ros.core.controllers import ControllerConfig as _C, make_controller
    from tractor_trailer_ros.core.goal import FAILED, GoalApproach, GoalConfig, WORSE_HITCH
    from tractor_trailer_ros.core.planner import CubicSCurve
    plan = CubicSCurve((0.0, 0.0), (-3.0, 0.0), 10.0, reverse=True)  # straight: beta = 0
    cfg = _C(controller='flat')
    a = GoalApproach(plan, cfg, GoalConfig(tolerance=0.05), make_controller)
    assert abs(a.config.hitch_limit - 2.0 * WORSE_HITCH) < 1e-12
    a.step(10.0, np.array([-2.8, 0.0, 0.0, 0.0]))  # (at rest first)
    cmd, phase = a.step(10.2, np.array([-2.8, 0.0, 0.0, 0.0]))  # 0.2 m short: drive in
    assert cmd is not None and a.heading_in == pytest.approx(0.2)
    cmd, phase = a.step(10.21, np.array([-2.6, 0.0, 0.0, 0.0]))  # 0.4 m: wider, stop
    assert cmd is None and phase == FAILED and 'farther' in a.reason


def test_a_plan_whose_inputs_come_after_its_start_starts_when_they_come():
    """At rest, as a late plan does: chased from rest it was overshot (three processes)."""
    sup = Supervisor(ControllerConfig(), SafetyLimits(), ('trailer/odom',))
    sup.set_plan(paper_reference())
    assert sup.decide(0.0, 2.0, None).status.message.startswith('waiting for')
    sup.received_input('trailer/odom', 2.4)
    d = sup.decide(2.4, 2.4, np.zeros(4))
    assert sup.take_shift() == pytest.approx(2.4) and d.active
    assert any('inputs came 2.40 s after' in line for _, line in sup.take_events())


def test_a_step_that_comes_late_first_steps_the_law_through_the_periods_it_missed():
    """Stepped every third period (a loaded machine), the law brakes as if stepped every one."""
    def run(every):
        cfg = ControllerConfig(controller='flat', hitch_length=D, accel_limit=1.0,
                               angular_accel_limit=2.0)
        sup = Supervisor(cfg, SafetyLimits(TIMEOUT, math.radians(88.0)), INPUTS)
        sup.set_plan(REF)
        out = {}
        for k in range(0, int(REF.duration / PERIOD), every):
            t = k * PERIOD
            _feed(sup, t)
            d = sup.decide(t, t, _state(t))
            out[k] = d.command.v
        return out

    each, late = run(1), run(3)
    common = sorted(set(each) & set(late))
    # (the missed periods see the newer measurement, the vehicle a little ahead of where the
    # law expected it then: its feedback holds v back, by under 2.5 % of the top speed, 2.4
    # m/s; not caught up, the law lags two thirds of the time: 1.09 m/s off)
    worst = max(abs(late[k] - each[k]) for k in common)
    assert worst < 0.025 * max(abs(v) for v in each.values()), worst


def test_a_trains_late_step_catches_up_in_one_law_step_and_brakes_as_if_stepped_every_one():
    """Two carts every third period: one law step per call (k made it later still), same v."""
    from tractor_trailer_ros.core.controllers.train_flat import TrainFlatTracker
    from tractor_trailer_ros.core.train import flat_inverse, Train
    train = Train((0.5, 0.5))

    def state(t):
        return flat_inverse(REF.derivatives(min(max(t, 0.05), REF.duration - 0.05), 4),
                            train)[0]

    def run(every):
        cfg = ControllerConfig(controller='flat', hitch_lengths=(0.5, 0.5), accel_limit=1.0,
                               angular_accel_limit=2.0)
        sup = Supervisor(cfg, SafetyLimits(TIMEOUT, math.radians(88.0)), INPUTS)
        sup.set_plan(REF)
        out, calls = {}, []
        original = TrainFlatTracker.step
        for k in range(5, int((REF.duration - 0.1) / PERIOD), every):
            t = k * PERIOD
            _feed(sup, t)
            law = sup.controller.law
            law.step = lambda *a, law=law: calls.append(1) or original(law, *a)
            out[k] = sup.decide(t, t, state(t)).command.v
        return out, len(calls)

    (each, n_each), (late, n_late) = run(1), run(3)
    assert n_late == len(late) and n_each == len(each)  # (stepped through: 3 per call)
    common = sorted(set(each) & set(late))
    worst = max(abs(late[k] - each[k]) for k in common)
    assert worst < 0.025 * max(abs(v) for v in each.values()), worst


def test_a_train_stops_where_a_joint_would_pass_the_jackknife_limit_before_the_drive_can():
    """Two carts backing with joint 2 at 80 deg and opening: zero, then the law again (#26)."""
    from tractor_trailer_ros.core.planner import CubicSCurve
    cfg = ControllerConfig(controller='flat', hitch_lengths=(0.5, 0.5), accel_limit=1.0)
    sup = Supervisor(cfg, SafetyLimits(TIMEOUT, math.radians(88.0)), INPUTS)
    plan = CubicSCurve((0.0, 0.0), (-4.0, 0.0), 8.0, reverse=True)
    sup.set_plan(plan)
    _feed(sup, 0.0)
    straight = np.array([0.0, 0.0, 0.0, 0.0, 0.0])
    assert sup.decide(0.0, 0.5, straight).active
    # (the command in force: backing at 1 m/s; joint 2 opens at v sin(beta_2) / d_2)
    sup.u_last = (-1.0, 0.0)
    bent = np.array([0.0, 0.0, 0.0, 0.0, -math.radians(80.0)])  # beta_2 = 80 deg
    _feed(sup, 1.0)
    d = sup.decide(1.0, 1.0, bent)
    assert (d.v, d.omega) == (0.0, 0.0) and d.status.level == Level.WARN
    assert 'hitch 2' in d.status.message and sup.counts['hitch_stops'] == 1
    assert not sup.counts['jackknifes']
    # held at rest while the drive stops, then the law tracks again
    _feed(sup, 1.2)
    assert not sup.decide(1.2, 1.2, bent).active
    _feed(sup, 3.0)
    sup.u_last = (0.0, 0.0)
    d = sup.decide(3.0, 3.0, straight)
    assert d.active and sup.joint_hold is None
    # the plan waited for the train: the law takes over where the plan was at the stop, and
    # the caller moves the plan's start by the 2 s held (chased, the plan ran 2 s ahead)
    assert sup.law_time == pytest.approx(1.0) and sup.take_shift() == pytest.approx(2.0)
    # the same joint closing (forward, restoring) is no stop
    sup.u_last = (1.0, 0.0)
    _feed(sup, 3.01)
    assert sup.decide(3.01, 3.01, bent).status.level != Level.ERROR
    assert sup.counts['hitch_stops'] == 1


def test_an_off_axle_trailer_is_a_train_of_one_for_the_joint_stop():
    """Forward, joint opening under omega: the train's stop (model (1)'s rule is for backing)."""
    from tractor_trailer_ros.core.planner import CubicSCurve
    cfg = ControllerConfig(controller='mpc', hitch_lengths=(0.5,), hitch_offsets=(0.2,),
                           accel_limit=1.0, angular_accel_limit=1.0)
    sup = Supervisor(cfg, SafetyLimits(TIMEOUT, math.radians(88.0)), INPUTS)
    sup.set_plan(CubicSCurve((0.0, 0.0), (4.0, 0.0), 8.0))
    _feed(sup, 1.0)
    sup.started, sup.u_last = True, (0.2, 1.0)  # (turning hard at 0.2 m/s: beta_1 opens)
    bent = np.array([0.0, 0.0, 1.5, 0.0])  # phi - theta = 86 deg
    d = sup.decide(1.0, 1.0, bent)
    assert (d.v, d.omega) == (0.0, 0.0) and 'stopped: hitch 1' in d.status.message
    assert sup.counts['hitch_stops'] == 1 and not sup.counts['jackknifes']


def test_the_joint_stop_predicts_each_joint_through_the_braking_not_at_the_rates_in_force():
    """A turn at 1.15 m/s, 0.09 rad: the rates in force over the 1.3 s stop passed the limit."""
    from tractor_trailer_ros.core.supervisor import joints_while_stopping
    from tractor_trailer_ros.core.train import Train
    drive = {'accel_limit': 0.5, 'angular_accel_limit': 1.0, 'drive_lag': 0.15}
    cfg = ControllerConfig(controller='mpc', hitch_lengths=(0.5,), hitch_offsets=(0.2,),
                           **drive)
    q, u = [0.0, 0.0, 0.09, 0.0], (1.15, 0.93)
    ahead, within = joints_while_stopping(q, u, Train((0.5,), (0.2,)), cfg)
    assert within == pytest.approx(0.15 + 0.01 + 1.15 / 0.5)
    assert 0.09 < ahead[0] < math.radians(60.0)  # (it opens, and stays well inside 88 deg)
    sup = Supervisor(cfg, SafetyLimits(TIMEOUT, math.radians(88.0)), INPUTS)
    from tractor_trailer_ros.core.planner import CubicSCurve
    sup.set_plan(CubicSCurve((0.0, 0.0), (4.0, 0.0), 8.0))
    _feed(sup, 1.0)
    sup.started, sup.u_last = True, u
    assert sup.decide(1.0, 1.0, np.array(q)).status.message in ('tracking', 'saturated')
    assert sup.counts['hitch_stops'] == 0
