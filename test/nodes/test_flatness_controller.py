"""flatness_controller alone against a probe that plays clock, odometry and the plan."""

import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import pytest
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from tractor_trailer_ros.core.planner import paper_reference
from tractor_trailer_ros.nodes.common import LATCHED_QOS
from tractor_trailer_ros.nodes.conversions import make_odometry, make_transform, ns_to_time
from tractor_trailer_ros.nodes.conversions import time_to_ns
from tractor_trailer_ros.nodes.conversions import trajectory_to_msg
from tractor_trailer_ros.nodes.flatness_controller import FlatnessControllerNode
from trajectory_msgs.msg import MultiDOFJointTrajectory
try:
    from tf2_msgs.msg import TFMessage
except ImportError:  # not on PyPI
    TFMessage = None

D = 0.5
START_NS = 1_000_000_000
REF = paper_reference()


class Feeder:
    """Probe node: /clock and consistent odometry every 10 ms (steady timer), records cmd_vel."""

    def __init__(self, ctx, executor, cmd_type=Twist, wall_clock=False):
        self.wall_clock = wall_clock  # stamps from the system clock, no /clock
        self.start_ns = time.time_ns() + 1_000_000_000 if wall_clock else START_NS
        self.node = rclpy.create_node('feeder', context=ctx)
        n = self.node
        self.clock_pub = n.create_publisher(ClockMsg, '/clock', 10)
        self.trailer_pub = n.create_publisher(Odometry, 'trailer/odom', 10)
        self.tractor_pub = n.create_publisher(Odometry, 'tractor/odom', 10)
        self.joint_pub = n.create_publisher(JointState, 'joint_states', 10)
        self.tf_pub = n.create_publisher(TFMessage, '/tf', 10) if TFMessage else None
        self.traj_pub = n.create_publisher(MultiDOFJointTrajectory, 'reference/trajectory',
                                           LATCHED_QOS)
        self.cmds = []
        self.cmd_wall = []
        self.diags = []
        n.create_subscription(cmd_type, 'cmd_vel', self._on_cmd, 100)
        n.create_subscription(DiagnosticArray, 'diagnostics', self.diags.append, 100)
        self.t_ns = 0
        self.feeding = True
        self.clock_stalled = False
        self.odom = True
        self.tf = True
        self.nan = False
        self.extra_beta = 0.0
        self.last_feed_wall = None
        n.create_timer(0.01, self.tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        executor.add_node(n)

    def _on_cmd(self, msg):
        tw = msg.twist if isinstance(msg, TwistStamped) else msg
        self.cmds.append((self.t_ns, tw.linear.x, tw.angular.z))
        self.cmd_wall.append(time.monotonic())

    def send_plan(self):
        self.traj_pub.publish(trajectory_to_msg(REF, ns_to_time(self.start_ns), 'odom',
                                                'trailer', 100.0, D))

    def tick(self):
        if self.clock_stalled:
            return
        self.t_ns = time.time_ns() if self.wall_clock else self.t_ns + 10_000_000
        stamp = ns_to_time(self.t_ns)
        if not self.wall_clock:
            self.clock_pub.publish(ClockMsg(clock=stamp))
        if not self.feeding:
            return
        st = REF.state(max(0.0, (self.t_ns - self.start_ns) * 1e-9), D)
        x = float('nan') if self.nan else st.x
        phi = st.phi + self.extra_beta
        if self.odom:
            self.trailer_pub.publish(make_odometry(stamp, 'odom', 'trailer_link', x, st.y,
                                                   st.theta, st.v_trailer, st.theta_dot))
            self.tractor_pub.publish(make_odometry(
                stamp, 'odom', 'base_link', st.x + D * math.cos(st.theta),
                st.y + D * math.sin(st.theta), phi, st.v, st.omega))
        js = JointState(name=['hitch_joint'], position=[phi - st.theta])
        js.header.stamp = stamp
        self.joint_pub.publish(js)
        if self.tf_pub is not None and self.tf:
            self.tf_pub.publish(TFMessage(transforms=[
                make_transform(stamp, 'odom', 'trailer_link', x, st.y, st.theta),
                make_transform(stamp, 'odom', 'base_link', st.x + D * math.cos(st.theta),
                               st.y + D * math.sin(st.theta), phi)]))
        self.last_feed_wall = time.monotonic()


try:
    import tf2_msgs.msg  # noqa: F401
    TF_MISSING = False
except ImportError:
    TF_MISSING = True


def _controller(ctx, executor, **over):
    # (the node takes its plans itself: test_plan_receiver_process_... test the child)
    params = {'use_sim_time': True, 'hitch_length': D, 'diagnostics_rate': 50.0,
              'plan_receiver': 'node'}
    params.update(over)
    node = FlatnessControllerNode(context=ctx, parameter_overrides=[
        Parameter(k, value=v) for k, v in params.items()])
    executor.add_node(node)
    return node


def _all_finite(cmds):
    return all(math.isfinite(v) and math.isfinite(w) for _, v, w in cmds)


@pytest.mark.parametrize('controller', ['paper', 'flat'])
def test_zero_until_plan_and_start_then_feedforward(ctx, executor, spin, controller):
    node = _controller(ctx, executor, controller=controller)
    feed = Feeder(ctx, executor)
    # (on a loaded machine the first /clock can come after the watchdog's 0.2 s: its zeros
    # and status come first, 'no /clock received yet', then the steps')
    waiting = 'waiting for reference'
    assert spin(lambda: len(feed.cmds) >= 5 and node.status[1].startswith(waiting))
    assert all(v == 0.0 and w == 0.0 for _, v, w in feed.cmds)
    feed.send_plan()
    assert spin(lambda: feed.t_ns > START_NS + 3_000_000_000)
    t, v, w = feed.cmds[-1]
    st = REF.state((t - START_NS) * 1e-9, D)
    assert v == pytest.approx(st.v, abs=0.02) and abs(v) > 0.5
    assert abs(w) < 1e-3
    assert node.status == (DiagnosticStatus.OK, 'tracking')


def test_stale_odometry_gives_zero_and_resumes(ctx, executor, spin):
    node = _controller(ctx, executor, input_timeout=0.1)
    feed = Feeder(ctx, executor)
    feed.send_plan()
    assert spin(lambda: feed.t_ns > START_NS + 2_000_000_000 and feed.cmds[-1][1] > 0.3)
    feed.feeding = False
    n0 = len(feed.cmds)
    assert spin(lambda: len(feed.cmds) > n0 and feed.cmds[-1][1] == 0.0)
    # (the timing itself, timeout plus one period, is tested on the supervisor)
    assert node.status[0] == DiagnosticStatus.WARN and 'stale' in node.status[1]
    assert spin(lambda: any(s.level == DiagnosticStatus.WARN and 'stale' in s.message
                            for a in feed.diags for s in a.status))
    feed.feeding = True
    assert spin(lambda: feed.cmds[-1][1] > 0.3)


def test_nan_odometry_never_reaches_cmd_vel(ctx, executor, spin):
    node = _controller(ctx, executor)
    feed = Feeder(ctx, executor)
    feed.send_plan()
    assert spin(lambda: feed.t_ns > START_NS + 1_000_000_000)
    feed.nan = True
    assert spin(lambda: node.counts['rejected_inputs'] >= 10)
    assert spin(lambda: feed.cmds[-1][1] == 0.0)  # goes stale: only NaN arrives
    assert _all_finite(feed.cmds)


def test_jackknife_gives_zero_and_error_diagnostic(ctx, executor, spin):
    node = _controller(ctx, executor)
    feed = Feeder(ctx, executor)
    feed.send_plan()
    assert spin(lambda: feed.t_ns > START_NS + 1_000_000_000 and feed.cmds[-1][1] > 0.05)
    feed.extra_beta = 1.6
    assert spin(lambda: node.status[0] == DiagnosticStatus.ERROR)
    assert 'jackknife' in node.status[1]
    n0 = len(feed.cmds)
    assert spin(lambda: len(feed.cmds) > n0 + 3)
    assert all(v == 0.0 and w == 0.0 for _, v, w in feed.cmds[n0 + 1:])
    assert spin(lambda: any(s.level == DiagnosticStatus.ERROR and 'jackknife' in s.message
                            for a in feed.diags for s in a.status))


@pytest.mark.parametrize('source', [{'heading_source': 'joint_states'},
                                    {'trailer_pose_source': 'tractor_and_hitch'}])
def test_twist_stamped_and_other_state_sources(ctx, executor, spin, source):
    node = _controller(ctx, executor, cmd_stamped=True, **source)
    feed = Feeder(ctx, executor, TwistStamped)
    feed.send_plan()
    assert spin(lambda: feed.t_ns > START_NS + 2_000_000_000 and feed.cmds[-1][1] > 0.3)
    q = node.estimator.state(feed.t_ns * 1e-9)
    st = REF.state((feed.t_ns - START_NS) * 1e-9, D)
    assert q == pytest.approx([st.x, st.y, st.phi, st.theta], abs=0.05)
    t, v, _ = feed.cmds[-1]
    assert v == pytest.approx(REF.state((t - START_NS) * 1e-9, D).v, abs=0.02)


@pytest.mark.parametrize('name,value', [('hitch_length', -1.0), ('omega_max', 0.0),
                                        ('flat_poles', [-1.0, 2.0, -3.0]),
                                        ('controller', 'pid'), ('heading_source', 'imu')])
def test_bad_parameter_at_start_names_it(ctx, name, value):
    with pytest.raises(Exception) as exc:
        FlatnessControllerNode(context=ctx, parameter_overrides=[Parameter(name, value=value)])
    assert name in str(exc.value)


def test_runtime_parameter_changes_are_validated(ctx, executor):
    node = _controller(ctx, executor)
    bad = node.set_parameters([Parameter('flat_poles', value=[-1.0, 1.0, -2.0])])[0]
    assert not bad.successful and 'flat_poles' in bad.reason
    bad = node.set_parameters([Parameter('jackknife_limit', value=0.5)])[0]
    assert not bad.successful and 'jackknife_limit' in bad.reason
    bad = node.set_parameters([Parameter('control_rate', value=50.0)])[0]
    assert not bad.successful and 'control_rate' in bad.reason
    bad = node.set_parameters([Parameter('omega_max', value=-2.0)])[0]
    assert not bad.successful
    ok = node.set_parameters([Parameter('omega_max', value=0.5)])[0]
    assert ok.successful and node.config.omega_max == 0.5
    assert list(node.get_parameter('flat_poles').value) == [-6.0, -6.0, -6.0]


def test_list_parameters_change_through_the_parameter_service(ctx, executor, spin):
    """As ``ros2 param set`` does it: the service hands the node an array of doubles."""
    from rclpy.parameter_client import AsyncParameterClient
    node = _controller(ctx, executor)
    probe = rclpy.create_node('param_probe', context=ctx)
    executor.add_node(probe)
    client = AsyncParameterClient(probe, 'flatness_controller')
    assert spin(lambda: client.services_are_ready())
    future = client.set_parameters([Parameter('flat_poles', value=[-3.0, -2.5, -2.0])])
    assert spin(future.done)
    assert future.result().results[0].successful, future.result().results[0].reason
    assert node.config.flat_poles == (-3.0, -2.5, -2.0)
    future = client.set_parameters([Parameter('flat_poles', value=[-1e300, -2.5, -2.0])])
    assert spin(future.done)
    result = future.result().results[0]
    assert not result.successful and 'flat_poles' in result.reason
    assert node.config.flat_poles == (-3.0, -2.5, -2.0)


def test_stop_publishes_zero(ctx, executor, spin):
    node = _controller(ctx, executor)
    feed = Feeder(ctx, executor)
    assert spin(lambda: node.cmd_pub.get_subscription_count() > 0)
    n0 = len(feed.cmds)
    node.publish(0.4, 0.1)
    node.stop()
    assert spin(lambda: len(feed.cmds) >= n0 + 2)
    assert feed.cmds[-1][1:] == (0.0, 0.0)


def test_optimal_plans_in_background_and_falls_back_when_late(ctx, executor, spin):
    """Zero Twist while the plan is solved; ready after the start, it yields to the flat law."""
    node = _controller(ctx, executor, controller='optimal')
    feed = Feeder(ctx, executor)
    assert spin(lambda: node.estimator.complete)
    feed.send_plan()
    assert spin(lambda: node.plans.planner is not None)
    assert spin(lambda: node.status[1].startswith('planning'))
    n0 = len(feed.cmds)
    assert spin(lambda: len(feed.cmds) > n0 + 20)
    assert all(v == 0.0 and w == 0.0 for _, v, w in feed.cmds[n0:])  # executor kept running
    tracking = (DiagnosticStatus.OK, 'tracking')
    assert spin(lambda: node.plans.planner is None and node.status == tracking, timeout=60.0)
    assert node.controller.name == 'flat'  # the plan was late for the 1 s start
    assert spin(lambda: feed.cmds[-1][1] > 0.3)


def test_stalled_clock_still_gives_zero_and_a_warning(ctx, executor, spin):
    """With use_sim_time and /clock stopped, the steady-clock watchdog stops the tractor."""
    node = _controller(ctx, executor)
    feed = Feeder(ctx, executor)
    feed.send_plan()
    assert spin(lambda: feed.t_ns > START_NS + 2_000_000_000 and feed.cmds[-1][1] > 0.3)
    feed.clock_stalled = True
    n0 = len(feed.cmds)
    assert spin(lambda: len(feed.cmds) > n0 and feed.cmds[-1][1:] == (0.0, 0.0))
    assert node.status[0] == DiagnosticStatus.WARN and 'clock' in node.status[1]
    assert spin(lambda: any(s.level == DiagnosticStatus.WARN and 'clock' in s.message
                            for a in feed.diags for s in a.status))
    # the status's name says what it is, not a state ('tracking' while stopped misled)
    assert {s.name for a in feed.diags for s in a.status} == {'/flatness_controller: controller'}
    assert node.counts['watchdog'] > 0


def test_use_sim_time_switched_on_without_clock_gives_zero_and_a_warning(ctx, executor, spin):
    """On the wall clock, moving; then use_sim_time := true with nobody publishing /clock."""
    node = _controller(ctx, executor, use_sim_time=False)
    feed = Feeder(ctx, executor, wall_clock=True)
    feed.send_plan()
    assert spin(lambda: feed.cmds and feed.cmds[-1][1] > 0.3)
    assert node.status == (DiagnosticStatus.OK, 'tracking')
    assert node.set_parameters([Parameter('use_sim_time', value=True)])[0].successful
    n0 = len(feed.cmds)
    assert spin(lambda: len(feed.cmds) > n0 and feed.cmds[-1][1:] == (0.0, 0.0))
    assert node.status[0] == DiagnosticStatus.WARN
    assert node.status[1].endswith('(use_sim_time: no /clock received yet)'), node.status[1]
    n1 = len(feed.cmds)
    assert spin(lambda: len(feed.cmds) > n1 + 3)  # the watchdog keeps sending zero
    assert all(c[1:] == (0.0, 0.0) for c in feed.cmds[n1:])


@pytest.mark.parametrize('trigger', ['timer', 'odometry'])
def test_odometry_trigger_commands_once_per_complete_set(ctx, executor, spin, trigger):
    """With trigger odometry: a command as soon as both odometries of one instant are in."""
    node = _controller(ctx, executor, trigger=trigger)
    sent = []
    node.publish = lambda v, w, now_ns=None: sent.append((v, w))
    st = REF.state(0.0, D)
    for k in range(1, 4):
        stamp = ns_to_time(k * 10_000_000)
        node.intake.on_trailer(serialize_message(make_odometry(  # (the node takes odometry as CDR)
            stamp, 'odom', 'trailer_link', st.x, st.y, st.theta, 0.0, 0.0)))
        n_after_trailer = len(sent)
        node.intake.on_tractor(serialize_message(make_odometry(
            stamp, 'odom', 'base_link', st.x + D, st.y, st.phi, 0.0, 0.0)))
        assert n_after_trailer == (k - 1 if trigger == 'odometry' else 0)
        assert len(sent) == (k if trigger == 'odometry' else 0)
    node.intake.on_tractor(serialize_message(make_odometry(
        ns_to_time(30_000_000), 'odom', 'base_link', st.x + D, st.y, st.phi, 0.0, 0.0)))
    assert len(sent) == (3 if trigger == 'odometry' else 0)  # the same instant again: no step
    feed = Feeder(ctx, executor)  # the timer still runs the loop (here: zero, no plan)
    feed.odom = False
    assert spin(lambda: len(sent) > 5)


def _odom_bytes(stamp_ns, child, x=0.0, y=0.0, yaw=0.0):
    return serialize_message(make_odometry(ns_to_time(stamp_ns), 'odom', child, x, y, yaw,
                                           0.0, 0.0))


def test_odometry_trigger_steps_once_per_fresh_set_whatever_the_stamps(ctx, executor):
    """Two sources, each with its own stamps (3 ms apart): a step as each set completes."""
    node = _controller(ctx, executor, trigger='odometry')
    sent = []
    node.publish = lambda v, w, now_ns=None: sent.append((v, w))
    for k in range(1, 6):
        node.intake.on_trailer(_odom_bytes(k * 10_000_000, 'trailer_link'))
        node.intake.on_trailer(_odom_bytes(k * 10_000_000 + 1_000_000, 'trailer_link'))  # (one)
        node.intake.on_tractor(_odom_bytes(k * 10_000_000 + 3_000_000, 'base_link', D))
        assert len(sent) == k  # (on main: none; it waited for equal stamps)


def test_stamps_far_from_the_clock_or_frozen_are_not_taken_and_named(ctx, executor):
    node = _controller(ctx, executor, use_sim_time=False)
    errors, warnings = [], []
    node.get_logger().error = lambda line, **kw: errors.append(line)
    node.get_logger().warning = lambda line, **kw: warnings.append(line)
    now = node.get_clock().now().nanoseconds
    for stamp in (now - 10_000_000_000, now + 3_600_000_000_000):  # 10 s old, 1 h ahead
        node.intake.on_trailer(_odom_bytes(stamp, 'trailer_link'))
    assert node.supervisor.received['trailer/odom'] == -math.inf  # neither was taken
    assert 'before the node' in errors[0] and 'after the node' in errors[1]
    assert errors[0].startswith('/trailer/odom rejected: stamped 10.0')
    node.intake.on_trailer(_odom_bytes(now, 'trailer_link'))
    taken = node.supervisor.received['trailer/odom']
    node.intake.on_trailer(_odom_bytes(now, 'trailer_link'))  # frozen: the same stamp again
    assert node.supervisor.received['trailer/odom'] == taken
    assert 'does not advance' in warnings[-1]


def test_inputs_are_named_as_remapped_in_the_log_and_the_status(ctx):
    node = FlatnessControllerNode(context=ctx, cli_args=[
        '--ros-args', '-r', 'trailer/odom:=/robot/trailer_pose', '-r', '__ns:=/agv3'])
    try:
        assert node.intake.labels == {'trailer/odom': '/robot/trailer_pose',
                                      'tractor/odom': '/agv3/tractor/odom'}
        node.supervisor.set_plan(REF)
        d = node.supervisor.decide(1.0, 0.0, None)
        assert d.status.message == 'waiting for /robot/trailer_pose, /agv3/tractor/odom'
    finally:
        node.destroy_node()


def test_markers_show_the_vehicle_its_plan_and_the_trail(ctx, executor, spin):
    """The markers on visualization: the hitch is the drawbar from K to P, d long."""
    from visualization_msgs.msg import MarkerArray
    _controller(ctx, executor, visualization_rate=50.0)
    feed = Feeder(ctx, executor)
    got = []
    feed.node.create_subscription(MarkerArray, 'visualization', got.append, 10)
    feed.send_plan()
    assert spin(lambda: feed.t_ns > START_NS + 1_500_000_000 and len(got) > 3)
    # the vehicle in every message; the plan and the trail with the plan, then every 2 s
    assert {m.ns for m in got[-1].markers} >= {'tractor', 'trailer', 'hitch'}
    assert sum('plan' in {m.ns for m in a.markers} for a in got) < len(got)
    ns = {m.ns: m for a in got for m in a.markers}
    assert set(ns) == {'tractor', 'trailer', 'hitch', 'plan', 'trail'}
    k, p = ns['hitch'].points
    assert math.hypot(p.x - k.x, p.y - k.y) == pytest.approx(D, abs=1e-9)
    assert all(m.header.frame_id == 'odom' for m in ns.values())
    end = REF.sample(REF.duration).z
    assert (ns['plan'].points[-1].x, ns['plan'].points[-1].y) == pytest.approx(tuple(end))
    assert len(ns['trail'].points) >= 2


def test_plan_in_another_frame_is_rejected_and_the_previous_kept(ctx, executor, spin):
    node = _controller(ctx, executor)
    feed = Feeder(ctx, executor)
    feed.send_plan()
    assert spin(lambda: node.supervisor.reference is not None)
    kept = node.supervisor.reference
    bad = trajectory_to_msg(REF, ns_to_time(START_NS), 'map', 'trailer', 100.0, D)
    feed.traj_pub.publish(bad)
    assert spin(lambda: node.counts['rejected_inputs'] >= 1)
    assert node.supervisor.reference is kept


@pytest.mark.skipif(TFMessage is None, reason='tf2_msgs is not installed (not on PyPI)')
def test_poses_from_tf_only(ctx, executor, spin):
    """pose_source tf: a robot that publishes only /tf is tracked like one with odometry."""
    node = _controller(ctx, executor, pose_source='tf')
    feed = Feeder(ctx, executor)
    feed.odom = False
    feed.send_plan()
    assert spin(lambda: feed.t_ns > START_NS + 2_000_000_000 and feed.cmds[-1][1] > 0.3)
    t, v, _ = feed.cmds[-1]
    assert v == pytest.approx(REF.state((t - START_NS) * 1e-9, D).v, abs=0.02)
    feed.tf = False
    assert spin(lambda: node.status[0] == DiagnosticStatus.WARN and 'stale' in node.status[1])


@pytest.mark.parametrize('late', [False, True])
def test_a_late_plan_at_rest_starts_on_arrival_as_reference_active_shows(ctx, executor, spin,
                                                                         late):
    """A plan 2 s late for its start (a latched plan, a stalled link) starts when it arrives."""
    node = _controller(ctx, executor)
    feed = Feeder(ctx, executor)
    feed.start_ns = 10 ** 15  # the odometry stays at the plan's start, at rest
    active = []
    feed.node.create_subscription(MultiDOFJointTrajectory, 'reference/active', active.append,
                                  LATCHED_QOS)
    assert spin(lambda: node.estimator.complete and feed.t_ns > START_NS + 2_000_000_000)
    stamp = START_NS if late else feed.t_ns + 1_000_000_000
    sent_at = feed.t_ns
    plan = trajectory_to_msg(REF, ns_to_time(stamp), 'odom', 'trailer', 100.0, D)
    feed.traj_pub.publish(plan)
    assert spin(lambda: active)
    got = time_to_ns(active[-1].header.stamp)
    assert len(active[-1].points) == len(plan.points)
    assert node.start_ns == got
    if not late:
        assert got == stamp
        return
    assert sent_at <= got <= sent_at + 200_000_000  # started on arrival
    n0 = len(feed.cmds)
    assert spin(lambda: len(feed.cmds) > n0 + 10)
    # from rest along the plan's start, not chasing a reference 2 m ahead
    assert max(abs(v) for _, v, _ in feed.cmds[n0:n0 + 10]) < 0.3


def test_a_slowed_plan_is_published_as_tracked_on_reference_active(ctx, executor, spin):
    """fit_plan: reference/active carries the stretched times, speeds and accelerations."""
    from tractor_trailer_ros.decoding import trajectory_from_msg
    node = _controller(ctx, executor, fit_plan=True, accel_limit=0.5, angular_accel_limit=2.0)
    feed = Feeder(ctx, executor)
    active = []
    feed.node.create_subscription(MultiDOFJointTrajectory, 'reference/active', active.append,
                                  LATCHED_QOS)
    feed.send_plan()
    assert spin(lambda: active)
    tracked = node.supervisor.reference
    assert tracked.duration > REF.duration * 1.2  # slowed
    got, start_ns = trajectory_from_msg(active[-1])
    assert start_ns == START_NS and got.duration == pytest.approx(tracked.duration, abs=1e-6)
    for t in (0.3, 2.0, 7.5, 11.0):
        a, b = got.sample(t), tracked.sample(t)
        assert a.z == pytest.approx(b.z, abs=1e-4) and a.dz == pytest.approx(b.dz, abs=1e-4)


def test_undecodable_odometry_bytes_are_rejected_and_counted(ctx, executor):
    """Odometry arrives as CDR bytes: garbage is a rejected input with its reason, no step."""
    node = _controller(ctx, executor, trigger='odometry')
    sent = []
    node.publish = lambda v, w, now_ns=None: sent.append((v, w))
    lines = []
    node.intake.reject = lambda name, reason: (lines.append((name, reason)),
                                               node.supervisor.rejected_input(name, reason))
    good = serialize_message(make_odometry(ns_to_time(10_000_000), 'odom', 'trailer_link',
                                           0.0, 0.0, 0.0, 0.0, 0.0))
    node.intake.on_trailer(good[:40])
    node.intake.on_tractor(b'\x00\x00\x00\x00' + good[4:])
    assert [n for n, _ in lines] == ['/trailer/odom', '/tractor/odom']  # (as remapped)
    assert all(r.startswith('undecodable Odometry: ') for _, r in lines)
    assert 'big-endian' in lines[1][1]
    assert node.counts['rejected_inputs'] == 2 and sent == []


def test_a_route_is_logged_with_its_directions_segment_by_segment():
    from tractor_trailer_ros.config_file import route_path
    from tractor_trailer_ros.core.routes import load_route, plan_route, RouteLimits
    from tractor_trailer_ros.nodes.controller_plans import directions
    route = plan_route(load_route(route_path('dock'))[1],
                       RouteLimits(D, 3.0, 1.0, 1.0, 2.0, 1.48), 1.0, 0.08)
    assert directions(route) == '2 segments: forward, reverse'  # (main logged 'forward')
    assert directions(REF) == 'forward'


def test_a_status_that_comes_and_goes_is_logged_once_per_5_s(ctx, executor):
    from tractor_trailer_ros.core.supervisor import Decision, Level, Status
    node = _controller(ctx, executor)
    logged = []
    node._log = lambda level, line: logged.append(line)
    node.publish = lambda v, w, now_ns=None: None
    stale = Status(Level.WARN, 'stale input: /trailer/odom older than 0.2 s')
    reached = Status(Level.OK, 'goal reached: 0.010 m from the goal')
    for _ in range(50):  # after the goal, odometry that comes and goes
        node._apply(Decision(0.0, 0.0, stale))
        node._apply(Decision(0.0, 0.0, reached))
    assert logged == [f'status: {stale.message}', f'status: {reached.message}']


@pytest.mark.skipif(TF_MISSING, reason='tf2_msgs is not installed (not on PyPI)')
def test_with_poses_from_tf_the_status_names_the_frames(ctx, executor):
    node = _controller(ctx, executor, pose_source='tf')
    assert node.intake.labels == {'trailer/odom': '/tf odom -> trailer_link',
                                  'tractor/odom': '/tf odom -> base_link'}
    node.supervisor.set_plan(REF)
    node.supervisor.started = True
    node.supervisor.received = dict.fromkeys(node.supervisor.received, 0.0)
    d = node.supervisor.decide(10.0, 0.0, None)
    assert d.status.message.startswith('stale input: /tf odom -> trailer_link, /tf odom -> ')


def test_a_plan_over_max_plan_knots_is_refused_by_its_count(ctx, executor, spin):
    """It is refused in one line before it is decoded; the previous plan stays."""
    node = _controller(ctx, executor, max_plan_knots=1500)
    feed = Feeder(ctx, executor)
    feed.send_plan()  # 1001 knots: taken (decoded in the thread)
    assert spin(lambda: node.supervisor.reference is not None)
    kept = node.supervisor.reference
    lines = []
    node.get_logger().error = lambda line, **kw: lines.append(line)
    feed.traj_pub.publish(trajectory_to_msg(REF, ns_to_time(START_NS), 'odom', 'trailer',
                                            200.0, D))  # 2001 knots
    assert spin(lambda: lines)
    assert len(lines) == 1 and '2001 points, more than max_plan_knots 1500' in lines[0]
    assert node.supervisor.reference is kept


def test_a_measurement_is_taken_under_the_step_lock(ctx, executor):
    """
    Odometry is taken under the step's lock, as commands are recorded.

    The watchdog's zero and a server's cancel record commands from threads of their own: the
    observer integrating the command history must hold the lock too.
    """
    node = _controller(ctx, executor, use_sim_time=False)
    held = []
    update = node.estimator.update
    node.estimator.update = lambda *a: (held.append(node._step_lock.locked()), update(*a))
    node.intake.on_trailer(_odom_bytes(node.get_clock().now().nanoseconds, 'trailer_link'))
    assert held == [True]
    assert not node._step_lock.locked()  # (released: the step it triggers takes it again)


def test_plan_receiver_process_takes_plans_through_a_child_and_falls_back(ctx, executor, spin):
    """
    With plan_receiver process the plan comes through the relay's child process.

    If the child dies, the node says so and subscribes itself.
    """
    node = _controller(ctx, executor, plan_receiver='process')
    relay = node.plans.relay
    assert relay is not None and relay.process.poll() is None
    assert relay.topic == '/reference/trajectory'
    assert spin(relay.ready.is_set, 30.0)  # (subscribed: a latched plan reaches it)
    feed = Feeder(ctx, executor)
    errors = []
    log = node.get_logger()
    log.error = lambda line, **kw: errors.append(line)
    active = []
    feed.node.create_subscription(MultiDOFJointTrajectory, 'reference/active', active.append,
                                  LATCHED_QOS)
    feed.send_plan()
    assert spin(lambda: node.supervisor.reference is not None, 20.0)
    assert node.supervisor.reference.duration == pytest.approx(REF.duration)
    assert spin(lambda: bool(active), 20.0)  # (the plan as tracked: the child publishes it)
    assert len(active[-1].points) == 1001
    publishers = feed.node.get_publishers_info_by_topic('/reference/active')
    assert {p.node_name for p in publishers} == {'flatness_controller_plan_relay'}  # (only)
    relay.process.kill()
    assert spin(lambda: node.plans.relay is None, 10.0)
    assert 'plan relay process ended' in errors[-1]
    node.supervisor.clear_plan()
    active.clear()
    feed.send_plan()  # (the node's own subscription now, and its own reference/active)
    assert spin(lambda: node.supervisor.reference is not None, 20.0)
    assert spin(lambda: bool(active), 20.0)
    publishers = feed.node.get_publishers_info_by_topic('/reference/active')
    assert 'flatness_controller' in {p.node_name for p in publishers}


def test_plan_relay_child_ends_with_the_node(ctx, executor, spin):
    node = _controller(ctx, executor, plan_receiver='process')
    process = node.plans.relay.process
    assert spin(node.plans.relay.ready.is_set, 30.0)
    executor.remove_node(node)
    node.destroy_node()
    assert process.poll() is not None  # (stopped: not left running)
