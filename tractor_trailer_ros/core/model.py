"""
Kinematic model (1) of the on-axle-hitched tractor-trailer.

State ``q = [x, y, phi, theta]``: trailer axle midpoint K (m), tractor heading phi (rad),
trailer heading theta (rad). Input ``u = [v, omega]``: speed of the tractor axle centre P (m/s)
and tractor yaw rate (rad/s). ``d`` is the hitch length PK (m).
"""

import math
from typing import Tuple

import numpy as np


def check_positive(name: str, value: float) -> float:
    """Return ``value`` as float; raise ValueError naming ``name`` unless finite and > 0."""
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f'{name} must be a finite number > 0, got {value!r}')
    return value


def wrap_angle(angle: float) -> float:
    """Wrap an angle (rad) to (-pi, pi]."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def hitch_angle(phi: float, theta: float) -> float:
    """Hitch angle beta = phi - theta (rad), wrapped to (-pi, pi]."""
    return wrap_angle(phi - theta)


def dynamics(q: np.ndarray, u: np.ndarray, d: float) -> np.ndarray:
    """Right-hand side of model (1): dq/dt for state ``q`` (4,) and input ``u`` (2,)."""
    _, _, phi, theta = q
    v, omega = u
    c = v * math.cos(phi - theta)
    return np.array([c * math.cos(theta), c * math.sin(theta), omega,
                     v * math.sin(phi - theta) / d])


def rk4_step(q: np.ndarray, u: np.ndarray, d: float, dt: float) -> np.ndarray:
    """
    Advance model (1) by one classical Runge-Kutta step of ``dt`` s with ``u`` held.

    In scalars (``rk4_scalar``), in the same order of operations as ``dynamics`` on arrays, so
    the result is the same to the bit, at a third of the cost.
    """
    return np.array(rk4_scalar(float(q[0]), float(q[1]), float(q[2]), float(q[3]),
                               float(u[0]), float(u[1]), d, dt))


def rk4_scalar(x: float, y: float, phi: float, theta: float, v: float, omega: float, d: float,
               dt: float) -> Tuple[float, float, float, float]:
    """``rk4_step`` on floats: (x, y, phi, theta) (m, m, rad, rad) after ``dt`` s of (v, omega)."""
    cos, sin = math.cos, math.sin
    h = 0.5 * dt
    p2 = phi + h * omega
    c = v * cos(phi - theta)
    x1, y1, t1 = c * cos(theta), c * sin(theta), v * sin(phi - theta) / d
    tt = theta + h * t1
    c = v * cos(p2 - tt)
    x2, y2, t2 = c * cos(tt), c * sin(tt), v * sin(p2 - tt) / d
    tt = theta + h * t2
    c = v * cos(p2 - tt)
    x3, y3, t3 = c * cos(tt), c * sin(tt), v * sin(p2 - tt) / d
    p4, tt = phi + dt * omega, theta + dt * t3
    c = v * cos(p4 - tt)
    x4, y4, t4 = c * cos(tt), c * sin(tt), v * sin(p4 - tt) / d
    s = dt / 6.0
    return (x + s * (x1 + 2.0 * x2 + 2.0 * x3 + x4),
            y + s * (y1 + 2.0 * y2 + 2.0 * y3 + y4),
            phi + s * (omega + 2.0 * omega + 2.0 * omega + omega),
            theta + s * (t1 + 2.0 * t2 + 2.0 * t3 + t4))


def integrate(q0: np.ndarray, u: np.ndarray, d: float, dt: float, steps: int) -> np.ndarray:
    """Integrate ``steps`` RK4 steps from ``q0`` with ``u`` held; return the final state."""
    q = np.asarray(q0, dtype=float)
    u = np.asarray(u, dtype=float)
    for _ in range(steps):
        q = rk4_step(q, u, d, dt)
    return q


def trailer_speed(v: float, phi: float, theta: float) -> float:
    """Signed speed of the trailer axle midpoint K (m/s): v_K = v cos(phi - theta)."""
    return v * math.cos(phi - theta)


def tractor_position(q: np.ndarray, d: float) -> Tuple[float, float]:
    """Position (m) of the tractor axle centre P = K + d (cos theta, sin theta)."""
    x, y, _, theta = q
    return x + d * math.cos(theta), y + d * math.sin(theta)


def r_matrix(phi: float, theta: float, d: float) -> np.ndarray:
    """R(phi, theta) of eq. (3): [x'', y'', theta''] = R [v', v theta', v phi']."""
    b = phi - theta
    return np.array([
        [math.cos(theta) * math.cos(b), math.sin(phi - 2 * theta),
         -math.cos(theta) * math.sin(b)],
        [math.sin(theta) * math.cos(b), math.cos(phi - 2 * theta),
         -math.sin(theta) * math.sin(b)],
        [math.sin(b) / d, -math.cos(b) / d, math.cos(b) / d],
    ])


def r_inverse(phi: float, theta: float, d: float) -> np.ndarray:
    """
    Corrected inverse of R (erratum 2), in the simplified form with beta = phi - theta.

    Rows: [cos th cos b, sin th cos b, d sin b], [-sin th / cos b, cos th / cos b, 0],
    [-sin th / cos b - sin b cos th, cos th / cos b - sin b sin th, d cos b].
    Singular (rows 2, 3) at |beta| = pi/2, the jackknife.
    """
    b = phi - theta
    cb, sb = math.cos(b), math.sin(b)
    ct, st = math.cos(theta), math.sin(theta)
    return np.array([
        [ct * cb, st * cb, d * sb],
        [-st / cb, ct / cb, 0.0],
        [-st / cb - sb * ct, ct / cb - sb * st, d * cb],
    ])
