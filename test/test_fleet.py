"""The fleet's parameters: presets cycled over the vehicles, per-vehicle sections, clear errors."""

import pytest

from tractor_trailer_ros.apps.fleet import main, vehicle_params
from tractor_trailer_ros.config_file import key_matches, load_params, sections_missed


def test_presets_cycle_over_the_vehicles_and_the_fleet_layer_triggers_on_odometry():
    ps = [vehicle_params(i, ['realistic', 'stress'], seed=10) for i in (1, 2, 3)]
    assert [p['plant_preset'] for p in ps] == ['realistic', 'stress', 'realistic']
    assert ps[0]['drive_lag'] == ps[2]['drive_lag'] != ps[1]['drive_lag']
    assert [p['noise_seed'] for p in ps] == [11, 12, 13]
    assert all(p['trigger'] == 'odometry' for p in ps)
    ideal = vehicle_params(1)
    assert ideal['plant_preset'] == 'ideal' and ideal['drive_lag'] == 0.0


def test_a_section_of_one_namespace_sets_only_that_vehicle(tmp_path):
    f = tmp_path / 'mine.yaml'
    f.write_text('flatness_controller:\n  ros__parameters:\n    v_eps: 0.2\n'
                 '/agv2/**:\n  ros__parameters:\n    hitch_length: 0.6\n'
                 '/agv3/flatness_controller:\n  ros__parameters:\n'
                 '    controller: paper\n    trigger: timer\n')
    ps = {i: vehicle_params(i, params_files=[str(f)]) for i in (1, 2, 3)}
    assert [ps[i]['hitch_length'] for i in (1, 2, 3)] == [0.5, 0.6, 0.5]
    assert [ps[i]['controller'] for i in (1, 2, 3)] == ['flat', 'flat', 'paper']
    assert [ps[i]['trigger'] for i in (1, 2, 3)] == ['odometry', 'odometry', 'timer']
    assert all(ps[i]['v_eps'] == 0.2 for i in (1, 2, 3))


def test_sections_match_node_names_as_rcl_does():
    fqn = '/agv4/plant_simulator'
    for key in ('/**', '/agv4/**', '/**/plant_simulator', '/agv4/plant_simulator',
                '/*/plant_simulator', 'agv4/plant_simulator', '/agv4/*'):
        assert key_matches(key, fqn), key
    for key in ('plant_simulator', '/plant_simulator', '/agv1/**', '/**/flatness_controller',
                '/agv4/plant', '/*/*/plant_simulator'):
        assert not key_matches(key, fqn), key
    assert key_matches('plant_simulator', '/plant_simulator')
    assert key_matches('/**/plant_simulator', '/plant_simulator')


def test_a_params_file_is_read_as_rcl_reads_it_nested_namespaces_and_order(tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text('/**/flatness_controller:\n  ros__parameters:\n    v_eps: 0.2\n'
                 '/**:\n  ros__parameters:\n    v_eps: 0.3\n    hitch_length: 0.6\n'
                 'agv1:\n  flatness_controller:\n    ros__parameters:\n'
                 '      goal: {tolerance: 0.1}\n'
                 'flatness_controller:\n  ros__parameters:\n    v_max: 1.0\n')
    # in file order, as rcl applies one file: the later /** wins over the node's section
    assert load_params(str(f), 'flatness_controller', 'agv1') == {
        'v_eps': 0.3, 'hitch_length': 0.6, 'goal.tolerance': 0.1}
    assert load_params(str(f), 'flatness_controller') == {
        'v_eps': 0.3, 'hitch_length': 0.6, 'v_max': 1.0}
    # a bare section read inside the namespace (a launch's or the fleet's params file)
    assert load_params(str(f), 'flatness_controller', 'agv1', bare_in_namespace=True)[
        'v_max'] == 1.0
    assert sections_missed(str(f), 'flatness_controller', 'agv1') == ['flatness_controller']
    assert sections_missed(str(f), 'flatness_controller') == ['agv1/flatness_controller']


def test_a_wrong_preset_or_file_is_a_clear_error_before_any_vehicle_starts(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(['--vehicles', '2', '--plant', 'realistic,reallistic'])
    assert exc.value.code == 2 and "'reallistic'" in capsys.readouterr().err
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/agv2/**:\n  hitch_length: 0.6\n')  # no ros__parameters
    assert main(['--vehicles', '2', '--params-file', str(bad)]) == 1
    assert "section '/agv2/**' has no ros__parameters" in capsys.readouterr().err


@pytest.mark.parametrize('args,needle', [
    (['--timeout', 'nan'], 'must be in [0.1, 1e+06] s, got nan'),
    (['--timeout', '-1'], 'got -1'), (['--processes', '-3'], 'must be in [1, 100]'),
    (['--vehicles', '1000'], 'must be in [1, 100], got 1000'), (['--vehicles', 'x'], "'x'")])
def test_a_bad_number_on_the_fleets_command_line_is_one_line_and_exit_2(capsys, args, needle):
    with pytest.raises(SystemExit) as exc:
        main(args)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and needle in err and 'Traceback' not in err, err
