"""A colcon build puts the package where ``ros2 run`` looks, checked through ament_index_python."""

import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXECUTABLES = {'simulate', 'trajectory_publisher', 'flatness_controller', 'plant_simulator',
               'recorder', 'demo', 'analyze'}


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    colcon = shutil.which('colcon') or str(Path(sys.executable).parent / 'colcon')
    if not Path(colcon).exists():
        pytest.fail('colcon is not installed (scripts/setup_env.sh installs it)')
    ws = tmp_path_factory.mktemp('ws')
    (ws / 'src').mkdir()
    os.symlink(ROOT, ws / 'src' / 'tractor_trailer_ros')
    subprocess.run([colcon, '--log-base', str(ws / 'log'), 'build', '--build-base',
                    str(ws / 'build'), '--install-base', str(ws / 'install'), '--paths',
                    str(ws / 'src' / 'tractor_trailer_ros')],
                   cwd=ws, check=True, capture_output=True, timeout=300)
    return ws / 'install'


def _query(install, code):
    env = dict(os.environ, AMENT_PREFIX_PATH=str(install / 'tractor_trailer_ros'))
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                         text=True, check=True, cwd='/')
    return out.stdout.strip().splitlines()


def test_index_marker_package_xml_and_executables(install):
    lines = _query(install, '\n'.join([
        'from ament_index_python.packages import get_package_prefix, '
        'get_package_share_directory, get_packages_with_prefixes',
        "print(get_package_prefix('tractor_trailer_ros'))",
        "print(get_package_share_directory('tractor_trailer_ros'))",
        "print('tractor_trailer_ros' in get_packages_with_prefixes())"]))
    prefix, share, listed = Path(lines[0]), Path(lines[1]), lines[2]
    assert listed == 'True'
    assert (prefix / 'share/ament_index/resource_index/packages/tractor_trailer_ros').is_file()
    assert (share / 'package.xml').is_file()
    assert (share / 'config' / 'tractor_trailer.yaml').is_file()
    lib = prefix / 'lib' / 'tractor_trailer_ros'
    found = {p.name for p in lib.iterdir() if os.access(p, os.X_OK)}
    assert EXECUTABLES <= found


def test_installed_executable_runs(install):
    exe = install / 'tractor_trailer_ros' / 'lib' / 'tractor_trailer_ros' / 'simulate'
    site = next((install / 'tractor_trailer_ros' / 'lib').glob('python3*/site-packages'))
    env = dict(os.environ, AMENT_PREFIX_PATH=str(install / 'tractor_trailer_ros'),
               PYTHONPATH=os.pathsep.join([str(site), os.environ.get('PYTHONPATH', '')]))
    out = subprocess.run([sys.executable, str(exe), '--scenario', 'paper-consistent', '--json'],
                         env=env, capture_output=True, text=True, cwd='/', timeout=120)
    assert out.returncode == 0, out.stderr
    assert '"scenario": "paper-consistent"' in out.stdout
