"""Touch-localization particle filter over the object's (x, y) position in the packaging box.

The paper's recursive Bayes filter (Murali et al. 2018, section III-A, Algorithm 1): the belief over the
object position is a particle set, uniform over the workspace at first; every line scan moves the
particles by a Gaussian motion model, weights them by an occupancy measurement model and resamples them
(systematic resampling). The estimate is the mean of the resampled set.

Measurement model (occupancy), per scan:

* particles within ``free_radius`` of the contact-free, swept part of the probe path are multiplied by
  ``free_weight`` (< 1). A scan that ended without contact sweeps its whole path (a capsule around the
  segment). A scan that stopped on contact sweeps the band from the start up to the contact point, *not*
  the half disc beyond it: that is where the object is;
* particles within ``contact_radius`` of the contact point are multiplied by ``contact_weight`` (> 1);
  this wins over the free band where the two overlap;
* all other particles keep their weight.

Beyond the paper (:class:`MeasurementModel`): ``contact_offset`` centres the up-weighted disc that far
along the scan direction past the contact point (a particle stands for the object's *centre*, while the
probe stops on its *surface*), and the default contact factor is x30 rather than x3. With a single
object, a contact is evidence against every place other than the contact, including the unswept shadow
behind it; with x3 that shadow keeps most of the mass (tests/test_particle_filter.py compares the paper's
values with the defaults on synthetic objects). ``MeasurementModel.paper()`` restores the paper's values.

Everything is vectorised numpy in float32 (docs/localization.md#implementation: float32 and
``rng.standard_normal(dtype=np.float32)`` keep a 5,000-particle update well under a millisecond).
Depends on numpy only.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from gws.planners.particles import reflect_into_box, systematic_resample
from gws.planners.touch_observations import Point, ScanResult, as_point

FloatArray = npt.NDArray[np.float32]

_EPS = 1e-9


@dataclass(frozen=True)
class BeliefSnapshot:
    """A copy of the belief, cheap to record: particles (n, 2) and weights (n,) in float32, the estimate
    (mean), the per-axis standard deviation, the scalar spread (RMS radius, metres), the effective sample
    size and the number of scans folded in so far."""

    particles: FloatArray
    weights: FloatArray
    estimate: Point
    std: Point
    spread: float
    ess: float
    n_scans: int
    radii: FloatArray | None = None
    """(n,) float32 object radius per particle, with the :class:`DiskModel`; None otherwise."""

    def as_dict(self) -> dict[str, Any]:
        """Plain arrays and numbers, e.g. for an HDF5 group or ``np.savez``."""
        return {
            "particles": self.particles,
            "weights": self.weights,
            "estimate": np.asarray(self.estimate, dtype=np.float64),
            "std": np.asarray(self.std, dtype=np.float64),
            "spread": self.spread,
            "ess": self.ess,
            "n_scans": self.n_scans,
        }


@dataclass(frozen=True)
class MeasurementModel:
    """The occupancy measurement model's knobs (see the module doc). Lengths in metres.

    The defaults are ours, tuned on synthetic scans of 2-4.5 cm objects (``tests/test_particle_filter``):
    the paper's x3 contact factor leaves most of the mass in the unswept "shadow" behind a contact after
    8 scans, so we up-weight x30 and centre the disc 3 cm past the contact.
    :meth:`paper` gives the paper's values (2.5 cm radii, no offset) with the factors of
    docs/localization.md#the-occupancy-model.
    """

    free_radius: float = 0.025
    """Particles closer than this to the contact-free swept path are down-weighted."""
    contact_radius: float = 0.03
    """Particles closer than this to the (offset) contact point are up-weighted."""
    free_weight: float = 0.1
    """Factor on the free band (< 1)."""
    contact_weight: float = 30.0
    """Factor on the contact disc (> 1); with one object it is also the odds against everywhere else."""
    contact_offset: float = 0.03
    """How far past the contact, along the scan direction, the disc is centred (about object radius
    plus probe radius: a particle is the object's centre, the probe stops on its surface)."""

    def __post_init__(self) -> None:
        if self.free_radius < 0 or self.contact_radius < 0:
            raise ValueError("free_radius and contact_radius must be >= 0")
        if not (self.free_weight > 0 and self.contact_weight > 0):
            raise ValueError("free_weight and contact_weight must be > 0")

    @classmethod
    def paper(cls) -> MeasurementModel:
        """Murali et al. 2018: 2.5 cm vicinity of the free path and of the contact point, x0.1 / x3."""
        return cls(free_radius=0.025, contact_radius=0.025, free_weight=0.1, contact_weight=3.0,
                   contact_offset=0.0)


def _line_frame(particles: FloatArray, scan: ScanResult) -> tuple[FloatArray, FloatArray]:
    """Particles (n, 2) in the scan's frame: the distance along it from its start, and to its left."""
    ux, uy = (np.float32(v) for v in scan.direction)
    px = particles[:, 0] - np.float32(scan.start[0])
    py = particles[:, 1] - np.float32(scan.start[1])
    return px * ux + py * uy, py * ux - px * uy


def _line_length(scan: ScanResult) -> float:
    return float(np.hypot(scan.end[0] - scan.start[0], scan.end[1] - scan.start[1]))


def measurement_likelihood(
    particles: FloatArray, scan: ScanResult, model: MeasurementModel | None = None
) -> FloatArray:
    """Per-particle weight factors (n,) float32 of the occupancy measurement model (see module doc)."""
    m = model if model is not None else MeasurementModel()
    p = particles
    ux, uy = scan.direction
    along, left = _line_frame(p, scan)
    perp = -left
    t_end = scan.swept_length if scan.contact is not None else _line_length(scan)
    overshoot = along - np.clip(along, np.float32(0.0), np.float32(t_end))
    free = overshoot * overshoot + perp * perp < np.float32(m.free_radius * m.free_radius)
    if scan.contact is not None:
        # the band stops at the contact: the half disc beyond it is where the object is
        free &= along <= np.float32(t_end)
    factor = np.where(free, np.float32(m.free_weight), np.float32(1.0))
    if scan.contact is not None:
        cx = scan.contact[0] + m.contact_offset * ux
        cy = scan.contact[1] + m.contact_offset * uy
        dx = p[:, 0] - np.float32(cx)
        dy = p[:, 1] - np.float32(cy)
        near = dx * dx + dy * dy < np.float32(m.contact_radius * m.contact_radius)
        factor[near] = np.float32(m.contact_weight)
    return factor


@dataclass(frozen=True)
class Sensor:
    """A sensing point of the hand during a scan, relative to the probe tip: ``back`` metres behind it
    along the scan, ``side`` metres to the left of the line, touching with a ``radius`` (m) of its own."""

    back: float = 0.0
    side: float = 0.0
    radius: float = 0.008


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


SensorTouch = Callable[[Sensor, FloatArray, FloatArray], tuple[FloatArray, FloatArray]]
"""For one sensor, the particles' centres passed at progress ``centre`` (n,) and lateral offset ``d`` (n,)
from its line: whether it touches each object (n,) bool, and the progress of the first touch (n,)."""


def _touch_likelihood(particles: FloatArray, scan: ScanResult, model: DiskModel, touch: SensorTouch) -> FloatArray:
    """The rules of the geometric models (:class:`DiskModel`) for ``scan``, the shape given by ``touch``: the
    contact sensor's first touch against the felt one, every other sensor's touch before the stop a miss."""
    return _touch_factors(particles, scan, model, touch)[0]


def _touch_factors(particles: FloatArray, scan: ScanResult, model: DiskModel, touch: SensorTouch,
                   ) -> tuple[FloatArray, FloatArray | None]:
    """:func:`_touch_likelihood`'s factors (n,), and with ``model.push_weight`` the pushes: how far along the
    scan each particle's object was pushed (n,), or None without pushes."""
    if not 0 <= scan.finger < len(model.sensors):
        raise ValueError(f"scan.finger {scan.finger} is not a sensor of the model ({len(model.sensors)} sensors)")
    ax, ay = scan.start
    ux, uy = scan.direction
    along, left = _line_frame(particles, scan)
    if scan.contact is None:
        t_stop = _line_length(scan)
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
    return _touch_likelihood(particles, scan, model, _disk_touch(radii))


def _disk_touch(radii: FloatArray) -> SensorTouch:
    """The :data:`SensorTouch` of object disks of ``radii``."""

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


@dataclass(frozen=True)
class EllipseModel(DiskModel):
    """Beyond the disk: each particle is an object *ellipse* (issue 16): centre (x, y), semi-major axis a
    (drawn over ``radius_range``, jittered by ``radius_sigma`` as the disk's radius), aspect k = b / a over
    ``aspect_range`` (jittered by ``aspect_sigma``) and yaw (any, jittered by ``yaw_sigma``). A sensor of
    radius rho touches the ellipse grown to semi-axes (a + rho, b + rho) (the exact grown shape is a
    rounded one; the grown ellipse is within rho (1 - 1/sqrt 2) of it). With k = 1 it is the disk model,
    number for number; a bar touched from two sides and along its length is found with its yaw and extent.
    The weights are the disk model's (``contact_sigma``, ``miss_weight``, ``stray_weight``, ``lead``)."""

    aspect_range: tuple[float, float] = (0.2, 1.0)
    aspect_sigma: float = 0.03
    yaw_sigma: float = 0.05

    def __post_init__(self) -> None:
        super().__post_init__()
        lo, hi = self.aspect_range
        if not 0 < lo <= hi <= 1:
            raise ValueError(f"aspect_range must be 0 < lo <= hi <= 1, got {self.aspect_range!r}")
        if self.aspect_sigma < 0 or self.yaw_sigma < 0:
            raise ValueError("aspect_sigma and yaw_sigma must be >= 0")


def _ellipse_terms(a: FloatArray, b: FloatArray, c: FloatArray, sn: FloatArray) -> tuple[FloatArray, ...]:
    """The per-ellipse terms of :func:`_ellipse_entry` that do not depend on the line's offset: for semi-axes
    (a, b) whose major axis is at an angle with cosine ``c`` and sine ``sn`` to the line (computed once where
    several sizes share the angle), the cos and sin, 1/b² − 1/a², the quadratic's coefficient of the
    progress² and that of the offset²."""
    ia2, ib2 = np.float32(1.0) / (a * a), np.float32(1.0) / (b * b)
    return c, sn, ib2 - ia2, c * c * ia2 + sn * sn * ib2, sn * sn * ia2 + c * c * ib2


def _ellipse_entry(centre: FloatArray, d: FloatArray, terms: tuple[FloatArray, ...],
                   ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Where a sensor moving along its line meets ellipses: the line passes at lateral offset ``-d`` from
    each centre, which it passes at progress ``centre``; ``terms`` are :func:`_ellipse_terms` of the ellipses
    (semi-axes, and the major axis' angle to the line). Returns (meets, entry progress, exit progress);
    entry/exit are meaningless where not meets."""
    c, sn, diff, alpha, off2 = terms
    beta = d * c * sn * diff
    gamma = d * d * off2 - np.float32(1.0)
    disc = beta * beta - alpha * gamma
    root = np.sqrt(np.maximum(disc, np.float32(0.0)))
    return disc > 0, centre + (-beta - root) / alpha, centre + (-beta + root) / alpha


def ellipse_likelihood(particles: FloatArray, a: FloatArray, k: FloatArray, yaw: FloatArray, scan: ScanResult,
                       model: EllipseModel) -> FloatArray:
    """Per-particle weight factors (n,) float32 of the :class:`EllipseModel` for ``scan`` (the disk model's
    rules, with each sensor's touch where its line enters the grown ellipse)."""
    return _touch_likelihood(particles, scan, model, _ellipse_touch(a, k, yaw, scan))


def _ellipse_touch(a: FloatArray, k: FloatArray, yaw: FloatArray, scan: ScanResult) -> SensorTouch:
    """The :data:`SensorTouch` of object ellipses (a, k, yaw) along ``scan``."""
    ux, uy = scan.direction
    phi = (yaw - np.float32(math.atan2(uy, ux))).astype(np.float32)
    b = a * k
    trig = (np.cos(phi), np.sin(phi))
    terms: dict[float, tuple[FloatArray, ...]] = {}  # per sensor radius: the sensors share the angles, B and C all

    def touch(sensor: Sensor, centre: FloatArray, d: FloatArray) -> tuple[FloatArray, FloatArray]:
        rho = np.float32(sensor.radius)
        if sensor.radius not in terms:
            terms[sensor.radius] = _ellipse_terms(a + rho, b + rho, *trig)
        meets, t_in, t_out = _ellipse_entry(centre, d, terms[sensor.radius])
        return meets & (t_out > 0), np.maximum(t_in, np.float32(0.0))

    return touch


def ellipse_half_extents(a: FloatArray, b: FloatArray, yaw: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The half-widths along x and y of ellipses with semi-axes (a, b) at ``yaw``."""
    c, sn = np.cos(yaw), np.sin(yaw)
    return np.sqrt((a * c) ** 2 + (b * sn) ** 2), np.sqrt((a * sn) ** 2 + (b * c) ** 2)


def ellipses_touching(scan: ScanResult, model: EllipseModel, n: int, rng: np.random.Generator,
                      ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``n`` object ellipses (centres (n, 2), a, k, yaw) that the scan's contact sensor touches exactly where
    it stopped: a shape drawn from the model's ranges, the touch anywhere across its leading edge."""
    assert scan.contact is not None
    f = model.sensors[scan.finger]
    lo, hi = model.radius_range
    klo, khi = model.aspect_range
    a = (lo + rng.random(n) * (hi - lo)).astype(np.float32)
    k = (klo + rng.random(n) * (khi - klo)).astype(np.float32)
    yaw = (rng.random(n) * np.pi - np.pi / 2).astype(np.float32)
    ux, uy = scan.direction
    phi = (yaw - np.float32(math.atan2(uy, ux))).astype(np.float32)
    big, small = a + np.float32(f.radius), a * k + np.float32(f.radius)
    c, sn = np.cos(phi), np.sin(phi)
    width = np.sqrt((big * sn) ** 2 + (small * c) ** 2)  # half-width across the line
    d = ((rng.random(n) * 2.0 - 1.0) * width * 0.999).astype(np.float32)
    _, t_in, _ = _ellipse_entry(np.zeros(n, np.float32), d, _ellipse_terms(big, small, c, sn))
    ahead = -t_in  # the centre lies this far past the contact along the line, d to its side
    cx = scan.contact[0] + ahead * ux - d * uy
    cy = scan.contact[1] + ahead * uy + d * ux
    return np.stack([cx, cy], axis=1).astype(np.float32), a, k, yaw


def footprint_overlap(cx: FloatArray, cy: FloatArray, a: FloatArray, b: FloatArray, yaw: FloatArray | float,
                      start: tuple[FloatArray | float, FloatArray | float],
                      u: tuple[FloatArray | float, FloatArray | float],
                      rear: float, half_width: float, grow: float = 0.0) -> npt.NDArray[np.bool_]:
    """Whether ellipses (centres, semi-axes a >= b, yaw; broadcastable arrays) reach under the hand's
    footprint at a line's start: the rectangle from the probe tip at ``start`` back ``rear`` along the
    line's direction ``u`` and ``half_width`` to each side, grown by ``grow``. Exact: in the ellipse's frame,
    scaled to the unit circle, the rectangle is a parallelogram, which overlaps it when it holds the origin or
    passes within 1 of it."""
    sx, sy = start
    ux, uy = u
    c, sn = np.cos(yaw), np.sin(yaw)
    ia, ib = np.float32(1.0) / a, np.float32(1.0) / b
    h, r = half_width + grow, rear + grow
    qs = []
    for back, side in ((grow, -h), (grow, h), (-r, h), (-r, -h)):  # corners, going round
        dx = sx + back * ux - side * uy - cx
        dy = sy + back * uy + side * ux - cy
        qs.append(((dx * c + dy * sn) * ia, (dy * c - dx * sn) * ib))
    inside_pos = np.ones(np.broadcast(cx, sx, a).shape, bool)
    inside_neg = inside_pos.copy()
    near = np.zeros_like(inside_pos)
    for k in range(4):
        (px, py), (qx, qy) = qs[k], qs[(k + 1) % 4]
        ex, ey = qx - px, qy - py
        cross = ex * -py - ey * -px  # which side of the edge the origin is on
        inside_pos &= cross >= 0
        inside_neg &= cross <= 0
        t = np.clip(-(px * ex + py * ey) / np.maximum(ex * ex + ey * ey, np.float32(1e-12)), 0.0, 1.0)
        near |= (px + t * ex) ** 2 + (py + t * ey) ** 2 <= 1.0
    return near | inside_pos | inside_neg


def lines_frame(particles: FloatArray, starts: FloatArray, ends: FloatArray,
                ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Particles (n, 2) in the frames of lines ``starts`` / ``ends`` (C, 2): each line's length (C,) and
    direction (C, 2), and each particle's progress along each line from its start and offset to its left,
    (n, C) each; float32 for float32 input. The predictive models' common geometry (:func:`predicted_touches`,
    :func:`gws.planners.scan.predicted_first_contact`)."""
    d = (ends - starts).astype(np.float32)
    length = np.sqrt((d * d).sum(axis=1))
    u = d / np.maximum(length, np.float32(_EPS))[:, None]
    rx = particles[:, 0:1] - starts[None, :, 0]  # (n, C)
    ry = particles[:, 1:2] - starts[None, :, 1]
    return length, u, rx * u[None, :, 0] + ry * u[None, :, 1], ry * u[None, :, 0] - rx * u[None, :, 1]


def predicted_touches(model: DiskModel, particles: FloatArray, shape: tuple[FloatArray, ...], starts: FloatArray,
                      ends: FloatArray) -> tuple[npt.NDArray[np.int8], FloatArray]:
    """What each particle's object would make each candidate line report, by the model's own geometry:
    for particles (n, 2) with their ``shape`` (the disk radii ``(r,)``, or the ellipses' ``(a, k, yaw)``)
    and lines ``starts`` / ``ends`` (C, 2), the first sensor of ``model.sensors`` to touch the object before
    the line's end, (n, C) int8 (-1: the line is free; ``len(model.sensors)``: the descent at the start is
    blocked, with a ``footprint``), and the probe's travel along the line at that touch, (n, C) float32 (inf
    where free). The planner's predictive model (:class:`~gws.planners.scan.ScanPlanner`)."""
    length, u, along, left = lines_frame(particles, starts, ends)
    if isinstance(model, EllipseModel):
        a, k, yaw = (v[:, None] for v in shape)
        b = a * k
        phi = (yaw - np.arctan2(u[:, 1], u[:, 0])[None, :]).astype(np.float32)
        trig = (np.cos(phi), np.sin(phi))  # the sensors share the angles
    else:
        (r,) = shape
        r = r[:, None]
    first = np.full(along.shape, np.inf, np.float32)
    sensor = np.full(along.shape, -1, np.int8)
    for g, s in enumerate(model.sensors):
        centre, off = along + np.float32(s.back), left - np.float32(s.side)
        rho = np.float32(s.radius)
        if isinstance(model, EllipseModel):
            meets, t_in, t_out = _ellipse_entry(centre, off, _ellipse_terms(a + rho, b + rho, *trig))
            meets &= t_out > 0
        else:
            chord2 = (r + rho) ** 2 - off * off
            half = np.sqrt(np.maximum(chord2, np.float32(0.0)))
            meets, t_in = (chord2 > 0) & (centre + half > 0), centre - half
        t = np.maximum(t_in, np.float32(0.0))
        better = meets & (t <= length[None, :]) & (t < first)
        first = np.where(better, t, first)
        sensor[better] = g
    rear, half_width = model.footprint
    if rear > 0:  # the descent at the start meets the object: that line is blocked, its own outcome
        if isinstance(model, EllipseModel):
            ea, eb, eyaw = a, b, yaw
        else:
            ea, eb, eyaw = r, r, np.float32(0.0)
        under = footprint_overlap(particles[:, 0:1], particles[:, 1:2], ea, eb, eyaw,
                                  (starts[None, :, 0], starts[None, :, 1]), (u[None, :, 0], u[None, :, 1]),
                                  rear, half_width, grow=model.sensors[0].radius)
        sensor[under] = len(model.sensors)
        first[under] = 0.0
    return sensor, first


class ParticleFilter:
    """Belief over the object's (x, y) in a rectangular workspace, updated one line scan at a time.

    ``box_center`` and ``box_size`` give the workspace (the packaging box's inner extent);
    ``motion_sigma`` is the std (m) of the Gaussian motion model per scan; ``model`` the measurement
    model (default :class:`MeasurementModel`); ``rng`` a numpy Generator or a seed. Particles (n, 2)
    and weights (n,) are float32; after each :meth:`update` the set is resampled, so the weights are
    uniform and the estimate is the plain mean.
    """

    def __init__(
        self,
        box_center: Sequence[float],
        box_size: Sequence[float],
        n_particles: int = 5000,
        *,
        motion_sigma: float = 0.005,
        touched_sigma: float | None = None,
        push_distance: float = 0.0,
        model: MeasurementModel | DiskModel | EllipseModel | None = None,
        rng: np.random.Generator | int | None = None,
    ) -> None:
        center = as_point(box_center, "box_center")
        size = as_point(box_size, "box_size")
        if size[0] <= 0 or size[1] <= 0:
            raise ValueError(f"box_size must be positive, got {box_size!r}")
        if n_particles < 1:
            raise ValueError(f"n_particles must be >= 1, got {n_particles}")
        if motion_sigma < 0:
            raise ValueError(f"motion_sigma must be >= 0, got {motion_sigma}")
        self.box_center = center
        self.box_size = size
        self.n_particles = int(n_particles)
        self.motion_sigma = float(motion_sigma)
        self.touched_sigma = None if touched_sigma is None else float(touched_sigma)
        if push_distance < 0:
            raise ValueError(f"push_distance must be >= 0, got {push_distance}")
        self.push_distance = float(push_distance)
        self.model = model if model is not None else MeasurementModel()
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        half = np.asarray(size, dtype=np.float32) / 2
        self._lo: FloatArray = (np.asarray(center, dtype=np.float32) - half).astype(np.float32)
        self._hi: FloatArray = (np.asarray(center, dtype=np.float32) + half).astype(np.float32)
        self._xy: FloatArray = np.empty((2, self.n_particles), dtype=np.float32)  # (2, n): contiguous axes
        self._weights: FloatArray = np.empty(self.n_particles, dtype=np.float32)
        self._r: FloatArray | None = None  # object radius per particle (DiskModel; EllipseModel: semi-major a)
        self._k: FloatArray | None = None  # EllipseModel only: aspect b / a and yaw per particle
        self._yaw: FloatArray | None = None
        self.n_scans = 0
        self.injected = 0
        """Scans after which particles were drawn anew from the contact (DiskModel.inject)."""
        self.history: list[ScanResult] = []
        self.reset()

    # ----------------------------------------------------------------- state
    @property
    def box_lo(self) -> Point:
        """Lower-left corner of the workspace."""
        return (float(self._lo[0]), float(self._lo[1]))

    @property
    def box_hi(self) -> Point:
        """Upper-right corner of the workspace."""
        return (float(self._hi[0]), float(self._hi[1]))

    @property
    def particles(self) -> FloatArray:
        """The particle positions (n, 2) float32: a view of the filter's own (2, n) array, do not write."""
        return self._xy.T


    @property
    def radii(self) -> FloatArray | None:
        """The object radius per particle (n,) float32 with the :class:`DiskModel`, else None."""
        return self._r

    @property
    def shapes(self) -> tuple[FloatArray, FloatArray, FloatArray] | None:
        """With the :class:`EllipseModel`: per particle (a, b, yaw) float32; else None."""
        if self._k is None or self._yaw is None or self._r is None:
            return None
        return self._r, self._r * self._k, self._yaw

    def shape_estimate(self) -> tuple[float, float, float] | None:
        """With the :class:`EllipseModel`: the object's (a, b, yaw) from the particles, the weighted means of
        a and b and the circular mean of the yaw (an ellipse is the same turned by pi), or None."""
        shapes = self.shapes
        if shapes is None:
            return None
        a, b, yaw = (v.astype(np.float64) for v in shapes)
        w = self._weights.astype(np.float64)
        w = w / w.sum()
        elong = a - b  # a round particle says nothing of the yaw
        zc, zs = float(np.dot(w * elong, np.cos(2 * yaw))), float(np.dot(w * elong, np.sin(2 * yaw)))
        return float(np.dot(w, a)), float(np.dot(w, b)), 0.5 * math.atan2(zs, zc)

    @property
    def weights(self) -> FloatArray:
        """Normalised weights (n,) float32 (uniform right after a resample)."""
        return self._weights

    @property
    def estimate(self) -> Point:
        """Weighted mean of the particles: the object position estimate (x, y)."""
        w = self._weights.astype(np.float64)
        m = self._xy.astype(np.float64) @ w / w.sum()
        return (float(m[0]), float(m[1]))

    def mode_estimate(self, radius: float = 0.03, cell: float = 0.01) -> Point:
        """Beyond the paper: the weighted mean of the particles within ``radius`` of the densest
        ``cell``-sized cell, i.e. the main mode. Unlike the mean it does not fall between two modes (an
        object touched at one place and found at another after it was pushed)."""
        lo = self._lo.astype(np.float64)
        shape = np.maximum(np.ceil((self._hi - self._lo) / cell).astype(int), 1)
        ij = np.clip(((self._xy.T - lo) / cell).astype(int), 0, shape - 1)
        hist = np.zeros(shape, np.float64)
        np.add.at(hist, (ij[:, 0], ij[:, 1]), self._weights.astype(np.float64))
        k = max(1, int(round(radius / cell)))
        padded = np.pad(hist, k)  # box-sum over a (2k+1)^2 window: density at the mode's scale
        c = padded.cumsum(0).cumsum(1)
        c = np.pad(c, ((1, 0), (1, 0)))
        n = 2 * k + 1
        box = c[n:, n:] - c[:-n, n:] - c[n:, :-n] + c[:-n, :-n]
        i, j = np.unravel_index(int(np.argmax(box)), box.shape)
        center = lo + (np.array([i, j]) + 0.5) * cell
        d2 = ((self._xy.T.astype(np.float64) - center) ** 2).sum(axis=1)
        near = d2 <= radius * radius
        w = self._weights.astype(np.float64) * near
        if w.sum() <= 0:
            return self.estimate
        m = self._xy.astype(np.float64) @ w / w.sum()
        return (float(m[0]), float(m[1]))

    @property
    def covariance(self) -> npt.NDArray[np.float64]:
        """Weighted 2x2 covariance of the particles (float64)."""
        w = self._weights.astype(np.float64)
        w /= w.sum()
        xy = self._xy.astype(np.float64)
        d = xy - (xy @ w)[:, None]
        return (d * w) @ d.T

    @property
    def std(self) -> Point:
        """Per-axis standard deviation of the belief (m)."""
        s = np.sqrt(np.diag(self.covariance))
        return (float(s[0]), float(s[1]))

    @property
    def spread(self) -> float:
        """Scalar spread: RMS distance of the particles to the estimate, sqrt(var_x + var_y) (m)."""
        return float(np.sqrt(max(0.0, float(np.trace(self.covariance)))))

    @property
    def ess(self) -> float:
        """Effective sample size 1 / sum(w^2) of the current weights."""
        w = self._weights.astype(np.float64)
        w /= w.sum()
        return float(1.0 / np.dot(w, w))

    def snapshot(self) -> BeliefSnapshot:
        """A copy of the belief for logging and plotting."""
        return BeliefSnapshot(
            particles=self.particles.copy(),
            weights=self._weights.copy(),
            estimate=self.estimate,
            std=self.std,
            spread=self.spread,
            ess=self.ess,
            n_scans=self.n_scans,
            radii=None if self._r is None else self._r.copy(),
        )

    # ----------------------------------------------------------------- steps
    def reset(self) -> None:
        """Particles uniform over the box, uniform weights, no scans."""
        u = self.rng.random((2, self.n_particles), dtype=np.float32)
        self._xy = self._lo[:, None] + u * (self._hi - self._lo)[:, None]
        self._weights = np.full(self.n_particles, 1.0 / self.n_particles, dtype=np.float32)
        self._reset_radii()
        self.n_scans = 0
        self.injected = 0
        self.history = []

    def _reset_radii(self) -> None:
        if isinstance(self.model, DiskModel):
            lo, hi = self.model.radius_range
            self._r = (np.float32(lo) + self.rng.random(self.n_particles, dtype=np.float32)
                       * np.float32(hi - lo)).astype(np.float32)
        else:
            self._r = None
        if isinstance(self.model, EllipseModel):
            klo, khi = self.model.aspect_range
            n = self.n_particles
            self._k = (np.float32(klo) + self.rng.random(n, dtype=np.float32) * np.float32(khi - klo))
            self._yaw = (self.rng.random(n, dtype=np.float32) * np.float32(np.pi) - np.float32(np.pi / 2))
        else:
            self._k = self._yaw = None

    def set_belief(self, particles: npt.ArrayLike, weights: npt.ArrayLike | None = None) -> None:
        """Replace the belief, e.g. with a prior from vision: particles (n, 2) inside the box (clipped),
        weights (n,) or uniform. The number of particles becomes n."""
        p = np.array(particles, dtype=np.float32, copy=True).reshape(-1, 2)
        if p.shape[0] < 1:
            raise ValueError("set_belief needs at least one particle")
        np.clip(p, self._lo, self._hi, out=p)
        if weights is None:
            w = np.full(p.shape[0], 1.0 / p.shape[0], dtype=np.float32)
        else:
            w = np.array(weights, dtype=np.float32, copy=True).reshape(-1)
            total = float(w.sum(dtype=np.float64))
            if w.shape[0] != p.shape[0] or np.any(w < 0) or not total > 0:
                raise ValueError("weights must be n non-negative numbers with a positive sum")
            w *= np.float32(1.0 / total)
        self.n_particles = p.shape[0]
        self._xy, self._weights = np.ascontiguousarray(p.T), w
        self._reset_radii()

    def predict(self, sigma: float | None = None) -> None:
        """Motion model: x_t ~ N(x_{t-1}, sigma^2 I) (default ``motion_sigma``), reflected at the walls."""
        sigma = self.motion_sigma if sigma is None else float(sigma)
        if isinstance(self.model, DiskModel) and self.model.radius_sigma > 0:
            assert self._r is not None
            r = self._r + np.float32(self.model.radius_sigma) * self.rng.standard_normal(
                self.n_particles, dtype=np.float32)
            lo, hi = self.model.radius_range
            self._r = reflect_into_box(r[:, None], np.array([lo], np.float32), np.array([hi], np.float32))[:, 0]
        if isinstance(self.model, EllipseModel):
            assert self._k is not None and self._yaw is not None
            m = self.model
            k = self._k + np.float32(m.aspect_sigma) * self.rng.standard_normal(self.n_particles, dtype=np.float32)
            klo, khi = m.aspect_range
            self._k = reflect_into_box(k[:, None], np.array([klo], np.float32), np.array([khi], np.float32))[:, 0]
            self._yaw = self._yaw + np.float32(m.yaw_sigma) * self.rng.standard_normal(self.n_particles,
                                                                                        dtype=np.float32)
        if sigma == 0.0:
            return
        noise = self.rng.standard_normal((2, self.n_particles), dtype=np.float32)
        noise *= np.float32(sigma)
        noise += self._xy
        reflect_into_box(noise.T, self._lo, self._hi)
        self._xy = noise

    def push(self, direction: Sequence[float], distance: float) -> None:
        """Beyond the paper: a touch pushes the object along the scan, by an unknown amount. Every particle
        moves ``u * direction`` with u ~ U(0, ``distance``) (reflected at the walls)."""
        d = np.asarray(direction, dtype=np.float64)
        norm = float(np.hypot(d[0], d[1]))
        if distance <= 0 or norm == 0:
            return
        u = self.rng.random(self.n_particles, dtype=np.float32) * np.float32(distance)
        moved = self._xy + np.outer((d / norm).astype(np.float32), u)
        reflect_into_box(moved.T, self._lo, self._hi)
        self._xy = np.ascontiguousarray(moved)

    def likelihood(self, scan: ScanResult) -> FloatArray:
        """Weight factors (n,) of the measurement model for ``scan`` at the current particles (with pushes,
        :attr:`DiskModel.push_weight`, those of the particles as the scan would have pushed them)."""
        return self._measure(scan)[0]

    def _measure(self, scan: ScanResult) -> tuple[FloatArray, FloatArray | None]:
        """The factors, and the particles (2, n) after the scan's pushes, or None where nothing moves."""
        moved = None
        if scan.blocked:
            if not isinstance(self.model, DiskModel):
                return np.ones(self.n_particles, np.float32), None  # the occupancy model has no shapes to weigh
            m = self.model
            shape = self.shapes
            a, b, yaw = shape if shape is not None else (self._r, self._r, np.float32(0.0))
            assert a is not None and b is not None
            under = footprint_overlap(self._xy[0], self._xy[1], a, b, yaw, scan.start, scan.direction,
                                      m.footprint[0], m.footprint[1], grow=m.sensors[0].radius)
            factor = np.where(under, np.float32(1.0), np.float32(m.miss_weight)).astype(np.float32)
            half = np.stack(ellipse_half_extents(a, b, yaw)) if shape is not None else self._r
        elif isinstance(self.model, DiskModel):
            assert self._r is not None
            if isinstance(self.model, EllipseModel):
                assert self._k is not None and self._yaw is not None
                touch = _ellipse_touch(self._r, self._k, self._yaw, scan)
                half = np.stack(ellipse_half_extents(self._r, self._r * self._k, self._yaw))
            else:
                touch, half = _disk_touch(self._r), self._r
            factor, shift = _touch_factors(self.particles, scan, self.model, touch)
            if shift is not None and shift.any():
                u = np.asarray(scan.direction, np.float32)[:, None]
                moved = np.clip(self._xy + u * shift, self._lo[:, None], self._hi[:, None])  # a wall stops it
        else:
            return measurement_likelihood(self.particles, scan, self.model), None
        # the object stands inside the box: a shape through a wall (by more than 5 mm) is unlikely
        xy = self._xy if moved is None else moved
        tol = np.float32(0.005)
        lo, hi = self._lo[:, None] - tol, self._hi[:, None] + tol
        out = ((xy - half < lo) | (xy + half > hi)).any(axis=0)
        factor[out] *= np.float32(self.model.miss_weight)
        return factor, moved

    def predicted_touches(self, idx: npt.NDArray[np.intp] | None, starts: FloatArray, ends: FloatArray,
                          ) -> tuple[npt.NDArray[np.int8], FloatArray] | None:
        """:func:`predicted_touches` of the particles (those of ``idx``, or all) with their own shapes, or
        None for the occupancy model, which has no shapes."""
        if not isinstance(self.model, DiskModel):
            return None
        assert self._r is not None
        pick = (lambda v: v) if idx is None else (lambda v: v[idx])
        if isinstance(self.model, EllipseModel):
            assert self._k is not None and self._yaw is not None
            shape: tuple[FloatArray, ...] = (pick(self._r), pick(self._k), pick(self._yaw))
        else:
            shape = (pick(self._r),)
        return predicted_touches(self.model, pick(self.particles), shape, starts, ends)

    def weigh(self, scan: ScanResult) -> FloatArray:
        """Multiply the weights by the measurement model and normalise, moving the particles the scan pushed
        (:attr:`DiskModel.push_weight`); returns the factors."""
        factor, moved = self._measure(scan)
        if moved is not None:
            self._xy = np.ascontiguousarray(moved)
        w = self._weights * factor
        total = float(w.sum(dtype=np.float64))
        if not (np.isfinite(total) and total > 0.0):  # cannot happen with factors > 0, but stay safe
            w = np.full(self.n_particles, 1.0 / self.n_particles, dtype=np.float32)
        else:
            w *= np.float32(1.0 / total)
        self._weights = w
        return factor

    def resample(self) -> None:
        """Systematic resampling; the weights become uniform."""
        self._resample_to(self.n_particles)

    def update(self, scan: ScanResult) -> None:
        """One step of Algorithm 1: motion model, measurement model, resampling. After a scan that touched
        the object the motion model uses ``touched_sigma`` and, with ``push_distance``, a push along that
        scan's direction: the touch may have pushed it."""
        touched = bool(self.history) and self.history[-1].hit
        self.predict(self.touched_sigma if touched and self.touched_sigma is not None else None)
        if touched and self.push_distance > 0:
            last = self.history[-1]
            self.push((last.end[0] - last.start[0], last.end[1] - last.start[1]), self.push_distance)
        prior = self._weights
        factor = self.weigh(scan)
        m = self.model
        if isinstance(m, DiskModel) and scan.contact is not None and m.inject > 0:
            explained = float(np.dot(prior.astype(np.float64), factor))
            if explained < m.inject_below:
                self._inject(scan, m)
                self.injected += 1
        self.resample()
        self.n_scans += 1
        self.history.append(scan)

    def _inject(self, scan: ScanResult, model: DiskModel) -> None:
        """Sensor resetting: a fraction ``model.inject`` of the mass goes to disks drawn from the contact
        alone; the resampling that follows brings the set back to ``n_particles``."""
        k = max(1, int(round(model.inject * self.n_particles)))
        if isinstance(model, EllipseModel):
            xy, r, kk, yaw = ellipses_touching(scan, model, 4 * k, self.rng)
            np.clip(xy, self._lo, self._hi, out=xy)
            pick = systematic_resample(ellipse_likelihood(xy, r, kk, yaw, scan, model), self.rng, k)
            assert self._k is not None and self._yaw is not None
            self._k = np.concatenate([self._k, kk[pick]])
            self._yaw = np.concatenate([self._yaw, yaw[pick]])
            xy, r = xy[pick], r[pick]
        else:
            xy, r = disks_touching(scan, model, 4 * k, self.rng)
            np.clip(xy, self._lo, self._hi, out=xy)
            # of those, k drawn by how well they explain the whole scan (no other sensor touching them first)
            pick = systematic_resample(disk_likelihood(xy, r, scan, model), self.rng, k)
            xy, r = xy[pick], r[pick]
        assert self._r is not None
        w = np.concatenate([self._weights * np.float32(1.0 - model.inject),
                            np.full(k, model.inject / k, np.float32)])
        self._xy = np.ascontiguousarray(np.concatenate([self._xy, xy.T], axis=1))
        self._r = np.concatenate([self._r, r])
        self._weights = w

    def _resample_to(self, n: int) -> None:
        idx = systematic_resample(self._weights, self.rng, n)
        self._xy = np.ascontiguousarray(np.take(self._xy, idx, axis=1))
        if self._r is not None:
            self._r = self._r[idx]
        if self._k is not None and self._yaw is not None:
            self._k, self._yaw = self._k[idx], self._yaw[idx]
        self._weights = np.full(n, 1.0 / n, dtype=np.float32)
