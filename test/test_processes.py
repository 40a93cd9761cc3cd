"""Three separate processes with their defaults bring the trailer to the goal over DDS."""

import json
from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]


def test_three_processes_reach_the_goal():
    out = subprocess.run([sys.executable, str(ROOT / 'scripts' / 'three_processes.py'),
                          '--tolerance', '0.02'], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result['ok'] and result['final_error'] < 0.02
    assert result['cmd_vel_nonzero'] > 500
