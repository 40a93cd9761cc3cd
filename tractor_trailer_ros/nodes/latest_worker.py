"""
A daemon thread that works on the newest item given to it, for work kept off the executor.

Used for what can take a second and must not hold a control period or SIGINT up: decoding a plan
(``controller_plans``) and planning a path (``path_planning``). An item that comes while one is
being worked on waits; a newer one replaces it (only the newest plan matters). The results wait
in order for the executor thread to ``take`` them.
"""

from collections import deque
import threading
from typing import Any, Callable, Deque, List, Optional


class LatestWorker:
    """Run ``work(item)`` in a thread on the newest item submitted (module docstring)."""

    def __init__(self, work: Callable[[Any], Any], name: str) -> None:
        self.work, self.name = work, name
        self._lock = threading.Lock()
        self._waiting: Optional[Any] = None
        self._thread: Optional[threading.Thread] = None
        self._done: Deque[Any] = deque()

    def submit(self, item: Any) -> None:
        """Work on ``item`` next (it replaces one still waiting)."""
        with self._lock:
            self._waiting = item
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
                self._thread.start()

    def put(self, result: Any) -> None:
        """Queue a result made elsewhere (work done inline), in order with the thread's."""
        self._done.append(result)

    def take(self) -> List[Any]:
        """Return the results since the last call."""
        out = []
        while self._done:
            out.append(self._done.popleft())
        return out

    def _run(self) -> None:
        while True:
            with self._lock:
                item, self._waiting = self._waiting, None
                if item is None:
                    self._thread = None
                    return
            self._done.append(self.work(item))
