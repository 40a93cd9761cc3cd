"""Tracking-error metrics of Table 3: RMS / min / max of |x - x_r|, |y - y_r|, |v - v_r|."""

from dataclasses import dataclass
from typing import Dict, List

import numpy as np


@dataclass(frozen=True)
class TrackingSeries:
    """
    Time-aligned measured and reference series (s, m, m/s), each of shape (n,).

    ``v_trailer`` is the signed speed of K (the paper's Fig. 7 "v of the trailer");
    ``v_tractor`` the speed of P, with their reference values from the flat inverse.
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    x_ref: np.ndarray
    y_ref: np.ndarray
    v_trailer: np.ndarray
    v_trailer_ref: np.ndarray
    v_tractor: np.ndarray
    v_tractor_ref: np.ndarray

    def __post_init__(self) -> None:
        """Check shapes agree and that there is at least one sample."""
        n = len(self.t)
        if n == 0:
            raise ValueError('tracking series is empty')
        for name in self.__dataclass_fields__:
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (n,):
                raise ValueError(f'{name} has shape {arr.shape}, expected ({n},)')
            object.__setattr__(self, name, arr)

    def window(self, t_start: float = -np.inf, t_end: float = np.inf) -> 'TrackingSeries':
        """Return the samples with t_start <= t <= t_end."""
        keep = (self.t >= t_start) & (self.t <= t_end)
        return TrackingSeries(**{k: getattr(self, k)[keep] for k in self.__dataclass_fields__})


def summary(err: np.ndarray) -> Dict[str, float]:
    """Return RMS, min and max of |err| (Table 3's convention: magnitudes)."""
    mag = np.abs(np.asarray(err, dtype=float))
    return {'rms': float(np.sqrt(np.mean(mag ** 2))), 'min': float(mag.min()),
            'max': float(mag.max())}


def tracking_errors(series: TrackingSeries) -> Dict[str, Dict[str, float]]:
    """
    Table-3 metrics in SI units, plus the position-error norm.

    Returns ``{"x", "y", "v", "v_tractor": {rms, min, max}, "position": {rms, max,
    integral_sq}}``, where ``v`` is the trailer-speed error and ``integral_sq`` is
    J = integral |p_K - p_r|^2 dt (m^2 s, trapezoidal).
    """
    ex = series.x - series.x_ref
    ey = series.y - series.y_ref
    pos2 = ex ** 2 + ey ** 2
    t = series.t
    integral = float(np.sum(0.5 * (pos2[1:] + pos2[:-1]) * np.diff(t))) if len(t) > 1 else 0.0
    return {
        'x': summary(ex),
        'y': summary(ey),
        'v': summary(series.v_trailer - series.v_trailer_ref),
        'v_tractor': summary(series.v_tractor - series.v_tractor_ref),
        'position': {'rms': float(np.sqrt(np.mean(pos2))), 'max': float(np.sqrt(pos2.max())),
                     'integral_sq': integral},
    }


def cusp_indices(v_ref: np.ndarray, rest: float = 1e-3) -> List[int]:
    """Return the indices where the reference speed of K flips sign (a route's cusps)."""
    moving = np.flatnonzero(np.abs(v_ref) > rest)
    if len(moving) < 2:
        return []
    sign = np.sign(v_ref[moving])
    out = []
    for j in np.flatnonzero(sign[1:] != sign[:-1]):
        a, b = moving[j], moving[j + 1]
        out.append(int(a + np.argmin(np.abs(v_ref[a:b + 1]))))
    return out
