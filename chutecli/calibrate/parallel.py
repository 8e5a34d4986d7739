"""Independent engine runs at once, stoppable with Ctrl-C or SIGTERM.

Only the main thread sees Ctrl-C (and SIGTERM, which it turns into the same interrupt); a LIGGGHTS run in a worker thread would go on to its
end.  Each run gets :meth:`Cancel.check` as its progress callback, which the engine
wrapper calls on every thermo line: once Ctrl-C has set the flag it raises
``KeyboardInterrupt`` inside the worker, and the wrapper stops its engine (SIGINT,
SIGTERM, SIGKILL) and keeps the logs, as for a single run.
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor, wait
from typing import Callable, Iterable, TypeVar

from chutecli.dem.engine import terminate_as_interrupt
from chutecli.errors import EngineError

T = TypeVar("T")
R = TypeVar("R")


class Cancel:
    """A flag the main thread sets and every run's progress callback checks."""

    def __init__(self) -> None:
        self.event = threading.Event()

    def check(self, progress=None) -> None:
        if self.event.is_set():
            raise KeyboardInterrupt


def run_parallel(func: Callable[[T], R], items: Iterable[T], jobs: int, cancel: Cancel, where: str) -> list[R]:
    """``[func(item) ...]`` with ``jobs`` at once, in order; Ctrl-C stops them all."""
    items = list(items)
    with ThreadPoolExecutor(max_workers=max(1, min(jobs, len(items) or 1))) as pool:
        futures = [pool.submit(func, item) for item in items]
        try:
            with terminate_as_interrupt():  # SIGTERM stops every run, as Ctrl-C does
                return [f.result() for f in futures]
        except KeyboardInterrupt:
            cancel.event.set()
            for f in futures:
                f.cancel()
            wait(futures)
            raise EngineError(f"interrupted: the engine runs were stopped; logs kept in {where}") from None
