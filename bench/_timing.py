"""What the benchmarks share: ``stepSimulation`` timed apart from everything else, the median time of a call,
and a process's resident memory.

The benchmarks run as scripts (``python bench/bench_sim.py``), which puts this folder first on
``sys.path``: they import this module as ``_timing``.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any


class StepTimer:
    """Replaces ``client.stepSimulation`` with a wrapper that adds the wall time of every call to
    :attr:`seconds`. The wrapper is an instance attribute of the client, so ``SimWorld.step()`` (which
    looks the method up on the client at each call) picks it up; set :attr:`seconds` to 0 to start afresh."""

    def __init__(self, client: Any) -> None:
        self.seconds = 0.0
        raw, clock = client.stepSimulation, time.perf_counter

        def timed() -> None:
            t = clock()
            raw()
            self.seconds += clock() - t

        client.stepSimulation = timed


def median_ms(fn: Callable[[], object], repeats: int, warmup: int = 5) -> float:
    """Median wall time of ``fn`` in milliseconds, after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def rss_kib(pid: int | str = "self") -> int:
    """Resident set size (VmRSS, KiB) of process ``pid`` (this one by default), 0 once it has gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0
