"""Touch-localization particle filter over the object's (x, y) position in the packaging box.

The paper's recursive Bayes filter (Murali et al. 2018, section III-A, Algorithm 1): the belief over the
object position is a particle set, uniform over the workspace at first; every line scan moves the
particles by a Gaussian motion model, weights them by a measurement model and resamples them
(systematic resampling). The estimate is the mean of the resampled set.

The measurement model is any :class:`~gws.planners.measurement.model.TouchModel` (:mod:`gws.planners.measurement`:
the paper's occupancy model by default, or the geometric models of object disks and ellipses). A geometric
model gives every particle a shape of its own; the filter carries that shape state beside the positions
(through resampling and sensor resetting) and leaves the rest to the model: it never asks which model it has.

Everything is vectorised numpy in float32 (docs/localization.md#implementation: float32 and
``rng.standard_normal(dtype=np.float32)`` keep a 5,000-particle update well under a millisecond).
Depends on numpy only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from gws.planners.measurement import default_model
from gws.planners.measurement.model import Injection, OutcomeModel, ShapeState, TouchModel
from gws.planners.particles import reflect_into_box, systematic_resample
from gws.planners.touch_observations import Point, ScanResult, as_point

FloatArray = npt.NDArray[np.float32]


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
    """(n,) float32 object radius per particle with a model of shapes (:attr:`ParticleFilter.radii`); None
    otherwise."""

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


class ParticleFilter:
    """Belief over the object's (x, y) in a rectangular workspace, updated one line scan at a time.

    ``box_center`` and ``box_size`` give the workspace (the packaging box's inner extent);
    ``motion_sigma`` is the std (m) of the Gaussian motion model per scan; ``model`` the measurement
    model (default: :func:`~gws.planners.measurement.default_model`, the paper's occupancy model); ``rng`` a
    numpy Generator or a seed. Particles (n, 2) and weights (n,) are float32; after each :meth:`update` the
    set is resampled, so the weights are uniform and the estimate is the plain mean.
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
        model: TouchModel | None = None,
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
        self.model: TouchModel = model if model is not None else default_model()
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        half = np.asarray(size, dtype=np.float32) / 2
        self._lo: FloatArray = (np.asarray(center, dtype=np.float32) - half).astype(np.float32)
        self._hi: FloatArray = (np.asarray(center, dtype=np.float32) + half).astype(np.float32)
        self._xy: FloatArray = np.empty((2, self.n_particles), dtype=np.float32)  # (2, n): contiguous axes
        self._weights: FloatArray = np.empty(self.n_particles, dtype=np.float32)
        self._state: ShapeState = ()  # the model's shapes per particle (model.ShapeState): carried, never read
        self.n_scans = 0
        self.injected = 0
        """Scans after which particles were drawn anew from the contact (the model's sensor resetting)."""
        self.history: list[ScanResult] = []
        self.n_outcomes = 0
        """Observations other than scans folded in (:meth:`update_outcome`: closed grasps)."""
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
        """The object radius per particle (n,) float32 with a model of shapes (the disk's radius, the
        ellipse's semi-major axis), else None."""
        return self.model.radii(self._state)

    @property
    def shapes(self) -> tuple[FloatArray, FloatArray, FloatArray] | None:
        """With a model of elongated shapes (the ellipse model): per particle (a, b, yaw) float32; else None."""
        return self.model.ellipses(self._state)

    def shape_estimate(self) -> tuple[float, float, float] | None:
        """With a model of elongated shapes: the object's (a, b, yaw) from the particles, the weighted means
        of a and b and the circular mean of the yaw (an ellipse is the same turned by pi), or None."""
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
        radii = self.radii
        return BeliefSnapshot(
            particles=self.particles.copy(),
            weights=self._weights.copy(),
            estimate=self.estimate,
            std=self.std,
            spread=self.spread,
            ess=self.ess,
            n_scans=self.n_scans,
            radii=None if radii is None else radii.copy(),
        )

    # ----------------------------------------------------------------- steps
    def reset(self) -> None:
        """Particles uniform over the box, uniform weights, the model's prior shapes, no scans."""
        u = self.rng.random((2, self.n_particles), dtype=np.float32)
        self._xy = self._lo[:, None] + u * (self._hi - self._lo)[:, None]
        self._weights = np.full(self.n_particles, 1.0 / self.n_particles, dtype=np.float32)
        self._state = self.model.prior(self.n_particles, self.rng)
        self.n_scans = 0
        self.injected = 0
        self.history = []
        self.n_outcomes = 0

    def set_belief(self, particles: npt.ArrayLike, weights: npt.ArrayLike | None = None,
                   state: ShapeState | None = None) -> None:
        """Replace the belief, e.g. with a prior from vision: particles (n, 2) inside the box (clipped),
        weights (n,) or uniform, and the model's shapes (n,) each in its own order
        (:data:`~gws.planners.measurement.model.ShapeState`) or drawn from its prior. The number of
        particles becomes n."""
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
        if state is not None:
            state = tuple(np.array(v, dtype=np.float32, copy=True).reshape(-1) for v in state)
            if any(v.shape[0] != p.shape[0] for v in state):
                raise ValueError("the shape state must hold n values per parameter")
        self.n_particles = p.shape[0]
        self._xy, self._weights = np.ascontiguousarray(p.T), w
        self._state = self.model.prior(self.n_particles, self.rng) if state is None else state

    def predict(self, sigma: float | None = None) -> None:
        """Motion model: x_t ~ N(x_{t-1}, sigma^2 I) (default ``motion_sigma``), reflected at the walls,
        after the model's own step on the shapes (:meth:`~gws.planners.measurement.model.TouchModel.jitter`)."""
        sigma = self.motion_sigma if sigma is None else float(sigma)
        self._state = self.model.jitter(self._state, self.rng)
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
        e.g. :attr:`~gws.planners.measurement.disk.DiskModel.push_weight`, those of the particles as the scan
        would have pushed them)."""
        return self._measure(scan)[0]

    def _measure(self, scan: ScanResult) -> tuple[FloatArray, FloatArray | None]:
        """The factors, and the particles (2, n) after the scan's pushes, or None where nothing moves."""
        return self.model.measure(self._xy, self._state, scan, self._lo, self._hi)

    def predicted_touches(self, idx: npt.NDArray[np.intp] | None, starts: FloatArray, ends: FloatArray,
                          ) -> tuple[npt.NDArray[np.int8], FloatArray] | None:
        """The model's :meth:`~gws.planners.measurement.model.TouchModel.predicted_touches` of the particles
        (those of ``idx``, or all) with their own shapes, or None for a model without shapes."""
        if idx is None:
            return self.model.predicted_touches(self.particles, self._state, starts, ends)
        return self.model.predicted_touches(self.particles[idx], tuple(v[idx] for v in self._state), starts, ends)

    def weigh(self, scan: ScanResult) -> FloatArray:
        """Multiply the weights by the measurement model and normalise, moving the particles the scan pushed
        (e.g. :attr:`~gws.planners.measurement.disk.DiskModel.push_weight`); returns the factors."""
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
        scan's direction: the touch may have pushed it. Between weighing and resampling, the model may draw
        particles anew from the contact (sensor resetting)."""
        touched = bool(self.history) and self.history[-1].hit
        self.predict(self.touched_sigma if touched and self.touched_sigma is not None else None)
        if touched and self.push_distance > 0:
            last = self.history[-1]
            self.push((last.end[0] - last.start[0], last.end[1] - last.start[1]), self.push_distance)
        prior = self._weights
        factor = self.weigh(scan)
        injection = self.model.sensor_reset(scan, prior, factor, self._lo, self._hi, self.rng)
        if injection is not None:
            self._inject(injection)
            self.injected += 1
        self.resample()
        self.n_scans += 1
        self.history.append(scan)

    def update_outcome(self, outcome: object, model: OutcomeModel, sigma: float | None = None) -> FloatArray:
        """Beyond the paper: folds in an observation that is no scan, e.g. a closed grasp's outcome, weighed by
        ``model`` (:class:`~gws.planners.measurement.model.OutcomeModel`, reading the particles' footprints from
        this filter's shape model): the motion model (``sigma``, default ``motion_sigma``: the object may
        have moved since the last observation), the weights, the model's sensor resetting, resampling.
        Returns the factors. Scans (:meth:`update`) and their history are untouched by it."""
        self.predict(sigma)
        prior = self._weights
        factor, moved = model.measure(self._xy, self._state, outcome, self.model, self._lo, self._hi)
        if moved is not None:
            self._xy = np.ascontiguousarray(moved)
        w = self._weights * factor
        total = float(w.sum(dtype=np.float64))
        if np.isfinite(total) and total > 0.0:
            self._weights = w * np.float32(1.0 / total)
        injection = model.sensor_reset(outcome, prior, factor, self._xy, self._state, self.model, self._lo,
                                       self._hi, self.rng)
        if injection is not None:
            self._inject(injection)
            self.injected += 1
        self.resample()
        self.n_outcomes += 1
        return factor

    def _inject(self, injection: Injection) -> None:
        """Sensor resetting: a share ``injection.share`` of the mass goes to the particles drawn from the
        contact alone; the resampling that follows brings the set back to ``n_particles``."""
        share, k = injection.share, injection.xy.shape[0]
        w = np.concatenate([self._weights * np.float32(1.0 - share), np.full(k, share / k, np.float32)])
        self._xy = np.ascontiguousarray(np.concatenate([self._xy, injection.xy.T], axis=1))
        self._state = tuple(np.concatenate([v, new]) for v, new in zip(self._state, injection.state, strict=True))
        self._weights = w

    def _resample_to(self, n: int) -> None:
        idx = systematic_resample(self._weights, self.rng, n)
        self._xy = np.ascontiguousarray(np.take(self._xy, idx, axis=1))
        self._state = tuple(v[idx] for v in self._state)
        self._weights = np.full(n, 1.0 / n, dtype=np.float32)
