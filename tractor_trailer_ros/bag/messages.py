"""
Readers of decoded messages that work on rclpy and rosbags objects alike (duck-typed).

Shared by the nodes and the offline analysis, so a plan is understood the same way live and
from a bag. Imports no message package.
"""

import math
from typing import Any, Tuple

import numpy as np

from ..core.planner import SampledTrajectory


def stamp_ns(msg: Any) -> int:
    """Return header.stamp of a message in integer nanoseconds."""
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def yaw(q: Any) -> float:
    """Return the rotation about z of a quaternion, in rad (roll and pitch ignored)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def trajectory_from_msg(msg: Any) -> Tuple[SampledTrajectory, int]:
    """
    Return (reference, start ns) of a MultiDOFJointTrajectory; ValueError if malformed.

    Knots from the first transform, velocity and acceleration of each point; the plan is a
    reversing one when the headings point against the velocities.
    """
    pts = msg.points
    if len(pts) < 2:
        raise ValueError('trajectory has fewer than two points')
    n = len(pts)
    t = np.empty(n)
    z, dz, ddz = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2))
    headings = np.empty(n)
    for i, pt in enumerate(pts):
        if not pt.transforms:
            raise ValueError(f'trajectory point {i} has no transform')
        t[i] = pt.time_from_start.sec + pt.time_from_start.nanosec * 1e-9
        tr = pt.transforms[0].translation
        z[i] = tr.x, tr.y
        headings[i] = yaw(pt.transforms[0].rotation)
        if len(pt.velocities):
            dz[i] = pt.velocities[0].linear.x, pt.velocities[0].linear.y
        if len(pt.accelerations):
            ddz[i] = pt.accelerations[0].linear.x, pt.accelerations[0].linear.y
    moving = np.hypot(dz[:, 0], dz[:, 1]) > 1e-6
    reverse = False
    if moving.any():
        along = (np.cos(headings) * dz[:, 0] + np.sin(headings) * dz[:, 1])[moving]
        reverse = bool(np.mean(along) < 0.0)
    return SampledTrajectory(t - t[0], z, dz, ddz, reverse), stamp_ns(msg)
