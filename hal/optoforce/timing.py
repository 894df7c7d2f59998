"""When the OptoForce DAQs' frames were taken, on the HAL clock, and which frames of three DAQs belong together.

- **Time.** A frame's time comes from the DAQ's 1 kHz sample counter (unwrapped), mapped onto the HAL clock
  by the lower envelope of the arrival latencies (:class:`CounterClock`): samples are evenly spaced and
  never stamped after they arrived; a latency that stays :data:`REANCHOR_S` above the envelope for
  :data:`DRIFT_WINDOW_S` moves it forward (the DAQ's clock runs slow), a frame that arrives sooner moves it
  back at once (fast).
- **Alignment.** Three DAQs sample on their own clocks: each sample of finger A is combined with the frames
  of B and C nearest to it (within half a period); a DAQ that falls behind by more than 3 periods is held
  at its last value until the dead-sensor timeout fires (:class:`Aligner`).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from gws.hal.optoforce.frames import COUNTER_HZ

REANCHOR_S = 0.01
"""A latency above the offset by this much, for a whole drift window, moves the offset forward."""
DRIFT_WINDOW_S = 10.0
"""The forward correction looks at the smallest latency over windows of this length."""


class CounterClock:
    """Maps a DAQ's u16 1 kHz sample counter onto the HAL clock (module docstring, "Time").

    time = counter / 1 kHz (unwrapped) + offset, the offset being the lower envelope of the arrival
    latencies: it follows a frame that arrives sooner than any before at once (the DAQ's clock runs fast, or
    the first frames were read late), and a latency that stays above it by :data:`REANCHOR_S` for
    :data:`DRIFT_WINDOW_S` (the DAQ's clock runs slow). Stamps are therefore evenly spaced and never later
    than the arrival."""

    def __init__(self, reanchor_s: float = REANCHOR_S) -> None:
        self.reanchor_s = reanchor_s
        self.reset()

    def reset(self) -> None:
        self._last: int | None = None
        self._ticks = 0
        self.offset: float | None = None
        self._window_min = math.inf
        self._window_start = -math.inf
        self.corrections = 0
        """Offset changes larger than ``reanchor_s`` (clock drift, or frames lost for a second and more)."""

    def stamp(self, counter: np.ndarray, arrival: np.ndarray | float) -> np.ndarray:
        """HAL-clock times of frames with these counters; ``arrival`` (per frame, or one for all) is when each
        had arrived at the latest."""
        c = counter.astype(np.int64)
        steps = np.diff(c, prepend=c[0] if self._last is None else self._last) & 0xFFFF
        if (steps > COUNTER_HZ).any():  # a jump of more than a second: frames lost or the DAQ restarted
            self.offset = None
        ticks = self._ticks + np.cumsum(steps)
        self._ticks = int(ticks[-1])
        self._last = int(c[-1])
        device_t = ticks / COUNTER_HZ
        arrivals = np.broadcast_to(np.asarray(arrival, dtype=np.float64), device_t.shape)
        latency = float(np.min(arrivals - device_t))  # upper bounds of each frame's latency: take the tightest
        last_arrival = float(arrivals[-1])
        if self.offset is None or latency < self.offset:
            if self.offset is not None and latency < self.offset - self.reanchor_s:
                self.corrections += 1
            self.offset = latency
            self._window_min, self._window_start = math.inf, last_arrival
        else:
            self._window_min = min(self._window_min, latency)
            if last_arrival - self._window_start >= DRIFT_WINDOW_S:
                if self._window_min > self.offset + self.reanchor_s:
                    self.offset = self._window_min
                    self.corrections += 1
                self._window_min, self._window_start = math.inf, last_arrival
        return device_t + self.offset


class Aligner:
    """Combines per-port streams of (t, xyz per finger) into 3-finger samples (module docstring)."""

    def __init__(self, groups: list[tuple[int, ...]], period: float) -> None:
        self.groups = groups
        self._rows = [list(g) for g in groups]
        """Per port: the rows (fingers) of a (3, 3) sample it fills."""
        self.tol = period / 2
        self.max_lag = 3 * period
        self.queues: list[deque[tuple[float, np.ndarray]]] = [deque() for _ in groups]
        self.newest = [-math.inf] * len(groups)
        self.held = [np.zeros((len(g), 3)) for g in groups]

    def push(self, i: int, t: np.ndarray, xyz: np.ndarray) -> None:
        q = self.queues[i]
        for k in range(len(t)):
            q.append((float(t[k]), xyz[k]))
        if len(t):
            self.newest[i] = max(self.newest[i], float(t[-1]))

    def pop(self) -> list[tuple[float, np.ndarray]]:
        out: list[tuple[float, np.ndarray]] = []
        primary = self.queues[0]
        if len(self.groups) == 1:  # one DAQ for all fingers: nothing to align
            out = list(primary)
            primary.clear()
            return out
        others = range(1, len(self.groups))
        while primary:
            t0, v0 = primary[0]
            behind = any(self.newest[j] < t0 - self.tol for j in others)
            if behind and self.newest[0] - t0 < self.max_lag:
                break
            primary.popleft()
            row = np.zeros((3, 3))
            row[self._rows[0]] = v0
            for j in others:
                q = self.queues[j]
                while q and q[0][0] <= t0 + self.tol:
                    self.held[j] = q.popleft()[1]
                row[self._rows[j]] = self.held[j]
            out.append((t0, row))
        return out

    def clear(self) -> None:
        for q in self.queues:
            q.clear()
