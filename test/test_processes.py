"""Three separate processes bring the trailer to the goal over DDS, ideal and realistic."""

import json
from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize('preset,tolerance', [
    pytest.param(None, 0.02, marks=pytest.mark.slow), ('realistic', 0.05)])
def test_three_processes_reach_the_goal(preset, tolerance):
    """Realistic: drive limits, lag, noise, 30 ms delay, d 5 % off, on the wall clock."""
    cmd = [sys.executable, str(ROOT / 'scripts' / 'three_processes.py'),
           '--tolerance', str(tolerance)] + (['--preset', preset] if preset else [])
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result['ok'] and result['final_error'] < tolerance
    assert result['status'].startswith('goal reached')
    assert result['cmd_vel_nonzero'] > 500


@pytest.mark.parametrize('preset', [pytest.param(None, marks=pytest.mark.slow), 'realistic'])
def test_three_processes_with_the_mpc_law_start_at_once_and_reach_the_goal(preset):
    """controller: mpc, wall clock, an ordinary 1 s start_delay: prepared, solving in a thread."""
    cmd = [sys.executable, str(ROOT / 'scripts' / 'three_processes.py'), '--controller', 'mpc',
           '--start-delay', '1.0', '--tolerance', '0.05'] + (['--preset', preset] if preset
                                                             else [])
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=150)
    assert out.returncode == 0, out.stdout + out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result['ok'] and result['final_error'] < 0.05
    assert result['status'].startswith('goal reached')
    diag = result['diagnostics']
    # it solved all along the 10 s plan (at least once a second; how often is the machine's:
    # 200 at mpc_period 0.05 s on a quiet one, 62-92 with two busy loops; bench/mpc.py times it)
    assert diag['controller'] == 'mpc' and int(diag['mpc_solves']) >= 10
    assert int(diag['mpc_failed']) == 0
    # moving as soon as the plan starts (the time it takes is measured in bench/mpc.py)
    assert result['first_command_delay'] is not None and result['first_command_delay'] > 0.0


@pytest.mark.parametrize('preset', [pytest.param(None, marks=pytest.mark.slow), 'realistic'])
def test_three_processes_follow_a_planners_path(preset):
    """A dense, noisy nav_msgs/Path with a 90 deg turn, sent once on 'plan', wall clock."""
    cmd = [sys.executable, str(ROOT / 'scripts' / 'three_processes.py'), '--path',
           '--tolerance', '0.05'] + (['--preset', preset] if preset else [])
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=150)
    assert out.returncode == 0, out.stdout + out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result['ok'] and result['final_error'] < 0.05
    assert result['goal'] == [4.0, 4.0] and result['status'].startswith('goal reached')
    assert result['max_cross_track'] < 0.15


def test_sigint_under_an_odometry_flood_exits_cleanly_with_a_zero_twist():
    """Three rounds: SIGINT while 1 kHz of trailer odometry arrives; exit 0, no traceback."""
    import os
    import signal
    import time

    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from tractor_trailer_ros.nodes.conversions import make_odometry, ns_to_time
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('flood', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    cmds = []
    node.create_subscription(Twist, 'cmd_vel', cmds.append, 100)
    pub = node.create_publisher(Odometry, 'trailer/odom', 100)
    try:
        for _ in range(3):
            proc = subprocess.Popen(
                [sys.executable, '-m', 'tractor_trailer_ros.nodes.flatness_controller'],
                env=dict(os.environ), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                text=True)
            deadline = time.monotonic() + 30
            while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.01)
            n0 = len(cmds)
            k = 0
            while (len(cmds) < n0 + 20 or k < 500) and time.monotonic() < deadline:
                pub.publish(make_odometry(ns_to_time(k), 'odom', 'trailer_link', 0.0, 0.0,
                                          0.0, 0.0, 0.0))
                k += 1
                ex.spin_once(timeout_sec=0.001)
            proc.send_signal(signal.SIGINT)
            while proc.poll() is None and time.monotonic() < deadline:
                pub.publish(make_odometry(ns_to_time(k), 'odom', 'trailer_link', 0.0, 0.0,
                                          0.0, 0.0, 0.0))
                k += 1
                ex.spin_once(timeout_sec=0.001)
            out, _ = proc.communicate(timeout=20)
            assert proc.returncode == 0 and 'Traceback' not in out, out
            assert k >= 500 and len(cmds) > n0
            assert (cmds[-1].linear.x, cmds[-1].angular.z) == (0.0, 0.0)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_a_fleet_of_three_keeps_its_vehicles_apart_and_each_reaches_its_goal(tmp_path):
    """``fleet --vehicles 3 --record``: /agv1../agv3, each to its own goal, one bag of all."""
    out = subprocess.run([sys.executable, '-m', 'tractor_trailer_ros.apps.fleet',
                          '--vehicles', '3', '--json', '--timeout', '90',
                          '--record', str(tmp_path)],
                         capture_output=True, text=True, timeout=150)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    result = json.loads(out.stdout.strip().splitlines()[-1])
    ns = [v['namespace'] for v in result['vehicles']]
    assert ns == ['/agv1', '/agv2', '/agv3'] and not result['errors']
    for v in result['vehicles']:
        # goals 8 m apart: a vehicle driven by another's commands would be metres off; within
        # the goal tolerance (0.05 m) on the wall clock, also on a loaded machine
        assert v['reached'] and v['goal_error'] <= 0.05 and v['position_rms'] < 0.05
    # one bag, analysed per vehicle
    from tractor_trailer_ros.apps.analyze import main as analyze
    import contextlib
    import io
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert analyze([result['bag'], '--json'] + sum(
            (['--namespace', f'/agv{i}'] for i in (1, 2, 3)), [])) == 0
    reports = json.loads(buf.getvalue())
    assert [r['namespace'] for r in reports] == ['/agv1', '/agv2', '/agv3']
    for r in reports:
        assert r['samples'] > 500 and r['errors']['position']['rms'] < 0.05


WATCHDOG = """
import time
from tractor_trailer_ros.nodes.common import teardown_watchdog
with teardown_watchdog(5.0):
    pass  # a teardown in time: the watchdog is cancelled
with teardown_watchdog(0.3):
    time.sleep(30)
"""

GIL_HELD = """
import ctypes
from tractor_trailer_ros.nodes import common
common.TEARDOWN_GRACE = 0.5
with common.teardown_watchdog(0.3):
    ctypes.PyDLL(None).sleep(30)  # (a C call that keeps the GIL: no Python thread runs)
"""


def test_the_teardown_watchdog_ends_a_hung_block_and_lets_a_quick_one_pass():
    out = subprocess.run([sys.executable, '-c', WATCHDOG], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 1 and out.stderr.count('Timeout (0.3 s)') == 1, out.stderr
    assert 'line 7 in <module>' in out.stderr  # the hung thread's traceback


def test_the_teardown_watchdog_ends_a_block_that_holds_the_gil():
    """The Python thread cannot run: faulthandler's C watchdog ends it TEARDOWN_GRACE later."""
    out = subprocess.run([sys.executable, '-c', GIL_HELD], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 1 and 'Timeout (0:00:00.800000)!' in out.stderr, out.stderr


HUNG_TEARDOWN = """
import sys, time
from tractor_trailer_ros.apps import demo, fleet
from tractor_trailer_ros.nodes import common
common.TEARDOWN_TIMEOUT = 1.0
demo.System.destroy = lambda self: time.sleep(3600)  # a teardown that never returns
sys.exit(fleet.main(['--vehicles', '1', '--worker', '1', '--timeout', '60']))
"""


def test_a_worker_whose_teardown_hangs_reports_first_then_exits_on_its_watchdog():
    """Fast DDS can deadlock destroying a participant: the results are out before, and it ends."""
    out = subprocess.run([sys.executable, '-c', HUNG_TEARDOWN], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 1, out.stderr[-2000:]
    (line,) = [ln for ln in out.stdout.splitlines() if ln.startswith('[{')]
    (vehicle,) = json.loads(line)
    assert vehicle['namespace'] == '/agv1' and vehicle['reached']
    assert 'Timeout (1.0 s)' in out.stderr  # the watchdog, with the threads' tracebacks


def test_ctrl_c_stops_a_fleet_at_once_with_what_it_has():
    """SIGINT to the fleet and its workers (a terminal's Ctrl-C): exit 130 within seconds."""
    import os
    import signal
    import time
    # (as from a terminal: a suite run in the background of a non-interactive shell has SIGINT
    # ignored, and a child inherits that)
    proc = subprocess.Popen([sys.executable, '-m', 'tractor_trailer_ros.apps.fleet',
                             '--vehicles', '2', '--processes', '1', '--json'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    worker, deadline = None, time.monotonic() + 60.0
    while time.monotonic() < deadline:  # a worker with DDS threads: its context is up
        for pid in filter(str.isdigit, os.listdir('/proc')):
            try:
                cmd = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
                if b'--worker' in cmd and len(os.listdir(f'/proc/{pid}/task')) > 5:
                    worker = int(pid)
            except OSError:
                continue
        if worker is not None:
            break
        time.sleep(0.05)
    assert worker is not None
    sent = time.monotonic()
    for pid in (proc.pid, worker):
        os.kill(pid, signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err[-2000:]
    assert time.monotonic() - sent < 30.0
    result = json.loads(out.strip().splitlines()[-1])
    assert any('interrupted' in e for e in result['errors'])
    assert all(isinstance(v['status'], str) for v in result['vehicles'])


def test_three_processes_drive_a_tugger_train_to_the_goal():
    """hitch_lengths [0.5, 0.5] on the realistic preset: the last cart within 5 cm (#26)."""
    cmd = [sys.executable, str(ROOT / 'scripts' / 'three_processes.py'), '--preset',
           'realistic', '--hitch-lengths', '0.5,0.5', '--tolerance', '0.05']
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=150)
    assert out.returncode == 0, out.stdout + out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result['ok'] and result['final_error'] < 0.05
    assert result['status'].startswith('goal reached')
    assert result['joints'] == ['hitch_joint_1', 'hitch_joint_2']
    assert result['diagnostics']['jackknifes'] == '0'
    try:
        import tf2_msgs  # noqa: F401
    except ImportError:
        pytest.skip('tf2_msgs (ros-extras) is not installed: /tf not checked')
    assert result['tf'] == ['odom -> base_link', 'odom -> trailer_link',
                            'odom -> trailer_link_1']
