"""
Reference trajectories for the trailer axle midpoint K: the paper's cubic S-curve and others.

A reference gives the flat output z(t) = (x_r, y_r) with derivatives up to third order.
"""

from dataclasses import dataclass
import math
from typing import Sequence, Tuple

import numpy as np

from .flatness import flat_to_state, FlatState, REST_SPEED
from .model import check_positive


@dataclass(frozen=True)
class FlatSample:
    """Flat output z (m) and its first three time derivatives at time t (s)."""

    t: float
    z: np.ndarray
    dz: np.ndarray
    ddz: np.ndarray
    dddz: np.ndarray


def solve_cubic(p0: float, v0: float, p1: float, v1: float, duration: float) -> np.ndarray:
    """
    Coefficients [a, b, c, d] of a + b t + c t^2 + d t^3 meeting p(0), p'(0), p(T), p'(T).

    Solved from the boundary conditions (erratum 1: the paper's c = 0.15, d = -0.01 belong to
    T = 10 s for 0 -> 5 m, not to the T = 5 s it states).
    """
    t = check_positive('duration', duration)
    a = np.array([[1.0, 0.0, 0.0, 0.0],
                  [0.0, 1.0, 0.0, 0.0],
                  [1.0, t, t * t, t ** 3],
                  [0.0, 1.0, 2.0 * t, 3.0 * t * t]])
    return np.linalg.solve(a, np.array([p0, v0, p1, v1], dtype=float))


class Reference:
    """Base of reference trajectories: ``sample(t)``, ``duration`` and the flat inverse."""

    duration: float = 0.0
    reverse: bool = False

    def sample(self, t: float) -> FlatSample:  # pragma: no cover - interface
        """Flat output and derivatives at time t (s)."""
        raise NotImplementedError

    def samples(self, times: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """z, z', z'' ((n, 2) each) at ``times`` (s); laws with many knots vectorise it."""
        out = [self.sample(float(t)) for t in times]
        return (np.array([s.z for s in out]), np.array([s.dz for s in out]),
                np.array([s.ddz for s in out]))

    def derivatives(self, t: float, order: int) -> np.ndarray:
        """
        Return z and its derivatives up to ``order`` at t (s): shape (order + 1, 2).

        Beyond z''' (what a tugger train's flat tracker needs: z^(N + 2)), by central
        differences of z''' (h = 1 ms); a reference that knows them exactly says so.
        """
        s = self.sample(t)
        out = [s.z, s.dz, s.ddz, s.dddz][:order + 1]
        h = 1e-3
        for k in range(4, order + 1):
            m = k - 3  # (the m-th derivative of z''')
            taps = np.array([self.sample(t + (j - m / 2.0) * h).dddz for j in range(m + 1)])
            binomial = np.array([math.comb(m, j) * (-1.0) ** (m - j) for j in range(m + 1)])
            out.append(binomial @ taps / h ** m)
        return np.array(out, dtype=float)

    def rest_heading(self, t: float) -> float:
        """Heading (rad) of K where the reference is at rest, from a neighbouring instant."""
        span = max(self.duration, 1.0)
        for eps in (1e-6 * span, 1e-4 * span, 1e-2 * span):
            for tn in (t + eps, t - eps):
                s = self.sample(tn)
                if math.hypot(s.dz[0], s.dz[1]) >= REST_SPEED:
                    sign = -1.0 if self.reverse else 1.0
                    return math.atan2(sign * s.dz[1], sign * s.dz[0])
        return 0.0

    def state(self, t: float, d: float) -> FlatState:
        """Feedforward state and inputs that realise the reference at time t (s)."""
        s = self.sample(t)
        heading = None
        if math.hypot(s.dz[0], s.dz[1]) < REST_SPEED:
            heading = self.rest_heading(t)
        return flat_to_state(s.z, s.dz, s.ddz, s.dddz, d, self.reverse, heading)


class CubicSCurve(Reference):
    """
    Point-to-point cubic for K from ``start`` to ``goal`` (m) in ``duration`` s, rest to rest.

    Before ``t = 0`` the reference holds ``start``; after ``duration`` it holds ``goal``.
    ``reverse`` makes the trailer back along the segment (heading opposite to the motion).
    """

    def __init__(self, start: Sequence[float], goal: Sequence[float], duration: float,
                 reverse: bool = False) -> None:
        self.duration = check_positive('duration', duration)
        self.start = np.asarray(start, dtype=float).reshape(2)
        self.goal = np.asarray(goal, dtype=float).reshape(2)
        if not (np.all(np.isfinite(self.start)) and np.all(np.isfinite(self.goal))):
            raise ValueError('start and goal must be finite')
        if np.allclose(self.start, self.goal):
            raise ValueError('goal must differ from start')
        self.reverse = bool(reverse)
        # z(t) = start + (goal - start) sigma(t), sigma the cubic 0 -> 1 at rest at both ends:
        # z', z'' and z''' stay exactly parallel, so the heading is clean down to rest.
        self.delta = self.goal - self.start
        self.sigma = solve_cubic(0.0, 0.0, 1.0, 0.0, self.duration)
        #: Per-axis coefficients [a, b, c, d] of eq. (2), shape (2, 4).
        self.coefficients = np.outer(self.delta, self.sigma)
        self.coefficients[:, 0] += self.start

    def sample(self, t: float) -> FlatSample:
        """Flat output and derivatives at time t (s), clamped to [0, duration]."""
        zero = np.zeros(2)
        if t < 0.0:
            return FlatSample(t, self.start.copy(), zero, zero.copy(), zero.copy())
        if t > self.duration:
            return FlatSample(t, self.goal.copy(), zero, zero.copy(), zero.copy())
        _, b, c, d = self.sigma
        s0 = t * (b + t * (c + t * d))
        s1 = b + t * (2.0 * c + 3.0 * d * t)
        s2 = 2.0 * c + 6.0 * d * t
        return FlatSample(t, self.start + s0 * self.delta, s1 * self.delta, s2 * self.delta,
                          6.0 * d * self.delta)

    def derivatives(self, t: float, order: int) -> np.ndarray:
        """Return z, z', ... to ``order`` at t (s), exactly (a cubic: 0 beyond z''')."""
        s = self.sample(t)
        return np.array(([s.z, s.dz, s.ddz, s.dddz] + [np.zeros(2)] * order)[:order + 1])


class FigureEight(Reference):
    """
    Lemniscate of Gerono x = A sin(p), y = (A/2) sin(2 p) about ``center`` (m), p the phase.

    Exercises the curvature and omega channels that the straight S-curve leaves at zero.
    With ``ramp`` = 0 the phase is p = w t: never at rest. With ``ramp`` T_r > 0 (s) the phase
    rate p' rises from 0 to w over T_r and falls back to 0 over the last T_r (quintic
    smoothstep, so z''' stays continuous): rest to rest, as a real vehicle must start and stop.
    """

    def __init__(self, amplitude: float = 2.0, frequency: float = 0.2,
                 center: Sequence[float] = (0.0, 0.0), laps: float = 1.0,
                 ramp: float = 0.0) -> None:
        self.amplitude = check_positive('amplitude', amplitude)
        self.w = check_positive('frequency', frequency)
        self.center = np.asarray(center, dtype=float).reshape(2)
        self.ramp = float(ramp)
        if not (math.isfinite(self.ramp) and self.ramp >= 0.0):
            raise ValueError(f'ramp must be >= 0 s, got {ramp!r}')
        self.duration = check_positive('laps', laps) * 2.0 * math.pi / self.w + self.ramp

    def _phase(self, t: float) -> tuple:
        """Return the phase p and its first three derivatives at t (s)."""
        w, tr = self.w, self.ramp
        if tr <= 0.0:
            return w * t, w, 0.0, 0.0
        t = min(max(t, 0.0), self.duration)
        if t < tr:
            u = t / tr
            return (w * tr * u ** 4 * (2.5 - 3.0 * u + u * u),
                    w * u ** 3 * (10.0 - 15.0 * u + 6.0 * u * u),
                    w * u * u * (30.0 - 60.0 * u + 30.0 * u * u) / tr,
                    w * u * (60.0 - 180.0 * u + 120.0 * u * u) / (tr * tr))
        if t > self.duration - tr:
            total = w * (self.duration - tr)
            p, p1, p2, p3 = self._phase(self.duration - t)
            return total - p, p1, -p2, p3
        return w * tr / 2.0 + w * (t - tr), w, 0.0, 0.0

    def derivatives(self, t: float, order: int) -> np.ndarray:
        """Return z, z', ... to ``order`` at t (s); exact without a ramp."""
        if self.ramp > 0.0:
            return super().derivatives(t, order)
        a, w, p = self.amplitude, self.w, self.w * t
        return np.array([self.center * (k == 0) + np.array(
            [a * w ** k * math.sin(p + k * math.pi / 2.0),
             0.5 * a * (2.0 * w) ** k * math.sin(2.0 * p + k * math.pi / 2.0)])
            for k in range(order + 1)])

    def sample(self, t: float) -> FlatSample:
        """Flat output and derivatives at time t (s)."""
        a = self.amplitude
        h = a / 2.0
        p, p1, p2, p3 = self._phase(t)
        s1, c1 = math.sin(p), math.cos(p)
        s2, c2 = math.sin(2 * p), math.cos(2 * p)
        return FlatSample(
            t, self.center + np.array([a * s1, h * s2]),
            np.array([a * c1 * p1, 2 * h * c2 * p1]),
            np.array([-a * s1 * p1 * p1 + a * c1 * p2,
                      -4 * h * s2 * p1 * p1 + 2 * h * c2 * p2]),
            np.array([-a * c1 * p1 ** 3 - 3 * a * s1 * p1 * p2 + a * c1 * p3,
                      -8 * h * c2 * p1 ** 3 - 12 * h * s2 * p1 * p2 + 2 * h * c2 * p3]))


def paper_reference() -> CubicSCurve:
    """Build the paper's S-curve: K (0, 0) -> (5, 15) m, y_r = 3 x_r, t_f = 10 s (erratum 1)."""
    return CubicSCurve((0.0, 0.0), (5.0, 15.0), 10.0)


#: Largest knot position (m), velocity (m/s) and acceleration (m/s^2) a plan may hold.
MAX_KNOT = (1e7, 1e3, 1e4)


class SampledTrajectory(Reference):
    """
    A reference given as knots (t_i, z_i, z'_i, z''_i), e.g. received over a topic.

    Between knots z is the quintic Hermite interpolant of position, velocity and acceleration,
    which reproduces any polynomial of degree <= 5 exactly (the cubic S-curve among them) and
    gives z''' for the flat tracker. Outside [t_0, t_n] the end knots are held at rest.
    ``times`` (n,) s from the trajectory start, strictly increasing; ``z``, ``dz``, ``ddz`` (n, 2).
    """

    def __init__(self, times: np.ndarray, z: np.ndarray, dz: np.ndarray, ddz: np.ndarray,
                 reverse: bool = False) -> None:
        t = np.asarray(times, dtype=float)
        arrays = [np.asarray(a, dtype=float) for a in (z, dz, ddz)]
        if t.ndim != 1 or len(t) < 2:
            raise ValueError('a sampled trajectory needs at least two knots')
        if any(a.shape != (len(t), 2) for a in arrays):
            raise ValueError('z, dz and ddz must have shape (n, 2)')
        if not all(np.all(np.isfinite(a)) for a in [t] + arrays):
            raise ValueError('trajectory knots must be finite')
        if np.any(np.diff(t) <= 0.0):
            raise ValueError('knot times must be strictly increasing')
        for arr, what, limit in zip(arrays, ('position', 'velocity', 'acceleration'),
                                    MAX_KNOT):
            if np.abs(arr).max() > limit:
                raise ValueError(f'a knot {what} of {np.abs(arr).max():.3g} is beyond what a '
                                 f'vehicle can have ({limit:g} in SI units)')
        self.times = t
        self.z, self.dz, self.ddz = arrays
        self.reverse = bool(reverse)
        self.duration = float(t[-1])
        h = np.diff(t)[:, None]
        p0, v0, a0 = self.z[:-1], self.dz[:-1], self.ddz[:-1]
        big_a = self.z[1:] - (p0 + v0 * h + 0.5 * a0 * h * h)
        big_b = self.dz[1:] - (v0 + a0 * h)
        big_c = self.ddz[1:] - a0
        with np.errstate(all='ignore'):
            c3 = (10 * big_a - 4 * big_b * h + 0.5 * big_c * h * h) / h ** 3
            c4 = (-15 * big_a + 7 * big_b * h - big_c * h * h) / h ** 4
            c5 = (6 * big_a - 3 * big_b * h + 0.5 * big_c * h * h) / h ** 5
        coef = np.stack([p0, v0, 0.5 * a0, c3, c4, c5], axis=1)  # (n-1, 6, 2)
        if not np.all(np.isfinite(coef)):
            raise ValueError('trajectory knots are too close in time for their values')
        # (n-1, 2, 6): x c0..c5, then y, per interval; each sample takes its interval's 12
        # as floats (scalar arithmetic on (2,) arrays is slow). No list of all of them: for
        # 10^5 knots building one held the GIL 50 ms of this thread's 100
        self._coef = np.ascontiguousarray(np.transpose(coef, (0, 2, 1)))

    def sample(self, t: float) -> FlatSample:
        """Flat output and derivatives at time t (s from the trajectory start)."""
        zero = np.zeros(2)
        if t < self.times[0]:
            return FlatSample(t, self.z[0].copy(), zero, zero.copy(), zero.copy())
        if t > self.times[-1]:
            return FlatSample(t, self.z[-1].copy(), zero, zero.copy(), zero.copy())
        times = self.times
        i = min(int(times.searchsorted(t, side='right')) - 1, len(times) - 2)
        s = t - float(times[i])
        out = []
        for c0, c1, c2, c3, c4, c5 in self._coef[i].tolist():  # x, then y
            out.append((c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5)))),
                        c1 + s * (2 * c2 + s * (3 * c3 + s * (4 * c4 + 5 * s * c5))),
                        2 * c2 + s * (6 * c3 + s * (12 * c4 + 20 * s * c5)),
                        6 * c3 + s * (24 * c4 + 60 * s * c5)))
        (px, vx, ax, jx), (py, vy, ay, jy) = out
        return FlatSample(t, np.array([px, py]), np.array([vx, vy]), np.array([ax, ay]),
                          np.array([jx, jy]))

    def derivatives(self, t: float, order: int) -> np.ndarray:
        """Return z and its derivatives to ``order`` at t (s): the quintic's own (0 past 5)."""
        s = self.sample(t)
        out = [s.z, s.dz, s.ddz, s.dddz][:order + 1]
        if order >= 4:
            inside = self.times[0] <= t <= self.times[-1]
            i = min(int(self.times.searchsorted(t, side='right')) - 1, len(self.times) - 2)
            c = self._coef[max(i, 0)]  # (2, 6): x, y
            u = t - float(self.times[max(i, 0)])
            fourth = 24.0 * c[:, 4] + 120.0 * u * c[:, 5]
            out.append(fourth if inside else np.zeros(2))
            if order >= 5:
                out.append(120.0 * c[:, 5] if inside else np.zeros(2))
            out += [np.zeros(2)] * (order - 5)
        return np.array(out, dtype=float)


def sample_reference(reference: Reference, rate: float) -> SampledTrajectory:
    """Knots of ``reference`` every 1/rate s over [0, duration] (and at a route's cusps)."""
    rate = check_positive('sample_rate', rate)
    n = max(2, int(math.ceil(reference.duration * rate - 1e-9)) + 1)
    times = np.linspace(0.0, reference.duration, n)
    offsets = getattr(reference, 'offsets', None)  # a route: a knot where each segment ends
    if offsets is not None:
        times = np.unique(np.concatenate([times, offsets]))
        times = times[np.concatenate([[True], np.diff(times) > 1e-6])]
    z, dz, ddz = reference.samples(times)
    # A plan at rest at its ends (and at a route's cusps) has z'' = 0 there, yet starts with
    # the acceleration of its profile: a knot at rest takes z'' from just inside (at a cusp,
    # the mean of both sides, which point the same way), or the quintic of the first interval
    # swings from 0 to that acceleration in one period: a jerk of +-600 m/s^3 at 100 Hz, which
    # a flat law's first step can land on.
    eps = 1e-9 * max(1.0, reference.duration)
    ends = [(0, times[0] + eps, None), (len(times) - 1, times[-1] - eps, None)]
    if offsets is not None:
        ends += [(int(i), times[i] - eps, times[i] + eps)
                 for i in np.flatnonzero(np.isin(times, np.asarray(offsets)))
                 if 0 < i < len(times) - 1]
    for i, t_a, t_b in ends:
        if math.hypot(*dz[i]) >= REST_SPEED:
            continue
        side = reference.samples(np.array([t_a] if t_b is None else [t_a, t_b]))[2].mean(0)
        if math.hypot(*(side - ddz[i])) > 1e-6:  # (a plan that starts smoothly keeps its own)
            ddz[i] = side
    return SampledTrajectory(times, z, dz, ddz, reference.reverse)
