"""
Readers of decoded messages, the same for rclpy and rosbags objects (duck-typed).

One place where the package reads what arrives: the nodes (live) and the analysis (from a bag)
understand a plan, a pose and a joint angle the same way, and reject the same bad input with
the same :class:`InputError`. Imports no message package.
"""

import math
from typing import Any, Sequence, Tuple

import numpy as np

from .core.planner import Reference, SampledTrajectory

#: Positions beyond this (m) are no vehicle's (and overflow the flat maps' powers).
MAX_POSITION = 1e7
#: A quaternion whose norm differs from 1 by more than this is rejected.
QUATERNION_TOLERANCE = 1e-2


class InputError(ValueError):
    """A message that cannot be trusted: non-finite, absurd, malformed. Says which and why."""


def stamp_ns(msg: Any) -> int:
    """Return header.stamp of a message in integer nanoseconds."""
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def yaw(q: Any) -> float:
    """
    Rotation about z of a quaternion (rad); roll and pitch ignored. Normalises first.

    InputError if a component is not finite or the norm is not within QUATERNION_TOLERANCE of 1.
    """
    return yaw_of(float(q.w), float(q.x), float(q.y), float(q.z))


def yaw_of(w: float, x: float, y: float, z: float) -> float:
    """:func:`yaw` of the quaternion (w, x, y, z)."""
    norm = math.sqrt(w * w + x * x + y * y + z * z) if all(
        math.isfinite(c) for c in (w, x, y, z)) else math.nan
    if not math.isfinite(norm) or abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise InputError(f'quaternion norm {norm:.6g} is not 1 (tolerance '
                         f'{QUATERNION_TOLERANCE})')
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _finite(name: str, values: Sequence[float], limit: float) -> None:
    for v in values:
        if not math.isfinite(v):
            raise InputError(f'{name} is not finite')
        if abs(v) > limit:
            raise InputError(f'{name} of {v:.6g} is beyond {limit:g}')


def planar_pose(msg: Any) -> Tuple[float, float, float]:
    """Return (x, y, yaw) of an Odometry's pose (m, m, rad); InputError if untrustworthy."""
    p = msg.pose.pose.position
    _finite('position', (p.x, p.y), MAX_POSITION)
    return float(p.x), float(p.y), yaw(msg.pose.pose.orientation)


def odometry_pose(odom: Any) -> Tuple[float, float, float]:
    """:func:`planar_pose` of a decoded ``cdr.Odom`` (m, m, rad); InputError if untrustworthy."""
    _finite('position', (odom.x, odom.y), MAX_POSITION)
    return float(odom.x), float(odom.y), yaw_of(odom.qw, odom.qx, odom.qy, odom.qz)


def planar_transform(msg: Any) -> Tuple[float, float, float]:
    """Return (x, y, yaw) of a TransformStamped (m, m, rad); InputError if untrustworthy."""
    p = msg.transform.translation
    _finite('translation', (p.x, p.y), MAX_POSITION)
    return float(p.x), float(p.y), yaw(msg.transform.rotation)


def joint_position(msg: Any, joint: str) -> float:
    """
    Position of ``joint`` in a JointState (rad); KeyError if absent, InputError if bad.

    A hitch angle beyond pi (rad) is no hitch's.
    """
    names = list(msg.name)
    if joint not in names:
        raise KeyError(joint)
    i = names.index(joint)
    if i >= len(msg.position):
        raise InputError(f'{joint} has no position')
    value = float(msg.position[i])
    _finite(f'{joint} position', (value,), math.pi)
    return value


def trajectory_from_msg(msg: Any) -> Tuple[SampledTrajectory, int]:
    """
    Return (reference, start ns) of a MultiDOFJointTrajectory; InputError if malformed.

    Knots from the first transform, velocity and acceleration of each point; the plan is a
    reversing one when the headings point against the velocities. A plan whose direction flips
    (a route with cusps) becomes a ``core.routes.Route`` of one segment per direction. Times
    must increase; positions, speeds and accelerations must be finite and of magnitudes a
    vehicle can have.
    """
    pts = msg.points
    if len(pts) < 2:
        raise InputError('trajectory has fewer than two points')
    n = len(pts)
    t = np.empty(n)
    z, dz, ddz = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2))
    headings = np.empty(n)
    for i, pt in enumerate(pts):
        if not pt.transforms:
            raise InputError(f'trajectory point {i} has no transform')
        t[i] = pt.time_from_start.sec + pt.time_from_start.nanosec * 1e-9
        tr = pt.transforms[0].translation
        z[i] = tr.x, tr.y
        try:
            headings[i] = yaw(pt.transforms[0].rotation)
        except InputError as exc:
            raise InputError(f'trajectory point {i}: {exc}') from None
        if len(pt.velocities):
            dz[i] = pt.velocities[0].linear.x, pt.velocities[0].linear.y
        if len(pt.accelerations):
            ddz[i] = pt.accelerations[0].linear.x, pt.accelerations[0].linear.y
    return plan_from_knots(t, z, headings, dz, ddz, msg.header.frame_id), stamp_ns(msg)


def plan_from_knots(t: np.ndarray, z: np.ndarray, headings: np.ndarray, dz: np.ndarray,
                    ddz: np.ndarray, frame_id: str = '') -> Reference:
    """
    Return the plan of knots (times s, K (n, 2) m, headings rad, z', z''); InputError if bad.

    Reverse where the headings point against the velocities; a plan whose direction flips (a
    route with cusps) becomes a ``core.routes.Route`` of one segment per direction.
    """
    n = len(t)
    if n < 2:
        raise InputError('trajectory has fewer than two points')
    try:
        cusps = _cusps(headings, dz)
        if not cusps:
            return SampledTrajectory(t - t[0], z, dz, ddz, _reverse(headings, dz))
        from .core.routes import Route
        bounds = [0] + cusps + [n - 1]
        segments = [SampledTrajectory(t[a:b + 1] - t[a], z[a:b + 1], dz[a:b + 1], ddz[a:b + 1],
                                      _reverse(headings[a:b + 1], dz[a:b + 1]))
                    for a, b in zip(bounds[:-1], bounds[1:])]
        return Route(segments, frame_id=frame_id or 'odom')
    except ValueError as exc:
        raise InputError(str(exc)) from None


def plan_from_cdr(plan: Any) -> Reference:
    """Return the plan of a decoded ``cdr.Plan`` (``cdr.decode_trajectory``); InputError if bad."""
    q = plan.transforms
    with np.errstate(all='ignore'):
        norm = np.sqrt((q[:, 3:] ** 2).sum(axis=1))
        bad = ~np.isfinite(q).all(axis=1) | ~(np.abs(norm - 1.0) <= QUATERNION_TOLERANCE)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f'trajectory point {i}: quaternion norm {norm[i]:.6g} is not 1 '
                         f'(tolerance {QUATERNION_TOLERANCE}) or a value is not finite')
    w, x, y, zq = (q[:, k] / norm for k in (6, 3, 4, 5))
    headings = np.arctan2(2.0 * (w * zq + x * y), 1.0 - 2.0 * (y * y + zq * zq))
    return plan_from_knots(plan.times, q[:, :2].copy(), headings,
                           plan.velocities[:, :2].copy(), plan.accelerations[:, :2].copy(),
                           plan.frame_id)


def _cusps(headings: np.ndarray, dz: np.ndarray) -> list:
    """Knot indices where the direction of travel flips (at rest): a route's segment ends."""
    speed = np.hypot(dz[:, 0], dz[:, 1])
    moving = np.flatnonzero(speed > 1e-3)
    if len(moving) < 2:
        return []
    sign = np.sign(np.cos(headings[moving]) * dz[moving, 0]
                   + np.sin(headings[moving]) * dz[moving, 1])
    cusps = []
    for j in np.flatnonzero(sign[1:] != sign[:-1]):
        a, b = moving[j], moving[j + 1]  # the slowest knot between: the cusp
        cusps.append(int(a + np.argmin(speed[a:b + 1])))
    return cusps


def _reverse(headings: np.ndarray, dz: np.ndarray) -> bool:
    moving = np.hypot(dz[:, 0], dz[:, 1]) > 1e-6
    if not moving.any():
        return False
    along = (np.cos(headings) * dz[:, 0] + np.sin(headings) * dz[:, 1])[moving]
    return bool(np.mean(along) < 0.0)
