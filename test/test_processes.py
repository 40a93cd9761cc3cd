"""Three separate processes bring the trailer to the goal over DDS, ideal and realistic."""

import json
from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize('preset,tolerance', [(None, 0.02), ('realistic', 0.05)])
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
