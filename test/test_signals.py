"""Ctrl-C at any moment: during the imports of each executable, as ``ros2 run`` starts it."""

import os
import signal
import subprocess

from ament_index_python.packages import get_package_prefix
import pytest


def _executable(name):
    return os.path.join(get_package_prefix('tractor_trailer_ros'), 'lib', 'tractor_trailer_ros',
                        name)


@pytest.mark.parametrize('name,module', [
    ('flatness_controller', 'numpy'), ('trajectory_publisher', 'scipy'),
    ('plant_simulator', 'numpy'), ('recorder', 'rosbags'),
    ('fleet', 'tractor_trailer_ros.nodes.common'), ('simulate', 'numpy')])
def test_sigint_while_the_executable_imports_exits_0_without_a_traceback(name, module):
    # python -X importtime reports each import as it finishes: the signal lands inside them
    env = dict(os.environ, PYTHONPROFILEIMPORTTIME='1')
    args = ['--vehicles', '1'] if name == 'fleet' else []
    proc = subprocess.Popen([_executable(name), *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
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
