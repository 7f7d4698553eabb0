"""Timing helper shared by the benchmarks (they run as scripts: ``python bench/x.py``)."""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable


def median_ms(fn: Callable[[], object], repeat: int, max_seconds: float = math.inf) -> float:
    """Median wall time of ``fn`` in ms after one warm-up call, or that call's own time
    when it took longer than ``max_seconds`` (a slow preset is timed once)."""
    start = time.perf_counter()
    fn()
    first = time.perf_counter() - start
    if first > max_seconds:
        return first * 1e3
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1e3
