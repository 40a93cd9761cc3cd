"""
Builders of ROS messages from the core's numbers (REP-103: m, rad, m/s, rad/s).

Reading messages is ``tractor_trailer_ros.decoding``'s job (shared with the bag analysis).
"""

from dataclasses import dataclass
import math
from typing import Optional, Tuple

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import (Point, Pose, PoseStamped, Quaternion, TransformStamped, Twist,
                               TwistStamped, Vector3)
from nav_msgs.msg import Odometry, Path
import numpy as np
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from ..cdr import encode_path, encode_trajectory, Plan, restamp
from ..core.flatness import REST_SPEED
from ..core.planner import Reference, sample_reference


def yaw_to_quaternion(yaw: float) -> Quaternion:
    """Quaternion of a rotation by ``yaw`` (rad) about z."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


def time_to_ns(t: Time) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def ns_to_time(ns: int) -> Time:
    """Integer nanoseconds -> builtin_interfaces/Time."""
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def seconds_to_duration(s: float) -> Duration:
    """Seconds -> builtin_interfaces/Duration."""
    ns = int(round(s * 1e9))
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def duration_to_seconds(d: Duration) -> float:
    """builtin_interfaces/Duration -> seconds."""
    return d.sec + d.nanosec * 1e-9


def make_odometry(stamp: Time, frame_id: str, child_frame_id: str, x: float, y: float,
                  yaw: float, v_forward: float, yaw_rate: float,
                  out: Optional[Odometry] = None) -> Odometry:
    """
    Odometry of a planar body: pose in ``frame_id``, twist in ``child_frame_id`` (REP-105).

    ``out``: a message to fill in place and return (a publisher's own, reused every period:
    rclpy serialises at ``publish``; building nested messages is most of the cost).
    """
    msg = Odometry() if out is None else out
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    p = msg.pose.pose
    p.position.x, p.position.y, p.position.z = float(x), float(y), 0.0
    o = p.orientation
    o.x, o.y, o.z, o.w = 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)
    t = msg.twist.twist
    t.linear.x, t.linear.y, t.linear.z = float(v_forward), 0.0, 0.0
    t.angular.x, t.angular.y, t.angular.z = 0.0, 0.0, float(yaw_rate)
    return msg


def make_transform(stamp: Time, frame_id: str, child_frame_id: str, x: float, y: float,
                   yaw: float) -> TransformStamped:
    """Build the TransformStamped of ``child_frame_id`` in ``frame_id`` (planar, REP-105)."""
    msg = TransformStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    tr, rot = msg.transform.translation, msg.transform.rotation
    tr.x, tr.y = float(x), float(y)
    rot.z, rot.w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
    return msg


def make_twist(v: float, omega: float, stamp: Optional[Time] = None,
               frame_id: str = '') -> object:
    """Twist (or TwistStamped when ``stamp`` is given) with linear.x = v, angular.z = omega."""
    if stamp is None:
        tw = Twist()
        tw.linear.x, tw.angular.z = float(v), float(omega)
        return tw
    msg = TwistStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.twist.linear.x, msg.twist.angular.z = float(v), float(omega)
    return msg


def plan_arrays(reference: Reference, sample_rate: float, d: float) -> Plan:
    """
    Return the plan's knots as arrays (``cdr.Plan``, stamp 0): K, the trailer heading, z', z''.

    Vectorised (``Reference.samples``): 10^5 knots in well under a second. The heading is the
    trailer's (against the velocity in reverse, which is how a receiver recognises reverse).
    """
    knots = sample_reference(reference, sample_rate)
    times, dz = knots.times, knots.dz
    offsets = getattr(reference, 'offsets', None)
    if offsets is not None:
        ks = np.clip(np.searchsorted(offsets, times, side='right') - 1, 0,
                     len(reference.segments) - 1)
        reverse = np.array([seg.reverse for seg in reference.segments])[ks]
    else:
        reverse = np.full(len(times), bool(reference.reverse))
    sign = np.where(reverse, -1.0, 1.0)
    heading = np.arctan2(sign * dz[:, 1], sign * dz[:, 0])
    for i in np.flatnonzero(np.hypot(dz[:, 0], dz[:, 1]) < REST_SPEED):
        heading[i] = reference.state(float(times[i]), d).theta
    n = len(times)
    tf = np.zeros((n, 7))
    tf[:, :2] = knots.z
    tf[:, 5], tf[:, 6] = np.sin(0.5 * heading), np.cos(0.5 * heading)
    vel, acc = np.zeros((n, 6)), np.zeros((n, 6))
    vel[:, :2], acc[:, :2] = dz, knots.ddz
    return Plan(0, '', [], times, tf, vel, acc)


def plan_bytes(plan: Plan, start_ns: int, frame_id: str, joint: str = 'trailer') -> bytes:
    """reference/trajectory (MultiDOFJointTrajectory) of ``plan`` as CDR, starting at start_ns."""
    return encode_trajectory(start_ns, frame_id, joint, plan.times, plan.transforms,
                             plan.velocities, plan.accelerations)


@dataclass(frozen=True)
class EncodedPlan:
    """
    A plan's knots and its two messages as CDR, encoded once: ``stamped`` only sets the start.

    Encoding 10^5 knots takes about a second; a node does it where it plans (a thread), and
    stamps the bytes when it sends them.
    """

    knots: Plan
    trajectory: bytes  # reference/trajectory, stamped 0
    path: bytes  # reference/path, poses stamped at their times from 0
    path_offsets: np.ndarray  # where the path's stamps are (bytes)

    @classmethod
    def of(cls, reference: Reference, sample_rate: float, d: float, frame_id: str,
           joint: str = 'trailer') -> 'EncodedPlan':
        """Sample and encode ``reference`` (``plan_arrays``) in ``frame_id``."""
        knots = plan_arrays(reference, sample_rate, d)._replace(frame_id=frame_id)
        offsets: list = []
        path = encode_path(0, frame_id, np.round(knots.times * 1e9).astype(np.int64).tolist(),
                           knots.transforms, offsets)
        return cls(knots, plan_bytes(knots, 0, frame_id, joint), path, np.array(offsets))

    def stamped(self, start_ns: int) -> Tuple[bytes, bytes]:
        """Return (reference/trajectory, reference/path) starting at ``start_ns`` (ns)."""
        traj = restamp(self.trajectory, [4], [start_ns])
        stamps = np.concatenate([[0], np.round(self.knots.times * 1e9).astype(np.int64)])
        return traj, restamp(self.path, self.path_offsets, start_ns + stamps)


def trajectory_to_msg(reference: Reference, start: Time, frame_id: str, joint: str,
                      sample_rate: float, d: float) -> MultiDOFJointTrajectory:
    """
    Encode the whole plan as knots: transforms (x, y, heading), velocities, accelerations.

    header.stamp is the trajectory's start time (``plan_arrays``, as message objects).
    """
    from rclpy.serialization import deserialize_message
    raw = plan_bytes(plan_arrays(reference, sample_rate, d), time_to_ns(start), frame_id, joint)
    return deserialize_message(raw, MultiDOFJointTrajectory)


def retimed_trajectory(msg: MultiDOFJointTrajectory, start_ns: int,
                       rate: float = 1.0) -> MultiDOFJointTrajectory:
    """
    Return the plan started at ``start_ns`` and run ``1 / rate`` times slower (0 < rate <= 1).

    Knot times scale by 1 / rate, velocities by rate and accelerations by rate^2: the plan a
    controller tracks after it shifted a late plan or slowed one to fit its limits.
    """
    out = MultiDOFJointTrajectory()
    out.header.frame_id = msg.header.frame_id
    out.header.stamp = ns_to_time(start_ns)
    out.joint_names = list(msg.joint_names)
    if rate == 1.0:
        out.points = list(msg.points)
        return out
    for pt in msg.points:
        new = MultiDOFJointTrajectoryPoint()
        new.transforms = list(pt.transforms)
        new.velocities = [Twist(linear=Vector3(x=w.linear.x * rate, y=w.linear.y * rate))
                          for w in pt.velocities]
        r2 = rate * rate
        new.accelerations = [Twist(linear=Vector3(x=a.linear.x * r2, y=a.linear.y * r2))
                             for a in pt.accelerations]
        new.time_from_start = seconds_to_duration(duration_to_seconds(pt.time_from_start) / rate)
        out.points.append(new)
    return out


def trajectory_to_path(msg: MultiDOFJointTrajectory) -> Path:
    """nav_msgs/Path of the trajectory's poses (stamped at their planned times)."""
    path = Path()
    for pt in msg.points:
        ps = PoseStamped()
        ps.header.frame_id = msg.header.frame_id
        tr = pt.transforms[0]
        ps.pose = Pose(position=Point(x=tr.translation.x, y=tr.translation.y, z=0.0),
                       orientation=tr.rotation)
        path.poses.append(ps)
    return stamp_path(path, msg)


def stamp_path(path: Path, msg: MultiDOFJointTrajectory) -> Path:
    """Stamp the poses of ``path`` (those of ``msg``) at their times from its start; return it."""
    path.header = msg.header
    start = time_to_ns(msg.header.stamp)
    for ps, pt in zip(path.poses, msg.points):
        ps.header.stamp = ns_to_time(start + int(round(duration_to_seconds(pt.time_from_start)
                                                       * 1e9)))
    return path
