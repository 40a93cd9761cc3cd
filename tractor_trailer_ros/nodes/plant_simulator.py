"""
``plant_simulator``: kinematic model (1) driven by ``cmd_vel``, standing in for the tractor.

Subscribes ``cmd_vel`` (Twist, or TwistStamped with ``cmd_stamped``); publishes ``trailer/odom``
(pose of K and heading theta in ``frame_id``, twist in the trailer's frame), ``tractor/odom``
(P and phi) and the hitch angle phi - theta on ``joint_states``. A tugger train
(``hitch_lengths``): ``trailer/odom`` is the last trailer's, ``joint_states`` has one joint per
trailer (``<hitch_joint>_1 ... _N``), /tf one frame per trailer (``<trailer_frame_id>_1 ...``,
the last ``trailer_frame_id``). With ``publish_clock`` it owns
simulated time: it publishes ``/clock`` and runs ``real_time_factor`` times faster than the wall
clock, or, at ``real_time_factor: 0``, in lock-step with the controller (it advances one
``publish_rate`` period per cmd_vel received; with ``cmd_stamped``, per command stamped at the
current sim time, which keeps the loop exactly in step) as fast as the computer allows.
"""

import math
import time
from typing import Any, Callable, List, Optional

from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
try:  # tf2_msgs is not on PyPI: without it there is no /tf (one log line)
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - depends on the install
    TFMessage = None

from .common import run_node
from .conversions import make_transform, ns_to_time
from .packed import odometry_packer, PackedMessage
from .params import declare_parameters
from ..cdr import CdrError, decode_twist
from ..core.model import check_positive
from ..core.parameters import PLANT
from ..core.plant import Measurement, Plant, PlantConfig
from ..core.train import (axles, describe, headings_from_joints, joint_names, start_state,
                          trailer_frames, vehicle_train)

#: The simulated drive saturates |v| (m/s) and |omega| (rad/s) here, as a real one would.
INPUT_LIMIT = 100.0


class PlantSimulatorNode(Node):
    """Integrates the tractor-trailer from cmd_vel and publishes odometry (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('plant_simulator', **kwargs)
        self.p = declare_parameters(self, PLANT)
        q0 = np.asarray(self.p['initial_state'], dtype=float)
        if q0.shape != (4,) or not np.all(np.isfinite(q0)):
            raise ValueError('initial_state must be 4 finite numbers [x, y, phi, theta]')
        self.train = vehicle_train(self.p['hitch_lengths'], self.p['hitch_offsets'])
        n = 1 if self.train is None else self.train.n
        lengths = self.p['hitch_lengths']
        self.d = check_positive('hitch_length', lengths[-1] if lengths else
                                self.p['hitch_length'])
        if self.train is not None:
            q0 = start_state(q0, self.train)  # (every trailer along theta)
        self.plant = Plant(q0, self.d, PlantConfig.from_params(self.p), self.train)
        self.u = np.zeros(2)
        self.lockstep = False
        #: Called after every step, once its messages are out (the demo's end-of-run check).
        self.step_listeners: List[Callable[[], None]] = []
        self.period_ns = int(round(1e9 / self.p['publish_rate']))
        self.cmd_count = 0
        self.lockstep_timeouts = 0
        self.rejected = 0
        self.saturated = 0
        self._stopped_for_timeout = False
        msg_type = TwistStamped if self.p['cmd_stamped'] else Twist
        # cmd_vel as bytes: two numbers (and the stamp) read straight from the CDR (cdr.py)
        self.create_subscription(msg_type, 'cmd_vel', self._on_cmd_raw, 10, raw=True)
        # every period's messages keep their layout: packed in place (packed.py)
        frame, trailer, tractor = (self.p['frame_id'], self.p['trailer_frame_id'],
                                   self.p['tractor_frame_id'])
        self.trailer_pub = self.create_publisher(Odometry, 'trailer/odom', 10)
        self._trailer_bytes = odometry_packer(frame, trailer)
        self.tractor_pub = self.create_publisher(Odometry, 'tractor/odom', 10)
        self._tractor_bytes = odometry_packer(frame, tractor)
        self.joint_pub = self.create_publisher(JointState, 'joint_states', 10)
        self._joint_bytes = PackedMessage(
            JointState(name=joint_names(self.p['hitch_joint'], n), position=[0.0] * n,
                       velocity=[0.0] * n),
            ['header.stamp'], [f'{f}[{i}]' for i in range(n) for f in ('position', 'velocity')])
        self.tf_pub = None
        if self.p['publish_tf']:
            if TFMessage is None:
                self.get_logger().info('tf2_msgs is not installed: not publishing /tf')
            else:
                self.tf_pub = self.create_publisher(TFMessage, '/tf', 100)
                bodies = [tractor] + trailer_frames(trailer, n)
                self._tf_bytes = PackedMessage(TFMessage(transforms=[
                    make_transform(ns_to_time(0), frame, body, 0.0, 0.0, 0.0)
                    for body in bodies]),
                    [f'transforms[{k}].header.stamp' for k in range(len(bodies))],
                    [f'transforms[{k}].transform.{f}' for k in range(len(bodies)) for f in (
                        'translation.x', 'translation.y', 'rotation.z', 'rotation.w')])
        self.owns_clock = bool(self.p['publish_clock'])
        if self.owns_clock:
            if self.get_parameter('use_sim_time').value:
                raise ValueError('publish_clock and use_sim_time cannot both be true')
            self.clock_pub = self.create_publisher(
                ClockMsg, '/clock', QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
            self._clock_bytes = PackedMessage(ClockMsg(), ['clock'], [])
            self.sim_ns = 0
            rtf = self.p['real_time_factor']
            self._wall = Clock(clock_type=ClockType.STEADY_TIME)
            self._last_step_wall = time.monotonic()
            # lock-step: each command steps at once (_command); the timer is the timeout's
            self.lockstep = rtf == 0.0
            period = (max(1e-4, 0.25 * self.p['lockstep_timeout']) if self.lockstep
                      else (self.period_ns * 1e-9) / rtf)
            self.timer = self.create_timer(period, self._tick_owned, clock=self._wall)
        else:
            self.sim_ns = self.get_clock().now().nanoseconds
            self.timer = self.create_timer(self.period_ns * 1e-9, self._tick_follow)
        self.last_cmd_ns = self.sim_ns
        self._publish()
        cfg = self.plant.config
        self.get_logger().info(
            'plant: ' + (f'a train of {describe(self.train)}, tracked ' if self.train else '')
            + f'd = {self.d} m (true {self.plant.d} m), q0 = {q0.tolist()}, '
            + ('ideal drive and sensors' if cfg.ideal else f'drive and sensors {cfg}') + ', '
            + ('publishing /clock' if self.owns_clock else 'following the node clock'))

    # -- inputs -------------------------------------------------------------------------
    def _on_cmd_raw(self, raw: bytes) -> None:
        try:
            stamp, v, w = decode_twist(raw, self.p['cmd_stamped'])
        except CdrError as exc:
            self.rejected += 1
            self.get_logger().error(f'cmd_vel ignored: {exc}', throttle_duration_sec=1.0)
            return
        self._command(v, w, stamp)

    def _command(self, v: float, w: float, stamp: Optional[int]) -> None:
        """Hold (v, omega) (m/s, rad/s); ``stamp`` (ns) of a TwistStamped, else None."""
        if not (math.isfinite(v) and math.isfinite(w)):
            self.rejected += 1
            self.get_logger().error('non-finite cmd_vel ignored', throttle_duration_sec=1.0)
            return
        if abs(v) > INPUT_LIMIT or abs(w) > INPUT_LIMIT:
            self.saturated += 1
            self.get_logger().warning(f'cmd_vel ({v:.3g} m/s, {w:.3g} rad/s) saturated at '
                                      f'{INPUT_LIMIT:g}', throttle_duration_sec=1.0)
            v = max(-INPUT_LIMIT, min(INPUT_LIMIT, v))
            w = max(-INPUT_LIMIT, min(INPUT_LIMIT, w))
        self.u = np.array([v, w])
        self.last_cmd_ns = self.sim_ns
        self.cmd_count += 1
        # Lock-step: a TwistStamped counts only if computed for the state now published (a late
        # command for an older state would make the loop slip one step); a Twist always counts.
        self._stopped_for_timeout = False
        if self.lockstep and (stamp is None or stamp >= self.sim_ns):
            self._step()  # the next step at once, without waiting for a timer

    # -- time ---------------------------------------------------------------------------
    def _tick_owned(self) -> None:
        if self.lockstep:  # no command for lockstep_timeout (wall): step anyway
            if time.monotonic() - self._last_step_wall < self.p['lockstep_timeout']:
                return
            self.lockstep_timeouts += 1
        self._step()

    def _step(self) -> None:
        """Advance one period of sim time (owning the clock)."""
        self._last_step_wall = time.monotonic()
        self.advance(self.period_ns)

    def _tick_follow(self) -> None:
        now = self.get_clock().now().nanoseconds
        if now > self.sim_ns:
            self.advance(now - self.sim_ns)
        elif now < self.sim_ns:  # time jumped back (bag loop, sim reset): restart from here
            self.sim_ns = now

    def advance(self, dt_ns: int) -> None:
        """Integrate by dt_ns with the held command (zero once it is older than cmd_timeout)."""
        if (self.sim_ns + dt_ns - self.last_cmd_ns) * 1e-9 > self.p['cmd_timeout'] and \
                self.u.any():
            self.u = np.zeros(2)
            if not self._stopped_for_timeout:
                self.get_logger().warning(
                    f"cmd_vel older than cmd_timeout = {self.p['cmd_timeout']} s: stopping")
            self._stopped_for_timeout = True
        dt = dt_ns * 1e-9
        n = max(1, int(math.ceil(dt / self.p['integration_step'] - 1e-9)))
        h = dt / n
        self.plant.advance(self.u, h, n)
        self.sim_ns += dt_ns
        if self.owns_clock:
            self.clock_pub.publish(self._clock_bytes.pack(self.sim_ns))
        self._publish()
        for listener in self.step_listeners:
            listener()

    # -- outputs ------------------------------------------------------------------------
    @property
    def q(self) -> np.ndarray:
        """Return the true state [x, y, phi, theta] (m, m, rad, rad)."""
        return self.plant.q

    def _publish(self) -> None:
        """Measure now; publish every measurement whose delivery time has come (odom_delay)."""
        for m in self.plant.measure(self.sim_ns * 1e-9):
            self._send(m)

    def _send(self, m: Measurement) -> None:
        stamp = int(round(m.stamp * 1e9))
        x, y, theta = m.trailer
        sz, cz = math.sin(0.5 * theta), math.cos(0.5 * theta)
        self.trailer_pub.publish(self._trailer_bytes.pack(stamp, x, y, sz, cz, m.trailer_speed,
                                                          m.trailer_rate))
        px, py, phi = m.tractor
        pz, pw = math.sin(0.5 * phi), math.cos(0.5 * phi)
        v, w = m.tractor_twist
        self.tractor_pub.publish(self._tractor_bytes.pack(stamp, px, py, pz, pw, v, w))
        if self.train is None:
            self.joint_pub.publish(self._joint_bytes.pack(stamp, m.hitch, w - m.trailer_rate))
            if self.tf_pub is not None:
                self.tf_pub.publish(self._tf_bytes.pack(stamp, px, py, pz, pw, x, y, sz, cz))
            return
        joints = [c for b, r in zip(m.hitches, m.joint_rates) for c in (b, r)]
        self.joint_pub.publish(self._joint_bytes.pack(stamp, *joints))
        if self.tf_pub is not None:
            values = [px, py, pz, pw]
            # (the middle trailers: their axles and headings as measured, from the joints)
            heading = phi
            points = axles(self._measured_q(m), self.train)
            for i, b in enumerate(m.hitches):
                heading -= b
                if i + 1 < self.train.n:
                    values += [points[i + 1][0], points[i + 1][1], math.sin(0.5 * heading),
                               math.cos(0.5 * heading)]
            values += [x, y, sz, cz]
            self.tf_pub.publish(self._tf_bytes.pack(stamp, *values))

    def _measured_q(self, m: Measurement) -> np.ndarray:
        """Return the train's q as measured: the last axle, the tractor's and the joints."""
        return np.array([m.trailer[0], m.trailer[1],
                         *headings_from_joints(m.tractor[2], m.hitches)])


def main(args: Optional[list] = None) -> int:
    """Entry point of ``ros2 run tractor_trailer_ros plant_simulator``."""
    return run_node(PlantSimulatorNode, args, node_name=PLANT)


if __name__ == '__main__':
    import sys
    sys.exit(main())
