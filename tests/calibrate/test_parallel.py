"""Parallel runs stop together on Ctrl-C (the flag every run's progress callback checks)."""

from __future__ import annotations

import time

import pytest

from chutecli.calibrate.parallel import Cancel, run_parallel
from chutecli.errors import EngineError


def test_results_in_order():
    cancel = Cancel()
    assert run_parallel(lambda x: x * x, [3, 1, 2], 2, cancel, "here") == [9, 1, 4]


def test_ctrl_c_stops_the_other_runs():
    """One run is interrupted (as the main thread is by Ctrl-C); the other, which would
    run for a minute, stops at its next progress line."""
    cancel = Cancel()
    started = time.monotonic()

    def job(i):
        if i == 0:
            time.sleep(0.05)
            raise KeyboardInterrupt
        for _ in range(6000):  # a 'run' that reports progress every 10 ms for a minute
            cancel.check()
            time.sleep(0.01)
        return i

    with pytest.raises(EngineError) as info:
        run_parallel(job, [0, 1], 2, cancel, "runs/")
    assert "interrupted" in str(info.value) and "runs/" in str(info.value)
    assert time.monotonic() - started < 5
