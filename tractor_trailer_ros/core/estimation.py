"""
The measured state q = [x, y, phi, theta] from the inputs a robot provides, predicted to "now".

Three ways to get it (the controller node's ``trailer_pose_source`` / ``heading_source``):
trailer odometry (K, theta) with the tractor heading phi from tractor odometry, or with the hitch
angle beta = phi - theta from joint_states; or, without trailer odometry, the tractor pose (P,
phi) and the hitch angle: theta = phi - beta, K = P - d (cos theta, sin theta). The state is
predicted from the measurement's stamp to the control instant with model (1) and the command
last applied (``predict_latency``), at most ``max_prediction`` s ahead.
"""

import math
from typing import Dict, Optional, Tuple

import numpy as np

from .model import check_positive, hitch_angle, rk4_step

TRAILER, TRACTOR, HITCH = 'trailer/odom', 'tractor/odom', 'joint_states'
POSE_SOURCES = ('trailer_odom', 'tractor_and_hitch')
HEADING_SOURCES = ('tractor_odom', 'joint_states')


def required_inputs(pose_source: str, heading_source: str) -> Tuple[str, ...]:
    """Names of the inputs a configuration needs (topic names relative to the node)."""
    if pose_source not in POSE_SOURCES:
        raise ValueError(f'trailer_pose_source must be one of {POSE_SOURCES}, '
                         f'got {pose_source!r}')
    if heading_source not in HEADING_SOURCES:
        raise ValueError(f'heading_source must be one of {HEADING_SOURCES}, '
                         f'got {heading_source!r}')
    if pose_source == 'tractor_and_hitch':
        return (TRACTOR, HITCH)
    return (TRAILER, TRACTOR if heading_source == 'tractor_odom' else HITCH)


class StateEstimator:
    """
    Latest inputs -> q at a given time (module docstring). Times in s on the plan's clock.

    ``update(name, values, stamp)``: ``trailer/odom`` and ``tractor/odom`` values are
    (x, y, yaw), ``joint_states`` is (beta,).
    """

    def __init__(self, hitch_length: float, pose_source: str = 'trailer_odom',
                 heading_source: str = 'tractor_odom', predict_latency: bool = True,
                 max_prediction: float = 0.2, step: float = 1e-3) -> None:
        self.d = check_positive('hitch_length', hitch_length)
        self.required = required_inputs(pose_source, heading_source)
        self.predict_latency = predict_latency
        self.max_prediction = max_prediction
        self.step = step
        self.latest: Dict[str, Optional[Tuple[Tuple[float, ...], float]]] = dict.fromkeys(
            self.required)
        self.last_u = np.zeros(2)

    @property
    def complete(self) -> bool:
        """Tell whether every required input has arrived at least once."""
        return all(v is not None for v in self.latest.values())

    def missing(self) -> Tuple[str, ...]:
        """Names of the required inputs never received."""
        return tuple(k for k, v in self.latest.items() if v is None)

    def update(self, name: str, values: Tuple[float, ...], stamp: float) -> None:
        """Store the latest values of input ``name``, measured at ``stamp`` (s)."""
        if name in self.latest:
            self.latest[name] = (tuple(float(v) for v in values), float(stamp))

    def applied(self, v: float, omega: float) -> None:
        """Remember the command in force, v (m/s) and omega (rad/s), for the prediction."""
        self.last_u = np.array([v, omega], dtype=float)

    def measured(self) -> Optional[Tuple[np.ndarray, float]]:
        """Return (q, stamp) from the latest inputs, or None if one is missing."""
        if not self.complete:
            return None
        lt = self.latest
        if TRAILER in lt:
            (x, y, theta), stamp = lt[TRAILER]
            phi = lt[TRACTOR][0][2] if TRACTOR in lt else theta + lt[HITCH][0][0]
        else:
            (px, py, phi), stamp = lt[TRACTOR]
            theta = phi - lt[HITCH][0][0]
            x, y = px - self.d * math.cos(theta), py - self.d * math.sin(theta)
        return np.array([x, y, theta + hitch_angle(phi, theta), theta]), stamp

    def state(self, now: float) -> Optional[np.ndarray]:
        """Return q at ``now`` (s), predicted from its stamp if enabled; None if incomplete."""
        m = self.measured()
        if m is None:
            return None
        q, stamp = m
        lag = now - stamp
        if self.predict_latency and 0.0 < lag <= self.max_prediction:
            n = max(1, int(math.ceil(lag / self.step)))
            for _ in range(n):
                q = rk4_step(q, self.last_u, self.d, lag / n)
        return q
