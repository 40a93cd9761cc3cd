"""cdr.py: the control loop's messages read from their bytes as rosbags' decoder reads them."""

import random
import struct

import numpy as np
import pytest
from rosbags.typesys import get_typestore, Stores
from tractor_trailer_ros.cdr import CdrError, decode_odometry, decode_twist

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types


def _twist(lx, az):
    v3 = T['geometry_msgs/msg/Vector3']
    return T['geometry_msgs/msg/Twist'](
        linear=v3(x=lx, y=0.25, z=-0.5), angular=v3(x=1.5, y=-2.5, z=az))


@pytest.mark.parametrize('frame', ['', 'b', 'base_link', 'x' * 9])
def test_twist_stamped_and_twist_decode_as_rosbags_encodes_them(frame):
    stamp = T['builtin_interfaces/msg/Time'](sec=12, nanosec=345_000_000)
    msg = T['geometry_msgs/msg/TwistStamped'](
        header=T['std_msgs/msg/Header'](stamp=stamp, frame_id=frame), twist=_twist(0.7, -0.3))
    raw = bytes(STORE.serialize_cdr(msg, 'geometry_msgs/msg/TwistStamped'))
    assert decode_twist(raw, stamped=True) == (12_345_000_000, 0.7, -0.3)
    raw = bytes(STORE.serialize_cdr(_twist(-1.25, 2.0), 'geometry_msgs/msg/Twist'))
    assert decode_twist(raw, stamped=False) == (None, -1.25, 2.0)


def _odometry_bytes(frame='odom', child='trailer_link'):
    stamp = T['builtin_interfaces/msg/Time'](sec=3, nanosec=5)
    pose = T['geometry_msgs/msg/PoseWithCovariance'](pose=T['geometry_msgs/msg/Pose'](
        position=T['geometry_msgs/msg/Point'](x=1.0, y=2.0, z=0.0),
        orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.6, w=0.8)),
        covariance=np.arange(36.0))
    tw = T['geometry_msgs/msg/TwistWithCovariance'](
        twist=_twist(0.5, 0.1), covariance=np.arange(36.0))
    msg = T['nav_msgs/msg/Odometry'](header=T['std_msgs/msg/Header'](stamp=stamp, frame_id=frame),
                                     child_frame_id=child, pose=pose, twist=tw)
    return bytes(STORE.serialize_cdr(msg, 'nav_msgs/msg/Odometry'))


def test_bad_bytes_are_a_cdr_error_never_another_exception():
    raw = _odometry_bytes()
    assert decode_odometry(raw)[:5] == (3_000_000_005, 'odom', 'trailer_link', 1.0, 2.0)
    with pytest.raises(CdrError, match='big-endian'):
        decode_odometry(b'\x00\x00\x00\x00' + raw[4:])
    with pytest.raises(CdrError, match='encapsulation'):
        decode_odometry(b'\x07')
    with pytest.raises(CdrError, match='truncated'):
        decode_odometry(raw[:-8])
    with pytest.raises(CdrError, match='string'):
        decode_odometry(raw[:12] + b'\xff\xff\xff\x7f' + raw[16:])
    bad_utf8 = bytearray(raw)
    bad_utf8[16] = 0xff  # first byte of 'odom'
    with pytest.raises(CdrError, match='UTF-8'):
        decode_odometry(bytes(bad_utf8))
    rng = random.Random(7)
    for _ in range(3000):  # truncations and flipped bytes: a result or a CdrError
        b = bytearray(raw[:rng.randrange(len(raw) + 1)])
        for _ in range(rng.randrange(4)):
            if b:
                b[rng.randrange(len(b))] = rng.randrange(256)
        for decode in (decode_odometry, lambda r: decode_twist(r, True),
                       lambda r: decode_twist(r, False)):
            try:
                decode(bytes(b))
            except CdrError:
                pass


def test_plans_and_paths_encode_as_rclpy_serializes_and_decode_back():
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path
    from rclpy.serialization import deserialize_message, serialize_message
    from tractor_trailer_ros.cdr import decode_path, decode_trajectory, restamp
    from tractor_trailer_ros.core.planner import CubicSCurve
    from tractor_trailer_ros.nodes.conversions import EncodedPlan, ns_to_time
    from tractor_trailer_ros.nodes.conversions import trajectory_to_msg, trajectory_to_path
    ref = CubicSCurve((0.0, 0.0), (5.0, 15.0), 10.0)
    start = 1_700_000_000_123_456_789
    enc = EncodedPlan.of(ref, 50.0, 0.5, 'odom')
    traj, path = enc.stamped(start)
    msg = trajectory_to_msg(ref, ns_to_time(start), 'odom', 'trailer', 50.0, 0.5)
    assert deserialize_message(traj, type(msg)) == msg
    assert deserialize_message(path, Path) == trajectory_to_path(msg)  # (stamps: at their times)
    plan = decode_trajectory(traj, 10_000)
    assert plan.stamp_ns == start and plan.frame_id == 'odom' and len(plan.times) == 501
    np.testing.assert_array_equal(plan.transforms[:, 0], [p.transforms[0].translation.x
                                                          for p in msg.points])
    with pytest.raises(CdrError, match='max_plan_knots'):
        decode_trajectory(traj, 500)
    assert deserialize_message(restamp(traj, [4], [7]), type(msg)).header.stamp.nanosec == 7
    other = Path()
    other.header.frame_id = 'map'
    for i, frame in enumerate(['', 'a', 'odom', 'a_long_frame_name']):  # every padding
        ps = PoseStamped()
        ps.header.frame_id = frame
        ps.pose.position.x, ps.pose.position.y = 0.5 * i, -1.0 * i
        other.poses.append(ps)
    _, frame, xy = decode_path(bytes(serialize_message(other)), 10)
    assert frame == 'map'
    np.testing.assert_array_equal(xy, [[0.0, 0.0], [0.5, -1.0], [1.0, -2.0], [1.5, -3.0]])
    with pytest.raises(CdrError):
        decode_path(bytes(serialize_message(other))[:-9], 10)


def _trajectory_msg(frame, joints, counts, seed):
    """Build a MultiDOFJointTrajectory of (transforms, velocities, accelerations) per point."""
    from geometry_msgs.msg import Transform, Twist
    from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
    rng = np.random.default_rng(seed)
    msg = MultiDOFJointTrajectory()
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = 17, 250
    msg.joint_names = joints
    for i, (m_tf, m_vel, m_acc) in enumerate(counts):
        pt = MultiDOFJointTrajectoryPoint()
        for _ in range(m_tf):
            tf = Transform()
            (tf.translation.x, tf.translation.y, tf.translation.z, tf.rotation.x,
             tf.rotation.y, tf.rotation.z, tf.rotation.w) = (float(v) for v in rng.normal(size=7))
            pt.transforms.append(tf)
        for rows, m in ((pt.velocities, m_vel), (pt.accelerations, m_acc)):
            for _ in range(m):
                tw = Twist()
                (tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.x, tw.angular.y,
                 tw.angular.z) = (float(v) for v in rng.normal(size=6))
                rows.append(tw)
        pt.time_from_start.sec, pt.time_from_start.nanosec = i, 10_000_000 * i
        msg.points.append(pt)
    return msg


@pytest.mark.parametrize('frame', ['', 'o', 'odom', 'map_', 'a_long_frame'])
@pytest.mark.parametrize('joints', [[], ['trailer'], ['a', 'bc']])
def test_regular_plans_decode_strided_as_point_by_point_and_as_rclpy(frame, joints):
    from rclpy.serialization import serialize_message
    from tractor_trailer_ros.cdr import _body, _looped_points, _regular_points
    from tractor_trailer_ros.cdr import decode_trajectory, trajectory_header
    msg = _trajectory_msg(frame, joints, [(1, 1, 1)] * 5, seed=len(frame) + len(joints))
    raw = bytes(serialize_message(msg))
    _, _, _, n, pos = trajectory_header(raw)
    strided = _regular_points(_body(raw), pos, n)
    assert strided is not None  # (the frame and joints move the points' alignment: both kinds)
    for got, want in zip(strided, _looped_points(_body(raw), pos, n)):
        np.testing.assert_array_equal(got, want)
    one = bytes(serialize_message(_trajectory_msg(frame, joints, [(1, 1, 1)], seed=1)))
    _, _, _, n1, pos1 = trajectory_header(one)
    for got, want in zip(_regular_points(_body(one), pos1, n1),
                         _looped_points(_body(one), pos1, n1)):
        np.testing.assert_array_equal(got, want)
    plan = decode_trajectory(raw, 10)
    assert (plan.stamp_ns, plan.frame_id, plan.joint_names) == (17_000_000_250, frame, joints)
    np.testing.assert_array_equal(plan.times, [i + 0.01 * i for i in range(5)])
    for i, pt in enumerate(msg.points):
        tr, rot = pt.transforms[0].translation, pt.transforms[0].rotation
        assert list(plan.transforms[i]) == [tr.x, tr.y, tr.z, rot.x, rot.y, rot.z, rot.w]
        assert plan.velocities[i, 0] == pt.velocities[0].linear.x
        assert plan.accelerations[i, 5] == pt.accelerations[0].angular.z


def test_irregular_plans_are_read_point_by_point_and_truncation_is_an_error():
    from rclpy.serialization import serialize_message
    from tractor_trailer_ros.cdr import decode_trajectory
    msg = _trajectory_msg('odom', ['trailer'], [(1, 1, 1), (2, 0, 1), (1, 1, 0), (1, 2, 1)], 3)
    raw = bytes(serialize_message(msg))
    plan = decode_trajectory(raw, 10)
    assert plan.transforms[1, 0] == msg.points[1].transforms[0].translation.x  # (the first)
    assert not plan.velocities[1].any() and not plan.accelerations[2].any()
    assert plan.velocities[3, 1] == msg.points[3].velocities[0].linear.y
    regular = bytes(serialize_message(_trajectory_msg('odom', [], [(1, 1, 1)] * 3, 4)))
    for cut in (1, 8, 60):
        with pytest.raises(CdrError, match='truncated'):
            decode_trajectory(regular[:-cut], 10)


def test_restamp_in_place_changes_only_the_stamp_of_a_writable_buffer():
    from tractor_trailer_ros.cdr import decode_trajectory, restamp, restamp_in_place, writable
    from rclpy.serialization import serialize_message
    raw = bytes(serialize_message(_trajectory_msg('odom', ['trailer'], [(1, 1, 1)] * 4, 5)))
    buf = memoryview(np.frombuffer(raw, dtype=np.uint8).copy())
    assert writable(buf) and writable(bytearray(raw)) and not writable(raw)
    assert not writable(memoryview(raw))
    assert restamp_in_place(buf, 4, 1_234_000_000_567) is buf
    assert bytes(buf) == restamp(raw, [4], [1_234_000_000_567])
    assert decode_trajectory(buf, 10).stamp_ns == 1_234_000_000_567


@pytest.mark.parametrize('path_frame', ['', 'map', 'odom_'])
@pytest.mark.parametrize('pose_frame', ['', 'm', 'map', 'odom', 'a_frame', 'a_frame_name'])
def test_paths_decode_strided_as_pose_by_pose(path_frame, pose_frame):
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path
    from rclpy.serialization import serialize_message
    from tractor_trailer_ros.cdr import _body, _count, _looped_path, _regular_path, _string
    from tractor_trailer_ros.cdr import decode_path
    rng = np.random.default_rng(len(pose_frame))
    for frames in ([pose_frame] * 7, [pose_frame] * 6 + [pose_frame + 'x'], [pose_frame] * 2):
        msg = Path()
        msg.header.frame_id = path_frame
        for frame in frames:
            ps = PoseStamped()
            ps.header.frame_id = frame
            ps.pose.position.x, ps.pose.position.y = (float(v) for v in rng.normal(size=2))
            msg.poses.append(ps)
        raw = bytes(serialize_message(msg))
        _, pos = _string(_body(raw), 8)
        n, pos = _count(_body(raw), pos, 'poses', 100)
        strided = _regular_path(_body(raw), pos, n)
        assert (strided is not None) == (len(set(frames)) == 1 and n > 2)
        want = [[p.pose.position.x, p.pose.position.y] for p in msg.poses]
        np.testing.assert_array_equal(_looped_path(_body(raw), pos, n), want)
        if strided is not None:
            np.testing.assert_array_equal(strided, want)
        _, got_frame, xy = decode_path(raw, 100)
        assert got_frame == path_frame
        np.testing.assert_array_equal(xy, want)
        with pytest.raises(CdrError, match='truncated'):
            decode_path(raw[:-20], 100)


@pytest.mark.parametrize('n', [0, 1, 2, 5])
@pytest.mark.parametrize('frame,joint', [('', ''), ('odom', 'trailer'), ('map_', 'a'),
                                         ('a_long_frame', 'trailer_axle')])
def test_plans_and_paths_encode_as_rclpy_serializes_them_to_the_padding(n, frame, joint):
    # (rclpy leaves its padding bytes unset: the same length, the same message back)
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path
    from rclpy.serialization import deserialize_message, serialize_message
    from tractor_trailer_ros.cdr import encode_path, encode_trajectory
    msg = _trajectory_msg(frame, [joint], [(1, 1, 1)] * n, seed=n)
    times = [2.5, 0.9999999999, 1e-9, 3.0, 7.123456789][:n]
    for pt, t in zip(msg.points, times):
        pt.time_from_start.sec = int(np.floor(t))
        pt.time_from_start.nanosec = int(round((t - np.floor(t)) * 1e9))
        if pt.time_from_start.nanosec >= 1_000_000_000:
            pt.time_from_start.sec += 1
            pt.time_from_start.nanosec -= 1_000_000_000

    def row(tf):
        return [tf.translation.x, tf.translation.y, tf.translation.z, tf.rotation.x,
                tf.rotation.y, tf.rotation.z, tf.rotation.w]

    def twist(tw):
        return [tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.x, tw.angular.y, tw.angular.z]

    mine = encode_trajectory(17_000_000_250, frame, joint, times,
                             np.array([row(p.transforms[0]) for p in msg.points]).reshape(n, 7),
                             np.array([twist(p.velocities[0]) for p in msg.points]).reshape(n, 6),
                             np.array([twist(p.accelerations[0])
                                       for p in msg.points]).reshape(n, 6))
    assert len(mine) == len(serialize_message(msg)) and deserialize_message(mine, type(msg)) == msg
    path = Path()
    path.header.frame_id = frame
    path.header.stamp.sec, path.header.stamp.nanosec = 3, 4
    stamps = [5_000_000_006 * (i + 1) for i in range(n)]
    poses = np.random.default_rng(n).normal(size=(n, 7))
    for stamp, pose in zip(stamps, poses):
        ps = PoseStamped()
        ps.header.frame_id = frame
        ps.header.stamp.sec, ps.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        (ps.pose.position.x, ps.pose.position.y, ps.pose.position.z, ps.pose.orientation.x,
         ps.pose.orientation.y, ps.pose.orientation.z, ps.pose.orientation.w) = (
            float(v) for v in pose)
        path.poses.append(ps)
    offsets = []
    raw = encode_path(3_000_000_004, frame, stamps, poses, offsets)
    assert len(raw) == len(serialize_message(path)) and deserialize_message(raw, Path) == path
    assert len(offsets) == n + 1
    for at, stamp in zip(offsets, [3_000_000_004] + stamps):
        assert raw[at:at + 8] == struct.pack('<iI', *divmod(stamp, 1_000_000_000))
