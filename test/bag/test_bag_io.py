"""BagWriter round trips through rosbags and through mcap + mcap-ros2-support; cut-off files."""

import shutil

from mcap_ros2.reader import read_ros2_messages
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores
from tractor_trailer_ros.bag.reader import BagError, read_bag
from tractor_trailer_ros.bag.writer import BagWriter, new_bag_path, QosSpec
import yaml

STORE = get_typestore(Stores.ROS2_JAZZY)
Odometry = STORE.types['nav_msgs/msg/Odometry']


def _odom(i):
    stamp = STORE.types['builtin_interfaces/msg/Time'](sec=i // 100, nanosec=(i % 100) * 10**7)
    h = STORE.types['std_msgs/msg/Header'](stamp=stamp, frame_id='odom')
    pose = STORE.types['geometry_msgs/msg/PoseWithCovariance'](
        pose=STORE.types['geometry_msgs/msg/Pose'](
            position=STORE.types['geometry_msgs/msg/Point'](x=0.1 * i, y=-0.2 * i, z=0.0),
            orientation=STORE.types['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)),
        covariance=__import__('numpy').zeros(36))
    tw = STORE.types['geometry_msgs/msg/TwistWithCovariance'](
        twist=STORE.types['geometry_msgs/msg/Twist'](
            linear=STORE.types['geometry_msgs/msg/Vector3'](x=float(i), y=0.0, z=0.0),
            angular=STORE.types['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.5)),
        covariance=__import__('numpy').zeros(36))
    return Odometry(header=h, child_frame_id='trailer_link', pose=pose, twist=tw)


def _write(path, n=250, **kw):
    w = BagWriter(path, **kw)
    w.add_topic('/trailer/odom', 'nav_msgs/msg/Odometry', [QosSpec(depth=10)])
    w.add_topic('/reference/path', 'nav_msgs/msg/Path', [QosSpec(transient_local=True, depth=1)])
    for i in range(n):
        w.write('/trailer/odom', 1_000 + i * 10_000_000,
                bytes(STORE.serialize_cdr(_odom(i), 'nav_msgs/msg/Odometry')))
    return w


def test_round_trip_with_rosbags_and_mcap(tmp_path):
    path = tmp_path / 'bag'
    counts = _write(path).close()
    assert counts == {'/trailer/odom': 250, '/reference/path': 0}
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['message_count'] == 250
    qos = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
           for t in meta['topics_with_message_count']}
    assert qos['/reference/path'][0]['durability'] == 'transient_local'
    with Reader(path) as r:
        msgs = [(t, STORE.deserialize_cdr(raw, c.msgtype)) for c, t, raw in r.messages()]
    assert [t for t, _ in msgs] == [1_000 + i * 10_000_000 for i in range(250)]
    assert msgs[17][1].pose.pose.position.x == pytest.approx(1.7)
    assert msgs[17][1].header.stamp.nanosec == 17 * 10**7
    mcap_file = next(path.glob('*.mcap'))
    got = list(read_ros2_messages(str(mcap_file)))
    assert len(got) == 250
    assert got[42].channel.topic == '/trailer/odom'
    assert got[42].schema.encoding == 'ros2msg'
    assert got[42].ros_msg.twist.twist.linear.x == 42.0
    assert got[42].log_time_ns == 1_000 + 42 * 10_000_000


def test_never_overwrites_and_new_names_are_fresh(tmp_path):
    path = tmp_path / 'bag'
    _write(path, n=1).close()
    with pytest.raises(FileExistsError):
        BagWriter(path)
    a = new_bag_path(str(tmp_path), 'run')
    a.mkdir()
    assert new_bag_path(str(tmp_path), 'run') != a


def test_split_by_size(tmp_path):
    w = _write(tmp_path / 'bag', n=300, split_size=20_000)
    w.close()
    assert len(w.paths) > 1
    total = sum(len(read_bag(str(p), ['/trailer/odom']).messages['/trailer/odom'])
                for p in w.paths)
    assert total == 300


def test_unclosed_bag_readable_up_to_last_flush(tmp_path):
    path = tmp_path / 'bag'
    w = _write(path, n=120)
    w.flush()
    for i in range(120, 130):  # written after the flush, still in memory: lost on SIGKILL
        w.write('/trailer/odom', i, bytes(STORE.serialize_cdr(_odom(i), 'nav_msgs/msg/Odometry')))
    copy = tmp_path / 'killed'
    copy.mkdir()
    shutil.copy(next(path.glob('*.mcap')), copy / 'killed_0.mcap')  # as a SIGKILL leaves it
    w.close()
    c = read_bag(str(copy), ['/trailer/odom'])
    assert len(c.messages['/trailer/odom']) == 120
    assert any('not closed' in n for n in c.notes)


def test_cut_off_mcap_keeps_complete_messages(tmp_path):
    path = tmp_path / 'bag'
    w = _write(path, n=0)
    for k in range(8):
        for i in range(50):
            w.write('/trailer/odom', 10**10 + k * 10**9 + i,
                    bytes(STORE.serialize_cdr(_odom(i), 'nav_msgs/msg/Odometry')))
        w.flush()
    w.close()
    mcap_file = next(path.glob('*.mcap'))
    data = mcap_file.read_bytes()
    mcap_file.write_bytes(data[:len(data) // 2])
    c = read_bag(str(path), ['/trailer/odom'])
    assert not c.complete
    n = len(c.messages['/trailer/odom'])
    assert n % 50 == 0 and 100 <= n < 400  # whole flushed chunks only
    assert c.notes


def test_not_a_bag(tmp_path):
    with pytest.raises(BagError, match='no such file'):
        read_bag(str(tmp_path / 'missing'), ['/x'])
    with pytest.raises(BagError, match='not a rosbag2 bag'):
        read_bag(str(tmp_path), ['/x'])


@pytest.mark.parametrize('frame,child', [('odom', 'trailer_link'), ('', ''), ('a' * 13, 'bc')])
def test_fast_odometry_decoder_matches_full_deserialisation(frame, child):
    from tractor_trailer_ros.bag.reader import decode_odometry
    msg = _odom(123)
    msg.header.frame_id = frame
    msg.child_frame_id = child
    msg.pose.pose.orientation.z = 0.3
    msg.twist.twist.angular.z = -0.7
    raw = bytes(STORE.serialize_cdr(msg, 'nav_msgs/msg/Odometry'))
    full = STORE.deserialize_cdr(raw, 'nav_msgs/msg/Odometry')
    fast = decode_odometry(raw)
    assert fast.stamp_ns == full.header.stamp.sec * 10**9 + full.header.stamp.nanosec
    assert fast.frame_id == frame and fast.child_frame_id == child
    p, o = full.pose.pose.position, full.pose.pose.orientation
    lin, ang = full.twist.twist.linear, full.twist.twist.angular
    assert (fast.x, fast.y, fast.z, fast.qx, fast.qy, fast.qz, fast.qw) == (
        p.x, p.y, p.z, o.x, o.y, o.z, o.w)
    assert (fast.vx, fast.vy, fast.vz, fast.wx, fast.wy, fast.wz) == (
        lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
    assert fast.qz == 0.3 and fast.wz == -0.7


def test_split_by_duration(tmp_path):
    # 250 messages 10 ms apart = 2.49 s; a new bag every 1 s of receive time
    w = _write(tmp_path / 'bag', n=250, split_duration=1_000_000_000)
    w.close()
    assert [p.name for p in w.paths] == ['bag', 'bag_1', 'bag_2']
    counts = [len(read_bag(str(p), ['/trailer/odom']).messages['/trailer/odom'])
              for p in w.paths]
    assert sum(counts) == 250 and counts[0] == 101


def test_the_bulk_reader_gives_what_the_per_message_decoders_give(tmp_path):
    """Odometry with frame ids of mixed lengths, out of order, Twist and a Path."""
    from tractor_trailer_ros.bag.columns import OdometryColumns, TwistColumns
    from tractor_trailer_ros.bag.reader import _scan
    twist_t = STORE.types['geometry_msgs/msg/Twist']
    vec = STORE.types['geometry_msgs/msg/Vector3']
    path = tmp_path / 'bag'
    w = BagWriter(path)
    w.add_topic('/trailer/odom', 'nav_msgs/msg/Odometry', [QosSpec(depth=10)])
    w.add_topic('/cmd_vel', 'geometry_msgs/msg/Twist', [QosSpec(depth=10)])
    w.add_topic('/reference/path', 'nav_msgs/msg/Path', [QosSpec(depth=1)])
    for i in range(300):
        m = _odom(i)
        m.header.frame_id = 'odom' if i % 3 else 'map_' + 'x' * (i % 7)
        m.child_frame_id = 'trailer_link' if i % 5 else ''
        m.pose.pose.orientation.z = 0.001 * i
        t = 1_000 + (299 - i) * 10_000_000  # written out of order: sorted by receive time
        w.write('/trailer/odom', t, bytes(STORE.serialize_cdr(m, 'nav_msgs/msg/Odometry')))
        tw = twist_t(linear=vec(x=0.01 * i, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=-i))
        w.write('/cmd_vel', t + 5, bytes(STORE.serialize_cdr(tw, 'geometry_msgs/msg/Twist')))
    path_msg = STORE.types['nav_msgs/msg/Path'](header=_odom(0).header, poses=[])
    w.write('/reference/path', 7, bytes(STORE.serialize_cdr(path_msg, 'nav_msgs/msg/Path')))
    w.close()
    topics = ['/trailer/odom', '/cmd_vel', '/reference/path']
    bulk = read_bag(str(path), topics)
    slow = _scan(path, set(topics))
    assert isinstance(bulk.messages['/trailer/odom'], OdometryColumns)
    assert isinstance(bulk.messages['/cmd_vel'], TwistColumns)
    assert bulk.types == slow.types
    for topic in topics:
        a, b = list(bulk.messages[topic]), slow.messages[topic]
        assert [t for t, _ in a] == [t for t, _ in b] and len(a) == len(b) > 0
    assert [m for _, m in bulk.messages['/trailer/odom']] == [
        m for _, m in slow.messages['/trailer/odom']]
    for (_, fa), (_, fb) in zip(bulk.messages['/cmd_vel'], slow.messages['/cmd_vel']):
        assert (fa.linear.x, fa.angular.z) == (fb.linear.x, fb.angular.z)
    assert bulk.messages['/reference/path'][0][1].header.frame_id == 'odom'
