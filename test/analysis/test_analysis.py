"""Offline analysis: agreement with metrics computed live, cut-off bags, CLI errors, plots."""

import json
import shutil

from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from tractor_trailer_ros.analysis.bag_analysis import analyze
from tractor_trailer_ros.apps.analyze import main
from tractor_trailer_ros.apps.demo import build_system, spin_until_finished
from tractor_trailer_ros.bag.writer import BagWriter
from tractor_trailer_ros.core.metrics import tracking_errors, TrackingSeries
from tractor_trailer_ros.decoding import trajectory_from_msg as msg_to_trajectory
from tractor_trailer_ros.nodes.common import LATCHED_QOS
from tractor_trailer_ros.nodes.conversions import time_to_ns
from trajectory_msgs.msg import MultiDOFJointTrajectory

AGREE_TOL = 1e-9


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """Record a closed-loop run (paper scenario, flat) recorded, with what a probe saw live."""
    from rclpy.context import Context
    out = tmp_path_factory.mktemp('bags')
    ctx = Context()
    rclpy.init(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    system = build_system(ctx, 'paper', {'controller': 'flat'}, output_dir=str(out))
    probe = rclpy.create_node('probe', context=ctx)
    live = {'trailer': [], 'tractor': [], 'traj': []}
    probe.create_subscription(Odometry, 'trailer/odom', live['trailer'].append, 1000)
    probe.create_subscription(Odometry, 'tractor/odom', live['tractor'].append, 1000)
    probe.create_subscription(MultiDOFJointTrajectory, 'reference/trajectory',
                              live['traj'].append, LATCHED_QOS)
    try:
        for n in system.nodes + [probe]:
            ex.add_node(n)
        assert spin_until_finished(ex, [system], wall_timeout=120.0, tail=0.3)
        bag = system.recorder.path
    finally:
        system.destroy()
        probe.destroy_node()
        ex.shutdown()
        rclpy.try_shutdown(context=ctx)
    return bag, live


def _live_errors(live, d=0.5):
    ref, start = msg_to_trajectory(live['traj'][-1])
    v_tr = {time_to_ns(m.header.stamp): m.twist.twist.linear.x for m in live['tractor']}
    rows = []
    for m in live['trailer']:
        tau = (time_to_ns(m.header.stamp) - start) * 1e-9
        if 0.0 <= tau <= ref.duration and time_to_ns(m.header.stamp) in v_tr:
            st = ref.state(tau, d)
            p = m.pose.pose.position
            rows.append((tau, p.x, p.y, st.x, st.y, m.twist.twist.linear.x, st.v_trailer,
                         v_tr[time_to_ns(m.header.stamp)], st.v))
    return tracking_errors(TrackingSeries(*np.array(rows).T))


def test_bag_analysis_equals_live_metrics(recorded):
    bag, live = recorded
    a = analyze(str(bag))
    assert a.hitch_length == pytest.approx(0.5, abs=1e-9)  # measured from the poses
    live_e = _live_errors(live)
    for key, stats in live_e.items():
        for stat, value in stats.items():
            assert a.errors[key][stat] == pytest.approx(value, abs=AGREE_TOL), (key, stat)
    assert len(a.series.t) == 1001


def test_cli_json_csv_and_plots(recorded, tmp_path, capsys):
    bag, _ = recorded
    assert main([str(bag), '--json', '--csv', str(tmp_path / 's.csv'),
                 '--plots', str(tmp_path / 'plots'), '--controller', 'flat']) == 0
    report = json.loads(capsys.readouterr().out)
    assert report['controller'] == 'flat' and report['samples'] == 1001
    assert set(report['errors']) == {'x', 'y', 'v', 'v_tractor', 'position'}
    lines = (tmp_path / 's.csv').read_text().splitlines()
    assert lines[0].startswith('t,x,y,x_ref') and len(lines) == 1002
    pngs = sorted(p.name for p in (tmp_path / 'plots').glob('*.png'))
    assert pngs == ['errors.png', 'inputs.png', 'path.png', 'v.png', 'x.png', 'y.png']
    assert all((tmp_path / 'plots' / p).stat().st_size > 10_000 for p in pngs)


def test_window(recorded):
    bag, _ = recorded
    a = analyze(str(bag), t_start=5.0, t_end=10.0)
    assert a.series.t.min() >= 5.0 - 1e-9 and a.series.t.max() <= 10.0 + 1e-9
    assert len(a.series.t) == 501


def test_bag_cut_off_mid_mcap(recorded, tmp_path, capsys):
    bag, _ = recorded
    cut = tmp_path / 'cut'
    shutil.copytree(bag, cut)
    f = next(cut.glob('*.mcap'))
    data = f.read_bytes()
    f.write_bytes(data[:int(len(data) * 0.6)])
    rc = main([str(cut), '--json'])
    captured = capsys.readouterr()
    assert 'Traceback' not in captured.err
    if rc == 0:
        report = json.loads(captured.out)
        assert not report['complete'] and report['notes']
        assert 0 < report['samples'] < 1001
    else:
        assert rc == 1 and captured.err.startswith('analyze: error:')


@pytest.mark.parametrize('case', ['missing', 'not_a_bag', 'no_topics', 'empty'])
def test_user_errors_are_one_line(tmp_path, capsys, case):
    path = tmp_path / case
    if case == 'not_a_bag':
        path.mkdir()
        (path / 'notes.txt').write_text('hello')
    elif case in ('no_topics', 'empty'):
        w = BagWriter(path)
        if case == 'no_topics':
            w.add_topic('/chatter', 'std_msgs/msg/String')
            w.write('/chatter', 1, bytes.fromhex('000100000600000068656c6c6f0000'))
        w.close()
    assert main([str(path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith('analyze: error:') and err.count('\n') == 1 and 'Traceback' not in err


@pytest.mark.parametrize('bad', ['nan', '-1', '0'])
def test_a_bad_hitch_length_is_one_line_and_exit_1(recorded, capsys, bad):
    bag, _ = recorded
    assert main([str(bag), '--hitch-length', bad, '--json']) == 1
    err = capsys.readouterr().err
    assert err.startswith('analyze: error: --hitch-length') and len(err.splitlines()) == 1


@pytest.mark.parametrize('keep', ['summary', 'few_bytes'])
def test_a_cut_mcap_is_read_or_refused_in_one_line(recorded, tmp_path, capsys, keep):
    bag, _ = recorded
    src = next(bag.glob('*.mcap'))
    data = src.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) - 1500] if keep == 'summary' else data[:12])
    code = main([str(cut), '--json'])
    err = capsys.readouterr().err
    assert 'Traceback' not in err
    if keep == 'summary':
        assert code == 0 and 'cut off or damaged' in err
    else:
        assert code == 1 and err.startswith('analyze: error:')


def test_recover_refuses_garbage_and_writes_nothing(tmp_path, capsys):
    from tractor_trailer_ros.bag.recover import main as recover_main
    src = tmp_path / 'junk'
    src.mkdir()
    (src / 'x.mcap').write_bytes(b'\x89MCAP0\r\n' + bytes(range(256)) * 4)
    assert recover_main([str(src), str(tmp_path / 'out')]) == 1
    assert 'no readable message' in capsys.readouterr().err
    assert not (tmp_path / 'out').exists()


def test_the_plan_as_tracked_on_reference_active_is_what_the_run_is_measured_against(tmp_path):
    """A plan started 2.5 s late (reference/active): measured from it, not from its stamp."""
    from rclpy.serialization import serialize_message
    from tractor_trailer_ros.bag.writer import QosSpec
    from tractor_trailer_ros.core.planner import paper_reference
    from tractor_trailer_ros.nodes.conversions import make_odometry, ns_to_time
    from tractor_trailer_ros.nodes.conversions import retimed_trajectory, trajectory_to_msg
    ref, d = paper_reference(), 0.5
    pub_ns, run_ns = 1_000_000_000, 3_500_000_000
    traj_type = 'trajectory_msgs/msg/MultiDOFJointTrajectory'
    w = BagWriter(tmp_path / 'bag')
    w.add_topic('/trailer/odom', 'nav_msgs/msg/Odometry', [QosSpec(depth=10)])
    for topic in ('/reference/trajectory', '/reference/active'):
        w.add_topic(topic, traj_type, [QosSpec(transient_local=True, depth=1)])
    plan = trajectory_to_msg(ref, ns_to_time(pub_ns), 'odom', 'trailer', 100.0, d)
    w.write('/reference/trajectory', pub_ns, bytes(serialize_message(plan)))
    w.write('/reference/active', run_ns, bytes(serialize_message(retimed_trajectory(plan,
                                                                                    run_ns))))
    for k in range(1001):  # the trailer exactly on the plan as started on arrival
        st, stamp = ref.state(0.01 * k, d), run_ns + k * 10_000_000
        w.write('/trailer/odom', stamp, bytes(serialize_message(make_odometry(
            ns_to_time(stamp), 'odom', 'trailer_link', st.x, st.y, st.theta, st.v_trailer,
            st.theta_dot))))
    w.close()
    a = analyze(str(tmp_path / 'bag'), hitch_length=d)
    assert a.errors['position']['max'] < 1e-6 and len(a.series.t) == 1001
    assert any('started the plan 2.50 s after its published start' in n for n in a.notes)
    stale = analyze(str(tmp_path / 'bag'), topics={'active': 'not_recorded'}, hitch_length=d)
    assert stale.errors['position']['max'] > 1.0  # against the published clock: metres off
