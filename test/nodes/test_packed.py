"""
packed.py: bytes packed in place decode to the message rclpy would serialize.

(Compared as decoded messages: the CDR's alignment padding is whatever memory held.)
"""

import math
import random

from nav_msgs.msg import Odometry
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from tractor_trailer_ros.nodes.conversions import make_odometry, make_transform, ns_to_time
from tractor_trailer_ros.nodes.packed import odometry_packer, PackedMessage


@pytest.mark.parametrize('frame,child', [('odom', 'trailer_link'), ('map', 'b'), ('', 'x' * 17)])
def test_packed_odometry_equals_rclpy_serialization(frame, child):
    packer = odometry_packer(frame, child)
    rng = random.Random(3)
    for _ in range(50):
        ns = rng.randrange(0, 2 ** 40)
        x, y, yaw, v, w = (rng.uniform(-1e3, 1e3) for _ in range(5))
        raw = packer.pack(ns, x, y, math.sin(0.5 * yaw), math.cos(0.5 * yaw), v, w)
        expected = make_odometry(ns_to_time(ns), frame, child, x, y, yaw, v, w)
        assert len(raw) == len(serialize_message(expected))
        assert deserialize_message(raw, Odometry) == expected


def test_packed_joint_state_and_tf_equal_rclpy_serialization():
    packer = PackedMessage(JointState(name=['hitch_joint'], position=[0.0], velocity=[0.0]),
                           ['header.stamp'], ['position[0]', 'velocity[0]'])
    raw = packer.pack(1_500_000_123, 0.25, -0.125)
    msg = deserialize_message(raw, JointState)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1, 500_000_123)
    assert list(msg.name) == ['hitch_joint'] and list(msg.position) == [0.25]
    assert list(msg.velocity) == [-0.125] and list(msg.effort) == []
    tf2_msgs = pytest.importorskip('tf2_msgs.msg', reason='tf2_msgs is not installed')
    proto = tf2_msgs.TFMessage(transforms=[
        make_transform(ns_to_time(0), 'odom', body, 0.0, 0.0, 0.0)
        for body in ('base_link', 'trailer_link')])
    packer = PackedMessage(proto, ['transforms[0].header.stamp', 'transforms[1].header.stamp'],
                           [f'transforms[{k}].transform.{f}' for k in (0, 1) for f in (
                               'translation.x', 'translation.y', 'rotation.z', 'rotation.w')])
    raw = packer.pack(7_000_000_001, 1.0, 2.0, math.sin(0.1), math.cos(0.1),
                      3.0, 4.0, math.sin(0.2), math.cos(0.2))
    assert deserialize_message(raw, tf2_msgs.TFMessage) == tf2_msgs.TFMessage(transforms=[
        make_transform(ns_to_time(7_000_000_001), 'odom', 'base_link', 1.0, 2.0, 0.2),
        make_transform(ns_to_time(7_000_000_001), 'odom', 'trailer_link', 3.0, 4.0, 0.4)])


def test_a_field_that_is_not_in_the_message_is_refused():
    with pytest.raises(AttributeError):
        PackedMessage(JointState(), ['header.stamp'], ['nothing'])
    with pytest.raises(IndexError):  # an empty sequence has no element to pack
        PackedMessage(JointState(), ['header.stamp'], ['position[0]'])
