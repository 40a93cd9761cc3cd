"""Re-plans in motion: the join of a new path, the hand-over, and a whole run under re-plans."""

import importlib
import math
from pathlib import Path
import sys

import numpy as np
import pytest

from tractor_trailer_ros.core.controllers import ControllerConfig
from tractor_trailer_ros.core.controllers.base import clamp_speed
from tractor_trailer_ros.core.replan import continues, join_segment, PlanQueue
from tractor_trailer_ros.core.routes import (load_route, parse_route, plan_route, RouteError,
                                             RouteLimits)
from tractor_trailer_ros.core.supervisor import SafetyLimits, Supervisor

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / 'bench'))
bench = importlib.import_module('replan')  # bench/replan.py: the re-planner of the benchmark

CFG = ControllerConfig(controller='flat')
LIM = RouteLimits.from_config(CFG)
XS = np.linspace(0.0, 20.0, 201)
PATH = np.stack([XS, 3.0 * np.sin(XS / 4.0)], axis=1)


def _plan(points, direction='forward'):
    seg = parse_route({'segments': [{'direction': direction, 'waypoints': points.tolist()}]})[1]
    return plan_route(seg, LIM)


def _curvature(s):
    return (s.dz[0] * s.ddz[1] - s.dz[1] * s.ddz[0]) / np.hypot(*s.dz) ** 3


@pytest.mark.parametrize('t_join,shift', [(2.0, 0.2), (5.0, 1.0), (8.0, -0.6)])
def test_a_joined_plan_starts_where_the_running_one_is(t_join, shift):
    old = _plan(PATH)
    new = join_segment(old, t_join, PATH + np.array([0.3, shift]), LIM)
    a, b = old.sample(t_join), new.sample(0.0)
    assert np.hypot(*(a.z - b.z)) < 1e-6
    assert np.hypot(*(a.dz - b.dz)) < 0.05  # the speed it had (m/s)
    assert abs(_curvature(a) - _curvature(b)) < 1e-3  # the hitch angle does not jump
    assert continues(old, t_join, new)
    end = new.sample(new.duration).z
    assert np.hypot(*(end - (PATH[-1] + np.array([0.3, shift])))) < 0.05


def test_a_path_behind_the_trailer_cannot_be_joined():
    old = _plan(PATH)
    with pytest.raises(RouteError):
        join_segment(old, old.duration - 0.5, PATH[:20], LIM)


def test_a_forward_law_never_backs_the_trailer():
    assert clamp_speed(-0.3, 0.2, CFG, reverse=False) == (0.0, True)
    assert clamp_speed(0.3, 0.2, CFG, reverse=True) == (0.0, True)
    assert clamp_speed(-0.3, 0.0, CFG) == (-0.3, False)


def _running_supervisor():
    plan = _plan(PATH)
    sup = Supervisor(CFG, SafetyLimits(), ('trailer',))
    sup.received_input('trailer', 0.0)
    sup.set_plan(plan)
    q = np.array([0.0, 0.0, 0.6, 0.6])
    for k in range(300):  # 3 s of the plan
        sup.received_input('trailer', k * 0.01)
        d = sup.decide(k * 0.01, k * 0.01, q)
        st = plan.state(k * 0.01, CFG.hitch_length)
        q = np.array([st.x, st.y, st.phi, st.theta])
    assert d.v > 0.1
    return sup, plan, q


def test_a_plan_that_continues_keeps_the_law_and_its_state():
    sup, plan, q = _running_supervisor()
    law = sup.controller
    queue = PlanQueue(sup)
    new = join_segment(plan, 3.3, PATH + np.array([0.0, 0.5]), LIM)
    assert queue.offer(new, 3.3, 3.0, 3.0) == 'queued'  # waits for its start
    assert queue.plan_time(3.2, 3.2) == pytest.approx(3.2)
    t = queue.plan_time(3.3, 3.3)
    assert t == pytest.approx(0.0) and queue.last_switch == 'joined'
    assert sup.controller is law and sup.reference is new
    sup.received_input('trailer', 3.3)
    d = sup.decide(3.3, t, q)
    assert d.active and d.v > 0.1  # no stop at the hand-over


def test_a_plan_that_does_not_continue_brakes_to_rest_first():
    sup, plan, q = _running_supervisor()
    queue = PlanQueue(sup)
    elsewhere = _plan(PATH + np.array([0.0, 3.0]))  # from rest, 3 m aside
    queue.offer(elsewhere, 3.0, 3.0, 3.0)
    assert queue.last_switch == 'braking'
    assert any('braking to rest' in line for _, line in sup.events)
    sup.received_input('trailer', 3.0)
    d = sup.decide(3.0, queue.plan_time(3.0, 3.0), q)
    assert (d.v, d.omega) == (0.0, 0.0) and 'braking' in d.status.message
    sup.received_input('trailer', 10.0)
    sup.decide(10.0, queue.plan_time(10.0, 10.0), q)  # at rest: it starts from there
    queue.settle()
    assert queue.start == pytest.approx(10.0)


@pytest.mark.parametrize('law,period', [('flat', 0.3), ('paper', 1.0), ('mpc', 1.0)])
def test_re_plans_in_motion_keep_the_hitch_and_reach_the_goal(law, period):
    row = bench.run(law, period, 7, 'forward')
    assert row['max_hitch_deg'] <= row['hitch_limit_deg']
    assert row['goal_reached'] and not row['jackknifed']
    assert row['plans'] >= 10 and row['joined'] == row['plans'] and row['braking'] == 0


def test_re_plans_backing_up_keep_the_hitch_and_reach_the_goal():
    row = bench.run('flat', 0.3, 7, 'reverse')
    assert row['max_hitch_deg'] <= 30.0 and row['goal_reached']
    assert row['joined'] == row['plans'] >= 10


def test_a_route_nested_too_deeply_is_refused_in_one_line(tmp_path):
    f = tmp_path / 'deep.yaml'
    f.write_text('[' * 5000 + ']' * 5000)
    with pytest.raises(RouteError, match='nested too deeply'):
        load_route(str(f))
    assert math.isfinite(LIM.v_max)


def test_the_optimal_law_hands_a_plan_joined_in_motion_to_the_exact_tracker():
    plan = _plan(PATH)
    cfg = ControllerConfig(controller='optimal')
    sup = Supervisor(cfg, SafetyLimits(), ('trailer',))
    sup.set_plan(plan)
    assert sup.controller.name == 'optimal' and not sup.controller.follows_new_plans
    sup.started, sup.u_last = True, (0.8, 0.0)  # (tracking, in motion)
    new = join_segment(plan, 3.0, PATH + np.array([0.0, 0.5]), LIM)
    assert sup.switch_plan(new, 3.0, 3.0) == 'joined'
    assert sup.controller.name == 'flat' and sup.braking is None
    assert any('joined in motion' in line for _, line in sup.events)
