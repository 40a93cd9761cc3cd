"""
The Nav2 controller_server drop-in across processes, driven as Nav2 drives it.

The server and the plant (realistic preset) run as their own processes; each test's node plays
bt_navigator (a real rclpy ActionClient on ``follow_path``) and lifecycle_manager (the lifecycle
services and a bond). Commands are TwistStamped (``enable_stamped_cmd_vel``), so gaps are read
from the server's own stamps, not from this process's scheduling.
"""

import importlib.util
import math
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

import pytest

try:
    from bondpy.bondpy import Bond
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState
    from nav2_msgs.action import FollowPath
    from nav2_msgs.msg import SpeedLimit
    HAVE = True
except ImportError:  # pragma: no cover - without ../shared/ros-extras
    HAVE = False

pytestmark = pytest.mark.skipif(not HAVE, reason='nav2_msgs and bondpy are not installed (not '
                                'on PyPI: scripts/setup_env.sh installs them from ros-extras)')

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'
PERIOD = 0.01  # control_rate 100 Hz
V_MAX = 1.5  # m/s, an AGV's
HITCH_LIMIT = math.radians(85.0)


def _process(module, *args):
    files = ['--params-file', str(CONFIG / 'tractor_trailer.yaml'), '--params-file',
             str(CONFIG / 'realistic.yaml')]
    return subprocess.Popen([sys.executable, '-m', f'tractor_trailer_ros.nodes.{module}',
                             '--ros-args', *files, *args], env=dict(os.environ),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(2)
        try:
            return proc.communicate(timeout=20)[0]
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.communicate()[0]


@pytest.fixture(scope='module')
def processes():
    """Start the plant and the server (unconfigured); stop both after the module."""
    plant = _process('plant_simulator', '-p', 'cmd_stamped:=true')
    server = _process('controller_server', '-p', 'enable_stamped_cmd_vel:=true', '-p',
                      f'v_max:={V_MAX}', '-p', 'use_realtime_priority:=true')
    procs = {'plant': plant, 'server': server}
    yield procs
    for name, proc in procs.items():
        out = _stop(proc)
        assert 'Traceback' not in out, f'{name}:\n{out}'


@pytest.fixture(scope='module')
def blocked_server():
    """Start a second server under /blocked: its 'vehicle' is the test's standing odometry."""
    server = _process('controller_server', '-r', '__ns:=/blocked', '-p',
                      'movement_time_allowance:=2.0')
    yield server
    out = _stop(server)
    assert 'Traceback' not in out, out


class Navigator:
    """bt_navigator and lifecycle_manager in one node of the test's Context."""

    def __init__(self, ctx, ns=''):
        import rclpy
        from geometry_msgs.msg import PolygonStamped, TwistStamped
        from nav_msgs.msg import Odometry
        from rclpy.action import ActionClient
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState
        self.node = rclpy.create_node('navigator', namespace=ns or '/', context=ctx)
        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(self.node)
        n = self.node
        self.change = n.create_client(ChangeState, 'controller_server/change_state')
        self.get = n.create_client(GetState, 'controller_server/get_state')
        self.action = ActionClient(n, FollowPath, 'follow_path')
        self.cmds = []  # (stamp s, v, omega)
        self.hitch = []  # |phi - theta| (rad)
        self.pose = None  # trailer (x, y, theta)
        n.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd, 100)
        n.create_subscription(JointState, 'joint_states', self._on_joints, 100)
        n.create_subscription(Odometry, 'trailer/odom', self._on_odom, 100)
        self.speed_pub = n.create_publisher(SpeedLimit, 'speed_limit', 10)
        self.footprints = []  # geometry_msgs/PolygonStamped in odom
        n.create_subscription(PolygonStamped, 'footprint', self.footprints.append, 10)
        self.bond = None

    def _on_cmd(self, m):
        self.cmds.append((m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
                          m.twist.linear.x, m.twist.angular.z))

    def _on_joints(self, m):
        self.hitch.extend(abs(v) for v in m.position)

    def _on_odom(self, m):
        q = m.pose.pose.orientation
        self.pose = (m.pose.pose.position.x, m.pose.pose.position.y,
                     2.0 * math.atan2(q.z, q.w))

    def spin_until(self, cond, timeout=30.0):
        deadline = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > deadline:
                return False
            self.ex.spin_once(timeout_sec=0.01)
        return True

    def wait(self, future, timeout=30.0):
        assert self.spin_until(future.done, timeout), 'no answer'
        return future.result()

    def state(self):
        assert self.spin_until(self.get.service_is_ready)
        return self.wait(self.get.call_async(GetState.Request())).current_state.label

    def transition(self, tid):
        assert self.spin_until(self.change.service_is_ready)
        req = ChangeState.Request(transition=Transition(id=tid))
        return self.wait(self.change.call_async(req)).success

    def activate(self):
        """Bring the server to active (from any state), with a bond as lifecycle_manager."""
        if self.state() == 'active':  # (a bond forms on activation: the last test's is gone)
            assert self.transition(Transition.TRANSITION_DEACTIVATE)
        if self.state() == 'unconfigured':
            assert self.transition(Transition.TRANSITION_CONFIGURE)
        if self.state() == 'inactive':
            assert self.transition(Transition.TRANSITION_ACTIVATE)
        self.bond = Bond(self.node, 'bond', 'controller_server')
        self.bond.start()
        assert self.spin_until(lambda: self.bond.sm.getState().getName() == 'SM.Alive', 10)
        assert self.spin_until(lambda: self.pose is not None)
        n = len(self.footprints)  # (the server knows where the vehicle is: it draws it)
        assert self.spin_until(lambda: len(self.footprints) > n, 20)

    def path(self, length, bend=0.0, step=0.05):
        """Return a nav_msgs/Path from the trailer: ``length`` m ahead, turning ``bend`` rad."""
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path as PathMsg
        x, y, th = self.pose
        msg = PathMsg()
        msg.header.frame_id = 'odom'
        n = int(length / step) + 1
        for k in range(n):
            if k:
                h = th + bend * (k / (n - 1)) ** 2
                x, y = x + step * math.cos(h), y + step * math.sin(h)
            ps = PoseStamped()
            ps.header.frame_id = 'odom'
            ps.pose.position.x, ps.pose.position.y = x, y
            msg.poses.append(ps)
        return msg

    def path_to(self, goal, bow, step=0.05):
        """Return a path from the trailer to ``goal``, bowed ``bow`` m sideways (a re-plan)."""
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path as PathMsg
        x, y, _ = self.pose
        dx, dy = goal[0] - x, goal[1] - y
        length = math.hypot(dx, dy)
        msg = PathMsg()
        msg.header.frame_id = 'odom'
        n = max(2, int(length / step) + 1)
        for k in range(n):
            s = k / (n - 1)
            off = bow * math.sin(math.pi * s)
            ps = PoseStamped()
            ps.header.frame_id = 'odom'
            ps.pose.position.x = x + s * dx - off * dy / length
            ps.pose.position.y = y + s * dy + off * dx / length
            msg.poses.append(ps)
        return msg

    def send(self, path, controller_id='FollowPath', feedback=None):
        goal = FollowPath.Goal(path=path, controller_id=controller_id)
        cb = (lambda f: feedback.append(f.feedback)) if feedback is not None else None
        return self.wait(self.action.send_goal_async(goal, feedback_callback=cb))

    def close(self):
        if self.bond is not None:
            from tractor_trailer_ros.nodes.nav2_side import close_bond
            close_bond(self.node, self.bond)
        self.action.destroy()
        self.ex.remove_node(self.node)
        self.node.destroy_node()
        self.ex.shutdown()


@pytest.fixture
def nav(ctx, processes):
    assert processes['server'].poll() is None, processes['server'].communicate()[0]
    navigator = Navigator(ctx)
    yield navigator
    navigator.close()


def _gaps(cmds, since):
    stamps = [c[0] for c in cmds if c[0] >= since]
    return max((b - a for a, b in zip(stamps, stamps[1:])), default=0.0)


def test_goals_are_rejected_until_active_and_bad_goals_fail_with_nav2_codes(nav):
    if nav.state() == 'active':
        assert nav.transition(Transition.TRANSITION_DEACTIVATE)
    if nav.state() == 'unconfigured':
        assert nav.transition(Transition.TRANSITION_CONFIGURE)
    assert nav.state() == 'inactive'
    assert nav.spin_until(nav.action.server_is_ready)
    assert nav.spin_until(lambda: nav.pose is not None)
    assert not nav.send(nav.path(2.0)).accepted  # configured, not active: rejected
    nav.activate()
    for goal, code in ((nav.path(2.0), 'FollowPath-x'), (type(nav.path(1.0))(), 'FollowPath')):
        handle = nav.send(goal, controller_id=code)
        assert handle.accepted
        res = nav.wait(handle.get_result_async())
        want = (FollowPath.Result.INVALID_CONTROLLER if code != 'FollowPath'
                else FollowPath.Result.INVALID_PATH)
        assert res.status == 6 and res.result.error_code == want, res.result.error_msg


def test_a_path_is_followed_to_its_end(nav):
    nav.activate()
    feedback = []
    path = nav.path(4.0, bend=0.6)
    end = path.poses[-1].pose.position
    handle = nav.send(path, feedback=feedback)
    assert handle.accepted
    res = nav.wait(handle.get_result_async(), 60)
    assert res.status == 4 and res.result.error_code == 0, res.result.error_msg  # SUCCEEDED
    assert nav.spin_until(lambda: nav.cmds and nav.cmds[-1][1:] == (0.0, 0.0))
    nav.spin_until(lambda: False, 0.3)  # (the last odometry of the trailer at rest)
    assert math.hypot(nav.pose[0] - end.x, nav.pose[1] - end.y) <= 0.05
    dist = [f.distance_to_goal for f in feedback]
    assert len(dist) > 20 and dist[0] > 3.5 and dist[-1] < 0.06
    assert all(b <= a + 0.05 for a, b in zip(dist, dist[1:]))  # (decreasing; pose noise)
    assert max(f.speed for f in feedback) > 0.3


def test_a_new_path_every_second_pre_empts_in_place(nav):
    """As Nav2 re-plans: each second a path from the trailer to one goal, bowed 0.2-0.5 m."""
    nav.activate()
    x0, y0, th = nav.pose
    goal = (x0 + 14.0 * math.cos(th) - 1.0 * math.sin(th),
            y0 + 14.0 * math.sin(th) + 1.0 * math.cos(th))
    t0 = time.time()
    handles = []
    for k in range(10):
        bow = (0.2 + 0.3 * (k % 2)) * (-1) ** (k // 2)
        handles.append(nav.send(nav.path_to(goal, bow)))
        assert handles[-1].accepted
        nav.spin_until(lambda: False, 1.0)
    for h in handles[:-1]:  # pre-empted: aborted with an empty result, as Nav2 does
        res = nav.wait(h.get_result_async())
        assert res.status == 6 and res.result.error_code == 0, res.result.error_msg
    res = nav.wait(handles[-1].get_result_async(), 60)
    assert res.status == 4, res.result.error_msg
    nav.spin_until(lambda: False, 0.3)
    assert math.hypot(nav.pose[0] - goal[0], nav.pose[1] - goal[1]) <= 0.05
    moving = [c for c in nav.cmds if c[0] >= t0]
    assert _gaps(moving, t0) <= 3 * PERIOD, 'a gap between commands'
    # in place: the vehicle did not stop between the first goal and the tenth
    during = [c for c in moving if t0 + 1.5 < c[0] < t0 + 9.0]
    assert during and min(abs(c[1]) for c in during) > 0.1
    assert max(nav.hitch) <= HITCH_LIMIT


def test_cancel_gives_a_zero_at_once_and_canceled(nav):
    nav.activate()
    handle = nav.send(nav.path(6.0))
    assert nav.spin_until(lambda: nav.cmds and abs(nav.cmds[-1][1]) > 0.3, 20)
    sent = time.time()
    nav.wait(handle.cancel_goal_async())
    res = nav.wait(handle.get_result_async())
    assert res.status == 5  # CANCELED
    assert nav.spin_until(lambda: nav.cmds[-1][0] > sent and nav.cmds[-1][1:] == (0.0, 0.0))
    after = [c for c in nav.cmds if c[0] > sent]
    first_zero = next(i for i, c in enumerate(after) if c[1:] == (0.0, 0.0))
    assert all(c[1:] == (0.0, 0.0) for c in after[first_zero:])
    before = [c for c in nav.cmds if c[0] <= after[first_zero][0]]
    assert after[first_zero][0] - before[-2][0] <= 3 * PERIOD  # in place of the next command


def test_a_speed_limit_of_half_halves_the_command_at_once(nav):
    nav.activate()
    handle = nav.send(nav.path(20.0))
    # (routes cruise at 0.8 v_max: room for the feedback)
    assert nav.spin_until(lambda: nav.cmds and abs(nav.cmds[-1][1]) > 0.75 * V_MAX, 20)
    v_before = abs(nav.cmds[-1][1])
    sent = time.time()
    nav.speed_pub.publish(SpeedLimit(percentage=True, speed_limit=50.0))
    assert nav.spin_until(lambda: nav.cmds[-1][0] > sent + 0.5)
    after = [c for c in nav.cmds if c[0] > sent]
    half = 0.5 * V_MAX + 1e-9
    first = next(i for i, c in enumerate(after) if abs(c[1]) <= half)
    assert after[first][0] - sent < 0.1  # (transport, then the next command)
    assert all(abs(c[1]) <= half for c in after[first:])
    assert max(abs(c[1]) for c in after[first:]) > 0.4 * v_before
    nav.speed_pub.publish(SpeedLimit(percentage=True, speed_limit=0.0))  # (no limit)
    nav.wait(handle.cancel_goal_async())
    assert nav.wait(handle.get_result_async()).status == 5


def test_deactivate_mid_goal_aborts_with_one_zero_and_breaks_the_bond(nav):
    nav.activate()
    broken = []
    nav.bond.set_broken_callback(lambda: broken.append(True))
    handle = nav.send(nav.path(6.0))
    assert nav.spin_until(lambda: nav.cmds and abs(nav.cmds[-1][1]) > 0.3, 20)
    result = handle.get_result_async()
    t = time.monotonic()
    sent = time.time()
    assert nav.transition(Transition.TRANSITION_DEACTIVATE)
    res = nav.wait(result)
    assert time.monotonic() - t <= 0.5 and res.status == 6

    def after():  # (the commands stamped after the request, as they arrive in order)
        return [c[1:] for c in nav.cmds if c[0] > sent]

    # the zero of the deactivation (on a loaded machine it may arrive behind older commands),
    # then 0.5 s more: nothing after it. A period the loop began before the request reached
    # the server may still have sent its command after ``sent``: never after the zero.
    assert nav.spin_until(lambda: (0.0, 0.0) in after(), 10), nav.cmds[-3:]
    nav.spin_until(lambda: False, 0.5)
    cmds = after()
    assert cmds[-1] == (0.0, 0.0) and (0.0, 0.0) not in cmds[:-1], cmds
    assert not nav.send(nav.path(2.0)).accepted
    assert nav.spin_until(lambda: broken, 10)
    nav.bond = None


def test_a_vehicle_that_does_not_move_fails_to_make_progress_and_its_footprint_fits(
        ctx, blocked_server):
    """A vehicle standing with its hitch at 0.6 rad: the costmap footprint, then a goal."""
    import numpy as np
    from nav_msgs.msg import Odometry
    from tractor_trailer_ros.core.footprint import bodies
    from tractor_trailer_ros.nodes.conversions import make_odometry, ns_to_time
    nav = Navigator(ctx, '/blocked')
    local = []
    from geometry_msgs.msg import Polygon
    nav.node.create_subscription(Polygon, 'local_costmap/footprint', local.append, 10)
    try:
        pubs = [nav.node.create_publisher(Odometry, t, 10)
                for t in ('trailer/odom', 'tractor/odom')]
        frames = ('trailer_link', 'base_link')

        def standing():
            now = time.time_ns()
            for pub, frame in zip(pubs, frames):
                pub.publish(make_odometry(ns_to_time(now), 'odom', frame, 0.5 if frame ==
                                          'base_link' else 0.0, 0.0, 0.6 if frame ==
                                          'base_link' else 0.0, 0.0, 0.0))

        nav.node.create_timer(0.01, standing)
        nav.pose = (0.0, 0.0, 0.0)
        nav.activate()
        q = (0.0, 0.0, 0.6, 0.0)  # K, phi, theta: the bodies where the costmap must see them
        corners = np.vstack(bodies(q, 0.5, (0.4, 0.6, 0.6), (0.35, 0.35, 0.6)))
        assert nav.spin_until(lambda: local, 10)
        world = np.array([(p.x, p.y) for p in nav.footprints[-1].polygon.points])
        assert nav.footprints[-1].header.frame_id == 'odom'
        for v in world:  # the outline's vertices are the bodies' corners
            assert np.min(np.hypot(*(corners - v).T)) <= 0.01
        for c in corners:  # and it covers every corner (counter-clockwise: left of each edge)
            for a, b in zip(world, np.roll(world, -1, axis=0)):
                e, r = b - a, c - a
                assert e[0] * r[1] - e[1] * r[0] >= -0.01 * np.hypot(*e)
        c, s = math.cos(0.6), math.sin(0.6)  # the costmap's: in base_link, origin P
        rel = np.array([(p.x, p.y) for p in local[-1].points])
        back = np.column_stack((0.5 + c * rel[:, 0] - s * rel[:, 1],
                                s * rel[:, 0] + c * rel[:, 1]))
        assert np.allclose(np.sort(back, axis=0), np.sort(world, axis=0), atol=0.01)
        path = nav.path(5.0)
        path.header.frame_id = 'map'  # (as Nav2 plans): no map -> odom yet
        res = nav.wait(nav.send(path).get_result_async())
        assert res.result.error_code == FollowPath.Result.TF_ERROR and "'map'" in \
            res.result.error_msg
        from tf2_msgs.msg import TFMessage
        from geometry_msgs.msg import TransformStamped
        tf = TransformStamped()
        tf.header.frame_id, tf.child_frame_id = 'map', 'odom'
        tf.transform.translation.x, tf.transform.rotation.w = 2.0, 1.0  # odom 2 m along map's x
        from tractor_trailer_ros.nodes.common import LATCHED_QOS
        nav.node.create_publisher(TFMessage, '/tf_static', LATCHED_QOS).publish(
            TFMessage(transforms=[tf]))
        for ps in path.poses:
            ps.pose.position.x += 2.0  # the same path, in map
        handle = nav.send(path)
        t = time.monotonic()
        res = nav.wait(handle.get_result_async(), 30)
        assert res.status == 6, res.result.error_msg  # planned from the trailer: no progress
        assert res.result.error_code == FollowPath.Result.FAILED_TO_MAKE_PROGRESS
        assert time.monotonic() - t >= 2.0
    finally:
        nav.close()


def test_without_nav2_msgs_the_server_exits_1_with_one_line():
    code = ('import sys; sys.modules["nav2_msgs"] = None; sys.modules["nav2_msgs.action"] = '
            'None; from tractor_trailer_ros.nodes import controller_server as c; '
            'sys.exit(c.main([]))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 1
    assert out.stderr.strip().splitlines() == [f'[ERROR] {_hint()}']


def _hint():
    from tractor_trailer_ros.nodes.controller_server import INSTALL_HINT
    return INSTALL_HINT


@pytest.mark.skipif(shutil.which('ros2') is None or importlib.util.find_spec('launch_ros') is None,
                    reason='ros2 launch is not installed (ros-extras, or a ROS machine)')
def test_nav2_launch_in_a_namespace_with_a_preset_serves_follow_path(ctx):
    """``ros2 launch ... nav2.launch.py namespace:=agv3 plant:=realistic``: autostart, a goal."""
    proc = subprocess.Popen(['ros2', 'launch', 'tractor_trailer_ros', 'nav2.launch.py',
                             'namespace:=agv3', 'plant:=realistic', 'controller:=flat'],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ), start_new_session=True)
    nav = Navigator(ctx, '/agv3')
    try:
        assert nav.spin_until(lambda: nav.pose is not None and nav.footprints, 60)
        assert nav.state() == 'active'  # (configured and activated by the launch file)
        path = nav.path(3.0, bend=0.5)
        end = path.poses[-1].pose.position
        handle = nav.send(path)
        assert handle.accepted
        res = nav.wait(handle.get_result_async(), 60)
        assert res.status == 4, res.result.error_msg
        nav.spin_until(lambda: False, 0.3)
        assert math.hypot(nav.pose[0] - end.x, nav.pose[1] - end.y) <= 0.05
    finally:
        nav.close()
        os.killpg(proc.pid, signal.SIGINT)
        try:
            out = proc.communicate(timeout=20)[0]
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out = proc.communicate()[0]
    assert 'Traceback' not in out and 'process has died' not in out, out
