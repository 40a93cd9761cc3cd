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
