"""A scan against a known footprint: the pure geometry of where a probe line first touches a disk or a
(rotated) rectangle, and the :class:`~gws.planners.touch_observations.ScanResult` it gives, for tests and
benchmarks of the filter and the scan planner without a simulator."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from gws.planners.scan import EPS, ScanLine
from gws.planners.touch_observations import Point, ScanResult


@dataclass(frozen=True)
class Disk:
    """A circular object footprint."""

    center: Point
    radius: float


@dataclass(frozen=True)
class Rectangle:
    """A rectangular object footprint: centre, full size (x, y) in its own frame, yaw ``theta`` (rad)."""

    center: Point
    size: Point
    theta: float = 0.0


Footprint = Disk | Rectangle


def _segment_disk(o: npt.NDArray[np.float64], u: npt.NDArray[np.float64], length: float,
                  c: npt.NDArray[np.float64], rho: float) -> float | None:
    """First t in [0, length] where o + t u lies in the disk (c, rho), or None."""
    r = c - o
    along = float(r @ u)
    perp2 = float(r @ r) - along * along
    disc = rho * rho - perp2
    if disc < 0:
        return None
    hc = math.sqrt(disc)
    if along + hc < 0:
        return None
    t = max(along - hc, 0.0)
    return t if t <= length else None


def _segment_aabb(o: npt.NDArray[np.float64], u: npt.NDArray[np.float64], length: float,
                  half: npt.NDArray[np.float64]) -> float | None:
    """First t in [0, length] where o + t u lies in the box |x| <= half (centred at 0), or None."""
    t_lo, t_hi = 0.0, length
    for k in range(2):
        if abs(u[k]) < EPS:
            if abs(o[k]) > half[k]:
                return None
            continue
        t1, t2 = (-half[k] - o[k]) / u[k], (half[k] - o[k]) / u[k]
        t_lo, t_hi = max(t_lo, min(t1, t2)), min(t_hi, max(t1, t2))
        if t_lo > t_hi:
            return None
    return t_lo


def first_contact(
    start: Sequence[float], end: Sequence[float], footprint: Footprint, probe_radius: float = 0.0
) -> Point | None:
    """Where a probe of ``probe_radius`` moving from ``start`` to ``end`` first touches ``footprint``
    (its centre at that moment), or None if it never does. Exact: the footprint is grown by the probe
    radius (a disk, or a rounded rectangle) and intersected with the segment."""
    a = np.asarray(start, dtype=np.float64)
    b = np.asarray(end, dtype=np.float64)
    length = float(np.hypot(*(b - a)))
    u = (b - a) / length if length > EPS else np.array([1.0, 0.0])
    t: float | None
    if isinstance(footprint, Disk):
        t = _segment_disk(a, u, length, np.asarray(footprint.center, float), footprint.radius + probe_radius)
    elif isinstance(footprint, Rectangle):
        cth, sth = math.cos(footprint.theta), math.sin(footprint.theta)
        rot = np.array([[cth, sth], [-sth, cth]])  # world -> rectangle frame
        o = rot @ (a - np.asarray(footprint.center, float))
        v = rot @ u
        half = np.asarray(footprint.size, float) / 2
        r = probe_radius
        hits = [
            _segment_aabb(o, v, length, half + np.array([r, 0.0])),
            _segment_aabb(o, v, length, half + np.array([0.0, r])),
        ]
        if r > 0:
            for sx in (-1.0, 1.0):
                for sy in (-1.0, 1.0):
                    hits.append(_segment_disk(o, v, length, half * np.array([sx, sy]), r))
        found = [h for h in hits if h is not None]
        t = min(found) if found else None
    else:
        raise TypeError(f"unknown footprint {footprint!r}")
    if t is None:
        return None
    p = a + t * u
    return (float(p[0]), float(p[1]))


def simulate_scan(
    line: ScanLine,
    footprint: Footprint,
    probe_radius: float = 0.0,
    *,
    contact_noise: float = 0.0,
    rng: np.random.Generator | None = None,
) -> ScanResult:
    """The :class:`ScanResult` of ``line`` against a known footprint; ``contact_noise`` (m, std) jitters
    the contact point along the line (sensor lag, a small push)."""
    c = first_contact(line.start, line.end, footprint, probe_radius)
    if c is not None and contact_noise > 0:
        g = rng if rng is not None else np.random.default_rng()
        ux, uy = line.direction
        e = float(g.normal(0.0, contact_noise))
        c = (c[0] + e * ux, c[1] + e * uy)
    return line.result(c)
