"""What the benchmarks share: ``stepSimulation`` timed apart from everything else, the other pybullet calls
timed by name, the simulated devices' step callbacks timed by device, the median time of a call, and a
process's resident memory.

The benchmarks run as scripts (``python bench/bench_sim.py``), which puts this folder first on
``sys.path``: they import this module as ``_timing``.
"""

from __future__ import annotations

import collections
import functools
import statistics
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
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


class _Counting:
    """Wall time and number of calls by key; nothing is counted while :attr:`paused` (a warm-up)."""

    def __init__(self) -> None:
        self.seconds: collections.Counter[str] = collections.Counter()
        self.calls: collections.Counter[str] = collections.Counter()
        self.paused = False


def _timed(fn: Callable[..., Any], key: str, timer: _Counting) -> Callable[..., Any]:
    """``fn`` wrapped to add its wall time and one call to ``timer``'s counters under ``key``, unless paused."""
    seconds, calls, clock = timer.seconds, timer.calls, time.perf_counter

    def timed(*args: Any, **kwargs: Any) -> Any:
        if timer.paused:
            return fn(*args, **kwargs)
        t = clock()
        try:
            return fn(*args, **kwargs)
        finally:
            seconds[key] += clock() - t
            calls[key] += 1

    return timed


class ApiTimer(_Counting):
    """Wall time and count of every pybullet call but ``stepSimulation``, by function name, for the worlds made
    inside :meth:`installed`: the queries and commands the devices make (contacts, joint and link states, motor
    commands, constraint targets), as against the Python around them. Each call gains a wrapper (about 0.3 us),
    so the loop runs a little slower while it is installed. Nothing is counted while :attr:`paused` (a warm-up)."""

    @contextmanager
    def installed(self) -> Iterator[ApiTimer]:
        from gws.sim_backend.world import _Client

        original = _Client.__getattr__
        timer = self

        def timed_getattr(client: Any, name: str) -> Any:
            attribute = original(client, name)
            if name == "stepSimulation" or not isinstance(attribute, functools.partial):
                return attribute
            timed = _timed(attribute, name, timer)
            client.__dict__[name] = timed
            return timed

        _Client.__getattr__ = timed_getattr  # type: ignore[method-assign]
        try:
            yield self
        finally:
            _Client.__getattr__ = original  # type: ignore[method-assign]

    @property
    def total(self) -> float:
        return sum(self.seconds.values())


class CallbackTimer(_Counting):
    """Wall time (inclusive) of the simulated devices' step callbacks, by :attr:`PARTS` key, for the devices
    made inside :meth:`installed`: the work a device does at every physics step or control tick (the gripper's
    controller, the wrist's target, the sensors' contact reads and interpolation), and, nested in the
    sensors' callback, the sensor model of each sample. The methods are wrapped on their classes, so the
    bound methods the devices register with the world are the wrapped ones (and still compare equal for
    ``remove_callback``). Nothing is counted while :attr:`paused`."""

    PARTS = {
        "gripper controller": ("gws.sim_backend.finger_control", "FingerController", ("_control", "_control_closing")),
        "wrist": ("gws.sim_backend.wrist", "SimWristArm", ("_on_step", "_on_sub_step")),
        "sensors": ("gws.sim_backend.tactile", "SimTactileSensors", ("_on_step",)),
        "sensor model (per sample)": ("gws.sim_backend.tactile", "SimTactileSensors", ("_emit",)),
    }
    NESTED = {"sensors": "sensor model (per sample)"}
    """The callback whose inclusive time contains the other's: :meth:`exclusive` subtracts it."""

    @contextmanager
    def installed(self) -> Iterator[CallbackTimer]:
        import importlib

        originals: list[tuple[type, str, Any]] = []
        for key, (module, cls_name, methods) in self.PARTS.items():
            cls = getattr(importlib.import_module(module), cls_name)
            for name in methods:
                fn = cls.__dict__[name]
                originals.append((cls, name, fn))
                setattr(cls, name, functools.wraps(fn)(_timed(fn, key, self)))
        try:
            yield self
        finally:
            for cls, name, fn in reversed(originals):
                setattr(cls, name, fn)

    def exclusive(self) -> dict[str, float]:
        """Seconds per part, the nested part taken out of the one that contains it."""
        out = {key: self.seconds[key] for key in self.PARTS}
        for outer, inner in self.NESTED.items():
            out[outer] -= out[inner]
        return out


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
