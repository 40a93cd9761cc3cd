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


@pytest.mark.parametrize('plant,goal_tol,heading_tol',
                         [(None, 0.02, 0.02), ('realistic', 0.05, 0.05)])
def test_route_dock_backs_the_trailer_in(capsys, plant, goal_tol, heading_tol):
    """Drive past the dock, stop, back in: at the dock, square to it, no jackknife."""
    argv = ['--route', 'dock', '--json']  # the package's config/routes/dock.yaml
    argv += ['--plant', plant, '--seed', '4'] if plant else []
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out['goal_error'] <= goal_tol and out['final_heading_error'] <= heading_tol
    assert not out['jackknifed'] and out['status'].startswith('goal reached')
    assert out['max_cross_track'] < 0.3
    assert out['duration'] >= out['optimal_duration'] > 0.0
    assert [s['direction'] for s in out['segments']] == ['forward', 'reverse']


def test_a_bad_route_file_is_one_line(tmp_path, capsys):
    bad = tmp_path / 'r.yaml'
    bad.write_text('segments:\n  - direction: forward\n'
                   '    waypoints: [[0, 0], [3, 0], [0, 0.02]]\n')
    assert main(['--route', str(bad)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith('simulate: error: route file') and 'hairpin' in err
    assert len(err.splitlines()) == 1


def test_demo_follows_the_dock_route_over_topics(tmp_path, capsys):
    """With --route dock --plant realistic: the route file planned by trajectory_publisher."""
    from tractor_trailer_ros.apps.demo import main as demo
    assert demo(['--route', 'dock', '--plant', 'realistic', '--seed', '1', '--json',
                 '--output', str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out['status'].startswith('goal reached') and out['goal_error'] <= 0.05
    assert out['final_heading_error'] <= 0.05 and out['max_cross_track'] < 0.3
    assert [s['direction'] for s in out['segments']] == ['forward', 'reverse']
    # the bag holds the route: its one cusp at (9, 7), drawn by analyze --plots
    from tractor_trailer_ros.analysis.bag_analysis import analyze
    from tractor_trailer_ros.analysis.plots import write_plots
    from tractor_trailer_ros.core.metrics import cusp_indices
    a = analyze(out['bag'], hitch_length=0.5)
    cusps = cusp_indices(a.series.v_trailer_ref)
    assert len(cusps) == 1
    x, y = a.series.x_ref[cusps[0]], a.series.y_ref[cusps[0]]
    assert abs(x - 9.0) < 0.05 and abs(y - 7.0) < 0.05
    assert any(f.endswith('path.png') for f in map(str, write_plots(a, str(tmp_path / 'p'))))


def test_a_train_of_two_carts_tracks_the_papers_s_curve_and_reports_each_joint(capsys):
    r = _json(capsys, '--scenario', 'paper-consistent', '--hitch-lengths', '0.5,0.5')
    assert r['hitch_lengths'] == [0.5, 0.5] and r['hitch_offsets'] == [0.0, 0.0]
    assert r['position_rms'] <= 1e-4 and r['goal_reached'] and not r['jackknifed']
    assert len(r['max_hitch_angles']) == 2
    r = _json(capsys, '--scenario', 'figure-eight', '--hitch-lengths', '0.5,0.5')
    assert r['goal_reached'] and 0.5 < min(r['max_hitch_angles']) < 1.2  # (it turns)


@pytest.mark.slow
def test_a_train_on_the_stress_preset_reaches_the_goal_its_approach_driven_by_mpc(capsys):
    """Two carts, flat: the end of a figure-eight 7 cm beside the goal, then within 5 cm."""
    r = _json(capsys, '--scenario', 'figure-eight', '--controller', 'flat', '--hitch-lengths',
              '0.5,0.5', '--plant', 'stress', '--seed', '0')
    assert r['controller'] == 'flat' and not r['jackknifed']
    assert r['goal_reached'] and r['goal_error'] < 0.05, r['status']


def test_an_off_axle_hitch_is_driven_by_the_mpc_law(capsys):
    r = _json(capsys, '--hitch-lengths', '0.5', '--hitch-offsets', '0.2', '--t-end', '1')
    assert r['controller'] == 'mpc' and r['hitch_offsets'] == [0.2]
    assert r['samples'] == 101 and 0.0 < r['J'] < 1.0 and not r['jackknifed']


def test_goal_and_duration_set_the_s_curve(capsys):
    r = _json(capsys, '--scenario', 'paper-consistent', '--controller', 'flat', '--goal', '8,4',
              '--duration', '12')
    assert r['samples'] == 12001 and r['errors']['position']['rms'] < 1e-3


@pytest.mark.parametrize('argv,needle', [
    (['--hitch-lengths', '0.5,0.5', '--hitch-offsets', '0.2,0', '--controller', 'flat'],
     '--controller mpc'),
    (['--hitch-lengths', '0.5,0.5', '--route', 'dock'], 'not a --route'),
    (['--hitch-lengths', '0.5,0.5', '--controller', 'paper'], '--controller mpc'),
    (['--hitch-lengths', '0.5,0,0.5'], 'hitch length'),
    (['--scenario', 'figure-eight', '--goal', '1,2'], 'paper-consistent'),
])
def test_train_and_s_curve_mistakes_are_one_line(capsys, argv, needle):
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.startswith('simulate: error:') and needle in err and err.count('\n') == 1


def test_a_tugger_train_on_the_realistic_plant_reaches_the_goal(capsys):
    """The supervised loop for two carts: drive limits, lag, noise, delay (#26)."""
    r = _json(capsys, '--scenario', 'paper-consistent', '--plant', 'realistic',
              '--hitch-lengths', '0.5,0.5')
    assert r['goal_reached'] and r['goal_error'] < 0.05, r['status']
    assert len(r['max_hitch_angles']) == 2 and not r['jackknifed']
    assert r['errors']['position']['rms'] < 0.03  # (10.8 mm, seed 0)
