"""Every node reads config/tractor_trailer.yaml (--params-file); bad files give one error line."""

from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context
from tractor_trailer_ros.nodes.common import check_params_files, command_line_overrides, run_node
from tractor_trailer_ros.nodes.flatness_controller import FlatnessControllerNode
from tractor_trailer_ros.nodes.plant_simulator import PlantSimulatorNode
from tractor_trailer_ros.nodes.recorder import RecorderNode
from tractor_trailer_ros.nodes.trajectory_publisher import TrajectoryPublisherNode
import yaml

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'tractor_trailer.yaml'


def test_shipped_params_file_loads_into_every_node(tmp_path):
    data = yaml.safe_load(CONFIG.read_text())
    data['/**']['ros__parameters']['hitch_length'] = 0.7
    data['/**/trajectory_publisher']['ros__parameters']['duration'] = 12.0
    data['/**/plant_simulator']['ros__parameters']['initial_state'] = [1.0, 2.0, 0.5, 0.5]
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


def _node_on(argv, cls, name, tmp_path=None):
    """Build a node as run_node builds it from ``argv`` (on its own Context)."""
    ctx = Context()
    rclpy.init(context=ctx, args=argv)
    params, warnings = command_line_overrides(argv, name)
    if cls is RecorderNode:
        params.append(rclpy.parameter.Parameter('output_dir', value=str(tmp_path)))
    return ctx, cls(context=ctx, parameter_overrides=params), warnings


@pytest.mark.parametrize('ns', ['', '/agv1', '/site/agv7'])
def test_the_presets_apply_in_any_namespace_and_later_layers_win(ns, tmp_path):
    realistic = CONFIG.parent / 'realistic.yaml'
    argv = ['node', '--ros-args', '--params-file', str(CONFIG), '--params-file', str(realistic),
            '-p', 'controller:=paper', '-p', 'v_max:=2', '-p', 'paper_poles:=[-3, -3]']
    if ns:
        argv += ['-r', f'__ns:={ns}']
    ctx, ctl, warnings = _node_on(argv, FlatnessControllerNode, 'flatness_controller')
    try:
        assert ctl.get_fully_qualified_name() == f'{ns}/flatness_controller'
        assert list(ctl.config.flat_poles) == [-2.0, -2.0, -2.0]  # realistic's node section
        assert ctl.config.drive_lag == 0.05 and ctl.p['fit_plan'] is True
        # -p wins over the files' node sections (rcl alone keeps 'flat' and the file's poles)
        assert ctl.config.controller == 'paper' and ctl.config.v_max == 2.0
        assert list(ctl.config.paper_poles) == [-3.0, -3.0] and warnings == []
    finally:
        ctl.destroy_node()
        rclpy.try_shutdown(context=ctx)
    ctx, plant, _ = _node_on(argv, PlantSimulatorNode, 'plant_simulator')
    try:
        assert plant.get_parameter('odom_delay').value == 0.03
        assert plant.get_parameter('true_hitch_length').value == 0.525
    finally:
        plant.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_a_later_file_wins_and_a_section_that_misses_the_namespace_is_named(tmp_path):
    mine = tmp_path / 'mine.yaml'
    mine.write_text('/**:\n  ros__parameters:\n    route_file: dock\n'
                    'trajectory_publisher:\n  ros__parameters:\n    duration: 7.0\n')
    argv = ['node', '--ros-args', '--params-file', str(CONFIG), '--params-file', str(mine),
            '-r', '__ns:=/agv1']
    ctx, traj, warnings = _node_on(argv, TrajectoryPublisherNode, 'trajectory_publisher')
    try:
        assert traj.p['route_file'] == 'dock'  # over the first file's node section
        assert traj.p['duration'] == 10.0  # the bare section is for /trajectory_publisher
        assert len(warnings) == 1 and "section 'trajectory_publisher'" in warnings[0]
        assert '/agv1/trajectory_publisher' in warnings[0]
    finally:
        traj.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_nav2s_nested_progress_checker_values_are_taken_and_the_rest_named(tmp_path):
    """A Nav2 controller_server section: its progress checker's values apply, others named."""
    from tractor_trailer_ros.nodes.common import command_line_overrides
    f = tmp_path / 'nav2_params.yaml'
    f.write_text('controller_server:\n  ros__parameters:\n    controller_frequency: 20.0\n'
                 '    progress_checker:\n      plugin: "nav2_controller::SimpleProgressChecker"\n'
                 '      required_movement_radius: 0.3\n    FollowPath:\n'
                 '      plugin: "dwb_core::DWBLocalPlanner"\n')
    params, warnings = command_line_overrides(['--ros-args', '--params-file', str(f)],
                                              'controller_server')
    values = {p.name: p.value for p in params}
    assert values['required_movement_radius'] == 0.3
    assert len(warnings) == 1
    assert 'taken: progress_checker.required_movement_radius as required_movement_radius' in \
        warnings[0]
    assert 'ignored: FollowPath.plugin, progress_checker.plugin' in warnings[0]
