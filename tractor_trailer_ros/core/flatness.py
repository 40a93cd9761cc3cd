"""
Flat maps of the tractor-trailer: flat output z = (x, y) of K <-> state and inputs.

The trailer is the rear axle of an equivalent car of wheelbase d with "steering"
beta = phi - theta. With T = (cos theta, sin theta), N = (-sin theta, cos theta), trailer speed
v_K = v cos(beta) (signed, negative in reverse), a = dv_K/dt, j = da/dt:

    z'   = v_K T
    z''  = a T + v_K^2 tan(beta) / d N
    z''' = (j - v_K^3 tan^2(beta) / d^2) T
           + (3 v_K a tan(beta) / d + v_K^2 / (d cos^2 beta) (omega - v_K tan(beta) / d)) N
"""

from dataclasses import dataclass
import math
from typing import Optional, Tuple

import numpy as np

#: Below this trailer speed (m/s) the heading is not defined by z' and must be supplied.
REST_SPEED = 1e-6


@dataclass(frozen=True)
class FlatState:
    """State and inputs of the vehicle that realise a flat-output sample (SI units, rad)."""

    x: float
    y: float
    theta: float
    phi: float
    v_trailer: float
    accel: float
    jerk: float
    v: float
    omega: float
    theta_dot: float
    curvature: float

    @property
    def beta(self) -> float:
        """Hitch angle phi - theta (rad)."""
        return self.phi - self.theta

    @property
    def q(self) -> np.ndarray:
        """State vector [x, y, phi, theta]."""
        return np.array([self.x, self.y, self.phi, self.theta])


def flat_to_state(z: np.ndarray, dz: np.ndarray, ddz: np.ndarray, dddz: np.ndarray, d: float,
                  reverse: bool = False, heading: Optional[float] = None) -> FlatState:
    """
    Invert the flat output: (z, z', z'', z''') -> state, inputs (v, omega) and (v_K, a, j).

    ``reverse`` selects the trailer driving backwards (heading opposite to z'). ``heading``
    (rad) is used where |z'| < REST_SPEED, where z' defines no direction; at rest the curvature
    terms are taken as zero.
    """
    speed = math.hypot(dz[0], dz[1])
    if speed < REST_SPEED:
        if heading is None:
            raise ValueError('flat output at rest: a heading must be supplied')
        theta = heading
        v_k = 0.0
        tan_b = 0.0
        theta_dot = 0.0
        curvature = 0.0
    else:
        theta = math.atan2(dz[1], dz[0])
        v_k = speed
        if reverse:
            theta = math.atan2(-dz[1], -dz[0])
            v_k = -speed
    ct, st = math.cos(theta), math.sin(theta)
    a = ct * ddz[0] + st * ddz[1]
    n_ddz = -st * ddz[0] + ct * ddz[1]
    t_dddz = ct * dddz[0] + st * dddz[1]
    n_dddz = -st * dddz[0] + ct * dddz[1]
    if speed >= REST_SPEED:
        tan_b = d * n_ddz / (v_k * v_k)
        theta_dot = v_k * tan_b / d
        curvature = tan_b / d
    beta = math.atan(tan_b)
    cb2 = math.cos(beta) ** 2
    jerk = t_dddz + v_k ** 3 * tan_b ** 2 / d ** 2
    if speed >= REST_SPEED:
        omega = theta_dot + d * cb2 * (n_dddz - 3.0 * v_k * a * tan_b / d) / (v_k * v_k)
    else:
        omega = 0.0
    return FlatState(x=float(z[0]), y=float(z[1]), theta=theta, phi=theta + beta,
                     v_trailer=v_k, accel=a, jerk=jerk, v=v_k / math.cos(beta), omega=omega,
                     theta_dot=theta_dot, curvature=curvature)


def state_to_flat(q: np.ndarray, v_trailer: float, accel: float, jerk: float, omega: float,
                  d: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Forward flat map: q = [x, y, phi, theta], (v_K, a, j), omega -> z, z', z'', z'''."""
    x, y, phi, theta = q
    beta = phi - theta
    tan_b = math.tan(beta)
    t = np.array([math.cos(theta), math.sin(theta)])
    n = np.array([-t[1], t[0]])
    v_k, a = v_trailer, accel
    dz = v_k * t
    ddz = a * t + v_k * v_k * tan_b / d * n
    dddz = ((jerk - v_k ** 3 * tan_b ** 2 / d ** 2) * t
            + (3.0 * v_k * a * tan_b / d
               + v_k * v_k / (d * math.cos(beta) ** 2) * (omega - v_k * tan_b / d)) * n)
    return np.array([x, y]), dz, ddz, dddz
