"""The fleet's parameters: presets cycled over the vehicles, per-vehicle sections, clear errors."""

import pytest

from tractor_trailer_ros.apps.fleet import main, vehicle_params
from tractor_trailer_ros.config_file import section_keys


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


def test_section_keys_go_from_general_to_specific():
    assert section_keys('plant_simulator', '/agv4') == [
        '/**', '/agv4/**', 'plant_simulator', '/**/plant_simulator', '/agv4/plant_simulator']
    assert section_keys(None) == ['/**']


def test_a_wrong_preset_or_file_is_a_clear_error_before_any_vehicle_starts(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(['--vehicles', '2', '--plant', 'realistic,reallistic'])
    assert exc.value.code == 2 and "'reallistic'" in capsys.readouterr().err
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/agv2/**:\n  hitch_length: 0.6\n')  # no ros__parameters
    assert main(['--vehicles', '2', '--params-file', str(bad)]) == 1
    assert "section '/agv2/**' has no ros__parameters" in capsys.readouterr().err
