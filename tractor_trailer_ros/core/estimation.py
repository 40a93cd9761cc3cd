"""
The measured state q = [x, y, phi, theta] from the inputs a robot provides, predicted to "now".

Three ways to get it (the controller node's ``trailer_pose_source`` / ``heading_source``):
trailer odometry (K, theta) with the tractor heading phi from tractor odometry, or with the hitch
angle beta = phi - theta from joint_states; or, without trailer odometry, the tractor pose (P,
phi) and the hitch angle: theta = phi - beta, K = P - d (cos theta, sin theta). The state is
predicted from the measurement's stamp to the control instant with model (1), driven by the
commands sent meanwhile through the drive's known limits and lag (``predict_latency``), at most
``max_prediction`` s ahead; optionally filtered (``filter_time_constant``).
"""

from collections import deque
import math
from typing import Deque, Dict, Optional, Tuple

import numpy as np

from .drive import Drive
from .model import check_positive, hitch_angle, rk4_scalar
from .train import headings_from_joints, rk4_step, Train

TRAILER, TRACTOR, HITCH = 'trailer/odom', 'tractor/odom', 'joint_states'
POSE_SOURCES = ('trailer_odom', 'tractor_and_hitch')
HEADING_SOURCES = ('tractor_odom', 'joint_states')


def required_inputs(pose_source: str, heading_source: str, train: bool = False
                    ) -> Tuple[str, ...]:
    """
    Names of the inputs a configuration needs (topic names relative to the node).

    ``train``: a tugger train, whose joints between the last trailer and the tractor only
    ``joint_states`` measures: it is always needed.
    """
    if pose_source not in POSE_SOURCES:
        raise ValueError(f'trailer_pose_source must be one of {POSE_SOURCES}, '
                         f'got {pose_source!r}')
    if heading_source not in HEADING_SOURCES:
        raise ValueError(f'heading_source must be one of {HEADING_SOURCES}, '
                         f'got {heading_source!r}')
    if pose_source == 'tractor_and_hitch':
        return (TRACTOR, HITCH)
    if train:
        return ((TRAILER, TRACTOR, HITCH) if heading_source == 'tractor_odom'
                else (TRAILER, HITCH))
    return (TRAILER, TRACTOR if heading_source == 'tractor_odom' else HITCH)


class StateEstimator:
    """
    Latest inputs -> q at a given time (module docstring). Times in s on the plan's clock.

    ``update(name, values, stamp)``: ``trailer/odom`` and ``tractor/odom`` values are
    (x, y, yaw), ``joint_states`` is (beta,), or (beta_1, ..., beta_N) for a ``train``
    (``core.train``; q is then [x, y, phi, theta_1, ..., theta_N], the last trailer's K).
    ``applied(v, omega, t)`` records each command sent. The prediction integrates the model
    driven by the commands through ``drive`` (the drive's rate limits and lag as the controller
    knows them; default ideal). With
    ``filter_time_constant`` tau > 0, each new pose measurement corrects a model-based estimate
    by the fraction 1 - exp(-dt / tau) (a fixed-gain observer: noise is averaged over about tau,
    while the model carries the motion); at 0 every measurement is taken as it is.
    """

    def __init__(self, hitch_length: float, pose_source: str = 'trailer_odom',
                 heading_source: str = 'tractor_odom', predict_latency: bool = True,
                 max_prediction: float = 0.2, step: float = 2e-3,
                 drive: Optional[Drive] = None, filter_time_constant: float = 0.0,
                 train: Optional[Train] = None) -> None:
        self.d = check_positive('hitch_length', hitch_length)
        self.train = train
        self.required = required_inputs(pose_source, heading_source, train is not None)
        self.primary = TRAILER if TRAILER in self.required else TRACTOR
        self.predict_latency = predict_latency
        self.max_prediction = max_prediction
        self.step = step
        self.drive = drive if drive is not None else Drive()
        self.filter_time_constant = filter_time_constant
        self.latest: Dict[str, Optional[Tuple[Tuple[float, ...], float]]] = dict.fromkeys(
            self.required)
        self.commands: Deque[Tuple[float, np.ndarray]] = deque()
        self.last_u = np.zeros(2)
        self.estimate: Optional[np.ndarray] = None
        self.estimate_time = -math.inf
        self._fresh: set = set()  # inputs updated since the observer's last correction

    @property
    def complete(self) -> bool:
        """Tell whether every required input has arrived at least once."""
        return None not in self.latest.values()

    def update(self, name: str, values: Tuple[float, ...], stamp: float) -> None:
        """Store the latest values of input ``name``, measured at ``stamp`` (s)."""
        if name not in self.latest:
            return
        self.latest[name] = (tuple(map(float, values)), float(stamp))
        # the observer corrects with a consistent set: each input new since the last correction
        # (the pose with the heading of its own time; at 20 Hz a held heading is 50 ms old)
        self._fresh.add(name)
        if self._fresh.issuperset(self.latest) or self.estimate is None:
            self._correct()
            if self.estimate is not None:
                self._fresh.clear()

    def reconfigure(self, hitch_length: float, predict_latency: bool, max_prediction: float,
                    filter_time_constant: float, drive: Drive) -> None:
        """Take new settings at run time (``ros2 param set``), keeping the drive's state."""
        self.d = check_positive('hitch_length', hitch_length)
        self.predict_latency = predict_latency
        self.max_prediction = max_prediction
        self.filter_time_constant = filter_time_constant
        self.drive.limits, self.drive.lag = drive.limits, drive.lag

    def applied(self, v: float, omega: float, t: Optional[float] = None) -> None:
        """Record the command sent at time t (s), v (m/s) and omega (rad/s)."""
        self.last_u = np.array([v, omega], dtype=float)
        if t is not None:
            if self.commands and t < self.commands[-1][0]:
                self.commands.clear()  # time went back (a new run, a bag loop)
            self.commands.append((float(t), self.last_u))
            horizon = min(self.estimate_time, t) - 1.0
            while len(self.commands) > 2 and self.commands[1][0] < horizon:
                self.commands.popleft()

    def measured(self) -> Optional[Tuple[np.ndarray, float]]:
        """Return (q, stamp) from the latest inputs, or None if one is missing."""
        if not self.complete:
            return None
        lt = self.latest
        if self.train is not None:
            return self._measured_train()
        if TRAILER in lt:
            (x, y, theta), stamp = lt[TRAILER]
            phi = lt[TRACTOR][0][2] if TRACTOR in lt else theta + lt[HITCH][0][0]
        else:
            (px, py, phi), stamp = lt[TRACTOR]
            theta = phi - lt[HITCH][0][0]
            x, y = px - self.d * math.cos(theta), py - self.d * math.sin(theta)
        return np.array([x, y, theta + hitch_angle(phi, theta), theta]), stamp

    def _measured_train(self) -> Optional[Tuple[np.ndarray, float]]:
        """Return (q, stamp) of a train: its last axle, the tractor's and every heading."""
        lt, train = self.latest, self.train
        betas = list(lt[HITCH][0][:train.n])
        if len(betas) < train.n:
            return None  # (not every joint: no state; the intake refuses such a message)
        if TRAILER in lt:
            (x, y, last), stamp = lt[TRAILER]
            headings = [last]
            for b in reversed(betas[1:]):  # (theta_{i-1} = theta_i + beta_i)
                headings.insert(0, headings[0] + b)
            phi = lt[TRACTOR][0][2] if TRACTOR in lt else headings[0] + betas[0]
            phi = headings[0] + hitch_angle(phi, headings[0])
            return np.array([x, y, phi, *headings]), stamp
        (px, py, phi), stamp = lt[TRACTOR]
        headings = headings_from_joints(phi, betas)
        point = np.array([px, py])
        for i in range(1, train.n + 1):  # (each hitch behind the previous axle, then the axle)
            prev, th = headings[i - 1], headings[i]
            a, d = train.hitch_offsets[i - 1], train.hitch_lengths[i - 1]
            point = (point - a * np.array([math.cos(prev), math.sin(prev)])
                     - d * np.array([math.cos(th), math.sin(th)]))
        return np.array([point[0], point[1], *headings]), stamp

    def _u_at(self, t: float) -> np.ndarray:
        """Return the command in force at t (s): the last one sent at or before t."""
        u = self.last_u if not self.commands else None
        for tc, uc in reversed(self.commands):
            if tc <= t + 1e-9:
                return uc
            u = uc
        return u if u is not None else self.last_u

    def _predict(self, q: np.ndarray, drive: Drive, t0: float, t1: float,
                 drive_only: bool = False) -> np.ndarray:
        """
        Integrate q from t0 to t1 (s) with the commands through ``drive`` (advanced too).

        ``drive_only``: advance the drive alone and return q as it is.
        """
        span = t1 - t0
        if span <= 0.0:
            return q
        n = max(1, int(math.ceil(span / self.step - 1e-9)))
        h = span / n
        if drive_only and drive.passthrough:  # its state is the last substep's command
            cv, cw = self.last_u if not self.commands else self._u_at(t0 + (n - 1) * h)
            drive.advance(float(cv), float(cw), h)
            return q
        if self.train is not None:
            qt = np.asarray(q, dtype=float)
            for k in range(n):
                cv, cw = self.last_u if not self.commands else self._u_at(t0 + k * h)
                u = drive.advance(float(cv), float(cw), h)
                if not drive_only:
                    qt = rk4_step(qt, u, self.train, h)
            return q if drive_only else qt
        x, y, phi, theta = (float(v) for v in q)
        d = self.d
        for k in range(n):
            # no history: the last command, as an ideal drive would
            cv, cw = self.last_u if not self.commands else self._u_at(t0 + k * h)
            v, w = drive.advance(float(cv), float(cw), h)
            if not drive_only:
                x, y, phi, theta = rk4_scalar(x, y, phi, theta, v, w, d, h)
        return q if drive_only else np.array([x, y, phi, theta])

    def _correct(self) -> None:
        m = self.measured()
        if m is None:
            return
        y, stamp = m
        if self.estimate is None or stamp - self.estimate_time > self.max_prediction + 1.0:
            self.estimate, self.estimate_time = y, stamp
            self.drive.reset(self._u_at(stamp) if self.commands else None)
            return
        if stamp < self.estimate_time:
            return  # out of order: older than what is known
        tau = self.filter_time_constant
        if tau <= 0.0:  # no filter: the estimate is the measurement; only the drive moves on
            self._predict(self.estimate, self.drive, self.estimate_time, stamp, drive_only=True)
            self.estimate, self.estimate_time = y, stamp
            return
        x = self._predict(self.estimate, self.drive, self.estimate_time, stamp)
        gain = 1.0 - math.exp(-(stamp - self.estimate_time) / tau)
        innovation = y - x
        innovation[2:] = [math.remainder(a, 2.0 * math.pi) for a in innovation[2:]]
        self.estimate, self.estimate_time = x + gain * innovation, stamp

    def state(self, now: float) -> Optional[np.ndarray]:
        """Return q at ``now`` (s), predicted from its stamp if enabled; None if incomplete."""
        m = self.measured()
        if m is None:
            return None
        if self.filter_time_constant > 0.0 and self.estimate is not None:
            q, stamp = self.estimate.copy(), self.estimate_time
        else:
            q, stamp = m
        lag = now - stamp
        if self.predict_latency and 0.0 < lag <= self.max_prediction:
            q = self._predict(q, self.drive.copy(), stamp, now)
        return q
