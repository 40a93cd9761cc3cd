"""
Controller step cost and closed-loop simulation speed, as ratios to the model's RK4 step.

Run: ``python bench/bench_core.py``. Everything is measured in this run on this machine; the
ratios (not the absolute times) are what to compare across machines.
"""

import statistics
import time

import numpy as np

from tractor_trailer_ros.core.controllers import ControllerConfig, make_controller
from tractor_trailer_ros.core.model import rk4_step
from tractor_trailer_ros.core.scenarios import make_scenario
from tractor_trailer_ros.core.simulation import simulate


def per_call(fn, n: int, repeats: int = 5) -> float:
    """Median seconds per call of fn over ``repeats`` batches of ``n`` calls."""
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        out.append((time.perf_counter() - t0) / n)
    return statistics.median(out)


def main() -> None:
    """Print a table of costs and ratios."""
    q = np.array([0.1, 0.2, 1.3, 1.2])
    u = np.array([1.0, 0.2])
    rk4 = per_call(lambda: rk4_step(q, u, 0.5, 1e-3), 20000)
    print(f'baseline: model RK4 step {rk4 * 1e6:.2f} us')
    print('| controller | step (us) | step / RK4 step | sim s per wall s (paper scenario, '
          '100 Hz, 1 ms plant) | wall per sim s / RK4 steps per sim s |')
    print('|---|---:|---:|---:|---:|')
    for name in ('paper', 'flat'):
        sc = make_scenario('paper', 0.5)
        ctl = make_controller(ControllerConfig(controller=name), sc.reference)
        ctl.reset(0.0, sc.q0)
        sample = sc.reference.sample(3.0)
        step = per_call(lambda: ctl.step(3.0, q, sample), 5000)
        walls = []
        for _ in range(3):
            c = make_controller(ControllerConfig(controller=name), sc.reference)
            t0 = time.perf_counter()
            simulate(c, sc.q0)
            walls.append(time.perf_counter() - t0)
        wall = statistics.median(walls)
        speed = sc.reference.duration / wall
        print(f'| {name} | {step * 1e6:.1f} | {step / rk4:.2f} | {speed:.1f} | '
              f'{(wall / sc.reference.duration) / (1000 * rk4):.2f} |')


if __name__ == '__main__':
    main()
