"""
Receding-horizon optimal tracking (``controller: mpc``): ``core.mpc_problem``, re-solved.

Every ``mpc_period`` s the law solves, from the measured state and the command in force, the
tracking problem over the next ``mpc_horizon`` s with the drive's limits (``core.mpc_problem``),
warm-started from the previous solution; every control period it sends that solution's command
sequence (held per period, stepping within the rate limits), through the same clamps and hitch
guard as the other laws. Synchronous (``asynchronous=False``: the core simulation, lock-step
sim time) the solve runs inside the step; asynchronous (the node) a worker thread solves (CasADi
releases the GIL) and the step takes the newest finished solution, never waiting. A failed or
late solve keeps the last good solution for up to ``MAX_AGE_PERIODS`` periods; then the exact
flat tracker (kept warm meanwhile) drives until a solve succeeds again; each switch is an event
for the diagnostics. No preparation is required: ``prepare`` only solves once before the start.
"""

from collections import deque
import dataclasses
import math
import os
import threading
from typing import Any, Deque, Dict, List, Optional, Sequence, Tuple
import weakref

import numpy as np

from .base import clamp, Command, Controller, ControllerConfig
from .flat import FlatTracker
from ..drive import Drive
from ..model import hitch_angle
from ..planner import FlatSample, Reference
from ..train import hitch_angles

#: A solution older than this many mpc periods is not used; the flat tracker drives instead.
MAX_AGE_PERIODS = 10
#: Handing back from the flat tracker, a solution must predict the measured state within these
#: (m, rad: position, heading and hitch angle): one solved from a state the flat tracker has
#: driven away from since commands the vehicle it expected, open loop (under load it folded
#: the hitch 55 ms after such a hand-back).
HANDBACK_POSITION = 0.05
HANDBACK_ANGLE = 0.05
#: The solver thread's niceness (Linux: per thread), above the node's own.
SOLVER_NICENESS = 5
#: The problem keeps the hitch this far (rad) inside hitch_limit at its nodes, so that between
#: them (it is sampled at mpc_step) the plant stays within it; the hitch guard (``limit_omega``)
#: holds hitch_limit itself at every period, as a backstop.
NODE_MARGIN = math.radians(1.0)
GUARD_MARGIN = 0.0
#: Asynchronous: once the median of the last SLOW_SOLVES solve times exceeds SLOW_ABOVE mpc
#: periods (a machine too busy for mpc_period: each solution comes from a state that old, and
#: is played open loop meanwhile), the flat tracker drives until it is back below SLOW_BELOW.
SLOW_SOLVES, SLOW_ABOVE, SLOW_BELOW = 5, 2.0, 1.5
#: A train's v against its plan's direction (m/s) at most: backing a train is unstable at
#: every joint, and at speed the drive cannot stop it before a joint folds (an off-axle
#: trailer on a forward plan, stress preset: the solutions backed it at 2.5 m/s into a
#: jackknife, 10 of 10 paper runs; allowed 0.1 m/s, they backed at 0.1 m/s for 10 s, a local
#: solution of the short horizon). An ideal drive (``accel_limit`` 0) stops at once: free there
#: (bounded, the paper scenario's J / J* went from 1.040 to 1.282, two carts).
TRAIN_REVERSE_ALLOWANCE = 0.0


def settings_of(config: ControllerConfig) -> Any:
    """Return the ``core.mpc_problem.MpcSettings`` of a configuration."""
    from ..mpc_problem import MpcSettings
    step = max(1, round(config.mpc_step / config.dt)) * config.dt
    return MpcSettings(config.hitch_length, config.v_max, config.omega_max,
                       config.hitch_limit - NODE_MARGIN,
                       config.accel_limit, config.angular_accel_limit, config.drive_lag,
                       horizon=config.mpc_horizon, step=step, dt=config.dt,
                       solver=config.mpc_solver, jit=config.mpc_jit, train=config.train)


def fallback_for(config: ControllerConfig, reference: Reference) -> Controller:
    """
    Return the law that drives while the mpc law has no solution.

    The exact flat tracker of the vehicle (model (1), or an on-axle train), or for a train with
    an off-axle hitch, which has none (not flat), braking to rest at the drive's limits.
    """
    train = config.train
    if train is None:
        return FlatTracker(config.with_controller('flat'), reference)
    if train.on_axle:
        from .train_flat import TrainFlatController
        return TrainFlatController(config.with_controller('flat'), reference)
    return BrakeController(config, reference)


class BrakeController(Controller):
    """To rest at the drive's limits from the command in force: (0, 0), rate-limited."""

    name = 'brake'

    def reset(self, t: float, q: np.ndarray) -> None:
        """Nothing to start (the command in force is ``u_sent``)."""

    def follow(self, v: float, beta: float) -> None:
        """Nothing to keep warm."""

    def reconfigure(self, config: ControllerConfig) -> None:
        """Take the new limits."""
        self.config = config

    def command(self, q: np.ndarray, sample: FlatSample) -> Command:
        """Brake: zero through the drive's rate limits."""
        v, w, v_lim, w_lim = self.drive_limit(0.0, 0.0)
        return Command(v, w, v_lim, w_lim)


class _Pool:
    """
    Built problems (building takes 0.1-1 s), one user at a time each.

    Problems whose settings differ in ``MpcProblem.LIMITS`` only (bounds: a goal approach's
    tighter hitch limit, a ``ros2 param set v_max``) are the same problem: the pool hands one
    out with the bounds of the settings asked for.
    """

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.free: Dict[Any, List[Any]] = {}

    @staticmethod
    def _key(settings: Any) -> Any:
        from ..mpc_problem import MpcProblem
        return dataclasses.replace(settings, **dict.fromkeys(MpcProblem.LIMITS, 0.0))

    def acquire(self, settings: Any) -> Any:
        with self.lock:
            free = self.free.get(self._key(settings))
            problem = free.pop() if free else None
        if problem is not None:
            if problem.settings != settings:
                problem.update_limits(settings)
            return problem
        from ..mpc_problem import MpcProblem
        return MpcProblem(settings)

    def release(self, problem: Any) -> None:
        with self.lock:
            self.free.setdefault(self._key(problem.settings), []).append(problem)

    def warm(self, settings: Any) -> None:
        """Build one problem for ``settings`` now (a node does it at start, not mid-run)."""
        self.release(self.acquire(settings))


POOL = _Pool()


def _solve(problem: Any, job: Tuple) -> Any:
    """
    Run one solve job (t0, x0, reference, warm); an exception is returned, not raised.

    A train on a drive with ``accel_limit`` drives in its plan's direction
    (``TRAIN_REVERSE_ALLOWANCE``).
    """
    t0, x0, reference, warm = job
    try:
        zr = np.array([reference.sample(float(t)).z for t in problem.reference_times(t0)])
        if problem.settings.train is None or not problem.settings.accel_limit:
            return problem.solve(t0, x0, zr, warm)  # (an ideal drive stops at once)
        bounds = problem.direction_bounds(float(x0[problem.nq]),
                                          -1.0 if reference.reverse else 1.0,
                                          TRAIN_REVERSE_ALLOWANCE)
        return problem.solve(t0, x0, zr, warm, bounds=bounds)
    except Exception as exc:  # noqa: B902 - a solver crash is a failed solve
        return exc


def predicts(sol: Any, t: float, q: np.ndarray) -> bool:
    """Tell whether ``sol``'s predicted state at t (s) is the measured q (HANDBACK_*)."""
    n = len(sol.X) - 1
    idx = min(max((t - sol.t0) / sol.step, 0.0), float(n))
    x, y, phi, theta = (float(np.interp(idx, np.arange(n + 1), sol.X[:, i])) for i in range(4))
    q = np.asarray(q, dtype=float)
    turn = abs(math.remainder(phi - float(q[2]), 2 * math.pi))
    hitch = abs(math.remainder((phi - theta) - float(q[2] - q[3]), 2 * math.pi))
    return (math.hypot(x - q[0], y - q[1]) <= HANDBACK_POSITION and turn <= HANDBACK_ANGLE
            and hitch <= HANDBACK_ANGLE)


def take_result(law: Any, res: Any) -> bool:
    """
    Count a solve's result into ``law`` (an mpc law); tell whether it is its new solution.

    A failure (or exception) is counted and, unless the fallback already drives, said once.
    """
    if isinstance(res, Exception) or not res.success:
        law.stats['failed'] += 1
        if not law.using_fallback:
            law.notes.append((True, 'mpc solve failed ('
                              + (str(res) if isinstance(res, Exception) else res.status)
                              + '): keeping the last good solution'))
        return False
    law.stats['solves'] += 1
    law.solve_times.append(res.solve_time)
    law.solution = res
    return True


def solve_diagnostics(law: Any) -> Dict[str, str]:
    """Return an mpc law's counts (``mpc_<stat>``) and solve time p50 / p99 (ms)."""
    out = {f'mpc_{k}': str(v) for k, v in law.stats.items()}
    if law.solve_times:
        ts = np.array(law.solve_times) * 1e3
        out['mpc_solve_ms_p50'] = f'{np.percentile(ts, 50):.2f}'
        out['mpc_solve_ms_p99'] = f'{np.percentile(ts, 99):.2f}'
    return out


class _Worker:
    """One solver thread: takes the newest job, leaves its result; stops with its law."""

    def __init__(self, problem: Any) -> None:
        self.problem = problem
        self.cond = threading.Condition()
        self.job: Optional[Tuple] = None
        self.result: Optional[Any] = None
        self.busy = False
        self.idle = threading.Event()  # set while no solve waits or runs
        self.idle.set()
        self.stopped = False
        self.thread = threading.Thread(target=self._run, name='mpc-solver', daemon=True)
        self.thread.start()

    def submit(self, job: Tuple) -> bool:
        """Queue a solve (t0, x0, reference, warm); False if one is still running (late)."""
        with self.cond:
            if self.busy or self.job is not None:
                return False
            self.job = job
            self.idle.clear()  # (idle: no job waiting and none running)
            self.cond.notify()
            return True

    def take(self) -> Optional[Any]:
        """Return and clear the newest finished solution."""
        with self.cond:
            out, self.result = self.result, None
            return out

    def stop(self) -> None:
        """End the thread after the running solve (the problem goes back to the pool)."""
        with self.cond:
            self.stopped = True
            self.cond.notify()

    def _run(self) -> None:
        try:  # below the executor's thread: on a busy machine the 100 Hz loop goes first
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), SOLVER_NICENESS)
        except (AttributeError, OSError):  # pragma: no cover - not Linux, or not permitted
            pass
        while True:
            with self.cond:
                while self.job is None and not self.stopped:
                    self.cond.wait()
                if self.stopped:
                    break
                job, self.job, self.busy = self.job, None, True
            res = _solve(self.problem, job)
            with self.cond:
                self.result, self.busy = res, False
                if self.job is None:
                    self.idle.set()
        POOL.release(self.problem)


def _give_back(owned: Dict[str, Any]) -> None:
    """Return a law's problem to the pool: by its worker thread when it has one."""
    worker, problem = owned.pop('worker', None), owned.pop('problem', None)
    if worker is not None:
        worker.stop()  # (the thread releases the problem after its last solve)
    elif problem is not None:
        POOL.release(problem)


class MpcController(Controller):
    """Receding-horizon optimal tracker with a flat fallback (module docstring)."""

    name = 'mpc'
    needs_preparation = True
    #: The law runs unprepared too (its first solve then comes with its first step).
    preparation_required = False

    def __init__(self, config: ControllerConfig, reference: Reference,
                 asynchronous: bool = False) -> None:
        super().__init__(config, reference)
        self.fallback = fallback_for(config, reference)
        self._braking_fallback = isinstance(self.fallback, BrakeController)
        self._gains()
        self.asynchronous = asynchronous
        self.settings = settings_of(config)
        self.notes: List[Tuple[bool, str]] = []  # (warning, line) for the supervisor
        self.problem: Optional[Any] = None
        self.worker: Optional[_Worker] = None
        self._owned: Dict[str, Any] = {}  # what goes back to the pool with this law
        weakref.finalize(self, _give_back, self._owned)
        try:
            self._replace_problem(POOL.acquire(self.settings), self.settings)
        except Exception as exc:  # noqa: B902 - e.g. a CasADi build without the solver
            self.notes.append((True, f'mpc: cannot build the problem with solver '
                               f'{config.mpc_solver!r} ({exc}): the flat tracker drives'))
        self.solution: Optional[Any] = None
        self.last_request = -math.inf
        self.using_fallback = False
        self.drive = Drive.from_config(config)
        self.stats = {'solves': 0, 'failed': 0, 'late': 0, 'fallback_steps': 0,
                      'handbacks_refused': 0}
        self.slow = False  # (SLOW_*: the solves too slow for mpc_period, flat drives)
        self.solve_times: Deque[float] = deque(maxlen=2000)  # s, the latest solves

    def _gains(self) -> None:
        self.fallback.reconfigure(self.config if self._braking_fallback
                                  else self.config.with_controller('flat'))
        self._guard_config = dataclasses.replace(
            self.config, hitch_limit=min(self.config.hitch_limit + GUARD_MARGIN, 1.5607))
        new = settings_of(self.config)
        problem = getattr(self, 'problem', None)
        if problem is None or new == self.settings:
            return
        # (run time: a ros2 param set) limits are bounds; d, the lag, the horizon: a rebuild
        if problem.update_limits(new):
            self.settings = new
            self.notes.append((False, 'mpc: new limits taken by the problem'))
            return
        try:
            fresh = POOL.acquire(new)
        except Exception as exc:  # noqa: B902 - keep the old problem and say why
            self.notes.append((True, f'mpc: cannot rebuild the problem ({exc}): keeping the '
                               'previous one'))
            return
        self.notes.append((False, 'mpc: problem rebuilt for the new vehicle or drive model'))
        self._replace_problem(fresh, new)

    def _replace_problem(self, problem: Any, settings: Any) -> None:
        """Use ``problem`` from now on; the previous one (and its thread) go back."""
        _give_back(self._owned)
        self.problem, self.settings = problem, settings
        self.solution = None  # (its stage layout may differ)
        self.worker = _Worker(problem) if self.asynchronous else None
        self._owned.update(problem=problem, worker=self.worker)

    # -- solving --------------------------------------------------------------------------
    def _job(self, t: float, q: np.ndarray) -> Tuple:
        """Return a solve job from state q at t (s): the stage state, the reference, warm."""
        x0 = [float(c) for c in q[:self.settings.nq]]
        x0 += [float(self.u_sent[0]), float(self.u_sent[1])]
        if self.settings.drive_lag > 0.0:
            x0 += [float(c) for c in self.drive.actual]
        return (t, np.array(x0), self.reference, self.solution)

    def _accept(self, res: Any) -> None:
        if not take_result(self, res):
            return
        # (slow solves hand over to the flat tracker; braking, an off-axle train's fallback,
        # is worse than a solution up to MAX_AGE_PERIODS old: it keeps them)
        if self.asynchronous and not self._braking_fallback and \
                len(self.solve_times) >= SLOW_SOLVES:
            recent = sorted(list(self.solve_times)[-SLOW_SOLVES:])
            median, period = recent[SLOW_SOLVES // 2], self.config.mpc_period
            if not self.slow and median > SLOW_ABOVE * period:
                self.slow = True
                self.notes.append((True, f'mpc: its solves take {1e3 * median:.0f} ms (median '
                                   f'of the last {SLOW_SOLVES}), over {SLOW_ABOVE:g} mpc_period:'
                                   ' the flat tracker drives until they are back under '
                                   f'{SLOW_BELOW:g} (a busy machine, or mpc_period too short)'))
            elif self.slow and median < SLOW_BELOW * period:
                self.slow = False
                self.notes.append((False, f'mpc: its solves take {1e3 * median:.0f} ms again '
                                   f'(under {SLOW_BELOW:g} mpc_period)'))

    def prepare(self, t: float, q: np.ndarray) -> None:
        """Solve once from q at t (s), before the start (cold start: more iterations)."""
        self.prepared = True
        self._accept_safely(self._job(t, q))

    def _accept_safely(self, job: Tuple) -> None:
        if self.problem is not None:
            self._accept(_solve(self.problem, job))

    def reset(self, t: float, q: np.ndarray) -> None:
        """Start at t from q: the fallback's state from the reference, the drive model at rest."""
        self.fallback.reset(t, q)
        self.drive.reset(self.u_sent)
        if self.solution is not None and abs(self.solution.t0 - t) > self.config.mpc_period:
            self.solution = None  # prepared for another start
        self.last_request = -math.inf if self.solution is None else self.solution.t0

    def take_over(self, t: float, q: np.ndarray, u: Sequence[float]) -> None:
        """Start at t from q in motion under u: the fallback from u too, no stale solution."""
        self.start_from(u)
        self.solution = None
        self.reset(t, q)
        self.fallback.take_over(t, q, u)

    def follow_reference(self, reference: Reference) -> None:
        """Track ``reference`` from now on (the warm start stays: the plans meet)."""
        self.reference = reference
        self.fallback.follow_reference(reference)

    def _due(self, t: float, q: np.ndarray) -> None:
        if self.worker is not None:
            res = self.worker.take()
            if res is not None:
                self._accept(res)
        if t - self.last_request < self.config.mpc_period - 1e-9 or self.problem is None:
            return
        job = self._job(t, q)
        if self.worker is None:
            self.last_request = t
            self._accept_safely(job)
        elif self.worker.submit(job):
            self.last_request = t
        else:
            self.stats['late'] += 1

    # -- one control period -----------------------------------------------------------------
    def command(self, q: np.ndarray, sample: FlatSample) -> Command:
        """Return the current solution's command for this period, or the fallback's."""
        t = sample.t
        cfg = self.config
        self._due(t, q)
        sol = self.solution
        fresh = (sol is not None and t - sol.t0 <= MAX_AGE_PERIODS * cfg.mpc_period + 1e-9
                 and t < sol.t_end and not self.slow)
        if fresh and self.using_fallback and not predicts(sol, t, q):
            fresh = False  # (made for where the vehicle was: the flat tracker drives on)
            self.stats['handbacks_refused'] += 1
        beta = hitch_angle(float(q[2]), float(q[3]))
        joints = beta if self.settings.train is None else hitch_angles(q)  # (to follow)
        if not fresh:
            if not self.using_fallback:
                self.using_fallback = True
                if self.slow:
                    pass  # (said when the solves became slow)
                elif self.stats['solves'] == 0 and self.problem is not None:
                    # unprepared (the plan came after its start): not a fault
                    self.notes.append((False, 'mpc: the first solve is running; '
                                       f'{self._fallback_text} meanwhile'))
                else:
                    self.notes.append((True, 'mpc: no solution within '
                                       f'{MAX_AGE_PERIODS * cfg.mpc_period:g} s: '
                                       + self._fallback_text))
                self.fallback.reset(t, q)
                self.fallback.follow(float(self.u_sent[0]), joints)
                self.fallback.u_sent = self.u_sent.copy()
            self.stats['fallback_steps'] += 1
            cmd = self.fallback.command(q, sample)
            self.u_sent = self.fallback.u_sent.copy()
            self.drive.step(self.u_sent, cfg.dt)
            return cmd
        if self.using_fallback:
            self.using_fallback = False
            self.notes.append((False, 'mpc: solving again, the mpc law drives'))
        u = sol.command(t, cfg.dt)
        # the solution keeps hitch_limit itself (no reverse speed guard: the model knows the
        # hitch); the guard stays as a backstop GUARD_MARGIN beyond it (model (1)'s; a train's
        # every joint is the solution's constraint)
        v, v_sat = clamp(float(u[0]), cfg.v_max)
        w, w_sat = clamp(float(u[1]), cfg.omega_max)
        w_sat2 = hitch = False
        if self.settings.train is None:
            w, w_sat2, hitch = self.hitch_guard(w, v, beta, self._guard_config)
        v, w, v_lim, w_lim = self.drive_limit(v, w)
        self.drive.step(self.u_sent, cfg.dt)
        self.fallback.follow(v, joints)
        self.fallback.u_sent = self.u_sent.copy()
        return Command(v, w, v_sat or v_lim, w_sat or w_sat2 or w_lim, hitch)

    @property
    def _fallback_text(self) -> str:
        return ('braking (an off-axle train has no exact tracker)' if self._braking_fallback
                else 'the flat tracker drives')

    def diagnostics(self) -> Dict[str, str]:
        """Key values for the node's diagnostics: solve counts and times, the fallback."""
        out = solve_diagnostics(self)
        out['mpc_fallback'] = self.fallback.name if self.using_fallback else 'none'
        out['mpc_too_slow'] = str(self.slow).lower()
        return out

    def take_notes(self) -> List[Tuple[bool, str]]:
        """Return and clear the law's events: (is a warning, line)."""
        out, self.notes = self.notes, []
        return out
