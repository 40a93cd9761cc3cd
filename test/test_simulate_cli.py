"""The ``simulate`` entry point: JSON report, exact tracking, one-line errors."""

import json

import pytest

from tractor_trailer_ros.apps.simulate import main


def _json(capsys, *argv):
    assert main(list(argv) + ['--json']) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize('controller', ['paper', 'flat'])
def test_paper_consistent_is_exact_at_100_hz(capsys, controller):
    r = _json(capsys, '--scenario', 'paper-consistent', '--controller', controller)
    assert r['scenario'] == 'paper-consistent' and r['controller'] == controller
    assert r['control_rate'] == 100.0 and r['hitch_length'] == 0.5
    assert r['samples'] == 10001
    assert set(r['errors']) == {'x', 'y', 'v', 'v_tractor', 'position'}
    assert set(r['errors']['x']) == {'rms', 'min', 'max'}
    assert r['errors']['position']['rms'] < 1e-3


def test_paper_scenario_cannot_reach_table3(capsys):
    """Under q(0) = 0 and |omega| <= 1 rad/s both laws stay far above Table 3's 23.56 mm."""
    for controller in ('paper', 'flat'):
        r = _json(capsys, '--scenario', 'paper', '--controller', controller)
        assert r['errors']['x']['rms'] > 0.05 or r['errors']['y']['rms'] > 0.05


def test_markdown_table_lists_the_paper_beside(capsys):
    assert main(['--scenario', 'paper-consistent', '--hitch-length', '1.0']) == 0
    out = capsys.readouterr().out
    assert '| x error (mm) |' in out and '23.56' in out and 'd = 1.0 m' in out


@pytest.mark.parametrize('argv,needle', [
    (['--hitch-length', '0'], 'hitch_length'),
    (['--omega-max', '-1'], 'omega_max'),
    (['--params-file', '/nonexistent.yaml'], 'cannot read params file'),
])
def test_user_errors_are_one_line(capsys, argv, needle):
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert needle in err and 'Traceback' not in err and err.count('\n') == 1


def test_params_file_is_read(tmp_path, capsys):
    f = tmp_path / 'p.yaml'
    f.write_text('/**:\n  ros__parameters:\n    hitch_length: 0.8\n    controller: paper\n')
    r = _json(capsys, '--params-file', str(f), '--scenario', 'paper-consistent')
    assert r['hitch_length'] == 0.8 and r['controller'] == 'paper'
    f.write_text('not: [valid')
    assert main(['--params-file', str(f)]) == 1
    assert 'not valid YAML' in capsys.readouterr().err


def test_demo_takes_the_plant_presets_and_reaches_the_goal_over_topics(tmp_path, capsys):
    """With --plant realistic: the plant preset's files, over ROS in lock-step, to the goal."""
    from tractor_trailer_ros.apps.demo import main as demo
    assert demo(['--plant', 'realistic', '--seed', '2', '--json', '--output',
                 str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out['status'].startswith('goal reached') and out['goal_error'] <= 0.05
