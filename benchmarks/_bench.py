"""Timing shared by the benchmark scripts (run them as ``python benchmarks/NAME.py``)."""

from __future__ import annotations

import time


def best_of(func, repeat, clock=time.perf_counter):
    """Run ``func`` ``repeat`` times; return (the shortest time in s, the last output).

    ``clock`` is wall time by default; ``time.process_time`` counts only this
    process's CPU time, so that other load on a shared machine does not count.
    """
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = clock()
        out = func()
        best = min(best, clock() - t0)
    return best, out
