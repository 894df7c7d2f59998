"""Scan planning for touch localization: which line the probe finger sweeps next.

One finger is the probe. It moves along a straight line in a fixed horizontal plane of the workspace
until the fingertip force magnitude exceeds a threshold (contact) or the line ends (free); the result
is a :class:`~gws.planners.touch_observations.ScanResult` for the particle filter.

Two patterns (``ScanSettings.pattern``):

* ``fixed`` — the paper's: parallel sweeps across the box (along x at evenly spaced y by default),
  alternating in direction so that the probe meets the object from both sides;
* ``info_gain`` — beyond the paper: each next line is the candidate (lines across the box at several
  offsets and directions, both senses) whose outcome is most uncertain under the current belief.
  Each particle is taken as an object disk of radius ``object_radius`` (plus the probe radius); along
  every candidate the predicted outcome is the first-contact position, binned by ``bin_size``, or
  "free". With this deterministic predictive model the expected entropy reduction of the belief equals
  the entropy of the predicted outcome, H(Z) = I(X; Z), computed vectorised over particles x candidates.

The scan of a known footprint, for tests and benchmarks, is :mod:`gws.planners.synthetic_scan`. Depends on
numpy and the particle filter's modules only
(:mod:`gws.planners.particle_filter`, :mod:`~gws.planners.touch_observations`, :mod:`~gws.planners.particles`,
:mod:`gws.planners.measurement.geometry`), besides :class:`~gws.skills.probe.ProbeSettings`, the probe's keys
of the ``scan:`` section that :class:`ScanSettings` extends.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from gws.config import ConfigError, spec
from gws.planners.measurement.geometry import lines_frame
from gws.planners.particle_filter import BeliefSnapshot, ParticleFilter
from gws.planners.particles import systematic_resample
from gws.planners.touch_observations import Point, ScanResult
from gws.skills.probe import ProbeSettings

Pattern = Literal["fixed", "info_gain"]
Axis = Literal["x", "y"]
FloatArray = npt.NDArray[np.float32]

EPS = 1e-9
"""m: lengths and direction components below this count as zero (here and in :mod:`gws.planners.synthetic_scan`)."""


# --------------------------------------------------------------------------- configuration
@dataclass(frozen=True)
class ScanSettings(ProbeSettings):
    """The scan stage, the ``scan:`` section of the config: where the lines go (the planner), how the probe
    moves along them and what counts as a touch (the Scan behaviour and the probe-line skill: the keys of
    :class:`~gws.skills.probe.ProbeSettings`, which it extends), and when to stop scanning. One dataclass for
    the schema, the planner and the behaviour.

    Lengths in metres, speed in m/s, force in newtons, angles in degrees.
    """

    pattern: str = spec("fixed", choices=("fixed", "info_gain"), doc="the paper's sweeps, or by information")
    n_scans: int = spec(8, lo=1, hi=200, doc="line scans per localization (the planned ones)")
    probe_height: float = spec(0.02, lo=0.0, hi=0.3, doc="m above the box floor: the scan plane")
    margin: float = spec(0.005, lo=0.0, hi=0.2,
                         doc="m from the walls to the scan lines (plus the hand's half width at the sides)")
    fixed_axis: str = spec("x", choices=("x", "y"), doc="fixed pattern: lines run along this axis")
    object_radius: float = spec(0.03, lo=0.0, hi=0.2, doc="info_gain: prior object radius")
    target_spread: float = spec(0.03, lo=0.0, hi=1.0, doc="m: scan on (by information) while the belief is wider")
    max_scans: int = spec(14, lo=1, hi=500, doc="lines of one localization at most, extra ones included")
    # the planner's finer knobs (rarely changed)
    probe_finger: str = spec("A", choices=("A", "B", "C"), doc="the finger whose fingertip is the probe point")
    probe_radius: float = spec(0.008, lo=0.0, hi=0.05, doc="m, fingertip radius of the predictive model")
    alternate: bool = spec(True, doc="fixed pattern: reverse every other line, so contacts come from both sides")
    candidate_angles_deg: list[float] = spec([0.0, 45.0, 90.0, 135.0], lo=-360.0, hi=360.0,
                                             doc="info_gain: directions of the candidate lines (each both senses)")
    candidate_offsets: int = spec(21, lo=1, hi=1000, doc="info_gain: parallel lines per direction")
    bin_size: float = spec(0.02, lo=1e-4, hi=1.0, doc="info_gain: resolution of the predicted first contact, m")
    max_eval_particles: int = spec(2000, lo=1, hi=1_000_000, doc="info_gain: belief subsampled to at most this")
    length_cost: float = spec(0.0, lo=0.0, hi=100.0, doc="info_gain: nats per metre of line (0 = information only)")
    min_line_length: float = spec(0.05, lo=0.0, hi=1.0, doc="m: shorter candidate lines are dropped")
    allow_repeats: bool = spec(False, doc="info_gain: may a localization scan the same candidate line twice")

    def __post_init__(self) -> None:
        super().__post_init__()  # every field against its spec (ranges, choices)
        if not self.candidate_angles_deg:  # the one rule a spec cannot state
            raise ConfigError("", "scan.candidate_angles_deg", self.candidate_angles_deg,
                              "a list of at least one angle", "is empty")


# --------------------------------------------------------------------------- lines
@dataclass(frozen=True)
class ScanLine:
    """A commanded probe path: from ``start`` to ``end`` (x, y) in the plane at height ``z``."""

    start: Point
    end: Point
    z: float = 0.0

    @property
    def length(self) -> float:
        """Path length (m)."""
        return math.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1])

    @property
    def direction(self) -> Point:
        """Unit vector from start to end."""
        n = self.length
        if n < EPS:
            return (1.0, 0.0)
        return ((self.end[0] - self.start[0]) / n, (self.end[1] - self.start[1]) / n)

    def duration(self, speed: float) -> float:
        """Time to sweep the whole line at ``speed`` (s)."""
        return self.length / speed

    def result(self, contact: Sequence[float] | None) -> ScanResult:
        """The :class:`ScanResult` of this line with the probe stopped at ``contact`` (None = free)."""
        c = None if contact is None else (float(contact[0]), float(contact[1]))
        return ScanResult(self.start, self.end, c)


def _box_bounds(
    box_center: Sequence[float], box_size: Sequence[float], margin: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    c = np.asarray(box_center, dtype=np.float64)
    h = np.asarray(box_size, dtype=np.float64) / 2 - margin
    if c.shape != (2,) or h.shape != (2,) or np.any(h <= 0):
        raise ValueError(f"box of size {box_size!r} leaves nothing to scan with margin {margin}")
    return c - h, c + h


def fixed_pattern(
    box_center: Sequence[float],
    box_size: Sequence[float],
    n_lines: int = 8,
    *,
    axis: Axis = "x",
    margin: float = 0.015,
    alternate: bool = True,
    z: float = 0.0,
) -> list[ScanLine]:
    """The paper's pattern: ``n_lines`` parallel lines running along ``axis`` across the whole box,
    at the centres of ``n_lines`` equal strips of the other axis, ``margin`` inside the walls; every
    other line reversed when ``alternate``."""
    if n_lines < 1:
        raise ValueError(f"n_lines must be >= 1, got {n_lines}")
    lo, hi = _box_bounds(box_center, box_size, margin)
    k = 0 if axis == "x" else 1  # the axis the lines run along
    j = 1 - k  # the axis they are spread across
    offsets = lo[j] + (np.arange(n_lines) + 0.5) * (hi[j] - lo[j]) / n_lines
    lines = []
    for i, off in enumerate(offsets):
        a = [0.0, 0.0]
        b = [0.0, 0.0]
        a[j] = b[j] = float(off)
        a[k], b[k] = float(lo[k]), float(hi[k])
        if alternate and i % 2 == 1:
            a, b = b, a
        lines.append(ScanLine((a[0], a[1]), (b[0], b[1]), z))
    return lines


def candidate_lines(
    box_center: Sequence[float],
    box_size: Sequence[float],
    *,
    angles_deg: Sequence[float] = (0.0, 45.0, 90.0, 135.0),
    n_offsets: int = 21,
    margin: float = 0.015,
    min_length: float = 0.05,
) -> tuple[FloatArray, FloatArray]:
    """Candidate scan lines across the box: for each angle (and its opposite sense), ``n_offsets``
    parallel lines evenly spread over the box's width seen from that direction, clipped to the box
    ``margin`` inside the walls. Returns ``starts`` and ``ends``, each (C, 2) float32."""
    lo, hi = _box_bounds(box_center, box_size, margin)
    c = (lo + hi) / 2
    half = (hi - lo) / 2
    starts: list[npt.NDArray[np.float64]] = []
    ends: list[npt.NDArray[np.float64]] = []
    angles = [float(a) for a in angles_deg]
    for a in angles + [a + 180.0 for a in angles]:
        th = math.radians(a)
        u = np.array([math.cos(th), math.sin(th)])
        nrm = np.array([-u[1], u[0]])
        h = abs(nrm[0]) * half[0] + abs(nrm[1]) * half[1]  # half-width of the box seen along u
        for s in -h + (np.arange(n_offsets) + 0.5) * (2 * h / n_offsets):
            o = c + s * nrm
            t_lo, t_hi = -np.inf, np.inf
            for k in range(2):  # slab clipping of the infinite line to the box
                if abs(u[k]) < EPS:
                    if not lo[k] <= o[k] <= hi[k]:
                        t_lo, t_hi = 1.0, 0.0
                    continue
                t1, t2 = (lo[k] - o[k]) / u[k], (hi[k] - o[k]) / u[k]
                t_lo, t_hi = max(t_lo, min(t1, t2)), min(t_hi, max(t1, t2))
            if t_hi - t_lo >= max(min_length, EPS):
                starts.append(o + t_lo * u)
                ends.append(o + t_hi * u)
    if not starts:
        raise ValueError("no candidate line is long enough: lower min_length or margin")
    return np.asarray(starts, dtype=np.float32), np.asarray(ends, dtype=np.float32)


# --------------------------------------------------------------------------- predictive model
def predicted_first_contact(
    particles: FloatArray, starts: FloatArray, ends: FloatArray, radius: float
) -> FloatArray:
    """Distance along each candidate line at which the probe would first touch an object disk of
    ``radius`` (object radius + probe radius) centred on each particle: (N, C) float32, ``inf`` where
    the line misses. A line starting inside the disk touches at 0."""
    length, _, along, left = lines_frame(particles, starts, ends)
    disc = np.float32(radius * radius) - left * left
    half_chord = np.sqrt(np.maximum(disc, np.float32(0.0)))
    t = np.maximum(along - half_chord, np.float32(0.0))
    hit = (disc >= 0) & (along + half_chord >= 0) & (t <= length[None, :])
    return np.where(hit, t, np.float32(np.inf))


def outcome_entropy(outcome: npt.NDArray[np.intp], n_outcomes: int, weights: FloatArray | None,
                    ) -> npt.NDArray[np.float64]:
    """Entropy (nats) of each candidate's predicted outcome (C,), from each particle's outcome (N, C) in
    0 .. ``n_outcomes - 1`` and the particles' weights (None: uniform)."""
    n, c = outcome.shape
    k = outcome + np.arange(c, dtype=np.intp)[None, :] * n_outcomes
    w = np.full(n, 1.0 / n) if weights is None else np.asarray(weights, dtype=np.float64)
    w = w / w.sum()
    p = np.bincount(k.ravel(), weights=np.repeat(w, c), minlength=c * n_outcomes).reshape(c, n_outcomes)
    with np.errstate(divide="ignore", invalid="ignore"):
        return -np.where(p > 0, p * np.log(p), 0.0).sum(axis=1)


def expected_information_gain(
    particles: FloatArray,
    weights: FloatArray | None,
    starts: FloatArray,
    ends: FloatArray,
    *,
    radius: float,
    bin_size: float = 0.02,
) -> npt.NDArray[np.float64]:
    """Expected entropy reduction (nats) of the particle belief for each candidate line (C,).

    The outcome of a line is "free" or the first-contact position binned by ``bin_size``; with the
    deterministic disk model of :func:`predicted_first_contact` the expected reduction is the entropy
    of the predicted outcome distribution under the particle weights."""
    t = predicted_first_contact(particles, starts, ends, radius)
    sensor = np.where(np.isfinite(t), 0, -1).astype(np.int8)
    return _touch_entropy(sensor, t, 1, starts, ends, weights, bin_size)


def _touch_entropy(sensor: npt.NDArray[np.int8], t: FloatArray, n_sensors: int, starts: FloatArray,
                   ends: FloatArray, weights: FloatArray | None, bin_size: float) -> npt.NDArray[np.float64]:
    """:func:`outcome_entropy` of the outcome (which sensor touches, where along the line by ``bin_size``,
    or free) from each particle's first touch (``sensor`` -1 = free) on each line."""
    d = ends - starts
    n_bins = int(np.ceil(float(np.sqrt((d * d).sum(axis=1)).max()) / bin_size)) + 1
    free = n_sensors * n_bins
    k = np.where(np.isfinite(t), np.minimum(t / np.float32(bin_size), n_bins - 1), 0).astype(np.intp)
    outcome = np.where(sensor >= 0, sensor.astype(np.intp) * n_bins + k, free)
    return outcome_entropy(outcome, free + 1, weights)


TouchPredictor = Callable[[npt.NDArray[np.intp] | None, FloatArray, FloatArray],
                          tuple[npt.NDArray[np.int8], FloatArray] | None]
"""The belief's own predictive model for the planner (``ParticleFilter.predicted_touches``): for the
particles of an index array (None: all) and lines (starts, ends), the first sensor to touch (N, C), -1 for
none, and the travel at that touch; None when the belief has no shapes."""


# --------------------------------------------------------------------------- planner
class ScanPlanner:
    """Gives the next scan line of a localization, by the configured pattern.

    ``fixed`` ignores the belief and returns the paper's lines in order; ``info_gain`` needs the current
    particles (and weights) and picks the most informative candidate not scanned yet in this
    localization (``config.allow_repeats`` lifts that). ``z`` of every line is
    ``floor_z + config.probe_height``. :meth:`next_line` returns None once ``n_scans`` lines were given.
    """

    def __init__(
        self,
        config: ScanSettings,
        box_center: Sequence[float],
        box_size: Sequence[float],
        *,
        floor_z: float = 0.0,
        rng: np.random.Generator | int | None = None,
        reach: Callable[[ScanLine], ScanLine | None] | None = None,
    ) -> None:
        self.config = config
        self.box_center: Point = (float(box_center[0]), float(box_center[1]))
        self.box_size: Point = (float(box_size[0]), float(box_size[1]))
        self.floor_z = float(floor_z)
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self._fixed = fixed_pattern(
            self.box_center,
            self.box_size,
            config.n_scans,
            axis=config.fixed_axis,
            margin=config.margin,
            alternate=config.alternate,
            z=self.z,
        )
        self.starts, self.ends = candidate_lines(
            self.box_center,
            self.box_size,
            angles_deg=config.candidate_angles_deg,
            n_offsets=config.candidate_offsets,
            margin=config.margin,
            min_length=config.min_line_length,
        )
        if reach is not None:
            self.starts, self.ends = self._reachable(reach)
        d = self.ends - self.starts
        self.lengths: npt.NDArray[np.float64] = np.sqrt((d * d).sum(axis=1)).astype(np.float64)
        self.n_planned = 0
        self.last_gains: npt.NDArray[np.float64] | None = None
        self._used = np.zeros(self.starts.shape[0], dtype=bool)

    def _reachable(self, reach: Callable[[ScanLine], ScanLine | None]) -> tuple[FloatArray, FloatArray]:
        """The candidates as the hand can sweep them (``reach``: the part of a line it reaches, or None),
        those still ``min_line_length`` long; a line planned but out of reach would be a wasted scan."""
        kept = []
        for i in range(self.starts.shape[0]):
            line = reach(self.candidate(i))
            if line is not None and line.length >= max(self.config.min_line_length, EPS):
                kept.append((line.start, line.end))
        if not kept:
            raise ValueError("no candidate line is within the hand's reach: check the box and scan.margin")
        return (np.asarray([k[0] for k in kept], np.float32), np.asarray([k[1] for k in kept], np.float32))

    @property
    def z(self) -> float:
        """Height of the scan plane."""
        return self.floor_z + self.config.probe_height

    @property
    def done(self) -> bool:
        """True once ``n_scans`` lines were planned."""
        return self.n_planned >= self.config.n_scans

    def reset(self) -> None:
        """Start a new localization."""
        self.n_planned = 0
        self.last_gains = None
        self._used[:] = False

    def fixed_lines(self) -> list[ScanLine]:
        """All lines of the fixed pattern, in order."""
        return list(self._fixed)

    def next_line(
        self, particles: FloatArray | None = None, weights: FloatArray | None = None,
        predict: TouchPredictor | None = None,
    ) -> ScanLine | None:
        """The next line to scan, or None when the localization has its ``n_scans`` lines."""
        if self.done:
            return None
        if self.config.pattern == "fixed":
            line = self._fixed[self.n_planned]
        else:
            if particles is None:
                raise ValueError("the info_gain pattern needs the current particles")
            i = self.best_index(particles, weights, predict)
            if not self.config.allow_repeats:
                self._used[i] = True
            line = self.candidate(i)
        self.n_planned += 1
        return line

    def candidate(self, i: int) -> ScanLine:
        """Candidate line ``i`` as a :class:`ScanLine`."""
        s, e = self.starts[i], self.ends[i]
        return ScanLine((float(s[0]), float(s[1])), (float(e[0]), float(e[1])), self.z)

    def gains(self, particles: FloatArray, weights: FloatArray | None = None,
              predict: TouchPredictor | None = None) -> npt.NDArray[np.float64]:
        """Expected information gain (nats) of every candidate under the belief (C,). With ``predict`` (the
        belief's own shapes and sensors) the outcome is which sensor touches where; without it, or when it
        gives None, each particle is a disk of ``object_radius`` felt by the probe alone."""
        cfg = self.config
        p = np.asarray(particles, dtype=np.float32)
        w = None if weights is None else np.asarray(weights, dtype=np.float32)
        idx = None
        if p.shape[0] > cfg.max_eval_particles:
            ones = np.ones(p.shape[0], np.float32)
            idx = systematic_resample(ones if w is None else w, self.rng, cfg.max_eval_particles)
            p, w = p[idx], None
        touches = None if predict is None else predict(idx, self.starts, self.ends)
        if touches is None:
            return expected_information_gain(
                p, w, self.starts, self.ends, radius=cfg.object_radius + cfg.probe_radius, bin_size=cfg.bin_size
            )
        sensor, t = touches
        return _touch_entropy(sensor, t, int(sensor.max(initial=0)) + 1, self.starts, self.ends, w, cfg.bin_size)

    def best_index(self, particles: FloatArray, weights: FloatArray | None = None,
                   predict: TouchPredictor | None = None) -> int:
        """Index of the candidate of highest gain minus length cost, among those not used yet."""
        gains = self.gains(particles, weights, predict)
        self.last_gains = gains
        score = gains - self.config.length_cost * self.lengths
        if not self._used.all():
            score = np.where(self._used, -np.inf, score)
        return int(np.argmax(score))

    def best_line(self, particles: FloatArray, weights: FloatArray | None = None,
                  predict: TouchPredictor | None = None) -> ScanLine:
        """The candidate line of highest expected information gain (does not mark it used)."""
        return self.candidate(self.best_index(particles, weights, predict))


def localize(
    planner: ScanPlanner,
    pf: ParticleFilter,
    execute: Callable[[ScanLine], ScanResult],
    on_scan: Callable[[ScanLine, ScanResult, BeliefSnapshot], None] | None = None,
) -> list[ScanResult]:
    """Run a whole touch localization: plan a line, ``execute`` it (robot, simulator or the geometry
    helper), fold the result into ``pf``, until the planner is done. ``on_scan`` sees every step (e.g.
    to record the belief). Returns the scan results; the estimate is ``pf.estimate``."""
    results: list[ScanResult] = []
    planner.reset()
    while (line := planner.next_line(pf.particles, pf.weights)) is not None:
        res = execute(line)
        pf.update(res)
        results.append(res)
        if on_scan is not None:
            on_scan(line, res, pf.snapshot())
    return results
