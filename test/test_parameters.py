"""The one parameter schema: the nodes declare exactly it, and config/*.yaml agrees with it."""

from pathlib import Path

import pytest
from rclpy.parameter import Parameter
from tractor_trailer_ros.config_file import INHERITS, read_params_file
from tractor_trailer_ros.core.controllers import ControllerConfig, CONTROLLERS, PARAMETERS
from tractor_trailer_ros.core.parameters import CONTROLLER, default, node_params, NODES, SCHEMA
from tractor_trailer_ros.nodes.controller_server import TrailerControllerServer
from tractor_trailer_ros.nodes.flatness_controller import FlatnessControllerNode
from tractor_trailer_ros.nodes.plant_simulator import PlantSimulatorNode
from tractor_trailer_ros.nodes.recorder import RecorderNode
from tractor_trailer_ros.nodes.trajectory_publisher import TrajectoryPublisherNode

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'tractor_trailer.yaml'
NODE_CLASSES = {'flatness_controller': FlatnessControllerNode,
                'plant_simulator': PlantSimulatorNode,
                'trajectory_publisher': TrajectoryPublisherNode, 'recorder': RecorderNode,
                'controller_server': TrailerControllerServer}


def _same(a, b):
    return (list(a) == list(b)) if isinstance(a, (list, tuple)) else a == b


def test_every_entry_is_complete():
    names = set()
    for p in SCHEMA:
        assert p.description and p.nodes and set(p.nodes) <= set(NODES), p.name
        strings = p.kind is list and bool(p.default) and isinstance(p.default[0], str)
        if p.kind in (int, float) or (p.kind is list and not strings):
            assert p.bounds is not None, f'{p.name} is a number without a range'
        assert p.check(p.default) is not None or p.default == '', p.name
        for n in p.nodes:
            assert (n, p.name) not in names, f'{p.name} declared twice for {n}'
            names.add((n, p.name))


def test_the_config_file_lists_every_parameter_at_its_default_and_nothing_else():
    data = read_params_file(str(CONFIG))
    assert set(data) <= {'/**', *(f'/**/{n}' for n in NODES)}  # (any namespace)
    sections = {k.rsplit('/', 1)[-1] if k != '/**' else k: v['ros__parameters']
                for k, v in data.items()}
    shared = sections.get('/**', {})
    for key in shared:
        assert any(key in node_params(n) for n in NODES), f'/**: {key} is no node parameter'
    for node in NODES:
        own = dict(sections.get(node, {}))
        for other in INHERITS.get(node, ()):  # (read first, its own section wins)
            own = {**sections.get(other, {}), **own}
        for key in own:
            assert key in node_params(node), f'{node}: {key} is not a parameter of {node}'
        for name, p in node_params(node).items():
            assert name in own or name in shared, f'{node}: {name} missing from {CONFIG.name}'
            value = own.get(name, shared.get(name))
            assert _same(value, p.default), f'{node}: {name} = {value!r}, schema {p.default!r}'


@pytest.mark.parametrize('name', ['realistic.yaml', 'stress.yaml', 'fleet.yaml', 'tugger.yaml'])
def test_the_presets_set_only_parameters_of_their_sections(name):
    data = read_params_file(str(CONFIG.parent / name))
    for section, body in data.items():
        node = section.rsplit('/', 1)[-1]  # (/agv2/** or /agv2/<node>: one vehicle's)
        nodes = NODES if node == '**' else (node,)
        for key, value in body['ros__parameters'].items():
            owners = [n for n in nodes if key in node_params(n)]
            assert owners, f'{name}: {section}: {key} is no parameter of {nodes}'
            node_params(owners[0])[key].check(value)


def test_controller_config_defaults_and_ranges_come_from_the_schema():
    cfg = ControllerConfig()
    for name in PARAMETERS:
        assert _same(getattr(cfg, name), default(name, CONTROLLER)), name
    assert set(CONTROLLERS) == set(node_params(CONTROLLER)['controller'].choices)
    with pytest.raises(ValueError, match=r'hitch_limit must be in \[0.01, 1.5607\] rad'):
        ControllerConfig(hitch_limit=1.6)


@pytest.mark.parametrize('node', NODES)
def test_each_node_declares_exactly_the_schema_with_descriptors(ctx, node, tmp_path):
    overrides = [Parameter('output_dir', value=str(tmp_path))] if node == 'recorder' else []
    n = NODE_CLASSES[node](context=ctx, parameter_overrides=overrides)
    try:
        declared = set(n._parameters) - {'use_sim_time', 'start_type_description_service'}
        assert declared == set(node_params(node))
        for name, p in node_params(node).items():
            desc = n.describe_parameter(name)
            assert desc.description.startswith(p.description)
            assert desc.type != 0, name
            assert desc.read_only == (not p.runtime_in(node)), name
            if p.kind in (int, float):
                rng = list(desc.floating_point_range) + list(desc.integer_range)
                assert rng and (rng[0].from_value, rng[0].to_value) == p.bounds, name
    finally:
        n.destroy_node()
