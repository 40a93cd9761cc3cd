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
