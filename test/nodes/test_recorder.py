"""recorder in-process (types from the graph, QoS, values) and as a process (SIGINT, SIGKILL)."""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from nav_msgs.msg import Odometry, Path as PathMsg
import pytest
import rclpy
from rclpy.parameter import Parameter
from tractor_trailer_ros.bag.reader import read_bag
from tractor_trailer_ros.nodes.common import LATCHED_QOS
from tractor_trailer_ros.nodes.conversions import make_odometry, ns_to_time
from tractor_trailer_ros.nodes.recorder import RecorderNode
import yaml


def _odom(i):
    return make_odometry(ns_to_time(i * 10_000_000), 'odom', 'trailer_link', 0.1 * i, 2.0,
                         0.01 * i, 1.5, 0.0)


def test_records_discovered_types_with_their_qos(ctx, executor, spin, tmp_path):
    probe = rclpy.create_node('probe', context=ctx)
    odom_pub = probe.create_publisher(Odometry, 'trailer/odom', 10)
    path_pub = probe.create_publisher(PathMsg, 'reference/path', LATCHED_QOS)
    path_pub.publish(PathMsg())
    executor.add_node(probe)
    rec = RecorderNode(context=ctx, parameter_overrides=[
        Parameter('output_dir', value=str(tmp_path)),
        Parameter('topics', value=['trailer/odom', 'reference/path', 'not/published'])])
    executor.add_node(rec)
    assert spin(lambda: len(rec.subs) == 2 and odom_pub.get_subscription_count() > 0)
    for i in range(30):
        odom_pub.publish(_odom(i))
    assert spin(lambda: rec.received['/trailer/odom'] == 30
                and rec.received['/reference/path'] == 1)
    written = rec.close()
    assert written == {'/trailer/odom': 30, '/reference/path': 1, '/not/published': 0} or \
        written == {'/trailer/odom': 30, '/reference/path': 1}
    c = read_bag(str(rec.path), ['/trailer/odom', '/reference/path'])
    msgs = [m for _, m in c.messages['/trailer/odom']]
    assert [m.stamp_ns for m in msgs] == [i * 10_000_000 for i in range(30)]
    assert msgs[7].x == pytest.approx(0.7) and msgs[7].child_frame_id == 'trailer_link'
    assert c.types['/trailer/odom'] == 'nav_msgs/msg/Odometry'
    meta = yaml.safe_load((rec.path / 'metadata.yaml').read_text())
    topics = {t['topic_metadata']['name']: t['topic_metadata']
              for t in meta['rosbag2_bagfile_information']['topics_with_message_count']}
    assert topics['/reference/path']['offered_qos_profiles'][0]['durability'] == \
        'transient_local'


def test_flushes_on_the_wall_clock_also_under_a_stopped_sim_time(ctx, executor, spin, tmp_path):
    """flush_period is wall time: with use_sim_time and no /clock the bag still reaches disk."""
    probe = rclpy.create_node('probe', context=ctx)
    pub = probe.create_publisher(Odometry, 'trailer/odom', 10)
    executor.add_node(probe)
    rec = RecorderNode(context=ctx, parameter_overrides=[
        Parameter('output_dir', value=str(tmp_path)), Parameter('use_sim_time', value=True),
        Parameter('flush_period', value=0.05), Parameter('topics', value=['trailer/odom'])])
    executor.add_node(rec)
    assert spin(lambda: len(rec.subs) == 1 and pub.get_subscription_count() > 0)
    for i in range(5):
        pub.publish(_odom(i))
    assert spin(lambda: rec.received['/trailer/odom'] == 5)

    def on_disk() -> int:
        return len(read_bag(str(rec.path), ['/trailer/odom']).messages['/trailer/odom'])
    assert spin(lambda: on_disk() == 5)  # (the bag still open: only a flush puts them there)
    rec.close()


def _start_recorder(tmp_path):
    env = dict(os.environ)  # conftest set this session's ROS_DOMAIN_ID, loopback discovery
    return subprocess.Popen(
        [sys.executable, '-m', 'tractor_trailer_ros.nodes.recorder', '--ros-args',
         '-p', f'output_dir:={tmp_path}', '-p', 'topics:=[trailer/odom]',
         '-p', 'flush_period:=0.05', '-p', 'bag_name:=proc'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _publish_and_wait(tmp_path, n, proc):
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(context=ctx)
    from rclpy.executors import SingleThreadedExecutor
    node = rclpy.create_node('pub', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    # history for all n (reliable): nothing is dropped while the recorder's side of the match
    # completes (the publisher can see the reader before the reader sees the publisher)
    pub = node.create_publisher(Odometry, 'trailer/odom', max(100, n))
    deadline = time.monotonic() + 20
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    assert pub.get_subscription_count() > 0, 'recorder never subscribed'
    for i in range(n):
        pub.publish(_odom(i))
        ex.spin_once(timeout_sec=0.001)
    from rclpy.duration import Duration
    assert pub.wait_for_all_acked(Duration(seconds=20)), 'the recorder did not take them all'
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    bag_dir = next(tmp_path.glob('proc*'))
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:  # wait until everything is flushed to disk
        got = read_bag(str(bag_dir), ['/trailer/odom']).messages['/trailer/odom']
        if len(got) >= n:
            return bag_dir
    pytest.fail(f'recorder flushed only {len(got)} of {n}')


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_process_stopped_by_signal_holds_every_message(tmp_path, sig):
    proc = _start_recorder(tmp_path)
    try:
        bag_dir = _publish_and_wait(tmp_path, 200, proc)
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    assert 'received 200, written 200' in out
    c = read_bag(str(bag_dir), ['/trailer/odom'])
    assert c.complete and (bag_dir / 'metadata.yaml').is_file()
    assert len(c.messages['/trailer/odom']) == 200


def test_process_killed_keeps_messages_up_to_last_flush(tmp_path):
    proc = _start_recorder(tmp_path)
    try:
        bag_dir = _publish_and_wait(tmp_path, 150, proc)
        proc.kill()
        proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not (bag_dir / 'metadata.yaml').exists()
    c = read_bag(str(bag_dir), ['/trailer/odom'])
    msgs = [m for _, m in c.messages['/trailer/odom']]
    assert len(msgs) == 150
    assert [round(m.x, 6) for m in msgs] == [round(0.1 * i, 6) for i in range(150)]
    assert any('not closed' in n for n in c.notes)
    out = Path(tmp_path / 'recovered')
    from tractor_trailer_ros.bag.recover import recover
    counts = recover(str(bag_dir), str(out))
    assert counts == {'/trailer/odom': 150}
    assert read_bag(str(out), ['/trailer/odom']).complete


@pytest.mark.parametrize('where', ['a_file', 'under_a_file', '/proc/no_such', '/proc',
                                   '/sys/kernel'])
def test_a_bad_output_dir_is_refused_at_start_in_one_line(ctx, tmp_path, where):
    f = tmp_path / 'file'
    f.write_text('x')
    out = f if where == 'a_file' else f / 'sub' if where == 'under_a_file' else where
    with pytest.raises(ValueError, match='output_dir|cannot create the bag') as exc:
        RecorderNode(context=ctx, parameter_overrides=[Parameter('output_dir', value=str(out))])
    assert len(str(exc.value).splitlines()) == 1


def test_a_full_disk_closes_the_bag_with_what_was_written(ctx, executor, spin, tmp_path,
                                                          monkeypatch):
    import errno
    rec = RecorderNode(context=ctx, parameter_overrides=[
        Parameter('output_dir', value=str(tmp_path)), Parameter('topics', value=['odom_x']),
        Parameter('topic_types', value=['odom_x:nav_msgs/msg/Odometry'])])
    executor.add_node(rec)
    src = rclpy.create_node('src', context=ctx)
    pub = src.create_publisher(Odometry, 'odom_x', 10)
    executor.add_node(src)
    assert spin(lambda: pub.get_subscription_count() > 0)
    write = rec.bag.write
    calls = {'n': 0}

    def limited(topic, t_ns, data, msgtype=None):
        calls['n'] += 1
        if calls['n'] > 5:
            raise OSError(errno.ENOSPC, 'No space left on device')
        write(topic, t_ns, data, msgtype)

    monkeypatch.setattr(rec.bag, 'write', limited)
    for k in range(10):
        pub.publish(make_odometry(ns_to_time(k), 'odom', 'x', k, 0.0, 0.0, 0.0, 0.0))
    assert spin(lambda: rec.closed)
    assert isinstance(rec.write_error, OSError) and not rec.subs  # recording stopped
    assert rec.received['/odom_x'] == 6 and rec.close() == {'/odom_x': 5}
    meta = yaml.safe_load((rec.path / 'metadata.yaml').read_text())
    assert meta['rosbag2_bagfile_information']['message_count'] == 5
    assert len(read_bag(str(rec.path), ['/odom_x']).messages['/odom_x']) == 5


def test_a_topic_whose_type_changes_is_recorded_with_both_types(ctx, executor, spin, tmp_path):
    """The first publisher goes away, one of another type comes: nothing of either is lost."""
    from std_msgs.msg import Int32, String
    rec = RecorderNode(context=ctx, parameter_overrides=[
        Parameter('output_dir', value=str(tmp_path)), Parameter('topics', value=['changing']),
        Parameter('discovery_period', value=0.05)])
    executor.add_node(rec)
    from rclpy.context import Context
    other = Context()  # one DDS participant cannot hold both types of a topic: another one
    rclpy.init(context=other)
    src = rclpy.create_node('src', context=other)
    first = src.create_publisher(String, 'changing', 10)
    assert spin(lambda: first.get_subscription_count() > 0)
    for k in range(3):
        first.publish(String(data=f'm{k}'))
    assert spin(lambda: rec.received['/changing'] == 3)
    src.destroy_publisher(first)
    second = src.create_publisher(Int32, 'changing', 10)
    assert spin(lambda: second.get_subscription_count() > 0)
    for k in range(4):
        second.publish(Int32(data=k))
    assert spin(lambda: rec.received['/changing'] == 7)
    assert rec.close() == {'/changing': 7}
    msgs = [m for _, m in read_bag(str(rec.path), ['/changing']).messages['/changing']]
    assert [m.data for m in msgs] == ['m0', 'm1', 'm2', 0, 1, 2, 3]
    meta = yaml.safe_load((rec.path / 'metadata.yaml').read_text())
    assert sorted(t['topic_metadata']['type'] for t in
                  meta['rosbag2_bagfile_information']['topics_with_message_count']) == \
        ['std_msgs/msg/Int32', 'std_msgs/msg/String']
    src.destroy_node()
    rclpy.try_shutdown(context=other)


def test_a_real_file_size_limit_closes_the_bag_without_a_traceback(tmp_path):
    """RLIMIT_FSIZE as a full disk: the MCAP write fails inside rosbags; what was written stays."""
    import re
    import resource

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (64 * 1024, 64 * 1024))
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)

    proc = subprocess.Popen(
        [sys.executable, '-m', 'tractor_trailer_ros.nodes.recorder', '--ros-args',
         '-p', f'output_dir:={tmp_path}', '-p', 'topics:=[trailer/odom]',
         '-p', 'flush_period:=0.02', '-p', 'bag_name:=full'],
        env=dict(os.environ), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        preexec_fn=limit)
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('pub', context=ctx)
    pub = node.create_publisher(Odometry, 'trailer/odom', 100)
    try:
        deadline = time.monotonic() + 20
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert pub.get_subscription_count() > 0, 'recorder never subscribed'
        for i in range(600):  # about 430 kB, far beyond the limit
            pub.publish(_odom(i))
            time.sleep(0.002)
        while pub.get_subscription_count() > 0 and time.monotonic() < deadline:
            time.sleep(0.01)  # the recorder stops recording at the error
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0 and 'Traceback' not in out, out
    assert 'File too large' in out
    written = int(re.search(r'/trailer/odom: received \d+, written (\d+)', out).group(1))
    bag_dir = next(tmp_path.glob('full*'))
    meta = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())
    assert meta['rosbag2_bagfile_information']['message_count'] == written > 0
    msgs = read_bag(str(bag_dir), ['/trailer/odom']).messages['/trailer/odom']
    assert [round(m.x, 6) for _, m in msgs] == [round(0.1 * i, 6) for i in range(written)]
