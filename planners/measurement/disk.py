"""Beyond the paper: the geometric measurement model of object disks, :class:`DiskModel`, felt by the
hand's sensors (:class:`Sensor`).

Its rules for a scan (a contact sensor's first touch against the felt one, every other sensor's touch before
the stop a miss, pushes, the blocked descent, the walls) hold for any shape a sensor's line can enter; the
disk gives the touches of a radius, the :class:`~gws.planners.measurement.ellipse.EllipseModel` (a subclass)
those of an ellipse, through the hooks at the end of the class. Vectorised numpy in float32; depends on
numpy only.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from gws.planners.measurement.geometry import footprint_overlap, line_frame, line_length, lines_frame
from gws.planners.measurement.model import Injection, ShapeState
from gws.planners.particles import reflect_into_box, systematic_resample
from gws.planners.touch_observations import ScanResult

FloatArray = npt.NDArray[np.float32]


@dataclass(frozen=True)
class Sensor:
    """A sensing point of the hand during a scan, relative to the probe tip: ``back`` metres behind it
    along the scan, ``side`` metres to the left of the line, touching with a ``radius`` (m) of its own."""

    back: float = 0.0
    side: float = 0.0
    radius: float = 0.008


SensorTouch = Callable[[Sensor, FloatArray, FloatArray], tuple[FloatArray, FloatArray]]
"""For one sensor, the particles' centres passed at progress ``centre`` (n,) and lateral offset ``d`` (n,)
from its line: whether it touches each object (n,) bool, and the progress of the first touch (n,)."""


@dataclass(frozen=True)
class DiskModel:
    """Beyond the paper: a geometric measurement model. Each particle is an object *disk*: its centre
    (x, y) and a radius r, drawn uniform over ``radius_range`` at first and carried through resampling
    (the motion model jitters r by ``radius_sigma``). For a scan, each sensor of the hand (``sensors``:
    the probe tip first, then e.g. the pads that sweep beside it) moves along its own line, parallel to
    the probe's; the disk predicts at which progress along the scan each sensor would first touch it
    (where the line enters the disk grown by the sensor's radius), or never.

    * A contact felt by sensor f at progress T: a particle whose f touches within ``contact_sigma`` of T
      weighs exp(-d^2 / 2 sigma^2), at least ``stray_weight`` (a touch the disk does not explain: another
      shape, a pushed object); each other sensor the disk makes touch earlier (by more than ``lead``)
      multiplies it by ``miss_weight``.
    * A free scan (or the free part up to where the arm stopped short): each sensor the disk makes touch
      within the swept part multiplies by ``miss_weight`` (a light object can slide away unfelt).

    Unlike the occupancy model the contact is the object's *surface*: with contacts from several lines
    and both directions the disk's radius is found with its centre, where a fixed offset would put every
    centre 3 cm past its contact whatever the object's size (a 10 x 7 cm slab touched at its corners).

    Its shape state (:data:`~gws.planners.measurement.model.ShapeState`) is ``(r,)``.
    """

    sensors: tuple[Sensor, ...] = (Sensor(),)
    radius_range: tuple[float, float] = (0.01, 0.07)
    radius_sigma: float = 0.002
    contact_sigma: float = 0.006
    miss_weight: float = 0.1
    stray_weight: float = 1.0 / 30.0
    lead: float = 0.01
    inject: float = 0.3
    """Sensor resetting: when the belief explains a contact poorly (the mean factor of the particles, i.e.
    the observation's likelihood under the belief relative to a perfect match, is below ``inject_below``),
    this fraction of the particles is drawn anew from the contact alone (disks that this sensor touches
    there); the object moved unfelt, e.g. a light one pushed along a free scan. 0 = never."""
    inject_below: float = 0.2
    push_weight: float = 0.0
    """Pushes in the motion model: an object that a sensor would have met before the scan stopped (a miss
    under the rules above) may instead have been pushed ahead of that sensor, unfelt, to where the scan
    stopped (a light object slides on less than the touch thresholds). Such a particle moves along the scan
    with the sensor to the stop (to the contact, when the same sensor felt it; to the end of a free line)
    and weighs ``push_weight``, the prior odds of an unfelt push, instead of the miss. 0 = no pushes."""
    footprint: tuple[float, float] = (0.0, 0.0)
    """The hand's footprint over a line's start, for a blocked descent (:attr:`ScanResult.blocked`): it
    reaches ``rear`` metres back from the probe tip along the line and ``half_width`` to each side. A blocked
    descent weighs the objects that do not reach under it by ``miss_weight``; (0, 0): the probe tip alone."""

    def __post_init__(self) -> None:
        if not (0 <= self.inject < 1 and 0 <= self.inject_below <= 1):
            raise ValueError("inject must be in [0, 1), inject_below in [0, 1]")
        lo, hi = self.radius_range
        if not 0 < lo <= hi:
            raise ValueError(f"radius_range must be 0 < lo <= hi, got {self.radius_range!r}")
        if not self.sensors:
            raise ValueError("DiskModel needs at least one sensor")
        if not (self.contact_sigma > 0 and 0 < self.miss_weight <= 1 and 0 < self.stray_weight <= 1):
            raise ValueError("contact_sigma must be > 0, miss_weight and stray_weight in (0, 1]")
        if self.radius_sigma < 0 or self.lead < 0:
            raise ValueError("radius_sigma and lead must be >= 0")
        if not 0 <= self.push_weight <= 1:
            raise ValueError(f"push_weight must be in [0, 1], got {self.push_weight}")
        if min(self.footprint) < 0:
            raise ValueError(f"footprint must be (rear, half_width) >= 0, got {self.footprint!r}")

    # ------------------------------------------------- the filter's interface (model.TouchModel)
    def prior(self, n: int, rng: np.random.Generator) -> ShapeState:
        """Radii uniform over ``radius_range``: one float32 draw per particle."""
        lo, hi = self.radius_range
        return ((np.float32(lo) + rng.random(n, dtype=np.float32) * np.float32(hi - lo)).astype(np.float32),)

    def jitter(self, state: ShapeState, rng: np.random.Generator) -> ShapeState:
        """The radii jittered by ``radius_sigma`` (one normal draw per particle unless 0), reflected into
        ``radius_range``."""
        r = state[0]
        if self.radius_sigma > 0:
            r = r + np.float32(self.radius_sigma) * rng.standard_normal(r.shape[0], dtype=np.float32)
            lo, hi = self.radius_range
            r = reflect_into_box(r[:, None], np.array([lo], np.float32), np.array([hi], np.float32))[:, 0]
        return (r, *state[1:])

    def measure(self, xy: FloatArray, state: ShapeState, scan: ScanResult, lo: FloatArray, hi: FloatArray,
                ) -> tuple[FloatArray, FloatArray | None]:
        """The rules of the class doc (:func:`touch_factors`) or, for a blocked descent, the footprint's;
        then the walls: a shape through one (by more than 5 mm) is unlikely. Pushed particles move along the
        scan, a wall stopping them. No draws."""
        moved = None
        if scan.blocked:
            a, b, yaw = self._outline(state)
            under = footprint_overlap(xy[0], xy[1], a, b, yaw, scan.start, scan.direction,
                                      self.footprint[0], self.footprint[1], grow=self.sensors[0].radius)
            factor = np.where(under, np.float32(1.0), np.float32(self.miss_weight)).astype(np.float32)
        else:
            factor, shift = touch_factors(xy.T, scan, self, self._touch(state, scan))
            if shift is not None and shift.any():
                u = np.asarray(scan.direction, np.float32)[:, None]
                moved = np.clip(xy + u * shift, lo[:, None], hi[:, None])  # a wall stops it
        # the object stands inside the box: a shape through a wall (by more than 5 mm) is unlikely
        half = self._half_extents(state)
        at = xy if moved is None else moved
        tol = np.float32(0.005)
        out = ((at - half < lo[:, None] - tol) | (at + half > hi[:, None] + tol)).any(axis=0)
        factor[out] *= np.float32(self.miss_weight)
        return factor, moved

    def sensor_reset(self, scan: ScanResult, prior: FloatArray, factor: FloatArray, lo: FloatArray,
                     hi: FloatArray, rng: np.random.Generator) -> Injection | None:
        """Sensor resetting (``inject``): after a contact the belief explains by less than ``inject_below``,
        a share ``inject`` of the mass goes to shapes drawn from the contact alone: 4k candidates that the
        contact sensor touches there (:meth:`_touching`'s draws), then k of them by how well they explain
        the whole scan (one systematic resample's draw)."""
        if scan.contact is None or not self.inject > 0:
            return None
        explained = float(np.dot(prior.astype(np.float64), factor))
        if not explained < self.inject_below:
            return None
        k = max(1, int(round(self.inject * prior.shape[0])))
        xy, state = self._touching(scan, 4 * k, rng)
        np.clip(xy, lo, hi, out=xy)
        # of those, k drawn by how well they explain the whole scan (no other sensor touching them first)
        pick = systematic_resample(touch_likelihood(xy, scan, self, self._touch(state, scan)), rng, k)
        return Injection(self.inject, xy[pick], tuple(v[pick] for v in state))

    def predicted_touches(self, particles: FloatArray, state: ShapeState, starts: FloatArray, ends: FloatArray,
                          ) -> tuple[npt.NDArray[np.int8], FloatArray]:
        """What each particle's object would make each candidate line report, by the model's own geometry:
        for particles (n, 2) with their shapes and lines ``starts`` / ``ends`` (C, 2), the first sensor of
        ``sensors`` to touch the object before the line's end, (n, C) int8 (-1: the line is free;
        ``len(sensors)``: the descent at the start is blocked, with a ``footprint``), and the probe's travel
        along the line at that touch, (n, C) float32 (inf where free). The planner's predictive model
        (:class:`~gws.planners.scan.ScanPlanner`)."""
        length, u, along, left = lines_frame(particles, starts, ends)
        column = tuple(v[:, None] for v in state)
        touch = self._lines_touch(column, u)
        first = np.full(along.shape, np.inf, np.float32)
        sensor = np.full(along.shape, -1, np.int8)
        for g, s in enumerate(self.sensors):
            meets, t = touch(s, along + np.float32(s.back), left - np.float32(s.side))
            better = meets & (t <= length[None, :]) & (t < first)
            first = np.where(better, t, first)
            sensor[better] = g
        rear, half_width = self.footprint
        if rear > 0:  # the descent at the start meets the object: that line is blocked, its own outcome
            a, b, yaw = self._outline(column)
            under = footprint_overlap(particles[:, 0:1], particles[:, 1:2], a, b, yaw,
                                      (starts[None, :, 0], starts[None, :, 1]), (u[None, :, 0], u[None, :, 1]),
                                      rear, half_width, grow=self.sensors[0].radius)
            sensor[under] = len(self.sensors)
            first[under] = 0.0
        return sensor, first

    def radii(self, state: ShapeState) -> FloatArray | None:
        """The disks' radii."""
        return state[0]

    def ellipses(self, state: ShapeState) -> tuple[FloatArray, FloatArray, FloatArray] | None:
        """None: a disk has no yaw to report."""
        return None

    # ------------------------------------------------- the shape's hooks (the EllipseModel overrides them)
    def _touch(self, state: ShapeState, scan: ScanResult) -> SensorTouch:
        """The :data:`SensorTouch` of the particles' shapes along ``scan``."""
        return _disk_touch(state[0])

    def _lines_touch(self, state: ShapeState, u: FloatArray) -> SensorTouch:
        """The :data:`SensorTouch` of shapes (n, 1) each along lines of directions ``u`` (C, 2), (n, C)."""
        return _disk_touch(state[0])

    def _outline(self, state: ShapeState) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The shapes as ellipses (a, b, yaw) for the footprint's geometry: a disk is (r, r, 0)."""
        return state[0], state[0], np.float32(0.0)

    def _half_extents(self, state: ShapeState) -> FloatArray:
        """The shapes' half-widths along x and y, (2, n) or (n,) for both."""
        return state[0]

    def _touching(self, scan: ScanResult, n: int, rng: np.random.Generator) -> tuple[FloatArray, ShapeState]:
        """``n`` shapes (centres (n, 2), state) that the scan's contact sensor touches where it stopped."""
        xy, r = disks_touching(scan, self, n, rng)
        return xy, (r,)


def touch_likelihood(particles: FloatArray, scan: ScanResult, model: DiskModel, touch: SensorTouch) -> FloatArray:
    """The rules of the geometric models (:class:`DiskModel`) for ``scan``, the shape given by ``touch``: the
    contact sensor's first touch against the felt one, every other sensor's touch before the stop a miss."""
    return touch_factors(particles, scan, model, touch)[0]


def touch_factors(particles: FloatArray, scan: ScanResult, model: DiskModel, touch: SensorTouch,
                  ) -> tuple[FloatArray, FloatArray | None]:
    """:func:`touch_likelihood`'s factors (n,), and with ``model.push_weight`` the pushes: how far along the
    scan each particle's object was pushed (n,), or None without pushes."""
    if not 0 <= scan.finger < len(model.sensors):
        raise ValueError(f"scan.finger {scan.finger} is not a sensor of the model ({len(model.sensors)} sensors)")
    ax, ay = scan.start
    ux, uy = scan.direction
    along, left = line_frame(particles, scan)
    if scan.contact is None:
        t_stop = line_length(scan)
    else:
        f = model.sensors[scan.finger]
        t_stop = (scan.contact[0] - ax) * ux + (scan.contact[1] - ay) * uy + f.back
    n = particles.shape[0]
    factor = np.ones(n, np.float32)
    miss, lead = np.float32(model.miss_weight), np.float32(model.lead)
    pushes = model.push_weight > 0
    first = np.full(n, np.inf, np.float32)  # the earliest touch of any sensor, and which
    first_g = np.full(n, -1, np.int8)
    for g, sensor in enumerate(model.sensors):
        # progress at which this sensor passes each centre, and its line's offset from it
        touches, t_touch = touch(sensor, along + np.float32(sensor.back), left - np.float32(sensor.side))
        if scan.contact is not None and g == scan.finger:
            z = (t_touch - np.float32(t_stop)) / np.float32(model.contact_sigma)
            match = np.where(touches, np.exp(np.float32(-0.5) * z * z), np.float32(0.0))
            factor *= np.maximum(match, np.float32(model.stray_weight))
        else:
            factor[touches & (t_touch < np.float32(t_stop) - lead)] *= miss
        if pushes:
            earlier = touches & (t_touch < first)
            first = np.where(earlier, t_touch, first)
            first_g[earlier] = g
    if not pushes:
        return factor, None
    # an object met before the stop may have been pushed there, unfelt, by the sensor that met it first
    pushed = first < np.float32(t_stop) - lead
    if scan.contact is not None:
        pushed &= first_g == scan.finger
    shift = np.where(pushed, np.float32(t_stop) - first, np.float32(0.0)).astype(np.float32)
    factor = np.where(pushed, np.maximum(factor, np.float32(model.push_weight)), factor).astype(np.float32)
    return factor, shift


def disk_likelihood(particles: FloatArray, radii: FloatArray, scan: ScanResult, model: DiskModel) -> FloatArray:
    """Per-particle weight factors (n,) float32 of the :class:`DiskModel` for ``scan``."""
    return touch_likelihood(particles, scan, model, _disk_touch(radii))


def _disk_touch(radii: FloatArray) -> SensorTouch:
    """The :data:`SensorTouch` of object disks of ``radii`` (any shape that broadcasts with the centres)."""

    def touch(sensor: Sensor, centre: FloatArray, d: FloatArray) -> tuple[FloatArray, FloatArray]:
        grown = radii + np.float32(sensor.radius)
        chord2 = grown * grown - d * d
        half = np.sqrt(np.maximum(chord2, np.float32(0.0)))
        touches = (chord2 > 0) & (centre + half > 0)  # the line meets the disk, not all behind the start
        return touches, np.maximum(centre - half, np.float32(0.0))

    return touch


def disks_touching(scan: ScanResult, model: DiskModel, n: int,
                   rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
    """``n`` object disks (centres (n, 2), radii (n,)) that the scan's contact sensor touches exactly where
    it stopped: radius from the model's range, the touch anywhere across the disk's leading edge (the
    centre lies sqrt(R^2 - d^2) ahead of the contact and d to its side, R = radius + the sensor's)."""
    assert scan.contact is not None
    f = model.sensors[scan.finger]
    lo, hi = model.radius_range
    r = (lo + rng.random(n) * (hi - lo)).astype(np.float32)
    grown = r + f.radius
    d = (rng.random(n) * 2.0 - 1.0) * grown
    ahead = np.sqrt(np.maximum(grown * grown - d * d, 0.0))
    ux, uy = scan.direction
    cx = scan.contact[0] + ahead * ux - d * uy
    cy = scan.contact[1] + ahead * uy + d * ux
    return np.stack([cx, cy], axis=1).astype(np.float32), r
