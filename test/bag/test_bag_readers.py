"""The package's bags as other tools read them: rosbags' AnyReader and mcap_ros2, whole."""

import json
from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from tractor_trailer_ros.analysis.bag_analysis import analyze
from tractor_trailer_ros.apps.analyze import main as analyze_main
from tractor_trailer_ros.apps.demo import build_system, spin_until_finished
from tractor_trailer_ros.config_file import node_values, preset_files
from tractor_trailer_ros.core.parameters import NODES


@pytest.fixture(scope='module', params=[('ideal', ''), ('realistic', 'agv1')],
                ids=['ideal', 'realistic-agv1'])
def demo_bag(request, tmp_path_factory):
    """Record a demo run; give (bag, the recorder's written counts, namespace, plant)."""
    plant, ns = request.param
    out = tmp_path_factory.mktemp('bags')
    ctx = Context()
    rclpy.init(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    params = dict(node_values(preset_files(plant), NODES), controller='flat')
    system = build_system(ctx, 'paper', params, namespace=ns, output_dir=str(out))
    try:
        # a limit changed at run time (ros2 param set): the bag must show the one in force
        assert system.controller.set_parameters([Parameter('omega_max', value=0.8)])[0].successful
        for n in system.nodes:
            ex.add_node(n)
        assert spin_until_finished(ex, [system], wall_timeout=120.0, tail=0.3)
        bag = system.recorder.path
        written = system.recorder.close()
    finally:
        system.destroy()
        ex.shutdown()
        rclpy.try_shutdown(context=ctx)
    return Path(bag), written, ns, plant


def test_rosbags_anyreader_deserializes_every_message_of_every_topic(demo_bag):
    from rosbags.highlevel import AnyReader
    bag, written, ns, _ = demo_bag
    counts = {}
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)  # raises on a size mismatch
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    assert counts == {t: n for t, n in written.items() if n}
    assert counts[f"{'/' + ns if ns else ''}/joint_states"] > 100


def test_mcap_ros2_decodes_every_message_of_every_topic(demo_bag):
    from mcap_ros2.reader import read_ros2_messages
    bag, written, _, _ = demo_bag
    counts = {}
    for f in sorted(bag.glob('*.mcap')):
        for m in read_ros2_messages(str(f)):
            assert m.ros_msg is not None
            counts[m.channel.topic] = counts.get(m.channel.topic, 0) + 1
    assert counts == {t: n for t, n in written.items() if n}


def test_analyze_finds_the_vehicle_names_the_law_and_the_limit_in_force(
        demo_bag, capsys, tmp_path):
    bag, _, ns, _ = demo_bag
    assert analyze_main([str(bag), '--json', '--plots', str(tmp_path)]) == 0  # no flags
    out = capsys.readouterr()
    report = json.loads(out.out)
    assert report['controller'] == 'flat'
    assert report.get('namespace', '') == (f'/{ns}' if ns else '')
    if ns:
        assert f'trailer/odom found under /{ns}' in out.err
    prefix = f'/{ns}/' if ns else ''
    a = analyze(str(bag), {k: prefix + v for k, v in (
        ('trailer', 'trailer/odom'), ('tractor', 'tractor/odom'), ('cmd', 'cmd_vel'),
        ('trajectory', 'reference/trajectory'), ('active', 'reference/active'),
        ('reference', 'reference/odom'), ('diagnostics', 'diagnostics'))})
    assert a.controller == 'flat'
    assert {v for _, v in a.limits['omega_max']} == {0.8}  # set at run time, not the default
    lo, hi = a.window
    assert lo == 0.0 and 10.0 <= hi < 12.0  # the plan's window (fit_plan may slow it)
    assert -1.0 < a.cmd_t.min() and a.cmd_t.max() < 60.0  # seconds on the plan's axis
    assert (tmp_path / 'inputs.png').stat().st_size > 0


def test_a_bag_without_the_plan_gives_command_times_in_seconds(demo_bag):
    bag, _, ns, _ = demo_bag
    prefix = f'/{ns}/' if ns else '/'
    a = analyze(str(bag), {'trailer': prefix + 'trailer/odom', 'tractor': prefix + 'tractor/odom',
                           'cmd': prefix + 'cmd_vel', 'reference': prefix + 'reference/odom',
                           'trajectory': 'not_recorded', 'active': 'not_recorded'})
    assert a.cmd_t.max() < 60.0 and a.window[1] < 60.0
