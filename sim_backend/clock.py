"""Simulated time for the HAL: :class:`SimClock` reads and advances a :class:`SimWorld`."""

from __future__ import annotations

import math

from gws.sim_backend.world import SimWorld


class SimClock:
    """Conforms to :class:`gws.hal.protocols.Clock`: ``now()`` is the world's simulated time and
    ``sleep(dt)`` steps the physics.

    Sleeps accumulate on an exact target time and step to the nearest physics step of it, so that, for
    example, 100 sleeps of 10 ms at 240 Hz take 240 steps (2 or 3 each) rather than 200 or 300."""

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        self._target = world.time

    def now(self) -> float:
        return self.world.time

    def sleep(self, dt: float) -> None:
        """Advances simulated time by ``dt`` seconds (>= 0), rounded on the accumulated target."""
        if not math.isfinite(dt) or dt < 0:
            raise ValueError(f"sleep({dt!r}): expected a finite duration >= 0")
        w = self.world
        now = w.time
        # somebody else stepped the world (or it was restored): re-base on the present
        if self._target < now - w.dt or self._target > now + w.dt:
            self._target = now
        self._target += dt
        n = int(round(self._target * w.hz)) - w.step_count
        if n > 0:
            w.step(n)
