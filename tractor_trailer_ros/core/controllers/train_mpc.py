"""
The receding-horizon law of a tugger train: any N, on-axle or off-axle hitches (#26).

The problem of ``controller: mpc`` (``core.mpc_problem``) on the train's model (``core.train``):
the last axle tracked, every joint within ``hitch_limit`` (less ``NODE_MARGIN``) at every node,
the drive's rate limits as bounds on the command's rates. Solved every ``mpc_period`` s from
the measured train and the command in force, warm-started; each control period sends the
solution's command sequence, clamped and rate-limited from the last command as the drive does.
A failed solve keeps the last good solution for ``MAX_AGE_PERIODS`` mpc periods; then an
on-axle train's exact flat tracker (``train_flat``) drives, an off-axle one (not flat: no exact
tracker exists) brakes to rest at the drive's limits, until a solve succeeds again; each switch
is a note. Synchronous: the solve runs inside the step (the core loop, ``simulate_train``).
"""

import dataclasses
import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from .base import clamp, Command, ControllerConfig
from .mpc import (_solve, MAX_AGE_PERIODS, POOL, settings_of, solve_diagnostics,
                  take_result)
from .train_flat import TrainFlatTracker
from ..drive import Drive, rate_limit
from ..planner import Reference
from ..train import Train


def train_settings(config: ControllerConfig, train: Train) -> Any:
    """Return the ``MpcSettings`` of ``config`` for ``train`` (its last hitch as d)."""
    return dataclasses.replace(settings_of(config), hitch_length=train.hitch_lengths[-1],
                               train=train)


class TrainMpcTracker:
    """The law of the module docstring for ``train`` on ``reference`` (the last axle's)."""

    name = 'mpc'

    def __init__(self, config: ControllerConfig, train: Train, reference: Reference) -> None:
        self.config, self.train, self.reference = config, train, reference
        self.settings = train_settings(config, train)
        self.problem = POOL.acquire(self.settings)
        self.fallback = TrainFlatTracker(config, train, reference) if train.on_axle else None
        self.drive = Drive.from_config(config)  # (the wheels, for a drive lag's stage state)
        self.solution: Optional[Any] = None
        self.last_request = -math.inf
        self.using_fallback = False
        self.u_sent = np.zeros(2)
        self.notes: List[Tuple[bool, str]] = []
        self.stats = {'solves': 0, 'failed': 0, 'fallback_steps': 0}
        self.solve_times: List[float] = []

    def close(self) -> None:
        """Give the problem back to the pool (another law of the same settings takes it)."""
        if self.problem is not None:
            POOL.release(self.problem)
            self.problem = None

    def reset(self, t: float, q: Sequence[float]) -> None:
        """Start at t (s) from the train at rest at q: solve once (a cold start)."""
        self.u_sent = np.zeros(2)
        self.drive.reset()
        self.solution = None
        if self.fallback is not None:
            self.fallback.reset(t, q)
        self._solve(t, np.asarray(q, dtype=float))

    def _solve(self, t: float, q: np.ndarray) -> None:
        self.last_request = t
        x0 = [float(c) for c in q] + [float(c) for c in self.u_sent]
        if self.settings.drive_lag > 0.0:
            x0 += [float(c) for c in self.drive.actual]
        take_result(self, _solve(self.problem, (t, np.array(x0), self.reference,
                                                self.solution)))

    def step(self, t: float, q: Sequence[float]) -> Command:
        """Command (v, omega) for the measured train q at t (s), held for one period."""
        cfg = self.config
        if t > self.reference.duration:
            return Command(0.0, 0.0, finished=True)
        q = np.asarray(q, dtype=float)
        if t - self.last_request >= cfg.mpc_period - 1e-9:
            self._solve(t, q)
        sol = self.solution
        fresh = (sol is not None and t - sol.t0 <= MAX_AGE_PERIODS * cfg.mpc_period + 1e-9
                 and t < sol.t_end)
        if fresh:
            if self.using_fallback:
                self.using_fallback = False
                self.notes.append((False, 'mpc: solving again, the mpc law drives'))
            v, w = (float(c) for c in sol.command(t, cfg.dt))
        else:
            if not self.using_fallback:
                self.using_fallback = True
                self.notes.append((True, f'mpc: no solution within '
                                   f'{MAX_AGE_PERIODS * cfg.mpc_period:g} s: '
                                   + ('the flat tracker drives' if self.fallback is not None
                                      else 'braking (an off-axle train has no exact tracker)')))
                if self.fallback is not None:
                    self.fallback.reset(t, q, float(self.u_sent[1]))
            self.stats['fallback_steps'] += 1
            if self.fallback is not None:
                cmd = self.fallback.step(t, q)
                v, w = cmd.v, cmd.omega
            else:
                v = w = 0.0
        v, v_sat = clamp(v, cfg.v_max)
        w, w_sat = clamp(w, cfg.omega_max)
        v_out = rate_limit(v, float(self.u_sent[0]), cfg.accel_limit, cfg.dt)
        w_out = rate_limit(w, float(self.u_sent[1]), cfg.angular_accel_limit, cfg.dt)
        self.u_sent = np.array([v_out, w_out])
        self.drive.step(self.u_sent, cfg.dt)
        return Command(v_out, w_out, v_sat or v_out != v, w_sat or w_out != w)

    def diagnostics(self) -> Dict[str, str]:
        """Key values: solve counts, solve time p50 / p99 (ms), the fallback."""
        return solve_diagnostics(self)

    def take_notes(self) -> List[Tuple[bool, str]]:
        """Return and clear the law's events: (is a warning, line)."""
        out, self.notes = self.notes, []
        return out
