"""Beyond the disk (issue 16): the measurement model of object ellipses, :class:`EllipseModel`.

The disk model's rules (:mod:`gws.planners.measurement.disk`) with each sensor's touch where its line
enters the ellipse grown by the sensor's radius, so that bars and bricks are found with their extent and
yaw. Vectorised numpy in float32; depends on numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from gws.planners.measurement.disk import DiskModel, Sensor, SensorTouch, touch_likelihood
from gws.planners.measurement.model import ShapeState
from gws.planners.particles import reflect_into_box
from gws.planners.touch_observations import ScanResult

FloatArray = npt.NDArray[np.float32]


@dataclass(frozen=True)
class EllipseModel(DiskModel):
    """Beyond the disk: each particle is an object *ellipse* (issue 16): centre (x, y), semi-major axis a
    (drawn over ``radius_range``, jittered by ``radius_sigma`` as the disk's radius), aspect k = b / a over
    ``aspect_range`` (jittered by ``aspect_sigma``) and yaw (any, jittered by ``yaw_sigma``). A sensor of
    radius rho touches the ellipse grown to semi-axes (a + rho, b + rho) (the exact grown shape is a
    rounded one; the grown ellipse is within rho (1 - 1/sqrt 2) of it). With k = 1 it is the disk model,
    number for number; a bar touched from two sides and along its length is found with its yaw and extent.
    The weights are the disk model's (``contact_sigma``, ``miss_weight``, ``stray_weight``, ``lead``).

    Its shape state (:data:`~gws.planners.measurement.model.ShapeState`) is ``(a, k, yaw)``.
    """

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

    # ------------------------------------------------- the filter's interface (model.TouchModel)
    def prior(self, n: int, rng: np.random.Generator) -> ShapeState:
        """The disk's radii as semi-major axes, then aspects uniform over ``aspect_range``, then yaws uniform
        over [-pi/2, pi/2): three float32 draws per particle, in that order."""
        (a,) = super().prior(n, rng)
        klo, khi = self.aspect_range
        k = (np.float32(klo) + rng.random(n, dtype=np.float32) * np.float32(khi - klo))
        yaw = (rng.random(n, dtype=np.float32) * np.float32(np.pi) - np.float32(np.pi / 2))
        return a, k, yaw

    def jitter(self, state: ShapeState, rng: np.random.Generator) -> ShapeState:
        """The disk's step on a, then the aspects by ``aspect_sigma`` (reflected into ``aspect_range``) and the
        yaws by ``yaw_sigma``: one normal draw per particle each, in that order, even where a sigma is 0."""
        a, k, yaw = super().jitter(state, rng)
        k = k + np.float32(self.aspect_sigma) * rng.standard_normal(k.shape[0], dtype=np.float32)
        klo, khi = self.aspect_range
        k = reflect_into_box(k[:, None], np.array([klo], np.float32), np.array([khi], np.float32))[:, 0]
        yaw = yaw + np.float32(self.yaw_sigma) * rng.standard_normal(yaw.shape[0], dtype=np.float32)
        return a, k, yaw

    def ellipses(self, state: ShapeState) -> tuple[FloatArray, FloatArray, FloatArray] | None:
        """Per particle (a, b, yaw)."""
        return self._outline(state)

    # ------------------------------------------------- the shape's hooks (DiskModel's)
    def _touch(self, state: ShapeState, scan: ScanResult) -> SensorTouch:
        a, k, yaw = state
        return _ellipse_touch(a, k, yaw, scan)

    def _lines_touch(self, state: ShapeState, u: FloatArray) -> SensorTouch:
        a, k, yaw = state
        phi = (yaw - np.arctan2(u[:, 1], u[:, 0])[None, :]).astype(np.float32)
        return _grown_ellipse_touch(a, a * k, (np.cos(phi), np.sin(phi)))  # the sensors share the angles

    def _outline(self, state: ShapeState) -> tuple[FloatArray, FloatArray, FloatArray]:
        a, k, yaw = state
        return a, a * k, yaw

    def _half_extents(self, state: ShapeState) -> FloatArray:
        return np.stack(ellipse_half_extents(*self._outline(state)))

    def _touching(self, scan: ScanResult, n: int, rng: np.random.Generator) -> tuple[FloatArray, ShapeState]:
        xy, a, k, yaw = ellipses_touching(scan, self, n, rng)
        return xy, (a, k, yaw)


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
    return touch_likelihood(particles, scan, model, _ellipse_touch(a, k, yaw, scan))


def _ellipse_touch(a: FloatArray, k: FloatArray, yaw: FloatArray, scan: ScanResult) -> SensorTouch:
    """The :data:`SensorTouch` of object ellipses (a, k, yaw) along ``scan``."""
    ux, uy = scan.direction
    phi = (yaw - np.float32(math.atan2(uy, ux))).astype(np.float32)
    return _grown_ellipse_touch(a, a * k, (np.cos(phi), np.sin(phi)))


def _grown_ellipse_touch(a: FloatArray, b: FloatArray, trig: tuple[FloatArray, FloatArray]) -> SensorTouch:
    """The :data:`SensorTouch` of ellipses of semi-axes (a, b) whose major axes are at the angles of cosine
    and sine ``trig`` to the sensors' lines, each sensor touching the ellipse grown by its radius."""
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
