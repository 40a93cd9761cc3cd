"""Ctrl-C at any moment: during the imports of each executable, as ``ros2 run`` starts it."""

import fcntl
import os
import signal
import subprocess
import sys

from ament_index_python.packages import get_package_prefix
import pytest


def _executable(name):
    return os.path.join(get_package_prefix('tractor_trailer_ros'), 'lib', 'tractor_trailer_ros',
                        name)


@pytest.mark.parametrize('name,module', [
    ('flatness_controller', 'numpy'), ('trajectory_publisher', 'scipy'),
    ('plant_simulator', 'numpy'), ('recorder', 'rosbags'),
    ('fleet', 'tractor_trailer_ros.config_file'), ('simulate', 'numpy')])
def test_sigint_while_the_executable_imports_exits_0_without_a_traceback(name, module):
    # python -X importtime reports each import as it finishes: the signal lands inside them
    env = dict(os.environ, PYTHONPROFILEIMPORTTIME='1')
    args = ['--vehicles', '1'] if name == 'fleet' else []
    proc = subprocess.Popen([_executable(name), *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:  # a one-page pipe: the child cannot run more than 4 kB of import lines ahead of the
        # reading here (on a loaded machine it finished its imports before the signal came)
        fcntl.fcntl(proc.stderr.fileno(), fcntl.F_SETPIPE_SZ, 4096)
    except OSError:  # pragma: no cover - more than a page written already
        pass
    seen = []
    try:
        for line in proc.stderr:  # (the module is imported by every one of them)
            seen.append(line)
            if line.startswith('import time:') and line.split('|')[-1].strip() == module:
                break
        assert proc.poll() is None, ''.join(seen[-20:])
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    text = out + err
    assert proc.returncode == 0, text[-2000:]
    assert 'Traceback' not in text and 'KeyboardInterrupt' not in text, text[-2000:]


_FLOODED = """
import os, signal, subprocess, sys, time
from tractor_trailer_ros.nodes.common import ignore_stop_signals
def caught(signum, frame):
    pass
signal.signal(signal.SIGINT, caught)
flood = subprocess.Popen([sys.executable, '-c', (
    'import os, signal, sys\\n'
    'while True:\\n'
    '    try:\\n'
    '        os.kill(int(sys.argv[1]), signal.SIGINT)\\n'
    '    except ProcessLookupError:\\n'
    '        break\\n'), str(os.getpid())])
turns = 0
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end or turns < 1000:
    signal.signal(signal.SIGINT, caught)
    signal.signal(signal.SIGTERM, caught)
    ignore_stop_signals()
    turns += 1
signal.signal(signal.SIGINT, caught)
flood.kill()
flood.wait()
print('turns', turns)
"""


def test_stop_signals_become_ignored_without_the_race_message_under_a_flood_of_sigint():
    # the old plain signal.signal(SIGINT, SIG_IGN) printed "Signal 2 ignored due to race
    # condition" about twice a second of this flood (a CI run's Ctrl-C through ros2 launch)
    proc = subprocess.run([sys.executable, '-c', _FLOODED, '3'],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.startswith('turns'), proc.stdout + proc.stderr[-2000:]
    assert 'race condition' not in proc.stderr and 'Traceback' not in proc.stderr, \
        proc.stderr[-2000:]


def _children(pid):
    """Return the pids whose parent is ``pid`` (from /proc)."""
    out = []
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                with open(f'/proc/{entry}/stat') as f:
                    stat = f.read()
            except OSError:  # (gone meanwhile)
                continue
            if int(stat.rsplit(')', 1)[1].split()[1]) == pid:
                out.append(int(entry))
    return out


def _execed(pid):
    """Tell whether ``pid`` runs a Python of its own (past the fork, its exec done)."""
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as f:
            args = f.read().split(b'\0')
    except OSError:
        return False
    return b'-c' in args or b'-m' in args


def test_a_terminals_ctrl_c_while_the_plan_relay_starts_exits_0_and_ends_the_child():
    """``plan_receiver: process`` (the default): Ctrl-C reaches the whole foreground group."""
    proc = subprocess.Popen([_executable('flatness_controller')], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        children = []
        while not children and proc.poll() is None:  # (the relay's child, in its imports:
            children = [c for c in _children(proc.pid) if _execed(c)]  # past its exec)
        assert children, proc.communicate()[0][-2000:]
        os.killpg(proc.pid, signal.SIGINT)  # as a terminal does: the node's whole group
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, out[-2000:]
    assert 'Traceback' not in out and 'KeyboardInterrupt' not in out, out[-2000:]
    assert 'plan relay process ended' not in out, out[-2000:]
    for child in children:  # (stopped by the node: no orphan left)
        assert not os.path.exists(f'/proc/{child}') or 'Z' in open(f'/proc/{child}/stat').read(
        ).rsplit(')', 1)[1].split()[0]
