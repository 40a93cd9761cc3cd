"""The exact flat tracker on z = (x, y): dynamic feedback linearisation (``controller: flat``)."""

import math
from typing import Sequence

import numpy as np

from .base import char_poly, clamp_speed, Command, Controller, ControllerConfig, limit_omega
from ..model import hitch_angle
from ..planner import FlatSample, Reference


class FlatTracker(Controller):
    """
    Exact flatness-based tracker on z = (x, y): dynamic feedback linearisation (erratum 4).

    Controller states (v_K, a); virtual input w = z_r''' - k2 (z'' - z_r'') - k1 (z' - z_r')
    - k0 (z - z_r), with z', z'' from the measured (phi, theta) and the controller states; then
    j = T.w + v_K^3 tan^2(b) / d^2, omega = v_K tan(b)/d + d cos^2(b) (N.w - 3 v_K a tan(b)/d)
    / v_K^2 (v_K^2 floored at v_eps^2), v = v_K / cos(b). Exact wherever v_K != 0, |b| < pi/2,
    forward and in reverse. (v_K, a) start from the reference's flat inverse at t0 (or from
    ``initial_speed``); |v| <= v_max clamps v_K (anti-windup).
    """

    name = 'flat'

    def __init__(self, config: ControllerConfig, reference: Reference) -> None:
        super().__init__(config, reference)
        self._gains()
        self.v_k = 0.0
        self.a = 0.0

    def _gains(self) -> None:
        self.k2, self.k1, self.k0 = char_poly(self.config.flat_poles)

    def reset(self, t: float, q: np.ndarray) -> None:
        """Initialise (v_K, a) from the reference at t, or v_K from initial_speed."""
        ref = self.reference_state(self.reference.sample(t))
        self.v_k, self.a = ref.v_trailer, ref.accel
        if self.config.initial_speed is not None:
            beta = float(q[2] - q[3])
            self.v_k = float(self.config.initial_speed) * math.cos(beta)
            self.a = 0.0
            self.start_from((self.config.initial_speed, 0.0))

    def take_over(self, t: float, q: np.ndarray, u: Sequence[float]) -> None:
        """Start at t from q in motion under u = (v, omega): v_K from v, no acceleration."""
        self.reset(t, q)
        self.start_from(u)
        self.v_k, self.a = float(u[0]) * math.cos(hitch_angle(float(q[2]), float(q[3]))), 0.0

    def follow(self, v: float, beta: float) -> None:
        """
        Track a command that another law applied (v in m/s, hitch angle beta in rad).

        Keeps the extension state warm, so that a later switch to this law is bumpless.
        """
        self.v_k = v * math.cos(beta)

    def command(self, q: np.ndarray, sample: FlatSample) -> Command:
        """One control period of the exact tracker."""
        cfg = self.config
        d, dt = cfg.hitch_length, cfg.dt
        x, y, phi, theta = (float(c) for c in q)
        beta = hitch_angle(phi, theta)
        # Keep the linearisation away from the jackknife singularity.
        b_lin = max(-cfg.hitch_limit, min(cfg.hitch_limit, beta))
        tan_b, cb = math.tan(b_lin), math.cos(b_lin)
        ct, st = math.cos(theta), math.sin(theta)
        v_k, a = self.v_k, self.a
        lat = v_k * v_k * tan_b / d
        dz = (v_k * ct, v_k * st)
        ddz = (a * ct - lat * st, a * st + lat * ct)
        w = [sample.dddz[i] - self.k2 * (ddz[i] - sample.ddz[i])
             - self.k1 * (dz[i] - sample.dz[i]) - self.k0 * ((x, y)[i] - sample.z[i])
             for i in range(2)]
        w_t = ct * w[0] + st * w[1]
        w_n = -st * w[0] + ct * w[1]
        jerk = w_t + v_k ** 3 * tan_b ** 2 / (d * d)
        theta_dot = v_k * tan_b / d
        v_k2 = max(v_k * v_k, cfg.v_eps ** 2)
        steer = d * cb * cb * (w_n - 3.0 * v_k * a * tan_b / d) / v_k2
        if cfg.low_speed_fade and v_k * v_k < cfg.v_eps ** 2:
            steer *= v_k * v_k / cfg.v_eps ** 2  # at rest the tractor does not turn on the spot
        omega = theta_dot + steer
        # guarded first with the law's own trailer rate (for the drive-lag lead below), then
        # again with the speed that is really commanded
        omega, w_sat, limited = limit_omega(omega, beta, theta_dot, cfg, self.u_sent[1])
        # The drive's acceleration limit bounds the trailer's too: a state constraint on a.
        if cfg.accel_limit > 0.0:
            a_max = cfg.accel_limit * abs(cb)
            if abs(a) > a_max:
                a = math.copysign(a_max, a)
                if jerk * a > 0.0:
                    jerk = 0.0
        # Command the mean of v_K over the hold interval, so the zero-order hold moves K as far
        # as the continuous law would (removes an O(dt) along-track lag); with a drive lag tau,
        # lead by tau dv/dt so that the wheels realise it.
        cos_b = math.cos(beta)
        v_hold = v_k + 0.5 * a * dt + jerk * dt * dt / 6.0
        lead = cfg.drive_lag * (a + v_k * math.tan(beta) * (omega - theta_dot)) / cos_b
        v_wanted = v_hold / cos_b + lead
        v_cmd, v_sat = clamp_speed(v_wanted, beta, cfg, self.reference.reverse)
        omega, w_sat2, limited2 = self.hitch_guard(omega, v_cmd, beta)
        w_sat, limited = w_sat or w_sat2, limited or limited2
        v_cmd, omega, v_lim, w_lim = self.drive_limit(v_cmd, omega)
        w_sat = w_sat or w_lim
        if v_sat and not v_lim:
            # anti-windup at the clamp (|v| = v_max, the reverse guard, or v = 0 where v would
            # take the plan's other sign): stop (v_K, a) only in the direction the clamp held
            # back. (With the sign of v_K instead, a clamp at v = 0 with a small v_K > 0 froze
            # a < 0 and blocked the jerk that recovers it: the tractor stood while the plan ran.)
            v_k = (v_cmd - lead) * cos_b
            held = v_wanted - v_cmd
            if a * held > 0.0:
                a = 0.0
            if jerk * held > 0.0:
                jerk = 0.0
        elif v_lim:
            # anti-windup under the drive's rate limit: the extension state follows the drive
            v_k = (v_cmd - lead) * cos_b - 0.5 * a * dt - jerk * dt * dt / 6.0
            v_sat = True
        self.v_k = v_k + a * dt + 0.5 * jerk * dt * dt
        self.a = a + jerk * dt
        return Command(v_cmd, omega, v_sat, w_sat, limited)
