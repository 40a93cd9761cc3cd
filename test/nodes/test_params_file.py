"""Every node reads config/tractor_trailer.yaml (--params-file); bad files give one error line."""

from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context
from tractor_trailer_ros.nodes.common import check_params_files, run_node
from tractor_trailer_ros.nodes.flatness_controller import FlatnessControllerNode
from tractor_trailer_ros.nodes.plant_simulator import PlantSimulatorNode
from tractor_trailer_ros.nodes.recorder import RecorderNode
from tractor_trailer_ros.nodes.trajectory_publisher import TrajectoryPublisherNode
import yaml

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'tractor_trailer.yaml'


def test_shipped_params_file_loads_into_every_node(tmp_path):
    data = yaml.safe_load(CONFIG.read_text())
    data['/**']['ros__parameters']['hitch_length'] = 0.7
    data['trajectory_publisher']['ros__parameters']['duration'] = 12.0
    data['plant_simulator']['ros__parameters']['initial_state'] = [1.0, 2.0, 0.5, 0.5]
    f = tmp_path / 'p.yaml'
    f.write_text(yaml.safe_dump(data))
    ctx = Context()
    rclpy.init(context=ctx, args=['--ros-args', '--params-file', str(f)])
    nodes = []
    try:
        traj = TrajectoryPublisherNode(context=ctx)
        ctl = FlatnessControllerNode(context=ctx)
        plant = PlantSimulatorNode(context=ctx)
        rec = RecorderNode(context=ctx, parameter_overrides=[
            rclpy.parameter.Parameter('output_dir', value=str(tmp_path))])
        nodes = [traj, ctl, plant, rec]
        assert traj.p['duration'] == 12.0 and traj.p['hitch_length'] == 0.7
        assert ctl.config.hitch_length == 0.7 and ctl.config.controller == 'flat'
        assert list(ctl.config.flat_poles) == [-6.0, -6.0, -6.0]
        assert plant.d == 0.7 and plant.q.tolist() == [1.0, 2.0, 0.5, 0.5]
        rec.close()
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize('content,needle', [(None, 'cannot read params file'),
                                            ('a: [1', 'not valid YAML'),
                                            ('- 1\n- 2\n', 'mapping')])
def test_unreadable_params_file_is_one_error(tmp_path, capsys, content, needle):
    f = tmp_path / 'bad.yaml'
    if content is not None:
        f.write_text(content)
    argv = ['node', '--ros-args', '--params-file', str(f)]
    assert needle in check_params_files(argv)
    assert run_node(FlatnessControllerNode, argv) == 1
    err = capsys.readouterr().err
    assert needle in err and 'Traceback' not in err


def test_out_of_range_parameter_exits_with_its_name(capsys):
    argv = ['node', '--ros-args', '-p', 'omega_max:=-1.0']
    assert run_node(FlatnessControllerNode, argv) == 1
    err = capsys.readouterr().err
    assert 'omega_max' in err and 'Traceback' not in err
