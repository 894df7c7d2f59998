"""What one line scan observes, the particle filter's observation: :class:`ScanResult`.

A scan is the probe's commanded path in the scan plane and where, if anywhere, a sensor of the hand stopped
it on contact (or that the descent to its start was blocked). The filter and every measurement model
(:mod:`gws.planners.measurement`) read it; the scan planner and the Scan behaviour make it. Depends on numpy
only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

Point = tuple[float, float]

_EPS = 1e-9


def as_point(p: Sequence[float] | npt.ArrayLike, name: str) -> Point:
    """``p`` as a finite (x, y) pair of floats; a ValueError naming ``name`` otherwise."""
    a = np.asarray(p, dtype=np.float64).reshape(-1)
    if a.shape != (2,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a finite (x, y) pair, got {p!r}")
    return (float(a[0]), float(a[1]))


@dataclass(frozen=True)
class ScanResult:
    """One executed line scan in the scan plane (metres, world frame).

    ``start`` and ``end`` are the commanded probe path; ``contact`` is where the probe stopped because the
    fingertip force exceeded the threshold, or None when it reached ``end`` without contact (a free scan).
    ``finger`` is the sensor that felt the contact, an index into
    :attr:`~gws.planners.measurement.disk.DiskModel.sensors` (0 = the probe tip; ``contact`` is then that
    sensor's position at the stop). The occupancy model ignores it.
    """

    start: Point
    end: Point
    contact: Point | None = None
    finger: int = 0
    blocked: bool = False
    """The descent to ``start`` met something (the hand's footprint there is over the object): nothing was
    swept; ``end`` gives the line's direction. The geometric models weigh it
    (:attr:`~gws.planners.measurement.disk.DiskModel.footprint`)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", as_point(self.start, "start"))
        object.__setattr__(self, "end", as_point(self.end, "end"))
        if self.contact is not None:
            object.__setattr__(self, "contact", as_point(self.contact, "contact"))

    @property
    def hit(self) -> bool:
        """True when the probe stopped on contact."""
        return self.contact is not None

    @property
    def direction(self) -> Point:
        """Unit vector from start to end ((1, 0) for a zero-length path)."""
        dx, dy = self.end[0] - self.start[0], self.end[1] - self.start[1]
        n = float(np.hypot(dx, dy))
        if n < _EPS:
            return (1.0, 0.0)
        return (dx / n, dy / n)

    @property
    def free_end(self) -> Point:
        """Where the contact-free swept part of the path ends: the contact point, or ``end``."""
        return self.contact if self.contact is not None else self.end

    @property
    def swept_length(self) -> float:
        """Length of the contact-free part of the path, measured along the scan direction."""
        ux, uy = self.direction
        fx, fy = self.free_end
        return max(0.0, (fx - self.start[0]) * ux + (fy - self.start[1]) * uy)


Scan = ScanResult
"""Alias: a scan is recorded by its result."""
