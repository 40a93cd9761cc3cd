"""The whole closed loop in one process, in sim time, against the core simulator."""

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor

from tractor_trailer_ros.analysis.bag_analysis import analyze
from tractor_trailer_ros.apps.demo import build_system, spin_until_finished
from tractor_trailer_ros.core.controllers import ControllerConfig, make_controller
from tractor_trailer_ros.core.metrics import tracking_errors, TrackingSeries
from tractor_trailer_ros.core.scenarios import make_scenario
from tractor_trailer_ros.core.simulation import simulate

ROS_VS_CORE_TOL = 1e-3  # m, position RMS


def _core(controller, scenario, d=0.5):
    s = make_scenario(scenario, d)
    r = simulate(make_controller(ControllerConfig(controller=controller, hitch_length=d),
                                 s.reference), s.q0)
    ser = r.series()
    idx = np.arange(0, len(ser.t), 10)  # the nodes' 100 Hz odometry instants
    return tracking_errors(TrackingSeries(*[getattr(ser, k)[idx]
                                            for k in ser.__dataclass_fields__]))


@pytest.mark.parametrize('controller,scenario', [('flat', 'paper'), ('paper', 'paper'),
                                                 ('flat', 'paper-consistent')])
def test_closed_loop_over_topics_reproduces_the_core(ctx, tmp_path, controller, scenario):
    ex = SingleThreadedExecutor(context=ctx)
    system = build_system(ctx, scenario, {'controller': controller}, output_dir=str(tmp_path))
    try:
        for n in system.nodes:
            ex.add_node(n)
        assert spin_until_finished(ex, [system], wall_timeout=120.0)
        bag = system.recorder.path
    finally:
        system.destroy()
        ex.shutdown()
    ros = analyze(str(bag), hitch_length=0.5).errors
    core = _core(controller, scenario)
    assert abs(ros['position']['rms'] - core['position']['rms']) < ROS_VS_CORE_TOL
    assert abs(ros['x']['max'] - core['x']['max']) < 5 * ROS_VS_CORE_TOL
    assert abs(ros['v']['rms'] - core['v']['rms']) < 0.01


def test_two_namespaced_vehicles_do_not_interfere(ctx):
    ex = SingleThreadedExecutor(context=ctx)
    a = build_system(ctx, 'paper-consistent', {'controller': 'flat'}, namespace='tt1')
    b = build_system(ctx, 'reverse', {'controller': 'flat', 'hitch_length': 0.8},
                     namespace='tt2', publish_clock=False)
    try:
        for n in a.nodes + b.nodes:
            ex.add_node(n)
        names = dict(a.plant.get_topic_names_and_types())
        for t in ('/tt1/trailer/odom', '/tt2/trailer/odom', '/tt1/cmd_vel', '/tt2/cmd_vel'):
            assert t in names
        assert '/trailer/odom' not in names
        assert spin_until_finished(ex, [a, b], wall_timeout=120.0)
        for system, goal, d in ((a, (5.0, 15.0), 0.5), (b, (-3.0, -1.0), 0.8)):
            assert np.hypot(*(system.plant.q[:2] - np.array(goal))) < 0.01
            assert system.plant.d == d and system.controller.config.hitch_length == d
        assert b.plant.q[2] == pytest.approx(b.plant.q[3], abs=0.01)  # b backed up straight
    finally:
        a.destroy()
        b.destroy()
        ex.shutdown()


@pytest.mark.parametrize('plant', ['ideal', 'realistic'])
def test_the_lock_step_demo_gives_the_same_run_on_both_executors(tmp_path, capfd, plant):
    """The EventsExecutor (the demo's default, also under a captured stderr) = SingleThreaded."""
    from tractor_trailer_ros.apps.demo import run
    from tractor_trailer_ros.config_file import node_values, preset_files
    from tractor_trailer_ros.core.parameters import NODES
    # (lock-step only: the plant's liveness fallback, a step without a command after
    # lockstep_timeout of wall time, fired on a loaded machine and changed the run by a period)
    params = dict(node_values(preset_files(plant), NODES), controller='flat',
                  lockstep_timeout=10.0)
    a, _ = run('paper', params, str(tmp_path / 'events'), executor_kind='events')
    b, _ = run('paper', params, str(tmp_path / 'single'), executor_kind='single')
    assert a['status'].startswith('goal reached') and b['status'].startswith('goal reached')
    assert a['sim_time'] == pytest.approx(b['sim_time'], abs=1e-9)
    # (the same run to a micrometre: with the realistic preset's delayed odometry the order of
    # two callbacks within one period can differ, worth nanometres)
    assert a['goal_error'] == pytest.approx(b['goal_error'], abs=1e-6)
    assert a['errors']['position']['rms'] == pytest.approx(b['errors']['position']['rms'],
                                                           abs=1e-6)


def test_a_tugger_train_over_topics_tracks_its_last_axle(ctx, tmp_path):
    """Two on-axle carts (hitch_lengths [0.5, 0.5]): the plant, the controller, the plan."""
    from tractor_trailer_ros.bag.reader import read_bag
    ex = SingleThreadedExecutor(context=ctx)
    system = build_system(ctx, 'paper-consistent', {'controller': 'flat',
                                                    'hitch_lengths': [0.5, 0.5]},
                          output_dir=str(tmp_path))
    try:
        for n in system.nodes:
            ex.add_node(n)
        assert spin_until_finished(ex, [system], wall_timeout=120.0)
        status = system.controller.supervisor.status.message
        q = system.plant.q
        bag = system.recorder.path
    finally:
        system.destroy()
        ex.shutdown()
    assert status.startswith('goal reached'), status
    assert len(q) == 5 and np.hypot(q[0] - 5.0, q[1] - 15.0) < 1e-3
    # the plan's quintic knots give the flat law z'''' exactly (finite differences of a
    # sampled plan's z''' left 21 mm RMS)
    a = analyze(str(bag), hitch_length=0.5)
    assert a.errors['position']['rms'] < 1e-4
    joints = read_bag(str(bag), ['/joint_states']).messages['/joint_states']
    assert joints and list(joints[-1][1].name) == ['hitch_joint_1', 'hitch_joint_2']
    # analyze reports every joint (the S-curve is a line: both stay near straight; the goal
    # approach at rest turns joint 1 by 3.3 deg, noted)
    assert set(a.max_hitch_angles) == {'hitch_joint_1', 'hitch_joint_2'}
    assert max(a.max_hitch_angles.values()) < 0.1
    assert any('2 hitch joints' in n for n in a.notes)
