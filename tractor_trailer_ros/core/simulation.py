"""Closed-loop simulation: sampled controller (zero-order hold) on the RK4-integrated plant."""

from dataclasses import dataclass
import math
from typing import Optional, Tuple

import numpy as np

from .controllers import Controller
from .metrics import TrackingSeries
from .model import check_positive, dynamics, rk4_step
from .planner import Reference


@dataclass(frozen=True)
class SimResult:
    """
    Time series of a closed-loop run, sampled every plant step.

    t (n,) s; q (n, 4) = [x, y, phi, theta]; v, omega (n,) the command held at each sample;
    ref_z (n, 2) m; ref_v_trailer, ref_v (n,) m/s the reference trailer and tractor speeds;
    saturated (n,) bool, True where the command was limited.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    ref_z: np.ndarray
    ref_v_trailer: np.ndarray
    ref_v: np.ndarray
    saturated: np.ndarray

    def series(self) -> TrackingSeries:
        """Return the run as a TrackingSeries for the metrics."""
        beta = self.q[:, 2] - self.q[:, 3]
        return TrackingSeries(self.t, self.q[:, 0], self.q[:, 1], self.ref_z[:, 0],
                              self.ref_z[:, 1], self.v * np.cos(beta), self.ref_v_trailer,
                              self.v, self.ref_v)


def simulate(controller: Controller, q0: np.ndarray, t_end: Optional[float] = None,
             plant_dt: float = 1e-3) -> SimResult:
    """
    Run ``controller`` against model (1) from ``q0`` over [0, t_end] s.

    The controller runs every 1/control_rate s (which must be a whole number of plant steps)
    and its command is held in between; the plant is RK4-integrated at ``plant_dt`` s.
    ``t_end`` defaults to the reference's duration.
    """
    cfg = controller.config
    plant_dt = check_positive('plant_dt', plant_dt)
    ratio = cfg.dt / plant_dt
    sub = int(round(ratio))
    if sub < 1 or abs(ratio - sub) > 1e-9 * ratio:
        raise ValueError(f'control_rate {cfg.control_rate} Hz: the control period must be a '
                         f'whole number of plant steps of {plant_dt} s')
    reference = controller.reference
    t_end = reference.duration if t_end is None else check_positive('t_end', t_end)
    n = int(math.floor(t_end / plant_dt + 1e-9)) + 1
    d = cfg.hitch_length
    t = np.arange(n) * plant_dt
    q = np.empty((n, 4))
    v = np.empty(n)
    omega = np.empty(n)
    ref_z = np.empty((n, 2))
    ref_vk = np.empty(n)
    ref_v = np.empty(n)
    sat = np.zeros(n, dtype=bool)
    state = np.asarray(q0, dtype=float).copy()
    controller.reset(0.0, state)
    u = np.zeros(2)
    limited = False
    for k in range(n):
        tk = t[k]
        sample = reference.sample(tk)
        if k % sub == 0:
            cmd = controller.step(tk, state, sample)
            u = np.array([cmd.v, cmd.omega])
            limited = cmd.limited
        rs = controller.reference_state(sample)
        q[k], v[k], omega[k], ref_z[k] = state, u[0], u[1], sample.z
        ref_vk[k], ref_v[k], sat[k] = rs.v_trailer, rs.v, limited
        if k + 1 < n:
            state = rk4_step(state, u, d, plant_dt)
    return SimResult(t, q, v, omega, ref_z, ref_vk, ref_v, sat)


def replay_feedforward(reference: Reference, d: float, q0: np.ndarray, t_end: float,
                       dt: float = 1e-3) -> Tuple[np.ndarray, np.ndarray]:
    """
    Open-loop replay of the flat feedforward (v_r(t), omega_r(t)) from ``q0``.

    RK4 with the input evaluated at each stage's time (no hold), so the result measures the
    flat inverse itself. Returns (t (n,), q (n, 4)).
    """
    n = int(math.floor(t_end / dt + 1e-9)) + 1
    t = np.arange(n) * dt
    q = np.empty((n, 4))
    q[0] = q0

    def u_at(tt: float) -> np.ndarray:
        s = reference.state(tt, d)
        return np.array([s.v, s.omega])

    for k in range(n - 1):
        tk, qk = t[k], q[k]
        k1 = dynamics(qk, u_at(tk), d)
        um = u_at(tk + 0.5 * dt)
        k2 = dynamics(qk + 0.5 * dt * k1, um, d)
        k3 = dynamics(qk + 0.5 * dt * k2, um, d)
        k4 = dynamics(qk + dt * k3, u_at(tk + dt), d)
        q[k + 1] = qk + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return t, q
