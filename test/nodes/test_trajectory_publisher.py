"""trajectory_publisher alone against a probe node."""

from nav_msgs.msg import Odometry, Path
import numpy as np
import pytest
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger
from tractor_trailer_ros.core.planner import paper_reference
from tractor_trailer_ros.decoding import trajectory_from_msg as msg_to_trajectory
from tractor_trailer_ros.nodes.common import LATCHED_QOS
from tractor_trailer_ros.nodes.conversions import time_to_ns
from tractor_trailer_ros.nodes.trajectory_publisher import TrajectoryPublisherNode
from trajectory_msgs.msg import MultiDOFJointTrajectory


def _probe(ctx, executor, ns=''):
    probe = rclpy_node(ctx, 'probe', ns)
    got = {'traj': [], 'path': [], 'odom': []}
    probe.create_subscription(MultiDOFJointTrajectory, 'reference/trajectory',
                              got['traj'].append, LATCHED_QOS)
    probe.create_subscription(Path, 'reference/path', got['path'].append, LATCHED_QOS)
    probe.create_subscription(Odometry, 'reference/odom', got['odom'].append, 10)
    executor.add_node(probe)
    return probe, got


def rclpy_node(ctx, name, ns=''):
    import rclpy
    return rclpy.create_node(name, namespace=ns, context=ctx)


def test_publishes_plan_path_and_reference_samples(ctx, executor, spin):
    node = TrajectoryPublisherNode(context=ctx, parameter_overrides=[
        Parameter('start_on_odom', value=False), Parameter('sample_rate', value=20.0)])
    executor.add_node(node)
    probe, got = _probe(ctx, executor)
    assert spin(lambda: got['traj'] and got['path'] and len(got['odom']) >= 5)
    msg = got['traj'][-1]
    assert msg.header.frame_id == 'odom' and msg.joint_names == ['trailer']
    assert len(msg.points) == 201
    ref, start_ns = msg_to_trajectory(msg)
    paper = paper_reference()
    for t in (0.0, 2.5, 5.0, 10.0):
        np.testing.assert_allclose(ref.sample(t).z, paper.sample(t).z, atol=1e-9)
        np.testing.assert_allclose(ref.sample(t).dddz, paper.sample(t).dddz, atol=1e-9)
    assert not ref.reverse
    assert len(got['path'][-1].poses) == 201
    o = got['odom'][-1]
    assert o.header.frame_id == 'odom' and o.child_frame_id == 'trailer_reference'
    t = (time_to_ns(o.header.stamp) - start_ns) * 1e-9
    z = paper.sample(t).z
    assert o.pose.pose.position.x == pytest.approx(z[0], abs=1e-9)
    assert o.pose.pose.position.y == pytest.approx(z[1], abs=1e-9)


def test_waits_for_odometry_then_restarts_on_service(ctx, executor, spin):
    node = TrajectoryPublisherNode(context=ctx)
    executor.add_node(node)
    probe, got = _probe(ctx, executor)
    pub = probe.create_publisher(Odometry, 'trailer/odom', 10)
    executor.spin_once(timeout_sec=0.05)
    assert node.start_ns is None and not got['traj']
    assert spin(lambda: pub.get_subscription_count() > 0)
    pub.publish(Odometry())
    assert spin(lambda: bool(got['traj']))
    first = time_to_ns(got['traj'][-1].header.stamp)
    client = probe.create_client(Trigger, 'trajectory_publisher/restart')
    assert client.wait_for_service(timeout_sec=5.0)
    fut = client.call_async(Trigger.Request())
    assert spin(lambda: fut.done() and len(got['traj']) >= 2)
    assert fut.result().success
    assert time_to_ns(got['traj'][-1].header.stamp) >= first


def test_bad_duration_fails_at_start_naming_the_parameter(ctx):
    from rclpy.exceptions import InvalidParameterValueException
    with pytest.raises(InvalidParameterValueException) as exc:
        TrajectoryPublisherNode(context=ctx, parameter_overrides=[
            Parameter('duration', value=-1.0)])
    assert 'duration' in str(exc.value)
