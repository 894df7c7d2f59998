"""Operations on particle sets: systematic resampling and reflection into a box.

Shared by the particle filter (:mod:`gws.planners.particle_filter`), the measurement models that draw or
jitter per-particle shapes (:mod:`gws.planners.measurement`) and the scan planner's subsampling of the
belief. Vectorised numpy, no Python loop over particles; depends on numpy only.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float32]
IndexArray = npt.NDArray[np.intp]


def systematic_resample(
    weights: npt.ArrayLike, rng: np.random.Generator, n_out: int | None = None
) -> IndexArray:
    """Indices of a systematic resample of ``weights`` (need not be normalised; must sum > 0).

    One uniform offset u places m evenly spaced pointers (u + i) / m on the normalised cumulative sum
    (m = ``n_out``, default len(weights)); index i is chosen ``floor(m w_i)`` or ``ceil(m w_i)`` times.
    cumsum + searchsorted, no Python loop. The cumulative sum runs in float64 so that the counts keep
    that bound at 50,000 particles.
    """
    w = np.asarray(weights)
    n = w.shape[0]
    m = n if n_out is None else int(n_out)
    if n == 0 or m == 0:
        return np.empty(0, dtype=np.intp)
    cum = np.cumsum(w, dtype=np.float64)
    total = cum[-1]
    if not (np.isfinite(total) and total > 0.0):
        raise ValueError("weights must be finite and sum to a positive number")
    positions = (np.arange(m, dtype=np.float64) + rng.random()) * (total / m)
    idx = np.searchsorted(cum, positions, side="right")
    np.minimum(idx, n - 1, out=idx)
    return idx


def reflect_into_box(xy: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """Reflect points (n, d) at the box walls into [lo, hi] (d values each), in place (returned).

    One reflection per wall, then a clip for the rare point that would need two (a jump larger than the
    box). Works column by column, so a (d, n) array seen as its transpose is processed contiguously.
    """
    for k in range(xy.shape[1]):
        col = xy[:, k]
        a, b = np.float32(lo[k]), np.float32(hi[k])
        np.subtract(col, a, out=col)
        np.abs(col, out=col)
        np.add(col, a, out=col)
        np.subtract(b, col, out=col)
        np.abs(col, out=col)
        np.subtract(b, col, out=col)
        np.clip(col, a, b, out=col)
    return xy
