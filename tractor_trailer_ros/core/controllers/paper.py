"""The paper's law, eqs (3)-(8), with errata 2 and 3 corrected (``controller: paper``)."""

import math
from typing import Sequence, Tuple

import numpy as np

from .base import (char_poly, clamp_speed, Command, Controller, ControllerConfig,
                   reference_heading_rates, regularised)
from ..model import hitch_angle, r_inverse, wrap_angle
from ..planner import FlatSample, Reference


class PaperController(Controller):
    """
    The paper's law, eqs (3)-(8), with errata 2 and 3 corrected.

    xi = [x_r'', y_r'', th_r''] - K1 ([x', y', th'] - [x_r', y_r', th_r'])
         - K2 ([x, y, th] - [x_r, y_r, th_r]),   K1 = -(p1 + p2), K2 = p1 p2,
    v' = lambda_1 xi (row 1 of R^-1), omega = lambda_3 xi / v (row 3 of R^-1; the paper calls it
    lambda_2). x', y', th' are those of model (1) at the controller's own v.

    Treatment of the singularities (the paper leaves them open, erratum 5):
    the internal v starts at ``initial_speed`` (default: the reference speed v_r(t0), 0 on the
    S-curve); in omega, v is replaced by +-v_eps where |v| < v_eps (the sign of the reference's
    direction at v = 0); |v| <= v_max is enforced on the integrated state (anti-windup) and
    |omega| <= omega_max on the output. ``rows`` gives lambda_1 and lambda_3; the rows as
    printed in the paper live in ``core.paper_fidelity`` (erratum 2), beside the other
    paper-fidelity code.
    """

    name = 'paper'

    def __init__(self, config: ControllerConfig, reference: Reference) -> None:
        super().__init__(config, reference)
        self._gains()
        self.v = 0.0

    @staticmethod
    def rows(phi: float, theta: float, d: float) -> Tuple[np.ndarray, np.ndarray]:
        """Rows 1 and 3 of R^-1 (erratum 2, corrected): v' and v omega from xi."""
        rinv = r_inverse(phi, theta, d)
        return rinv[0], rinv[2]

    def _gains(self) -> None:
        self.k1, self.k2 = char_poly(self.config.paper_poles)

    def reset(self, t: float, q: np.ndarray) -> None:
        """Set the internal speed to initial_speed, or to the reference's v_r(t)."""
        if self.config.initial_speed is not None:
            self.v = float(self.config.initial_speed)
            self.start_from((self.v, 0.0))
        else:
            self.v = self.reference_state(self.reference.sample(t)).v

    def take_over(self, t: float, q: np.ndarray, u: Sequence[float]) -> None:
        """Start at t from q in motion under u = (v, omega): the internal speed is v."""
        self.reset(t, q)
        self.start_from(u)
        self.v = float(u[0])

    def command(self, q: np.ndarray, sample: FlatSample) -> Command:
        """One control period of the corrected law."""
        cfg = self.config
        d = cfg.hitch_length
        x, y, phi, theta = (float(c) for c in q)
        ref = self.reference_state(sample)
        th_dot_r, th_ddot_r = reference_heading_rates(sample)
        beta = phi - theta
        v = self.v
        vel = np.array([v * math.cos(theta) * math.cos(beta),
                        v * math.sin(theta) * math.cos(beta), v * math.sin(beta) / d])
        vel_r = np.array([sample.dz[0], sample.dz[1], th_dot_r])
        err = np.array([x - sample.z[0], y - sample.z[1], wrap_angle(theta - ref.theta)])
        xi = (np.array([sample.ddz[0], sample.ddz[1], th_ddot_r])
              - self.k1 * (vel - vel_r) - self.k2 * err)
        lam1, lam3 = self.rows(phi, theta, d)
        v_dot = float(lam1 @ xi)
        direction = -1.0 if self.reference.reverse else 1.0
        omega = float(lam3 @ xi) / regularised(v, cfg.v_eps, direction)
        if cfg.low_speed_fade and abs(v) < cfg.v_eps:
            omega *= abs(v) / cfg.v_eps  # at rest the tractor does not turn on the spot
        # The drive's acceleration limit bounds v' (a state constraint, no windup).
        if cfg.accel_limit > 0.0:
            v_dot = max(-cfg.accel_limit, min(cfg.accel_limit, v_dot))
        # Mean of v over the hold interval (zero-order-hold compensation, as in FlatTracker);
        # with a drive lag tau, lead by tau v'.
        lead = cfg.drive_lag * v_dot
        v_cmd, v_sat = clamp_speed(v + 0.5 * v_dot * cfg.dt + lead, beta, cfg,
                                   self.reference.reverse)
        omega, w_sat, limited = self.hitch_guard(omega, v_cmd, hitch_angle(phi, theta))
        v_cmd, omega, v_lim, w_lim = self.drive_limit(v_cmd, omega)
        w_sat = w_sat or w_lim
        if v_lim:
            v, v_sat = v_cmd - lead - 0.5 * v_dot * cfg.dt, True
        self.v, _ = clamp_speed(v + v_dot * cfg.dt, beta, cfg, self.reference.reverse)
        return Command(v_cmd, omega, v_sat, w_sat, limited)
