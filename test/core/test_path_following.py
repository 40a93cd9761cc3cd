"""Nav2's controller_server semantics in numbers: footprint, progress, speed limit, goal ends."""

import math

import numpy as np
import pytest

from tractor_trailer_ros.core import path_following as pf
from tractor_trailer_ros.core.controllers import ControllerConfig, make_controller
from tractor_trailer_ros.core.footprint import bodies, convex_hull, footprint
from tractor_trailer_ros.core.scenarios import make_scenario
from tractor_trailer_ros.core.simulation import simulate

TRACTOR, TRAILER = (0.4, 0.6, 0.6), (0.35, 0.35, 0.6)


def _inside_or_on(poly, pt, tol):
    """Tell whether pt is inside the CCW convex polygon, or within tol (m) of it."""
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        edge, rel = b - a, pt - a
        if edge[0] * rel[1] - edge[1] * rel[0] < -tol * np.hypot(*edge):
            return False
    return True


def _as_world(local, q, d):
    x, y, phi, theta = q
    px, py = x + d * math.cos(theta), y + d * math.sin(theta)
    c, s = math.cos(phi), math.sin(phi)
    return np.column_stack((px + c * local[:, 0] - s * local[:, 1],
                            py + s * local[:, 0] + c * local[:, 1]))


def test_the_footprint_covers_both_bodies_within_1_cm_all_along_a_turn():
    """The paper's turn (flat law, ideal plant): hull = bodies' corners, in either frame."""
    d = 0.5
    sc = make_scenario('paper', d)
    run = simulate(make_controller(ControllerConfig(controller='flat'), sc.reference), sc.q0)
    betas = []
    for q in run.q[::200]:
        a, b = bodies(q, d, TRACTOR, TRAILER)
        local = footprint(q, d, TRACTOR, TRAILER)
        world = footprint(q, d, TRACTOR, TRAILER, in_tractor_frame=False)
        assert np.allclose(_as_world(local, q, d), world, atol=1e-9)
        corners = np.vstack((a, b))
        for c in corners:  # every corner of both bodies is covered
            assert _inside_or_on(world, c, 0.01)
        for v in world:  # and the outline is made of the bodies' corners (no more)
            assert np.min(np.hypot(*(corners - v).T)) <= 0.01
        betas.append(abs(q[2] - q[3]))
    assert max(betas) > 0.3  # (the hitch did bend)


def test_the_hull_of_a_square_with_inner_points_is_the_square_counter_clockwise():
    pts = np.array([(0, 0), (1, 0), (1, 1), (0, 1), (0.5, 0.5), (0.2, 0.7), (1, 0.5)])
    hull = convex_hull(pts)
    assert sorted(map(tuple, hull)) == [(0, 0), (0, 1), (1, 0), (1, 1)]
    area = 0.5 * sum(a[0] * b[1] - b[0] * a[1] for a, b in zip(hull, np.roll(hull, -1, 0)))
    assert area == pytest.approx(1.0)  # positive: counter-clockwise


def test_the_progress_checker_fails_only_after_the_allowance_without_moving():
    pc = pf.ProgressChecker(0.5, 10.0)
    assert pc.check(0.0, 0.0, 0.0) and pc.check(0.3, 0.0, 9.9)  # not 0.5 m, within 10 s
    assert not pc.check(0.4, 0.0, 10.1)
    assert pc.check(0.6, 0.0, 10.2)  # moved: a new baseline
    assert pc.check(0.6, 0.0, 20.1) and not pc.check(0.6, 0.0, 20.3)
    pc.reset()
    assert pc.check(0.6, 0.0, 30.0)


def test_distance_to_goal_is_the_path_length_from_the_nearest_pose():
    path = np.column_stack((np.linspace(0.0, 4.0, 41), np.zeros(41)))
    assert pf.distance_to_goal(path, 1.02, 0.3) == pytest.approx(3.0)
    assert pf.distance_to_goal(path, 9.0, 0.0) == 0.0
    assert pf.distance_to_goal(path[:1], 0.0, 0.0) == 0.0


@pytest.mark.parametrize('limit,percentage,cap', [
    (50.0, True, 1.5), (0.0, True, 3.0), (1.2, False, 1.2), (9.0, False, 3.0),
    (250.0, True, 3.0), (math.nan, False, 3.0)])
def test_a_speed_limit_caps_v_as_nav2_reads_it(limit, percentage, cap):
    assert pf.speed_cap(limit, percentage, 3.0) == pytest.approx(cap)


def test_a_capped_command_keeps_its_curvature():
    v, w, k = pf.scale_to_cap(-2.0, 0.8, 1.0)
    assert (v, w, k) == (-1.0, 0.4, 0.5)
    assert pf.scale_to_cap(0.5, 0.8, 1.0) == (0.5, 0.8, 1.0)


def test_the_result_codes_are_nav2s():
    nav2 = pytest.importorskip('nav2_msgs.action', reason='nav2_msgs is not installed')
    R = nav2.FollowPath.Result
    for name in ('NONE', 'UNKNOWN', 'INVALID_CONTROLLER', 'TF_ERROR', 'INVALID_PATH',
                 'PATIENCE_EXCEEDED', 'FAILED_TO_MAKE_PROGRESS', 'NO_VALID_CONTROL'):
        assert getattr(pf, name) == getattr(R, name), name


def _step(m, now, error=False, status='tracking', stale=(), xy=(0.0, 0.0), in_plan=True,
          planned=True):
    return m.step(now, error, status, list(stale), xy, in_plan, planned)


def test_a_goal_succeeds_when_the_supervisor_reaches_it():
    m = pf.GoalMonitor(0.5, 10.0, 0.0)
    assert _step(m, 0.0) is None
    end = _step(m, 1.0, status='goal reached: 0.010 m from the goal')
    assert (end.outcome, end.code) == ('succeed', pf.NONE)
    assert _step(m, 1.0, status='finished', planned=False) is None  # (no plan yet)
    assert _step(m, 1.0, status='finished').outcome == 'succeed'


def test_invalid_control_fails_at_once_or_after_the_failure_tolerance():
    assert _step(pf.GoalMonitor(0.5, 10.0, 0.0), 0.0, error=True,
                 status='jackknife').code == pf.NO_VALID_CONTROL
    m = pf.GoalMonitor(0.5, 10.0, 2.0)
    assert _step(m, 0.0, error=True) is None and _step(m, 1.9, error=True) is None
    assert _step(m, 2.1, error=True).code == pf.PATIENCE_EXCEEDED
    m = pf.GoalMonitor(0.5, 100.0, -1.0)
    assert all(_step(m, t, error=True) is None for t in (0.0, 50.0, 99.0))


def test_stale_inputs_fail_with_tf_error_after_a_second_and_a_blip_does_not():
    m = pf.GoalMonitor(0.5, 10.0, 0.0)
    assert _step(m, 0.0, stale=['/trailer/odom']) is None
    assert _step(m, 0.5) is None  # (it came back: the count starts over)
    assert _step(m, 0.6, stale=['/trailer/odom']) is None
    end = _step(m, 1.7, stale=['/trailer/odom'])
    assert end.code == pf.TF_ERROR and '/trailer/odom' in end.message


def test_no_progress_fails_while_the_plan_runs_not_in_the_goal_approach():
    m = pf.GoalMonitor(0.5, 2.0, 0.0)
    assert _step(m, 0.0) is None and _step(m, 1.9, xy=(0.4, 0.0)) is None
    assert _step(m, 2.1, xy=(0.4, 0.0)).code == pf.FAILED_TO_MAKE_PROGRESS
    m = pf.GoalMonitor(0.5, 2.0, 0.0)
    assert all(_step(m, t, in_plan=False) is None for t in (0.0, 5.0, 10.0))
    end = _step(m, 11.0, error=True, status='goal not reached: 0.4 m from the goal')
    assert end.code == pf.FAILED_TO_MAKE_PROGRESS


def test_a_path_in_map_comes_to_odom_through_either_direction_of_the_transform():
    g = pf.FrameGraph()
    pts = np.array([(1.0, 0.0), (2.0, 1.0)])
    assert g.points_in('odom', 'map', pts) is None  # (no transform yet)
    assert np.array_equal(g.points_in('odom', 'odom', pts), pts)
    g.take('/map', 'odom', 10.0, 5.0, math.pi / 2)  # odom's origin at (10, 5) in map, turned
    odom = g.points_in('odom', 'map', pts)
    assert np.allclose(g.points_in('map', 'odom', odom), pts)
    assert np.allclose(odom[0], (-5.0, 9.0))  # map (1, 0): 9 m left of, 5 m behind odom's origin
