"""The paper's occupancy measurement model (Murali et al. 2018, section III-A): :class:`MeasurementModel`.

Per scan:

* particles within ``free_radius`` of the contact-free, swept part of the probe path are multiplied by
  ``free_weight`` (< 1). A scan that ended without contact sweeps its whole path (a capsule around the
  segment). A scan that stopped on contact sweeps the band from the start up to the contact point, *not*
  the half disc beyond it: that is where the object is;
* particles within ``contact_radius`` of the contact point are multiplied by ``contact_weight`` (> 1);
  this wins over the free band where the two overlap;
* all other particles keep their weight.

Beyond the paper: ``contact_offset`` centres the up-weighted disc that far along the scan direction past
the contact point (a particle stands for the object's *centre*, while the probe stops on its *surface*), and
the default contact factor is x30 rather than x3. With a single object, a contact is evidence against every
place other than the contact, including the unswept shadow behind it; with x3 that shadow keeps most of the
mass (tests/test_particle_filter.py compares the paper's values with the defaults on synthetic objects).
``MeasurementModel.paper()`` restores the paper's values.

A particle is a point: the model has no shape state, draws nothing, pushes nothing and never resets.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from gws.planners.measurement.geometry import line_frame, line_length
from gws.planners.measurement.model import Injection, ShapeState
from gws.planners.touch_observations import ScanResult

FloatArray = npt.NDArray[np.float32]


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

    # ------------------------------------------------- the filter's interface (model.TouchModel)
    def prior(self, n: int, rng: np.random.Generator) -> ShapeState:
        """No shapes."""
        return ()

    def jitter(self, state: ShapeState, rng: np.random.Generator) -> ShapeState:
        """No shapes to move."""
        return state

    def measure(self, xy: FloatArray, state: ShapeState, scan: ScanResult, lo: FloatArray, hi: FloatArray,
                ) -> tuple[FloatArray, FloatArray | None]:
        """:func:`measurement_likelihood` of the particles; a blocked descent says nothing (no shapes to
        weigh), and nothing is pushed."""
        if scan.blocked:
            return np.ones(xy.shape[1], np.float32), None
        return measurement_likelihood(xy.T, scan, self), None

    def sensor_reset(self, scan: ScanResult, prior: FloatArray, factor: FloatArray, lo: FloatArray,
                     hi: FloatArray, rng: np.random.Generator) -> Injection | None:
        """Never: the paper's filter has no sensor resetting."""
        return None

    def predicted_touches(self, particles: FloatArray, state: ShapeState, starts: FloatArray, ends: FloatArray,
                          ) -> tuple[npt.NDArray[np.int8], FloatArray] | None:
        """None: without shapes the planner uses its own prior disk."""
        return None

    def radii(self, state: ShapeState) -> FloatArray | None:
        """None: a particle is a point."""
        return None

    def ellipses(self, state: ShapeState) -> tuple[FloatArray, FloatArray, FloatArray] | None:
        """None: a particle is a point."""
        return None


def measurement_likelihood(
    particles: FloatArray, scan: ScanResult, model: MeasurementModel | None = None
) -> FloatArray:
    """Per-particle weight factors (n,) float32 of the occupancy measurement model (see module doc)."""
    m = model if model is not None else MeasurementModel()
    p = particles
    ux, uy = scan.direction
    along, left = line_frame(p, scan)
    perp = -left
    t_end = scan.swept_length if scan.contact is not None else line_length(scan)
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
