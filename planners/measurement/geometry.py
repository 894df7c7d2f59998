"""Scan-line geometry the measurement models share: particles in a line's frame (one scan, or many candidate
lines at once for the predictive models) and the hand's footprint against object ellipses. Float32 in,
float32 out; depends on numpy only."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from gws.planners.touch_observations import ScanResult

FloatArray = npt.NDArray[np.float32]

_EPS = 1e-9


def line_frame(particles: FloatArray, scan: ScanResult) -> tuple[FloatArray, FloatArray]:
    """Particles (n, 2) in the scan's frame: the distance along it from its start, and to its left."""
    ux, uy = (np.float32(v) for v in scan.direction)
    px = particles[:, 0] - np.float32(scan.start[0])
    py = particles[:, 1] - np.float32(scan.start[1])
    return px * ux + py * uy, py * ux - px * uy


def line_length(scan: ScanResult) -> float:
    """The commanded path's length, start to end (m)."""
    return float(np.hypot(scan.end[0] - scan.start[0], scan.end[1] - scan.start[1]))


def lines_frame(particles: FloatArray, starts: FloatArray, ends: FloatArray,
                ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Particles (n, 2) in the frames of lines ``starts`` / ``ends`` (C, 2): each line's length (C,) and
    direction (C, 2), and each particle's progress along each line from its start and offset to its left,
    (n, C) each; float32 for float32 input. The predictive models' common geometry
    (:meth:`~gws.planners.measurement.disk.DiskModel.predicted_touches`,
    :func:`gws.planners.scan.predicted_first_contact`)."""
    d = (ends - starts).astype(np.float32)
    length = np.sqrt((d * d).sum(axis=1))
    u = d / np.maximum(length, np.float32(_EPS))[:, None]
    rx = particles[:, 0:1] - starts[None, :, 0]  # (n, C)
    ry = particles[:, 1:2] - starts[None, :, 1]
    return length, u, rx * u[None, :, 0] + ry * u[None, :, 1], ry * u[None, :, 0] - rx * u[None, :, 1]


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
