"""cdr.py: the control loop's messages read from their bytes as rosbags' decoder reads them."""

import random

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
