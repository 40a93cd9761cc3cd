"""
Plans stretched to fit the drive: a whole plan slowed uniformly, s = r t.

A plan timed for the ideal model may ask more of a real drive than it can give (the paper's
S-curve starts at 0.95 m/s^2; the stress preset's drive gives 0.5). Tracking it anyway, the
trailer falls behind, the law saturates and overshoots the goal. With ``fit_plan`` the
controller slows such a plan uniformly, by the largest rate r <= 1 at which every sample,
through the flat maps, keeps the tractor's |v|, |omega|, |dv/dt|, |domega/dt| within
``MARGIN`` of v_max, omega_max and the drive's limits (speeds scale with r, accelerations with
r^2); the geometry and the goal are the plan's. A :class:`TimeScaled` plan is an ordinary
:class:`Reference`: the laws need no change.
"""

import math
from typing import Tuple

import numpy as np

from .flatness import flat_to_state, REST_SPEED
from .planner import FlatSample, Reference

#: Fraction of each limit a stretched plan may use (the rest is margin for the feedback).
MARGIN = 0.8


class TimeScaled(Reference):
    """A plan run uniformly slower: z_s(t) = z(r t), with 0 < r <= 1 (``rate``)."""

    def __init__(self, plan: Reference, rate: float) -> None:
        if not 0.0 < rate <= 1.0:
            raise ValueError(f'time-scaling rate must be in (0, 1], got {rate!r}')
        self.plan, self.rate = plan, float(rate)
        self.duration = plan.duration / self.rate
        self.reverse = plan.reverse

    def sample(self, t: float) -> FlatSample:
        """Flat output at time t (s) of the slowed plan."""
        r = self.rate
        s = self.plan.sample(r * t)
        return FlatSample(t, s.z, s.dz * r, s.ddz * r * r, s.dddz * r ** 3)

    def derivatives(self, t: float, order: int) -> np.ndarray:
        """Return z_s and its derivatives to ``order`` at t (s): r^k z^(k)(r t), the plan's own."""
        r = self.rate
        out = self.plan.derivatives(r * t, order)
        return out * (r ** np.arange(order + 1))[:, None]


def profile(reference: Reference, d: float, t0: float, t1: float, n: int = 80
            ) -> Tuple[np.ndarray, ...]:
    """Return beta, v, omega, dv/dt, domega/dt on n samples of [t0, t1] (flat inverse)."""
    ts = np.linspace(t0, t1, n)
    beta, v, w = np.empty(n), np.empty(n), np.empty(n)
    for i, t in enumerate(ts):
        smp = reference.sample(float(t))
        heading = None
        if math.hypot(smp.dz[0], smp.dz[1]) < REST_SPEED:
            heading = reference.rest_heading(float(t))
        st = flat_to_state(smp.z, smp.dz, smp.ddz, smp.dddz, d, reference.reverse, heading)
        beta[i], v[i], w[i] = st.beta, st.v, st.omega
    h = ts[1] - ts[0] if n > 1 else 1.0
    return beta, v, w, np.gradient(v, h), np.gradient(w, h)


def fit_rate(plan: Reference, cfg: object) -> float:
    """Return the largest uniform rate r <= 1 at which ``plan`` fits the limits of ``cfg``."""
    beta, v, w, dv, dw = profile(plan, cfg.hitch_length, 0.0, plan.duration, 400)
    r = 1.0
    m = MARGIN
    if np.abs(v).max() > 0.0:
        r = min(r, m * cfg.v_max / np.abs(v).max())
    if np.abs(w).max() > 0.0:
        r = min(r, m * cfg.omega_max / np.abs(w).max())
    if cfg.accel_limit > 0.0 and np.abs(dv).max() > 0.0:
        r = min(r, math.sqrt(m * cfg.accel_limit / np.abs(dv).max()))
    if cfg.angular_accel_limit > 0.0 and np.abs(dw).max() > 0.0:
        r = min(r, math.sqrt(m * cfg.angular_accel_limit / np.abs(dw).max()))
    return float(r)
