"""
Plan the best rejoin from the measured state, then track the plan (``controller: optimal``).

``prepare`` solves the tracking OCP (``core.ocp``, the same problem as the lower bound) from the
measured state over the rest of the reference, or only its next ``horizon`` s where more than
twice that is left, and a time-varying LQR around that plan: seconds, once, and safe to run in
a thread before the start. Each step then applies u_k* - K_k (q - x_k*), saturated:
microseconds. Past the plan's end the exact flat tracker, which followed every command, tracks
the rest: the rejoin is where the plan pays, and a longer plan only costs time before the start
(a 34 s figure eight ran into ``max_plan_time``, 60 s, and fell back to flat after that wait).
Not a hand-over in the last braking: a 10.9 s plan cut at 10 s overshot its goal by 0.1 m.
If the solver fails or exceeds ``max_plan_time``, or the state leaves the plan by more than
``max_deviation`` m, it falls back to the exact flat tracker, which is also what a consistent
start reduces to (the plan is then the feedforward).
"""

import math
import time
from typing import Optional

import numpy as np

from .base import Command, Controller, ControllerConfig
from .flat import FlatTracker
from ..ocp import linearise_plan, OcpResult, solve_tracking_ocp, tv_lqr
from ..planner import FlatSample, Reference


class OptimalPlanController(Controller):
    """OCP plan from the measured state, then TV-LQR along it; flat fallback (module doc)."""

    name = 'optimal'
    needs_preparation = True
    #: Its plan is made once, from rest, for its reference: a re-plan in motion goes to flat.
    follows_new_plans = False

    def __init__(self, config: ControllerConfig, reference: Reference,
                 max_plan_time: float = 60.0, max_deviation: float = 0.25,
                 plant_dt: float = 1e-3, horizon: float = 10.0) -> None:
        super().__init__(config, reference)
        self.max_plan_time = max_plan_time
        self.horizon = horizon  # s of the reference the OCP plans (module docstring)
        self.max_deviation = max_deviation
        self.plant_dt = plant_dt
        self.fallback = FlatTracker(config.with_controller('flat'), reference)
        self.plan: Optional[OcpResult] = None
        self.gains: Optional[np.ndarray] = None
        self.use_fallback = False
        self.plan_time = 0.0
        self.reason = ''

    def _gains(self) -> None:
        self.fallback.reconfigure(self.config.with_controller('flat'))

    def prepare(self, t: float, q: np.ndarray) -> None:
        """Solve the OCP from q at t and the TV-LQR around it; fall back on failure."""
        self.prepared = True
        self.plan, self.gains = None, None
        self.use_fallback, self.reason = False, ''
        t0 = time.perf_counter()
        try:
            self._solve(t, q)
        finally:
            self.plan_time = time.perf_counter() - t0

    def _solve(self, t: float, q: np.ndarray) -> None:
        t_end = self.reference.duration
        if t_end - t > 2.0 * self.horizon:
            t_end = t + self.horizon
        if t_end - t < 2 * self.config.dt:
            self.use_fallback, self.reason = True, 'too little of the plan left'
            return
        try:
            # the plan respects the package's hitch_limit (the bound allows pi/2)
            res = solve_tracking_ocp(self.reference, q, self.config, t, t_end, self.plant_dt,
                                     max_cpu_time=self.max_plan_time,
                                     beta_max=self.config.hitch_limit, u0=self.u_sent)
        except Exception as exc:  # noqa: B902 - any solver trouble means: use the fallback
            self.use_fallback, self.reason = True, f'solver error: {exc}'
            return
        if not res.success or not np.all(np.isfinite(res.U)):
            self.use_fallback, self.reason = True, f'solver: {res.status}'
            return
        a, b = linearise_plan(res, self.config, self.plant_dt)
        dt = self.config.dt
        self.gains = tv_lqr(a, b, np.diag([1.0, 1.0, 0.1, 0.1]) * dt,
                            np.diag([0.05, 0.05]) * dt)
        self.plan = res

    def reset(self, t: float, q: np.ndarray) -> None:
        """Start at t from q: prepare first if nobody did (blocking), then reset the fallback."""
        if not self.prepared:
            self.prepare(t, q)
        self.fallback.reset(t, q)

    def command(self, q: np.ndarray, sample: FlatSample) -> Command:
        """One control period: the plan's input with the TV-LQR correction, or the fallback."""
        if not self.use_fallback and self.plan is not None:
            k = int(round((sample.t - self.plan.t[0]) / self.config.dt))
            if 0 <= k < len(self.plan.U):
                dx = np.asarray(q, dtype=float) - self.plan.X[k]
                if math.hypot(dx[0], dx[1]) > self.max_deviation:
                    self.use_fallback, self.reason = True, 'left the plan'
                    self.fallback.reset(sample.t, q)
                else:
                    dx[2] = math.remainder(dx[2], 2 * math.pi)
                    dx[3] = math.remainder(dx[3], 2 * math.pi)
                    u = self.plan.U[k] - self.gains[k] @ dx
                    v = max(-self.config.v_max, min(self.config.v_max, float(u[0])))
                    w = max(-self.config.omega_max, min(self.config.omega_max, float(u[1])))
                    v, w, v_lim, w_lim = self.drive_limit(v, w)
                    self.fallback.follow(v, float(q[2] - q[3]))
                    self.fallback.u_sent = self.u_sent
                    return Command(v, w, v != u[0], w != u[1])
        cmd = self.fallback.command(q, sample)
        self.u_sent = self.fallback.u_sent
        return cmd
