"""PNG figures like the paper's Figs 4-10 from an Analysis (matplotlib, Agg backend)."""

from pathlib import Path
from typing import List, Optional

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402,I100
import numpy as np  # noqa: E402

from .bag_analysis import Analysis  # noqa: E402
from ..core.metrics import cusp_indices  # noqa: E402


def write_plots(a: Analysis, out_dir: str, omega_max: Optional[float] = None,
                v_max: Optional[float] = None) -> List[Path]:
    """Write path.png, x.png, y.png, v.png, errors.png, inputs.png into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    s = a.series
    files = []

    def save(fig: plt.Figure, name: str) -> None:
        fig.tight_layout()
        p = out / name
        fig.savefig(p, dpi=110)
        plt.close(fig)
        files.append(p)

    fig, ax = plt.subplots(figsize=(5, 6))
    ax.plot(s.x_ref, s.y_ref, 'k--', label='reference $(x_r, y_r)$')
    ax.plot(s.x, s.y, 'C0', label='trailer K $(x, y)$')
    cusps = cusp_indices(s.v_trailer_ref)
    if cusps:
        ax.plot(s.x_ref[cusps], s.y_ref[cusps], 'rx', markersize=10, mew=2,
                label='cusp (forward / reverse)')
    ax.plot(s.x_ref[-1:], s.y_ref[-1:], 'ks', label='goal')
    ax.set(xlabel='x (m)', ylabel='y (m)', title='Path of the trailer in the plane (Fig. 4)')
    ax.axis('equal')
    ax.legend()
    save(fig, 'path.png')
    for key, ref, lab, fig_no in (('x', s.x_ref, 'x', 5), ('y', s.y_ref, 'y', 6)):
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.plot(s.t, ref, 'k--', label=f'${lab}_r(t)$')
        ax.plot(s.t, getattr(s, key), 'C0', label=f'${lab}(t)$')
        ax.set(xlabel='t (s)', ylabel=f'{lab} (m)',
               title=f'Tracking of {lab}(t) to {lab}_r(t), trailer (Fig. {fig_no})')
        ax.legend()
        save(fig, f'{key}.png')
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(s.t, s.v_trailer_ref, 'k--', label='$v_{K,r}$ reference')
    ax.plot(s.t, s.v_trailer, 'C0', label='$v_K$ trailer')
    if np.isfinite(s.v_tractor).any():
        ax.plot(s.t, s.v_tractor, 'C1', alpha=0.7, label='$v$ tractor')
    ax.set(xlabel='t (s)', ylabel='speed (m/s)', title='Tracking of v(t) to v_r(t) (Fig. 7)')
    ax.legend()
    save(fig, 'v.png')
    fig, axs = plt.subplots(3, 1, figsize=(6, 7), sharex=True)
    for axi, err, lab, unit in ((axs[0], s.v_trailer - s.v_trailer_ref, 'v - v_r', 'mm/s'),
                                (axs[1], s.x - s.x_ref, 'x - x_r', 'mm'),
                                (axs[2], s.y - s.y_ref, 'y - y_r', 'mm')):
        axi.plot(s.t, 1e3 * err, 'C3')
        axi.set(ylabel=f'{lab} ({unit})')
        axi.grid(alpha=0.3)
    axs[0].set_title('Tracking errors (Figs. 8-10)')
    axs[2].set(xlabel='t (s)')
    save(fig, 'errors.png')
    fig, axs = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
    axs[0].step(a.cmd_t, a.cmd_v, where='post')
    axs[0].set(ylabel='v (m/s)', title='Commands on cmd_vel against their limits')
    axs[1].step(a.cmd_t, a.cmd_omega, where='post', color='C2')
    axs[1].set(ylabel='omega (rad/s)', xlabel='t (s)')
    lo, hi = a.window
    for axi, key, lim in ((axs[0], 'v_max', v_max), (axs[1], 'omega_max', omega_max)):
        steps = a.limits.get(key) if lim is None else None
        if steps:  # the limit in force over time, as the controller reported it
            t = np.array([min(lo, steps[0][0])] + [s[0] for s in steps] + [max(hi, steps[-1][0])])
            val = np.array([steps[0][1]] + [s[1] for s in steps] + [steps[-1][1]])
            axi.step(t, val, where='post', color='r', ls=':', label=f'{key} in force')
            axi.step(t, -val, where='post', color='r', ls=':')
        elif lim:
            axi.axhline(lim, color='r', ls=':')
            axi.axhline(-lim, color='r', ls=':')
    axs[1].set_xlim(lo, hi)  # the plan's window, not the whole bag
    save(fig, 'inputs.png')
    return files
