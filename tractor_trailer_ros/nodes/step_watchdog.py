"""
A watchdog thread of the controller's step, on the steady clock, that no callback can block.

A timer of the node's executor stops with the executor: a callback that takes seconds (a plan
decoded in the executor, a slow law step) would hold the last command standing, moving. This
thread wakes every period by itself and calls ``check``; the node gives it the step's lock, so
that the check never runs in the middle of a step, and what it does when the lock is held too
long (a zero command without the supervisor).
"""

import threading
import time
from typing import Callable


class StepWatchdog:
    """Call ``check()`` every ``period`` s (steady clock) in a daemon thread until ``stop``."""

    def __init__(self, period: float, check: Callable[[], None]) -> None:
        self.period = float(period)
        self.check = check
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, name='step-watchdog', daemon=True)
        self.thread.start()

    def _run(self) -> None:
        next_at = time.monotonic()
        while True:
            next_at += self.period
            if self._stop.wait(max(0.0, next_at - time.monotonic())):
                return
            try:
                self.check()
            except Exception:  # noqa: B902 - a context shut down under it: end quietly
                if self._stop.is_set():
                    return
                raise

    def stop(self) -> None:
        """End the thread (joins it, up to a second)."""
        self._stop.set()
        if self.thread is not threading.current_thread():
            self.thread.join(1.0)
