"""What the simulation benchmarks share: ``stepSimulation`` timed apart from everything else.

The benchmarks run as scripts (``python bench/bench_sim.py``), which puts this folder first on
``sys.path``: they import this module as ``_timing``.
"""

from __future__ import annotations

import time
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
