"""Hostile input at the boundaries: each is refused or contained, in one line, nothing lost."""

import math

import numpy as np
import pytest
from rclpy.parameter import Parameter
from tractor_trailer_ros.config_file import ConfigError, read_params_file
from tractor_trailer_ros.core.controllers import ControllerConfig, FlatTracker
from tractor_trailer_ros.core.planner import paper_reference, SampledTrajectory
from tractor_trailer_ros.decoding import InputError, joint_position, yaw
from tractor_trailer_ros.nodes.plant_simulator import PlantSimulatorNode
from tractor_trailer_ros.nodes.trajectory_publisher import TrajectoryPublisherNode


class Q:
    def __init__(self, w, x, y, z):
        self.w, self.x, self.y, self.z = w, x, y, z


def test_a_quaternion_not_of_norm_1_is_refused_and_a_slightly_off_one_normalised():
    half = 0.25
    exact = Q(math.cos(half), 0.0, 0.0, math.sin(half))
    assert yaw(exact) == pytest.approx(0.5)
    near = Q(1.005 * math.cos(half), 0.0, 0.0, 1.005 * math.sin(half))
    assert yaw(near) == pytest.approx(0.5, abs=1e-12)
    for bad in (Q(0, 0, 0, 0), Q(1.1 * math.cos(half), 0, 0, 1.1 * math.sin(half)),
                Q(math.nan, 0, 0, 1)):
        with pytest.raises(InputError, match='quaternion norm'):
            yaw(bad)


def test_an_absurd_hitch_angle_is_refused():
    class JS:
        name = ['hitch_joint']
        position = [1e300]
    with pytest.raises(InputError, match='hitch_joint position of 1e\\+300'):
        joint_position(JS(), 'hitch_joint')


def test_a_plan_no_vehicle_can_drive_is_refused():
    t = np.array([0.0, 1.0])
    z = np.zeros((2, 2))
    with pytest.raises(ValueError, match='velocity'):
        SampledTrajectory(t, z, np.full((2, 2), 1e103), z)


def test_a_law_whose_states_went_non_finite_starts_afresh():
    ref = paper_reference()
    ctl = FlatTracker(ControllerConfig(), ref)
    ctl.reset(1.0, ref.state(1.0, 0.5).q)
    ctl.v_k = 1e200  # overflows the flat maps (v_K ** 3)
    s = ref.sample(1.0)
    assert ctl.step(1.0, ref.state(1.0, 0.5).q, s).invalid
    cmd = ctl.step(1.01, ref.state(1.01, 0.5).q, ref.sample(1.01))
    assert not cmd.invalid and math.isfinite(cmd.v)
    assert cmd.v == pytest.approx(ref.state(1.01, 0.5).v, abs=0.05)


def test_extreme_poles_are_refused():
    with pytest.raises(ValueError, match='flat_poles'):
        ControllerConfig(flat_poles=(-1e300, -6.0, -6.0))


def test_the_plant_saturates_absurd_commands(ctx, executor, spin):
    from geometry_msgs.msg import Twist, Vector3
    import rclpy
    plant = PlantSimulatorNode(context=ctx)
    pub = rclpy.create_node('cmd_source', context=ctx).create_publisher(Twist, 'cmd_vel', 10)
    executor.add_node(plant)
    assert spin(lambda: pub.get_subscription_count() > 0)
    pub.publish(Twist(linear=Vector3(x=1e308), angular=Vector3(z=-1e308)))
    assert spin(lambda: plant.saturated == 1)
    assert plant.u.tolist() == [100.0, -100.0]


def test_a_goal_beyond_any_plant_is_refused_at_start_naming_it(ctx):
    with pytest.raises(Exception) as exc:
        TrajectoryPublisherNode(context=ctx, parameter_overrides=[
            Parameter('goal', value=[1.0e308, 1.0e308])])
    assert 'goal' in str(exc.value)


def test_a_params_file_that_is_not_utf8_is_one_line(tmp_path):
    f = tmp_path / 'bad.yaml'
    f.write_bytes(b'/**:\n  ros__parameters:\n    x: "\xff\xfe"\n')
    with pytest.raises(ConfigError, match='not UTF-8') as exc:
        read_params_file(str(f))
    assert len(str(exc.value).splitlines()) == 1


def test_a_params_file_as_launch_ros_writes_lists_is_read_with_lists(tmp_path):
    """launch_ros dumps a launch file's list parameters as tuples (``!!python/tuple``)."""
    import yaml
    f = tmp_path / 'launch_params.yaml'
    f.write_text(yaml.dump({'/**': {'ros__parameters': {'hitch_lengths': (0.5, 0.5)}}}))
    assert '!!python/tuple' in f.read_text()
    assert read_params_file(str(f)) == {'/**': {'ros__parameters': {'hitch_lengths': [0.5, 0.5]}}}
    f.write_text('/**:\n  ros__parameters:\n    x: !!python/object/apply:os.system ["true"]\n')
    with pytest.raises(ConfigError, match='not valid YAML'):  # (still a safe loader)
        read_params_file(str(f))
