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


@pytest.mark.parametrize('d,frame', [(0.5, 'odom'), (1.25, 'agv3/odom')])
def test_packed_vehicle_markers_equal_rclpy_serialization(d, frame):
    """markers.VehiclePacker: the vehicle_markers message, without building it."""
    pytest.importorskip('visualization_msgs.msg', reason='visualization_msgs is not installed')
    from visualization_msgs.msg import MarkerArray
    from tractor_trailer_ros.nodes.markers import vehicle_markers, VehiclePacker
    packer = VehiclePacker(d, frame)
    rng = random.Random(5)
    for _ in range(50):
        ns = rng.randrange(0, 2 ** 40)
        q = [rng.uniform(-1e3, 1e3), rng.uniform(-1e3, 1e3), rng.uniform(-7, 7),
             rng.uniform(-7, 7)]
        expected = serialize_message(vehicle_markers(q, d, frame, ns_to_time(ns)))
        raw = packer.pack(ns, q)
        assert len(raw) == len(expected)
        # (float32 colours compared as serialized: a message object holds them as doubles)
        assert deserialize_message(raw, MarkerArray) == deserialize_message(expected,
                                                                            MarkerArray)


def test_encoded_diagnostics_equal_rclpy_serialization():
    """cdr.encode_diagnostics: any status count, empty and UTF-8 strings, any value count."""
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from tractor_trailer_ros.cdr import encode_diagnostics
    rng = random.Random(7)

    def text() -> str:
        return ''.join(rng.choice('ab_/: 1.é') for _ in range(rng.randrange(0, 12)))

    for _ in range(300):
        statuses = [(rng.randrange(0, 4), text(), text(), text(),
                     [(text(), text()) for _ in range(rng.randrange(0, 6))])
                    for _ in range(rng.randrange(0, 4))]
        ns, frame = rng.randrange(0, 2 ** 40), text()
        expected = DiagnosticArray(status=[
            DiagnosticStatus(level=bytes([level]), name=name, message=message,
                             hardware_id=hw, values=[KeyValue(key=k, value=v) for k, v in kv])
            for level, name, message, hw, kv in statuses])
        expected.header.stamp = Time(sec=ns // 10 ** 9, nanosec=ns % 10 ** 9)
        expected.header.frame_id = frame
        raw = encode_diagnostics(ns, statuses, frame)
        assert len(raw) == len(serialize_message(expected))
        assert deserialize_message(raw, DiagnosticArray) == expected


def test_packed_train_markers_draw_every_cart_as_rclpy_serializes_them():
    """A tugger train's markers (#26): one outline per cart, every drawbar, packed in place."""
    pytest.importorskip('visualization_msgs.msg', reason='visualization_msgs is not installed')
    from visualization_msgs.msg import MarkerArray
    from tractor_trailer_ros.core.train import axles, Train
    from tractor_trailer_ros.nodes.markers import outlines, vehicle_markers, VehiclePacker
    train = Train((0.5, 0.6, 0.4), (0.0, 0.2, 0.1))
    packer = VehiclePacker(0.4, 'odom', train)
    rng = random.Random(7)
    for _ in range(20):
        ns = rng.randrange(0, 2 ** 40)
        q = [rng.uniform(-10, 10), rng.uniform(-10, 10)]
        q += [rng.uniform(-3, 3) for _ in range(4)]
        msg = vehicle_markers(q, 0.4, 'odom', ns_to_time(ns), train=train)
        assert [(m.ns, m.id) for m in msg.markers] == [('tractor', 0), ('trailer', 0),
                                                       ('hitch', 0), ('trailer', 1),
                                                       ('trailer', 2)]
        assert deserialize_message(packer.pack(ns, q), MarkerArray) == deserialize_message(
            serialize_message(msg), MarkerArray)
        # every drawbar ends on an axle: the last cart's K, ..., the tractor's P
        bars = outlines(q, 0.4, train)['hitch']
        ends = {(round(x, 9), round(y, 9)) for x, y in bars[0::4] + bars[3::4]}
        assert ends == {(round(x, 9), round(y, 9)) for x, y in axles(q, train)}
