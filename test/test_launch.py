"""
The launch files through the real ``ros2 launch``, and /tf from the plant simulator.

They need launch, launch_ros, ros2cli and tf2_msgs, which are not on PyPI: CI installs them
from ../shared/ros-extras (scripts/setup_env.sh), a ROS machine has them from apt; elsewhere
these tests are skipped with that reason.
"""

import math
import os
import shutil
import signal
import subprocess
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

try:
    import launch_ros  # noqa: F401
    import ros2launch  # noqa: F401
    from tf2_msgs.msg import TFMessage
    HAVE = shutil.which('ros2') is not None
except ImportError:
    HAVE = False
needs_launch = pytest.mark.skipif(
    not HAVE, reason='launch, launch_ros, ros2cli and tf2_msgs are not installed (not on '
    'PyPI; bash ../shared/ros-extras/install.sh or a ROS machine provides them)')


class Monitor:
    """A probe on its own Context: the latest message of a few topics."""

    def __init__(self, topics):
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node('launch_monitor', context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.last = {}
        self.count = dict.fromkeys(topics, 0)
        for topic, msg_type in topics.items():
            self.node.create_subscription(msg_type, topic, self._cb(topic), 10)

    def _cb(self, topic):
        def store(msg):
            self.last[topic] = msg
            self.count[topic] += 1
        return store

    def spin_until(self, condition, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.ex.spin_once(timeout_sec=0.05)
            if condition():
                return True
        return False

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def _launch(*args):
    return subprocess.Popen(['ros2', 'launch', 'tractor_trailer_ros', *args],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ), start_new_session=True)


def _stop(proc):
    os.killpg(proc.pid, signal.SIGINT)
    try:
        return proc.communicate(timeout=20)[0]
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        return proc.communicate()[0]


def _status(mon, topic):
    msg = mon.last.get(topic)
    return msg.status[0].message if msg is not None and msg.status else ''


@needs_launch
def test_sim_launch_in_a_namespace_brings_the_trailer_to_the_goal():
    mon = Monitor({'/agv1/diagnostics': DiagnosticArray, '/agv1/trailer/odom': Odometry})
    proc = _launch('sim.launch.py', 'namespace:=agv1')
    out = ''
    try:
        assert mon.spin_until(lambda: _status(mon, '/agv1/diagnostics').startswith(
            'goal reached'), 60.0), 'no "goal reached" on /agv1/diagnostics'
        p = mon.last['/agv1/trailer/odom'].pose.pose.position
        assert math.hypot(p.x - 5.0, p.y - 15.0) < 0.02
        topics = {name for name, _ in mon.node.get_topic_names_and_types()}
        ours = topics - {'/tf', '/rosout', '/parameter_events', '/clock'}
        assert '/agv1/cmd_vel' in ours and all(t.startswith('/agv1/') for t in ours), ours
    finally:
        out = _stop(proc)
        mon.close()
    assert 'Traceback' not in out


@needs_launch
def test_tractor_launch_without_a_plant_waits_with_zero_twists():
    mon = Monitor({'/diagnostics': DiagnosticArray, '/cmd_vel': Twist})
    proc = _launch('tractor.launch.py')
    try:
        assert mon.spin_until(lambda: mon.count['/cmd_vel'] >= 20 and _status(
            mon, '/diagnostics').startswith('waiting'), 30.0)
        tw = mon.last['/cmd_vel']
        assert (tw.linear.x, tw.angular.z) == (0.0, 0.0)
    finally:
        out = _stop(proc)
        mon.close()
    assert 'Traceback' not in out


@pytest.mark.skipif(not HAVE, reason='tf2_msgs is not installed (not on PyPI)')
def test_tf_matches_the_odometry(ctx, executor, spin):
    from tractor_trailer_ros.nodes.plant_simulator import PlantSimulatorNode
    plant = PlantSimulatorNode(context=ctx, parameter_overrides=[
        Parameter('initial_state', value=[1.0, 2.0, 0.7, 0.4])])
    probe = rclpy.create_node('tf_probe', context=ctx)
    got = {'tf': [], 'trailer': [], 'tractor': []}
    probe.create_subscription(TFMessage, '/tf', got['tf'].append, 100)
    probe.create_subscription(Odometry, 'trailer/odom', got['trailer'].append, 100)
    probe.create_subscription(Odometry, 'tractor/odom', got['tractor'].append, 100)
    executor.add_node(plant)
    executor.add_node(probe)
    assert spin(lambda: len(got['tf']) >= 5 and len(got['trailer']) >= 5)
    tf = {(t.header.stamp.sec, t.header.stamp.nanosec, t.child_frame_id): t
          for m in got['tf'] for t in m.transforms}
    for kind, child in (('trailer', 'trailer_link'), ('tractor', 'base_link')):
        for odom in got[kind]:
            key = (odom.header.stamp.sec, odom.header.stamp.nanosec, child)
            tr = tf[key]
            assert tr.header.frame_id == odom.header.frame_id == 'odom'
            p, o = odom.pose.pose.position, odom.pose.pose.orientation
            tt, r = tr.transform.translation, tr.transform.rotation
            assert abs(tt.x - p.x) < 1e-9 and abs(tt.y - p.y) < 1e-9
            assert max(abs(r.z - o.z), abs(r.w - o.w)) < 1e-9


def _get_parameters(mon, node, names):
    """Read ``names`` of ``node`` over its parameter service (as ``ros2 param get`` does)."""
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python
    client = mon.node.create_client(GetParameters, f'{node}/get_parameters')
    try:
        assert mon.spin_until(client.service_is_ready, 30.0), f'no {node}/get_parameters'
        future = client.call_async(GetParameters.Request(names=names))
        assert mon.spin_until(future.done, 10.0)
        values = [parameter_value_to_python(v) for v in future.result().values]
        return {n: list(v) if isinstance(v, (list, tuple)) or hasattr(v, 'tolist') else v
                for n, v in zip(names, values)}
    finally:
        mon.node.destroy_client(client)


@needs_launch
def test_a_namespace_keeps_the_preset_the_launch_arguments_and_the_users_file(tmp_path):
    mine = tmp_path / 'mine.yaml'  # node sections as a user writes them, and one for all
    mine.write_text('flatness_controller:\n  ros__parameters:\n    goal_tolerance: 0.04\n'
                    '/**/plant_simulator:\n  ros__parameters:\n    noise_seed: 5\n')
    mon = Monitor({'/agv1/diagnostics': DiagnosticArray, '/agv1/trailer/odom': Odometry})
    proc = _launch('sim.launch.py', 'namespace:=agv1', 'plant:=realistic', 'controller:=mpc',
                   f'params_file:={mine}')
    try:
        ctl = _get_parameters(mon, '/agv1/flatness_controller', [
            'controller', 'flat_poles', 'fit_plan', 'drive_lag', 'goal_tolerance'])
        assert ctl == {'controller': 'mpc', 'flat_poles': [-2.0, -2.0, -2.0], 'fit_plan': True,
                       'drive_lag': 0.05, 'goal_tolerance': 0.04}
        plant = _get_parameters(mon, '/agv1/plant_simulator', [
            'odom_delay', 'true_hitch_length', 'odom_noise_xy', 'noise_seed', 'drive_lag'])
        assert plant == {'odom_delay': 0.03, 'true_hitch_length': 0.525, 'odom_noise_xy': 0.005,
                         'noise_seed': 5, 'drive_lag': 0.05}
        assert mon.spin_until(lambda: _status(mon, '/agv1/diagnostics').startswith(
            'goal reached'), 90.0), 'no "goal reached" on /agv1/diagnostics'
        p = mon.last['/agv1/trailer/odom'].pose.pose.position
        assert math.hypot(p.x - 5.0, p.y - 15.0) < 0.05
    finally:
        out = _stop(proc)
        mon.close()
    assert 'Traceback' not in out
    assert 'arrived' not in out, 'the mpc plan started before the controller was ready'


@needs_launch
@pytest.mark.parametrize('arg,needle', [
    ('controller:=nope', 'controller must be one of'),
    ('params_file:=/nonexistent', 'params_file /nonexistent: no such file'),
    ('params_file:=latin1', 'is not UTF-8 text'),
    ('plant:=reallistic', 'plant must be one of'),
    ('route_file:=nowhere', "route_file 'nowhere'"),
    ('use_sim_time:=maybe', 'use_sim_time must be true or false'),
    ('hitch_lengths:=[0.5,1,1,1,1,1]', 'a train has 1 to 5 trailers')])
def test_a_bad_launch_argument_is_one_line_and_a_non_zero_exit(arg, needle, tmp_path):
    if arg == 'params_file:=latin1':
        latin = tmp_path / 'latin1.yaml'
        latin.write_bytes(b'/**:\n  ros__parameters:\n    frame_id: \xe9\n')
        arg = f'params_file:={latin}'
    run = subprocess.run(['ros2', 'launch', 'tractor_trailer_ros', 'sim.launch.py', arg],
                         capture_output=True, text=True, timeout=60)
    errors = [line for line in (run.stdout + run.stderr).splitlines() if 'ERROR' in line]
    assert run.returncode != 0 and len(errors) == 1 and needle in errors[0], errors
    assert 'process started' not in run.stdout + run.stderr


@needs_launch
def test_use_sim_time_brings_its_own_clock_and_the_plan_runs_on_it():
    from rosgraph_msgs.msg import Clock
    mon = Monitor({'/clock': Clock, '/diagnostics': DiagnosticArray})
    proc = _launch('sim.launch.py', 'use_sim_time:=true')
    try:
        assert _get_parameters(mon, '/flatness_controller', ['use_sim_time']) == {
            'use_sim_time': True}
        assert mon.spin_until(lambda: _status(mon, '/diagnostics').startswith('goal reached'),
                              90.0), 'no "goal reached" on sim time'
        assert mon.count['/clock'] > 100
    finally:
        out = _stop(proc)
        mon.close()
    assert 'Traceback' not in out


def test_a_tugger_trains_launch_arguments_reach_the_controller_and_the_plant_checked():
    from tractor_trailer_ros.launching import LaunchError, overrides
    names = ['controller', 'hitch_lengths', 'hitch_offsets']

    def given(**args):
        return overrides(lambda n: args.get(n, ''), names)

    out = given(hitch_lengths='[0.5, 0.5]', hitch_offsets='0,0.2')
    for node in ('flatness_controller', 'plant_simulator', 'controller_server'):
        assert out[node] == {'hitch_lengths': [0.5, 0.5], 'hitch_offsets': [0.0, 0.2]}
    assert out['trajectory_publisher'] == {}
    assert given()['flatness_controller'] == {}  # (not given: the files' value)
    for args, needle in (({'hitch_lengths': '[0.5,x]'}, 'must be a list of numbers'),
                         ({'hitch_lengths': '0.5,-1'}, 'must be in'),
                         ({'hitch_lengths': '0.5,0.5', 'hitch_offsets': '0.0,0.6'},
                          'must be shorter than trailer 1'),
                         ({'hitch_lengths': '0.5,0.5', 'hitch_offsets': '0.1'},
                          'need 2 hitch offsets')):
        with pytest.raises(LaunchError, match=needle) as err:
            given(**args)
        assert '\n' not in str(err.value)
