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
    probe = rclpy_node(ctx, 'flatness_controller', ns)  # (plays the controller: controller_node)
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
    # started (no path_topic): it stops taking the odometry it no longer needs
    assert spin(lambda: node.odom_sub is None and pub.get_subscription_count() == 0)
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


def test_a_route_file_is_published_as_one_plan_with_its_cusp(ctx, executor, spin):
    """The dock route: forward then reverse; the controller's decoder finds both segments."""
    node = TrajectoryPublisherNode(context=ctx, parameter_overrides=[
        Parameter('start_on_odom', value=False), Parameter('route_file', value='dock'),
        Parameter('sample_rate', value=20.0)])
    executor.add_node(node)
    probe, got = _probe(ctx, executor)
    assert spin(lambda: got['traj'])
    plan, _ = msg_to_trajectory(got['traj'][-1])
    assert [s.reverse for s in plan.segments] == [False, True]
    assert plan.duration == pytest.approx(node.reference.duration, abs=1e-6)
    np.testing.assert_allclose(plan.sample(plan.duration).z, [9.0, 3.5], atol=1e-6)
    cusp = plan.offsets[1]
    np.testing.assert_allclose(plan.sample(cusp).z, [9.0, 7.0], atol=1e-3)
    assert np.hypot(*plan.sample(cusp).dz) < 1e-6  # they meet at rest


def _turn_path(frame='odom', n=120, seed=0):
    rng = np.random.default_rng(seed)
    msg = Path()
    msg.header.frame_id = frame
    from geometry_msgs.msg import PoseStamped
    pts = [(1.0 + 0.05 * i, 2.0) for i in range(60)] + [(4.0, 2.0 + 0.05 * i)
                                                        for i in range(1, n - 59)]
    for x, y in pts:
        ps = PoseStamped()
        ps.pose.position.x = x + rng.normal(0.0, 0.01)
        ps.pose.position.y = y + rng.normal(0.0, 0.01)
        ps.pose.orientation.w = 1.0
        msg.poses.append(ps)
    return msg


def _path_node(ctx, executor, spin):
    """Return a path_topic node, the probe's outputs and publishers (the pose: K at (1, 2))."""
    from tractor_trailer_ros.nodes.conversions import make_odometry, ns_to_time
    node = TrajectoryPublisherNode(context=ctx, parameter_overrides=[
        Parameter('path_topic', value='plan')])
    executor.add_node(node)
    probe, got = _probe(ctx, executor)
    odom = probe.create_publisher(Odometry, 'trailer/odom', 10)
    path_pub = probe.create_publisher(Path, 'plan', 10)
    assert spin(lambda: path_pub.get_subscription_count() > 0)

    def send_pose():
        odom.publish(make_odometry(ns_to_time(0), 'odom', 'trailer_link', 1.0, 2.0, 0.0, 0, 0))
    return node, got, odom, send_pose, path_pub


def test_a_received_path_is_planned_from_the_trailer_and_started(ctx, executor, spin):
    """path_topic: nothing until a path, then a plan from K along the trailer's heading."""
    node, got, _, send_pose, path_pub = _path_node(ctx, executor, spin)
    for _ in range(3):
        send_pose()
        executor.spin_once(timeout_sec=0.01)
    assert not got['traj'] and node.reference is None  # no plan before a path
    path_pub.publish(_turn_path('map'))  # another frame: refused
    path_pub.publish(_turn_path())
    assert spin(lambda: got['traj'])
    plan, _ = msg_to_trajectory(got['traj'][-1])
    np.testing.assert_allclose(plan.sample(0.0).z, [1.0, 2.0], atol=1e-9)
    end = _turn_path().poses[-1].pose.position
    assert np.hypot(*(plan.sample(plan.duration).z - [end.x, end.y])) < 1e-6
    assert len(got['traj']) == 1


def test_a_path_before_the_trailers_pose_is_planned_when_the_pose_comes(ctx, executor, spin):
    node, got, odom, send_pose, path_pub = _path_node(ctx, executor, spin)
    path_pub.publish(_turn_path())
    assert spin(lambda: node._pending_path is not None)
    assert not got['traj']
    assert spin(lambda: odom.get_subscription_count() > 0)
    send_pose()
    assert spin(lambda: got['traj'])
    plan, _ = msg_to_trajectory(got['traj'][-1])
    np.testing.assert_allclose(plan.sample(0.0).z, [1.0, 2.0], atol=1e-9)


def test_a_plan_starts_only_once_the_controller_subscribes(ctx, executor, spin):
    node = TrajectoryPublisherNode(context=ctx, parameter_overrides=[
        Parameter('start_on_odom', value=False), Parameter('sample_rate', value=20.0)])
    executor.add_node(node)
    other = rclpy_node(ctx, 'recorder')  # a subscriber that is not the controller
    got = []
    other.create_subscription(MultiDOFJointTrajectory, 'reference/trajectory', got.append,
                              LATCHED_QOS)
    executor.add_node(other)
    assert spin(lambda: node.count_subscribers('reference/trajectory') == 1)
    for _ in range(50):
        executor.spin_once(timeout_sec=0.01)
    assert node.start_ns is None and got == []  # no plan starts before the controller is there
    subscribed_ns = node.get_clock().now().nanoseconds
    probe, seen = _probe(ctx, executor)
    assert spin(lambda: seen['traj'] and got)
    assert msg_to_trajectory(seen['traj'][-1])[1] >= subscribed_ns


def _path(points, frame='odom'):
    from geometry_msgs.msg import PoseStamped
    msg = Path()
    msg.header.frame_id = frame
    for x, y in points:
        ps = PoseStamped()
        ps.pose.position.x, ps.pose.position.y = float(x), float(y)
        ps.pose.orientation.w = 1.0
        msg.poses.append(ps)
    return msg


@pytest.mark.parametrize('points,why', [
    ([], 'no poses'), ([(40.0, 2.0), (41.0, 2.0)], 'max_start_offset'),
    ([(1.0, 2.0), (3000.0, 2.0)], 'max_path_length')])
def test_a_path_it_cannot_plan_in_bounded_time_is_refused_in_one_line(ctx, executor, spin,
                                                                      points, why):
    node, got, _, send_pose, path_pub = _path_node(ctx, executor, spin)
    send_pose()
    assert spin(lambda: node.pose is not None)
    lines = []
    node.get_logger().error = lambda line, **kw: lines.append(line)
    path_pub.publish(_path(points))
    assert spin(lambda: lines)
    assert len(lines) == 1 and why in lines[0] and 'refused' in lines[0]
    assert node.reference is None and not got['traj']


def test_a_path_while_a_plan_runs_is_joined_onto_it_ahead(ctx, executor, spin):
    """Nav2 re-plans: the new plan starts replan_lead s ahead, where the running one is then."""
    node, got, _, send_pose, path_pub = _path_node(ctx, executor, spin)
    send_pose()
    assert spin(lambda: node.pose is not None)
    line = [(1.0 + 0.25 * k, 2.0) for k in range(80)]
    path_pub.publish(_path(line))
    assert spin(lambda: got['traj'])
    first, start = msg_to_trajectory(got['traj'][-1])
    assert spin(lambda: node.get_clock().now().nanoseconds > start + 2_000_000_000)
    path_pub.publish(_path([(x, y + 0.4) for x, y in line]))
    assert spin(lambda: len(got['traj']) == 2)
    second, start2 = msg_to_trajectory(got['traj'][-1])
    t_join = (start2 - start) * 1e-9
    assert 2.0 + 0.3 <= t_join < 2.0 + 0.3 + 1.0  # (replan_lead ahead of the path's arrival)
    a, b = first.sample(t_join), second.sample(0.0)
    assert np.hypot(*(a.z - b.z)) < 1e-3  # where the running plan is at the join
    assert np.hypot(*(a.dz - b.dz)) < 0.05  # at its speed (it was accelerating hard)
    assert np.hypot(*a.dz) > 0.1  # in motion: no stop
    assert abs(second.sample(second.duration).z[1] - 2.4) < 0.05
    # until the join, reference/odom is still the running plan's
    before = [o for o in got['odom'] if time_to_ns(o.header.stamp) < start2]
    o = before[-1]
    z = first.sample((time_to_ns(o.header.stamp) - start) * 1e-9).z
    assert o.pose.pose.position.x == pytest.approx(z[0], abs=1e-6)


def test_a_plan_starts_once_the_controllers_plan_relay_subscribes(ctx, executor, spin):
    """``plan_receiver: process``: the controller's child takes the plan, under its name."""
    node = TrajectoryPublisherNode(context=ctx, parameter_overrides=[
        Parameter('start_on_odom', value=False)])
    executor.add_node(node)
    assert not node._controller_ready()
    probe = rclpy_node(ctx, 'flatness_controller_plan_relay')
    probe.create_subscription(MultiDOFJointTrajectory, 'reference/trajectory', lambda m: None,
                              LATCHED_QOS)
    executor.add_node(probe)
    assert spin(lambda: node.traj_pub.get_subscription_count() > 0)
    assert spin(lambda: node.start_ns is not None)
