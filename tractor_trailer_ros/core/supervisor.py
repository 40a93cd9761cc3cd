"""
The safety state machine of the controller: when to command, when to command zero, and why.

A pure object fed with explicit times (no ROS, no clock of its own), so every rule is tested
deterministically. Two clocks: ``now`` is the steady (monotonic) clock, in s, on which inputs go
stale; ``t`` is plan time, in s from the plan's start, on the clock the plan is timed in (ROS
time, simulated or not). The rules, in order (README, "Safety behaviour"):

1. no plan                                  -> zero, OK    "waiting for reference/trajectory"
2. an input older than ``input_timeout``    -> zero, WARN  "stale input: ..." (OK "waiting for"
   before the first message of each)
3. the law's plan still being prepared      -> zero, OK    "planning" (WARN once the start passed)
4. before the plan's start                  -> zero, OK    "waiting for the trajectory start"
5. after its end, with ``goal_tolerance`` 0 -> zero, OK    "finished"
6. a non-finite state                       -> zero, ERROR "non-finite state"
7. |phi - theta| > ``jackknife_limit``      -> zero, ERROR "jackknife: ..."
   backing up, it would pass that before    -> v = 0 and a turn towards the trailer until
   the drive could stop (``_hitch_ahead``)     |beta| < RESUME_HITCH, WARN "straightening"
8. after the plan's end, K not yet within   -> the approach's command, OK "approaching the
   ``goal_tolerance`` of the goal              goal" (``core.goal``); within it: zero, OK "goal
                                               reached"; not within ``finish_timeout``: zero,
                                               ERROR "goal not reached ..."
9. the law's command not finite             -> zero, ERROR "non-finite command"
10. a limited command                       -> the command, WARN "saturated"; else OK "tracking"

``watchdog(now)`` covers a control loop that stopped being called (a stalled ROS clock: the
timer that calls ``decide`` never fires): zero, WARN, once ``input_timeout`` has passed.

``switch_plan(plan, join, now)`` hands over to a new plan while one runs (``core.replan``):
a plan that continues the running one at the join keeps the law and its state; one that does
not, with the tractor in motion, brakes it to rest first (WARN "braking"), then starts from rest;
with the tractor at rest it simply starts. ``take_shift()`` tells the caller how far to move the
plan's start after a braking.

``late_start(late)`` covers a plan that reaches the controller ``late`` s after its start (a
controller started after a latched plan, a process stalled, a slow link): chased from rest, the
reference is already metres ahead, the law saturates and overshoots the goal. When the last
decision was a zero command (the tractor at rest) and ``late`` exceeds ``late_start_tolerance``,
the plan starts on arrival instead: the caller shifts its clock by the returned time, WARN.
"""

from dataclasses import dataclass
import enum
import math
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from .controllers import Command, Controller, ControllerConfig, make_controller
from .controllers.base import step_caught_up
from .drive import DEFAULT_ACCEL
from .goal import FAILED, GoalApproach, GoalConfig, REACHED
from .model import hitch_angle
from .parameters import CONTROLLER, default
from .planner import Reference
from .replan import continues, Shifted
from .timescale import fit_rate, TimeScaled
from .train import chain, hitch_angles, Train


#: The laws that hand a reverse plan to the exact ``flat`` tracker, and why (a WARN says it).
BACKS_UP_WITH_FLAT = {
    'paper': 'no lateral correction in reverse, erratum 4',
    'optimal': 'its TV-LQR on the lag-free model diverges backing up against a drive lag',
}

#: Straightening a hitch (rule 7): the law resumes below this |beta| (rad), turning at this gain
#: (1/s, omega = -gain beta, within omega_max).
RESUME_HITCH = math.radians(30.0)
STRAIGHTEN_GAIN = 2.0


class Level(enum.IntEnum):
    """Status level; the values are diagnostic_msgs/DiagnosticStatus's."""

    OK = 0
    WARN = 1
    ERROR = 2


@dataclass(frozen=True)
class Status:
    """A level and a message that stays the same while the situation does (no log floods)."""

    level: Level
    message: str


@dataclass(frozen=True)
class Decision:
    """What to publish now: (v, omega) in m/s, rad/s, why, and the law's command if it ran."""

    v: float
    omega: float
    status: Status
    command: Optional[Command] = None

    @property
    def active(self) -> bool:
        """Tell whether the law's command is published (else a zero Twist)."""
        return self.command is not None


@dataclass(frozen=True)
class SafetyLimits:
    """Limits of the supervisor itself (s, rad); ``jackknife_limit`` must exceed hitch_limit."""

    input_timeout: float = 0.2
    jackknife_limit: float = math.radians(88.0)

    def check(self, config: ControllerConfig) -> 'SafetyLimits':
        """Return self if consistent with ``config``; ValueError naming the parameter if not."""
        if not (math.isfinite(self.input_timeout) and self.input_timeout > 0.0):
            raise ValueError(f'input_timeout must be > 0 s, got {self.input_timeout!r}')
        if not self.jackknife_limit > config.hitch_limit:
            raise ValueError(f'jackknife_limit ({self.jackknife_limit} rad) must exceed '
                             f'hitch_limit ({config.hitch_limit} rad)')
        return self


WAITING_PLAN = Status(Level.OK, 'waiting for reference/trajectory')
WAITING_START = Status(Level.OK, 'waiting for the trajectory start')
PLANNING = Status(Level.OK, 'planning')
PLANNING_LATE = Status(Level.WARN, 'planning: the plan is late for the start')
FINISHED = Status(Level.OK, 'finished')
TRACKING = Status(Level.OK, 'tracking')
SATURATED = Status(Level.WARN, 'saturated')
NON_FINITE_STATE = Status(Level.ERROR, 'non-finite state')
NON_FINITE_COMMAND = Status(Level.ERROR, 'controller produced a non-finite command')


def _braked(value: float, limit: float, late: float) -> float:
    """Return ``value`` braked towards 0 at ``limit`` (per s) for ``late`` s (at once if 0)."""
    if limit > 0.0:
        return math.copysign(max(0.0, abs(value) - limit * late), value)
    return value if late <= 0.0 else 0.0


def joints_while_stopping(q: Sequence[float], u: Sequence[float], train: Train,
                          cfg: ControllerConfig, steps: int = 20
                          ) -> Tuple[np.ndarray, float]:
    """
    Return each joint's angle (rad) of largest size through a stop begun now, and its time (s).

    The command in force u = (v, omega) acts through ``drive_lag`` and one period, then v and
    omega come down to zero at ``accel_limit`` and ``angular_accel_limit`` (at once where 0);
    the headings follow ``core.train.chain``, ``steps`` Euler steps over the stop (about
    0.1 ms). Extrapolating the rates in force over the whole stop instead held a turning
    off-axle trailer at rest again and again (predicted to pass the limit from 0.09 rad).
    """
    v, w = float(u[0]), float(u[1])
    hold = cfg.drive_lag + cfg.dt
    t_v = abs(v) / cfg.accel_limit if cfg.accel_limit > 0.0 else 0.0
    t_w = abs(w) / cfg.angular_accel_limit if cfg.angular_accel_limit > 0.0 else 0.0
    within = hold + max(t_v, t_w)
    x = [float(c) for c in q]
    n, h = train.n, within / steps

    def joints() -> List[float]:
        return [math.remainder(x[1 + i] - x[2 + i], 2.0 * math.pi) for i in range(1, n + 1)]

    worst = joints()
    for k in range(steps):
        late = max(0.0, (k + 0.5) * h - hold)  # (braking time at the step's middle)
        u_k = (_braked(v, cfg.accel_limit, late), _braked(w, cfg.angular_accel_limit, late))
        _, _, yaw = chain(x, u_k, train)
        for i, rate in enumerate(yaw):
            x[2 + i] += rate * h
        worst = [b if abs(b) > abs(m) else m for b, m in zip(joints(), worst)]
    return np.array(worst), within


class Supervisor:
    """
    Plan, law and safety rules of one controller (module docstring).

    ``inputs``: the names of the required inputs. ``factory`` builds a law (default
    ``make_controller``); the fallback for a law whose preparation came too late is
    ``fallback_law``.
    """

    def __init__(self, config: ControllerConfig, limits: SafetyLimits, inputs: Sequence[str],
                 factory: Callable[[ControllerConfig, Reference], Controller] = make_controller,
                 fallback_law: str = 'flat', goal: GoalConfig = GoalConfig(tolerance=0.0),
                 fit_plan: bool = False,
                 late_start_tolerance: float = default('late_start_tolerance', CONTROLLER),
                 labels: Optional[Dict[str, str]] = None) -> None:
        self.config = config
        #: How the log names each input (its topic as remapped, or its TF frames).
        self.labels = dict(labels or {})
        self.late_start_tolerance = float(late_start_tolerance)
        self.u_last = (0.0, 0.0)  # the last decision's (v, omega): zero = at rest
        self.goal = goal
        self.fit_plan = fit_plan
        self.approach: Optional[GoalApproach] = None
        self.limits = limits.check(config)
        self.factory = factory
        self.fallback_law = fallback_law
        self.received: Dict[str, float] = dict.fromkeys(inputs, -math.inf)
        self.reference: Optional[Reference] = None
        self.controller: Optional[Controller] = None
        self.started = False
        self.law_time: Optional[float] = None  # (the law's time at its last step, s)
        self.preparing = False
        self.route: Optional[Any] = None  # a core.routes.Route, run segment by segment
        self.segment = 0
        self.route_law = config.controller
        #: Law time - plan time (s): a law that joined a new plan keeps its own clock.
        self.law_offset = 0.0
        self.braking: Optional[Tuple[float, str]] = None  # (steady time at rest, why)
        self.straightening = False  # stopped backing up, turning the hitch straight
        #: A train stopped for a joint about to pass jackknife_limit: (steady time, why).
        self.joint_hold: Optional[Tuple[float, str, float]] = None  # (until, why, since)
        self._inputs_late = False
        self._shift = 0.0  # s to move the plan's start by (after braking)
        #: The status without a plan (the Nav2 server waits for a goal, not a topic).
        self.idle = WAITING_PLAN
        self.status = self.idle
        self.last_decision = -math.inf
        self.events: List[Tuple[Level, str]] = []
        self.counts = {'commands': 0, 'saturated': 0, 'rejected_inputs': 0, 'stale': 0,
                       'non_finite_commands': 0, 'jackknifes': 0, 'hitch_stops': 0,
                       'watchdog': 0}

    # -- intake ----------------------------------------------------------------------------
    def received_input(self, name: str, now: float) -> None:
        """Note that input ``name`` arrived, valid, at steady time ``now`` (s)."""
        if name in self.received:
            self.received[name] = now

    def rejected_input(self, name: str, reason: str) -> str:
        """Count a rejected input ``name``; return the line to log."""
        self.counts['rejected_inputs'] += 1
        return f'{name} rejected: {reason}'

    # -- plan and configuration ------------------------------------------------------------
    def set_plan(self, reference: Reference, law: Optional[Controller] = None) -> Controller:
        """
        Take a new plan (times from its start): a fresh law (or ``law``), not started.

        With ``fit_plan`` a plan faster than the limits allow is slowed uniformly to fit them.
        """
        self.route = reference if getattr(reference, 'segments', None) else None
        self.segment = 0
        if self.route is not None:
            # a route runs segment by segment, each a plan of its own direction (they meet at
            # rest); it was planned within the limits, so fit_plan does not apply
            self.route_law = law.name if law is not None else self.config.controller
            first = self.route.segments[0]
            law = self.factory(self.config.with_controller(self._law_for(first,
                                                                         self.route_law)),
                               first)
        elif self.fit_plan and not getattr(reference, 'fitted', False):
            # (``fitted``: its maker fitted it already, off the control step)
            rate = fit_rate(reference, self.config)
            if rate < 1.0:
                reference = TimeScaled(reference, rate)
                self.events.append((Level.WARN, f'the plan exceeds the limits: run {1 / rate:.2f} '
                                    f'times slower ({reference.duration:.2f} s)'))
                if law is not None:
                    law.reference = reference
        if law is not None and self.route is None and self._law_for(reference,
                                                                    law.name) != law.name:
            law = None  # (the factory builds the law that can back up)
        if law is None:
            name = self._law_for(reference, self.config.controller)
            if name != self.config.controller:
                self.events.append((Level.WARN, f'the {self.config.controller} law does not back '
                                    f'a trailer ({BACKS_UP_WITH_FLAT[self.config.controller]}): '
                                    f'the {name} law drives this reverse plan'))
            law = self.factory(self.config.with_controller(name), reference)
        self.controller = law
        self.reference = reference
        self.approach = None
        self.started = False
        self.preparing = False
        self.law_offset = 0.0
        self.braking = None
        self.straightening = False
        self.joint_hold = None
        self._inputs_late = False  # the plan started before its inputs' first message
        return self.controller

    def clear_plan(self) -> None:
        """Drop the plan and its law: zero commands until the next plan (a goal that ended)."""
        self.reference = self.controller = self.route = self.approach = self.braking = None
        self.started = self.preparing = self.straightening = False
        self.status = self.idle

    @property
    def moving(self) -> bool:
        """Tell whether the last decision commanded motion (else the tractor is held at rest)."""
        return max(abs(self.u_last[0]), abs(self.u_last[1])) > 1e-3

    def running(self, t: float) -> bool:
        """Tell whether a plan drives now (plan time t, s): started, not ended or braking."""
        return (self.reference is not None and self.controller is not None and self.started
                and self.braking is None and (t <= self.reference.duration or (
                    self.approach is not None and self.approach.phase == 'approaching')))

    def switch_plan(self, reference: Reference, join: float, now: float) -> str:
        """
        Hand over to ``reference``, which starts at ``join`` (s, in the running plan's time).

        Steady time ``now`` (s). Returns how: 'joined', 'braking' or 'started' (module
        docstring); the line for the log is an event.
        """
        law, u = self.controller, self.u_last
        old = self.reference
        one_way = self.route is None or len(self.route.segments) == 1
        joins = (old is not None and law is not None and self.started and one_way
                 and not getattr(reference, 'segments', None) and self.approach is None
                 and continues(old, join, reference))
        if joins and not law.follows_new_plans:
            # (its plan is made once, from rest): the exact tracker takes over in motion
            self.set_plan(reference, self.factory(
                self.config.with_controller(self.fallback_law), reference))
            self.events.append((Level.WARN, f'the {law.name} law plans once per plan, from '
                                f'rest: the {self.fallback_law} law tracks this plan, joined '
                                'in motion'))
            return 'joined'
        if joins:
            tl = join - self.segment_offset + self.law_offset  # the law's time at the join
            law.follow_reference(Shifted(reference, tl))
            self.reference, self.law_offset, self.route = reference, tl, None
            self.events.append((Level.OK, f'new plan joined in motion ({reference.duration:.2f}'
                                f' s, {"reverse" if reference.reverse else "forward"}'
                                f'{self._gap(old, join, reference, 0.01)})'))
            return 'joined'
        self.set_plan(reference)
        if not self.moving:
            return 'started'
        gap = self._gap(old, join, reference)
        a = self.config.accel_limit or DEFAULT_ACCEL[0]
        rest = now + abs(u[0]) / a + 3.0 * self.config.drive_lag + 0.2
        why = ('the new plan does not continue the running one' + gap
               + ': braking to rest, then it starts')
        self.braking = (rest, why)
        self.events.append((Level.WARN, why))
        return 'braking'

    @staticmethod
    def _gap(old: Optional[Reference], join: float, new: Reference, least: float = 0.0
             ) -> str:
        """Say how far apart two plans are at a join (m, m/s; '' below ``least``)."""
        if old is None:
            return ''
        a, b = old.sample(join), new.sample(0.0)
        dz, dv = float(np.hypot(*(a.z - b.z))), float(np.hypot(*(a.dz - b.dz)))
        if max(dz, dv) < least:
            return ''
        return f' ({dz:.2f} m and {dv:.2f} m/s apart at the join)'

    def take_shift(self) -> float:
        """Return (and clear) how far (s) the caller moves the plan's start: after braking."""
        out, self._shift = self._shift, 0.0
        return out

    @staticmethod
    def _law_for(reference: Reference, name: str) -> str:
        """Return the law that drives ``reference`` (those of ``BACKS_UP_WITH_FLAT``: flat)."""
        reverse = getattr(reference, 'reverse', False)
        return 'flat' if reverse and name in BACKS_UP_WITH_FLAT else name

    def late_start(self, late: float) -> float:
        """
        Return how far (s) to shift the start of a plan that arrived ``late`` s after it.

        ``late`` if it starts on arrival, else 0 (tracked on its own clock); module docstring.
        """
        tol = self.late_start_tolerance
        if not (tol > 0.0 and late > tol and math.isfinite(late)):
            return 0.0
        if self.moving:
            self.events.append((Level.WARN, f'the plan arrived {late:.2f} s after its start '
                                'while the tractor moves: tracked on its own clock'))
            return 0.0
        self.events.append((Level.WARN, f'the plan arrived {late:.2f} s after its start (more '
                            f'than late_start_tolerance {tol:g} s), with the tractor at rest: '
                            'it starts now'))
        return float(late)

    @property
    def segment_offset(self) -> float:
        """Start (s, plan time) of the route segment running now; 0 for a plain plan."""
        return 0.0 if self.route is None else float(self.route.offsets[self.segment])

    @property
    def approach_offset(self) -> float:
        """Start (s) of the plan the goal approach continues: a route's last segment."""
        return 0.0 if self.route is None else float(self.route.offsets[-2])

    def _next_segment(self, t: float) -> None:
        """Past the end of a route's segment (at rest): the next segment, with a fresh law."""
        route = self.route
        while (self.segment + 1 < len(route.segments)
               and t > route.offsets[self.segment + 1]):
            self.segment += 1
            u = self.controller.u_sent
            seg = route.segments[self.segment]
            # backing up from a cusp, the exact tracker drives for the laws of BACKS_UP_WITH_FLAT
            # (as in the goal approach): the paper's law lost a third of the docks there
            name = self._law_for(seg, self.route_law)
            self.controller = self.factory(self.config.with_controller(name), seg)
            self.controller.start_from(u)
            self.started = False
            seg = route.segments[self.segment]
            self.events.append((Level.OK, f'route segment {self.segment + 1} of '
                                f"{len(route.segments)}: {'reverse' if seg.reverse else 'forward'}"
                                f', {seg.duration:.2f} s'))

    def reconfigure(self, config: ControllerConfig, limits: SafetyLimits,
                    goal: Optional[GoalConfig] = None) -> None:
        """Take new gains and limits (validated first; nothing changes on ValueError)."""
        limits.check(config)
        if config.controller != self.config.controller:
            raise ValueError('controller can only be set at start')
        if self.controller is not None:
            self.controller.reconfigure(config.with_controller(self.controller.name))
        self.config, self.limits = config, limits
        if goal is not None:
            self.goal = goal
            if self.approach is not None:
                self.approach.goal = goal

    # -- preparation (the slow, once-per-plan work of some laws) ------------------------------
    def preparation_due(self, t: float) -> bool:
        """Tell whether the law's preparation should start now (plan time t, s)."""
        c = self.controller
        if c is None or not c.needs_preparation or c.prepared or self.preparing:
            return False
        if t >= 0.0 and not self.started:
            if not c.preparation_required:
                return False  # it runs unprepared
            # too late to prepare before the start: never block the loop, use the fallback
            self._fall_back('the plan arrived after its start: no time to prepare the '
                            f'{c.name} law')
            return False
        return not self.started

    def preparation_started(self) -> None:
        """Note that the node started ``controller.prepare`` (in a thread or inline)."""
        self.preparing = True

    def preparation_finished(self, t: float) -> None:
        """Note the end of the preparation at plan time t (s); after the start, discard it."""
        self.preparing = False
        c = self.controller
        reason = getattr(c, 'reason', '')
        if t > 0.0 and c.preparation_required:
            self._fall_back(f'the {c.name} plan was ready only {t:.2f} s after the start '
                            '(raise start_delay above the planning time)')
        elif reason:
            self.events.append((Level.WARN, f'{c.name} law: {reason}; the flat tracker takes '
                                'over'))

    def _fall_back(self, why: str) -> None:
        plan = self.reference if self.route is None else self.route.segments[self.segment]
        self.controller = self.factory(self.config.with_controller(self.fallback_law), plan)
        self.started = False
        self.events.append((Level.WARN, f'{why}: tracking with the {self.fallback_law} law'))

    def take_events(self) -> List[Tuple[Level, str]]:
        """Return and clear the one-off events to log (level, line)."""
        out, self.events = self.events, []
        return out

    # -- decisions ---------------------------------------------------------------------------
    def _zero(self, status: Status) -> Decision:
        self.status = status
        return Decision(0.0, 0.0, status)

    def decide(self, now: float, t: float, q: Optional[np.ndarray]) -> Decision:
        """
        Return the command at steady time ``now`` and time ``t`` (s) for the measured state q.

        ``t`` counts from the plan's start on the plan's clock; with pacing the plan itself
        ``q`` is None while an input has never arrived.
        """
        self.last_decision = now
        decision = self._decide(now, t, q)
        self.u_last = (decision.v, decision.omega)
        return decision

    def _decide(self, now: float, t: float, q: Optional[np.ndarray]) -> Decision:
        if self.reference is None or self.controller is None:
            return self._zero(self.idle)
        timeout = self.limits.input_timeout
        stale = [n for n, rx in self.received.items() if now - rx > timeout]
        if stale:
            self.counts['stale'] += 1
            never = [n for n in stale if self.received[n] == -math.inf]
            name = self.labels.get
            if never and not self.started:
                self._inputs_late = self._inputs_late or t > 0.0
                return self._zero(Status(Level.OK, 'waiting for ' + ', '.join(
                    name(n, n) for n in never)))
            return self._zero(Status(Level.WARN, 'stale input: ' + ', '.join(
                name(n, n) for n in stale) + f' older than {timeout} s'))
        if self.braking is not None:
            if now < self.braking[0]:
                return self._zero(Status(Level.WARN, self.braking[1]))
            self.braking = None  # at rest: the plan starts now, from rest
            self._shift, t = t, 0.0
            self.started = False
        if self.preparing:
            return self._zero(PLANNING if t < 0.0 else PLANNING_LATE)
        if t < 0.0:
            return self._zero(WAITING_START)
        if self._inputs_late and not self.started:
            self._inputs_late = False
            tol = self.late_start_tolerance
            if tol > 0.0 and t > tol and not self.moving:
                # the inputs came only after the plan's start (a sensor or a link that comes up
                # late): chased from rest the plan is overshot; at rest it starts now instead
                self.events.append((Level.WARN, f'the inputs came {t:.2f} s after the start of '
                                    f'the plan (more than late_start_tolerance {tol:g} s), '
                                    'with the tractor at rest: it starts now'))
                self._shift, t = t, 0.0
        finished = t > self.reference.duration
        if finished and (self.goal.tolerance <= 0.0 or (
                self.approach is not None and self.approach.phase != 'approaching')):
            return self._zero(self._end_status())
        if q is None:
            return self._zero(Status(Level.OK, 'waiting for the state'))
        if not all(map(math.isfinite, q)):
            return self._zero(NON_FINITE_STATE)
        train = self.config.train  # (None: model (1); an off-axle trailer is a train of one)
        if train is not None:  # (every joint)
            betas = hitch_angles(q)
            worst = int(np.argmax(np.abs(betas)))
            beta, joint = float(betas[worst]), f'hitch {worst + 1} |beta_{worst + 1}|'
        else:
            beta, joint = hitch_angle(float(q[2]), float(q[3])), '|phi - theta|'
        if abs(beta) > self.limits.jackknife_limit:
            self.counts['jackknifes'] += 1
            return self._zero(Status(Level.ERROR, f'jackknife: {joint} = {abs(beta):.3f} '
                                     f'rad > jackknife_limit {self.limits.jackknife_limit:.3f} '
                                     'rad'))
        shift = self._shift
        straighten = self._straighten(beta) if train is None else self._hold_joints(now, q)
        if straighten is not None:
            return straighten
        if self._shift != shift:  # (a joint stop ended: the plan resumes where it stopped)
            t -= self._shift - shift
            finished = t > self.reference.duration
        if finished:
            return self._approach(t, q)
        if self.route is not None:
            self._next_segment(t)
        if (self.controller.needs_preparation and self.controller.preparation_required
                and not self.controller.prepared):
            self._fall_back(f'the {self.controller.name} law was never prepared')
        tl = t - self.segment_offset + self.law_offset  # the law's time
        if not self.started:
            if self.moving:
                self.controller.take_over(tl, q, self.u_last)  # (in motion: no step)
            else:
                self.controller.reset(tl, q)
            self.started = True
            self.law_time = None
        cmd = self._law_step(tl, q)
        for warning, line in self.controller.take_notes():
            self.events.append((Level.WARN if warning else Level.OK, line))
        if cmd.invalid:
            self.counts['non_finite_commands'] += 1
            return self._zero(NON_FINITE_COMMAND)
        if cmd.finished:
            return self._zero(FINISHED)
        self.counts['commands'] += 1
        if cmd.limited:
            self.counts['saturated'] += 1
            self.status = SATURATED
        else:
            self.status = TRACKING
        return Decision(cmd.v, cmd.omega, self.status, cmd)

    def _law_step(self, tl: float, q: np.ndarray) -> Command:
        """Step the law at its time tl (s), through the periods it missed (``step_caught_up``)."""
        last, self.law_time = self.law_time, tl
        return step_caught_up(self.controller, last, tl, q)

    def _straighten(self, beta: float) -> Optional[Decision]:
        """
        Backing up with the hitch about to pass ``jackknife_limit``: stop and straighten it.

        The tractor brakes to rest and turns towards the trailer (at rest beta' = omega), until
        |beta| is below ``RESUME_HITCH``; then the law takes over again from there. None while
        there is nothing to do.
        """
        if self.straightening:
            if abs(beta) < RESUME_HITCH:
                self.straightening = False
                self.started = False  # (the law takes over from the command in force)
                self.events.append((Level.WARN, f'hitch straightened to {abs(beta):.2f} rad: '
                                    'tracking again'))
                return None
        else:
            ahead, within = self._hitch_ahead(beta)
            if abs(ahead) <= self.limits.jackknife_limit:
                return None
            self.straightening = True
            self.counts['hitch_stops'] += 1
            self.events.append((Level.ERROR, f'backing up, |phi - theta| = {abs(beta):.3f} rad '
                                'would pass jackknife_limit '
                                f'{self.limits.jackknife_limit:.3f} rad within the '
                                f'{within:.2f} s the drive takes to stop: stopping to '
                                'straighten the hitch'))
        w = -math.copysign(min(self.config.omega_max, STRAIGHTEN_GAIN * abs(beta)), beta)
        self.status = Status(Level.WARN, 'straightening the hitch (stopped backing up)')
        return Decision(0.0, w, self.status)

    def _hold_joints(self, now: float, q: np.ndarray) -> Optional[Decision]:
        """
        Stop a train where a joint would pass ``jackknife_limit`` before the drive could stop.

        Each joint is predicted through a stop begun now (``joints_while_stopping``: the
        command in force through the lag and one period, then v and omega braked to rest at
        the drive's limits). Held at rest that long, then the law takes over again if no joint
        is still heading past the limit. None while there is nothing to do.
        """
        train, cfg = self.config.train, self.config
        if train is None:
            return None
        if self.joint_hold is not None:
            if now < self.joint_hold[0]:
                return self._zero(Status(Level.WARN, self.joint_hold[1]))
            # the law takes over again, from rest, where the plan was when the train stopped:
            # the plan waited (chasing a plan that ran on, two carts fell 4 m behind)
            self._shift += now - self.joint_hold[2]
            self.joint_hold = None
            self.started = False
            self.events.append((Level.WARN, 'at rest after a joint stop: tracking again, the '
                                'plan resumed where it stopped'))
            return None
        betas = hitch_angles(q)
        ahead, within = joints_while_stopping(q, self.u_last, train, cfg)
        worst = int(np.argmax(np.abs(ahead)))
        limit = self.limits.jackknife_limit
        if abs(ahead[worst]) <= limit or abs(ahead[worst]) <= abs(betas[worst]):
            return None
        self.counts['hitch_stops'] += 1
        why = (f'stopped: hitch {worst + 1} at {abs(betas[worst]):.3f} rad would pass '
               f'jackknife_limit {limit:.3f} rad within the {within:.2f} s the drive takes to '
               'stop')
        self.events.append((Level.ERROR, why))
        self.joint_hold = (now + within + cfg.drive_lag, why, now)
        return self._zero(Status(Level.WARN, why))

    def _hitch_ahead(self, beta: float) -> Tuple[float, float]:
        """
        Predict beta (rad) when the tractor could be at rest (s), under the command in force.

        Backing up, beta' = omega - v sin(beta) / d grows by itself: measured alone, the hitch
        is at the limit before a stop there takes effect (a 20 Hz sensor, the drive's braking).
        Forward the swing is restoring, and an ideal drive (``accel_limit`` 0) reverses v at
        once: beta as it is.
        """
        v, w = self.u_last
        cfg = self.config
        if v >= 0.0 or cfg.accel_limit <= 0.0:
            return beta, 0.0  # (an ideal drive turns v around at once: laws plan on it)
        within = abs(v) / cfg.accel_limit + cfg.drive_lag + cfg.dt
        rate = w - v * math.sin(beta) / cfg.hitch_length
        return beta + rate * within, within

    def _end_status(self) -> Status:
        a = self.approach
        if a is None or self.goal.tolerance <= 0.0:
            return FINISHED
        if a.phase == REACHED:
            return Status(Level.OK, f'goal reached: {a.error:.3f} m from the goal')
        if a.phase == FAILED:
            why = a.reason or f'not within finish_timeout {self.goal.timeout:g} s'
            return Status(Level.ERROR, f'goal not reached: {a.error:.3f} m from the goal, {why}')
        return Status(Level.OK, 'approaching the goal')

    def _approach(self, t: float, q: np.ndarray) -> Decision:
        if self.approach is None:
            u = tuple(self.controller.u_sent)
            plan = self.reference if self.route is None else self.route.segments[-1]
            self.approach = GoalApproach(plan, self.config, self.goal, self.factory, u,
                                         t - self.approach_offset)
        cmd, _ = self.approach.step(t - self.approach_offset, q)
        if cmd is None:
            return self._zero(self._end_status())
        if cmd.invalid:
            self.counts['non_finite_commands'] += 1
            return self._zero(NON_FINITE_COMMAND)
        self.counts['commands'] += 1
        self.status = self._end_status()
        return Decision(cmd.v, cmd.omega, self.status, cmd)

    def watchdog(self, now: float, cause: Union[str, Callable[[], str]] = 'ROS clock stalled?'
                 ) -> Optional[Decision]:
        """
        Return a zero Decision if ``decide`` has not run for ``input_timeout`` s of steady time.

        None while the control loop runs; the first call starts the count. (A stalled ROS clock
        stops the loop's timer.) ``cause`` (or what it returns, asked only then) is what the
        caller knows of why, for the status.
        """
        if self.last_decision == -math.inf:
            self.last_decision = now  # count from the first look
        if now - self.last_decision <= self.limits.input_timeout:
            return None
        self.counts['watchdog'] += 1
        self.u_last = (0.0, 0.0)
        return self._zero(Status(Level.WARN, 'no control step for more than '
                                 f'{self.limits.input_timeout} s '
                                 f'({cause if isinstance(cause, str) else cause()})'))
