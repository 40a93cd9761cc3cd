"""plant_simulator alone against a probe that closes the loop with fixed commands."""

import math

from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from tractor_trailer_ros.core.model import integrate
from tractor_trailer_ros.decoding import yaw as quaternion_to_yaw
from tractor_trailer_ros.nodes.conversions import time_to_ns
from tractor_trailer_ros.nodes.plant_simulator import PlantSimulatorNode

Q0 = [1.0, 2.0, 0.3, 0.1]


def _plant(ctx, **over):
    params = {'initial_state': Q0, 'publish_clock': True, 'real_time_factor': 0.0,
              'lockstep_timeout': 0.002, 'hitch_length': 0.6}
    params.update(over)
    return PlantSimulatorNode(context=ctx, parameter_overrides=[
        Parameter(k, value=v) for k, v in params.items()])


def _probe(ctx, executor, cmd_type=Twist):
    probe = rclpy.create_node('probe', context=ctx)
    got = {'trailer': [], 'tractor': [], 'joints': [], 'clock': []}
    probe.create_subscription(Odometry, 'trailer/odom', got['trailer'].append, 100)
    probe.create_subscription(Odometry, 'tractor/odom', got['tractor'].append, 100)
    probe.create_subscription(JointState, 'joint_states', got['joints'].append, 100)
    probe.create_subscription(Clock, '/clock', got['clock'].append, 100)
    pub = probe.create_publisher(cmd_type, 'cmd_vel', 100)
    executor.add_node(probe)
    return probe, pub, got


def test_integrates_model_1_from_cmd_vel_in_lockstep(ctx, executor, spin):
    # only commands step it (a timeout step with no command yet would not be the model's run;
    # under load a 2 ms lockstep_timeout passes before the first command arrives)
    plant = _plant(ctx, lockstep_timeout=5.0)
    executor.add_node(plant)
    probe, pub, got = _probe(ctx, executor)
    assert spin(lambda: pub.get_subscription_count() > 0)
    cmd = Twist()
    cmd.linear.x, cmd.angular.z = 0.8, 0.4
    start = plant.sim_ns
    pub.publish(cmd)
    assert spin(lambda: plant.cmd_count >= 1)
    for _ in range(50):  # one command per step: lock-step advances one 10 ms period each
        n = plant.sim_ns
        pub.publish(cmd)
        assert spin(lambda: plant.sim_ns > n)
    steps = (plant.sim_ns - start) // 10_000_000
    q_applied = integrate(np.array(Q0), np.array([0.8, 0.4]), 0.6, 1e-3, int(steps * 10))
    assert spin(lambda: got['trailer'] and time_to_ns(got['trailer'][-1].header.stamp)
                == plant.sim_ns)
    o = got['trailer'][-1]
    assert o.header.frame_id == 'odom' and o.child_frame_id == 'trailer_link'
    # the first steps may have run before the command arrived: compare with the plant's state
    np.testing.assert_allclose(plant.q, [o.pose.pose.position.x, o.pose.pose.position.y,
                                         plant.q[2], quaternion_to_yaw(o.pose.pose.orientation)],
                               atol=1e-12)
    assert np.abs(plant.q - q_applied).max() < 0.02
    assert o.twist.twist.linear.x == pytest.approx(0.8 * math.cos(plant.q[2] - plant.q[3]))
    assert spin(lambda: any(m.header.stamp == o.header.stamp for m in got['tractor']))
    t = next(m for m in got['tractor'] if m.header.stamp == o.header.stamp)
    assert t.child_frame_id == 'base_link'
    assert math.hypot(t.pose.pose.position.x - o.pose.pose.position.x,
                      t.pose.pose.position.y - o.pose.pose.position.y) == pytest.approx(0.6)
    assert spin(lambda: any(m.header.stamp == o.header.stamp for m in got['joints']))
    js = next(m for m in got['joints'] if m.header.stamp == o.header.stamp)
    assert js.name == ['hitch_joint']
    assert js.position[0] == pytest.approx(quaternion_to_yaw(t.pose.pose.orientation)
                                           - quaternion_to_yaw(o.pose.pose.orientation))
    assert got['clock'] and time_to_ns(got['clock'][-1].clock) <= plant.sim_ns


def test_lockstep_steps_in_the_command_callback_once_per_command_for_this_state(ctx):
    """A command stamped now steps one period at once; an older one only updates u."""
    from rclpy.serialization import serialize_message
    plant = _plant(ctx, cmd_stamped=True, lockstep_timeout=10.0)  # its timer never steps
    try:
        period = plant.period_ns
        msg = TwistStamped()
        msg.twist.linear.x = 0.5
        for k in range(3):
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(plant.sim_ns, 10 ** 9)
            plant._on_cmd_raw(serialize_message(msg))  # (no executor: the callback itself)
            assert plant.sim_ns == (k + 1) * period
        msg.twist.linear.x = 0.7  # computed for an older state: taken, but no step
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(plant.sim_ns - period, 10 ** 9)
        plant._on_cmd_raw(serialize_message(msg))
        assert plant.sim_ns == 3 * period and plant.u[0] == 0.7
        plant._tick_owned()  # within lockstep_timeout: the timer does not step
        assert plant.sim_ns == 3 * period and plant.lockstep_timeouts == 0
        plant._last_step_wall -= 10.0  # no command for lockstep_timeout: it steps anyway
        plant._tick_owned()
        assert plant.sim_ns == 4 * period and plant.lockstep_timeouts == 1
    finally:
        plant.destroy_node()


def test_non_finite_command_ignored_and_stale_command_stops(ctx, executor, spin):
    plant = _plant(ctx, cmd_timeout=0.1)
    executor.add_node(plant)
    probe, pub, got = _probe(ctx, executor)
    assert spin(lambda: pub.get_subscription_count() > 0)
    cmd = Twist()
    cmd.linear.x = 1.0
    pub.publish(cmd)
    assert spin(lambda: plant.cmd_count == 1)
    bad = Twist()
    bad.linear.x = float('nan')
    pub.publish(bad)
    assert spin(lambda: plant.rejected == 1)
    assert plant.u[0] == 1.0 and np.all(np.isfinite(plant.q))
    t_cmd = plant.last_cmd_ns
    assert spin(lambda: plant.sim_ns > t_cmd + 200_000_000)  # no further cmd_vel
    assert not plant.u.any()
    x = plant.q[0]
    n = plant.sim_ns
    assert spin(lambda: plant.sim_ns > n + 50_000_000)
    assert plant.q[0] == x


def test_accepts_twist_stamped(ctx, executor, spin):
    plant = _plant(ctx, cmd_stamped=True)
    executor.add_node(plant)
    probe, pub, got = _probe(ctx, executor, TwistStamped)
    assert spin(lambda: pub.get_subscription_count() > 0)
    msg = TwistStamped()
    msg.twist.angular.z = 0.5
    pub.publish(msg)
    assert spin(lambda: plant.cmd_count == 1)
    assert plant.u[1] == 0.5


@pytest.mark.parametrize('name,value', [('initial_state', [0.0, 0.0]),
                                        ('integration_step', 0.0), ('hitch_length', -1.0)])
def test_bad_parameters_fail_at_start(ctx, name, value):
    with pytest.raises(Exception) as exc:
        _plant(ctx, **{name: value})
    assert name in str(exc.value)
