"""The interface between the particle filter and a measurement model: :class:`TouchModel`.

A measurement model weighs the particles by a scan (:class:`~gws.planners.touch_observations.ScanResult`).
The geometric ones also give every particle a shape of its own (a disk's radius; an ellipse's semi-major
axis, aspect and yaw): the model draws, jitters and reads that *shape state*; the filter only carries it
along with the positions, as a tuple of per-particle arrays (:data:`ShapeState`), through resampling and
sensor resetting. So the filter never asks which model it has. The random draws a model makes happen where
the filter calls it, in the order the filter calls it: the models' docstrings say which.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from gws.planners.touch_observations import ScanResult

FloatArray = npt.NDArray[np.float32]

ShapeState = tuple[FloatArray, ...]
"""A model's per-particle shape parameters: one (n,) float32 array each, in the model's own order (none for
the occupancy model, the radii for the disk model, (a, k, yaw) for the ellipse model). The filter indexes and
concatenates them as it does the positions, and reads nothing else of them."""


@dataclass(frozen=True)
class Injection:
    """Particles drawn anew from a contact (sensor resetting): their positions (k, 2) inside the box and
    their shapes (k,) each; they get ``share`` of the mass, the old particles the rest."""

    share: float
    xy: FloatArray
    state: ShapeState


class TouchModel(Protocol):
    """What the particle filter asks of a measurement model. Positions come as the filter keeps them, (2, n)
    float32; ``lo`` and ``hi`` are the box's corners (2,) float32."""

    def prior(self, n: int, rng: np.random.Generator) -> ShapeState:
        """The shapes of ``n`` new particles, drawn from the model's prior (a reset, a new belief)."""
        ...

    def jitter(self, state: ShapeState, rng: np.random.Generator) -> ShapeState:
        """The motion model's step on the shapes (before the positions' step)."""
        ...

    def measure(self, xy: FloatArray, state: ShapeState, scan: ScanResult, lo: FloatArray, hi: FloatArray,
                ) -> tuple[FloatArray, FloatArray | None]:
        """The weight factors (n,) float32 of ``scan`` for the particles, and the particles (2, n) as the
        scan pushed them, or None where nothing moves."""
        ...

    def sensor_reset(self, scan: ScanResult, prior: FloatArray, factor: FloatArray, lo: FloatArray,
                     hi: FloatArray, rng: np.random.Generator) -> Injection | None:
        """After :meth:`measure`: particles to draw anew from the scan's contact when the belief, of weights
        ``prior`` (n,) before the scan, explains it poorly by ``factor`` (n,); None for none."""
        ...

    def predicted_touches(self, particles: FloatArray, state: ShapeState, starts: FloatArray, ends: FloatArray,
                          ) -> tuple[npt.NDArray[np.int8], FloatArray] | None:
        """What each particle (n, 2) would make each candidate line (C, 2 starts and ends) report: the first
        sensor to touch (n, C) int8 (-1: free) and the probe's travel then (n, C); None without shapes (the
        scan planner's predictive model, :data:`~gws.planners.scan.TouchPredictor`)."""
        ...

    def radii(self, state: ShapeState) -> FloatArray | None:
        """The object's radius per particle (an ellipse's semi-major axis), or None without shapes."""
        ...

    def ellipses(self, state: ShapeState) -> tuple[FloatArray, FloatArray, FloatArray] | None:
        """Per particle the object ellipse's (a, b, yaw) where the model has elongated shapes, else None."""
        ...


class OutcomeModel(Protocol):
    """What the particle filter asks of a model of another observation than a scan, e.g. a closed grasp's
    outcome (:mod:`gws.planners.measurement.grasp_outcome`): its weight factors, and particles drawn anew
    when the belief explains it poorly. The particles' footprints come from the filter's own
    :class:`TouchModel` ``shapes`` (its :meth:`~TouchModel.ellipses` and :meth:`~TouchModel.radii`), so it
    works over any of them."""

    def measure(self, xy: FloatArray, state: ShapeState, outcome: object, shapes: TouchModel, lo: FloatArray,
                hi: FloatArray) -> tuple[FloatArray, FloatArray | None]:
        """The weight factors (n,) float32 of ``outcome`` for the particles (2, n), and the particles as the
        outcome moved them, or None where nothing moves."""
        ...

    def sensor_reset(self, outcome: object, prior: FloatArray, factor: FloatArray, xy: FloatArray,
                     state: ShapeState, shapes: TouchModel, lo: FloatArray, hi: FloatArray,
                     rng: np.random.Generator) -> Injection | None:
        """After :meth:`measure`: particles to draw anew when the belief (weights ``prior``) explains the
        outcome poorly by ``factor``; None for none."""
        ...
