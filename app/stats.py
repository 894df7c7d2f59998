"""Statistics of the evaluation tables: a rate's interval, and the paired comparison of two conditions.

The tables compare decision makers over the *same* scenes (episode i of every condition meets the same
object at the same pose), and the episodes cluster by object (8 or 5 per object): episodes of one object
succeed or fail together far more than episodes of different objects. So a learned-vs-baseline row gets

- :func:`wilson`: each rate's Wilson score interval (as before; it treats episodes as independent, which
  is right for "what would another episode of these objects give" and too narrow for "another set of
  objects");
- :func:`paired_bootstrap`: the paired difference of the two rates with a percentile interval from a
  bootstrap over *objects* (resampling objects with replacement and keeping each object's episodes
  together), the interval that answers "would the gain hold on other objects like these";
- :func:`mcnemar_exact`: the exact McNemar test on the discordant pairs (episodes that one condition
  grasped and the other did not), a two-sided binomial test of those counts against 1/2.

All rates and differences are proportions in [0, 1] (multiply by 100 for percent). scipy does the
binomial work (:func:`scipy.stats.binomtest`); the bootstrap is numpy, vectorised over the replicates
(the whole 10,000-replicate bootstrap of 1,040 episodes costs milliseconds).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from scipy.stats import binomtest

DEFAULT_BOOT = 10_000
"""Bootstrap replicates by default: the percentile interval's ends move by about 0.3 points between seeds."""


class PairedDifference(NamedTuple):
    """``difference`` = mean(a) - mean(b) over the paired items; ``interval`` its (low, high) bootstrap
    percentile interval at ``level``; ``groups`` the number of clusters (objects) resampled."""

    difference: float
    interval: tuple[float, float]
    level: float
    n_boot: int
    groups: int


class McNemar(NamedTuple):
    """``a_only``: items a succeeded on and b did not; ``b_only`` the reverse; ``p_value`` two-sided, exact
    (1.0 when there is no discordant pair)."""

    a_only: int
    b_only: int
    p_value: float


def wilson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of ``k`` successes in ``n`` trials, as proportions (low, high).

    ``n = 0`` gives (0, 1): nothing is known. ``k = 0`` gives low exactly 0, ``k = n`` high exactly 1."""
    k, n = int(k), int(n)
    if n < 0 or not 0 <= k <= max(n, 0):
        raise ValueError(f"wilson: k = {k}, n = {n}: expected 0 <= k <= n")
    _check_level(level, "wilson")
    if n == 0:
        return (0.0, 1.0)
    ci = binomtest(k, n).proportion_ci(confidence_level=level, method="wilson")
    return (float(ci.low), float(ci.high))


def _outcomes(x: Any, name: str, fn: str) -> np.ndarray:
    arr = np.asarray(x)
    if arr.ndim != 1:
        raise ValueError(f"{fn}: {name} has shape {arr.shape}: expected a 1-D sequence of 0/1 outcomes")
    if arr.dtype != bool and not np.isin(arr, (0, 1)).all():
        raise ValueError(f"{fn}: {name} holds {sorted(set(arr.tolist()) - {0, 1})[:3]}: expected 0/1 outcomes")
    return arr.astype(np.float64)


def _check_level(level: float, fn: str) -> None:
    if not 0.0 < level < 1.0:
        raise ValueError(f"{fn}: level = {level!r}: expected a confidence level in (0, 1), e.g. 0.95")


def paired_bootstrap(a: Sequence[int] | np.ndarray, b: Sequence[int] | np.ndarray, groups: Sequence[Any] | np.ndarray,
                     n_boot: int = DEFAULT_BOOT, rng: np.random.Generator | int | None = None,
                     level: float = 0.95) -> PairedDifference:
    """The paired difference mean(a) - mean(b) with a bootstrap-over-groups percentile interval.

    ``a[i]`` and ``b[i]`` are the 0/1 outcomes of the two conditions on the same item (episode) i, and
    ``groups[i]`` its cluster (the object). Each replicate draws as many groups as there are, with
    replacement, takes every item of each drawn group (a group drawn twice counts twice), and computes
    the difference of the two rates over those items: sum of (a - b) over the drawn items / their number.
    Unequal group sizes are handled by that ratio. ``rng``: a numpy Generator or a seed (None: seed 0, so
    a report is reproducible)."""
    fn = "paired_bootstrap"
    a_arr, b_arr = _outcomes(a, "a", fn), _outcomes(b, "b", fn)
    g_arr = np.asarray(groups)
    if not (len(a_arr) == len(b_arr) == len(g_arr)):
        raise ValueError(f"{fn}: a, b and groups have lengths {len(a_arr)}, {len(b_arr)}, {len(g_arr)}: "
                         "expected one outcome of each condition and one group per paired item")
    if len(a_arr) == 0:
        raise ValueError(f"{fn}: no paired items: expected at least one")
    if int(n_boot) < 1:
        raise ValueError(f"{fn}: n_boot = {n_boot!r}: expected a number of replicates >= 1")
    _check_level(level, fn)
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(0 if rng is None else rng)
    _, inverse = np.unique(g_arr, return_inverse=True)
    n_groups = int(inverse.max()) + 1
    d_sum = np.bincount(inverse, weights=a_arr - b_arr, minlength=n_groups)
    count = np.bincount(inverse, minlength=n_groups).astype(np.float64)
    diff = float(d_sum.sum() / count.sum())
    # times each group is drawn in each replicate: (n_boot, n_groups), rows sum to n_groups
    weights = gen.multinomial(n_groups, np.full(n_groups, 1.0 / n_groups), size=int(n_boot)).astype(np.float64)
    reps = (weights @ d_sum) / (weights @ count)
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(reps, [alpha, 1.0 - alpha])
    return PairedDifference(diff, (float(lo), float(hi)), float(level), int(n_boot), n_groups)


def mcnemar_exact(a: Sequence[int] | np.ndarray, b: Sequence[int] | np.ndarray) -> McNemar:
    """Exact McNemar test of paired 0/1 outcomes: the discordant pairs (a 1 and b 0, or a 0 and b 1) and
    the two-sided binomial p-value of their split against 1/2 (``scipy.stats.binomtest``)."""
    fn = "mcnemar_exact"
    a_arr, b_arr = _outcomes(a, "a", fn), _outcomes(b, "b", fn)
    if len(a_arr) != len(b_arr):
        raise ValueError(f"{fn}: a and b have lengths {len(a_arr)}, {len(b_arr)}: expected paired outcomes")
    a_only = int(np.sum((a_arr == 1) & (b_arr == 0)))
    b_only = int(np.sum((a_arr == 0) & (b_arr == 1)))
    if a_only + b_only == 0:
        return McNemar(0, 0, 1.0)
    return McNemar(a_only, b_only, float(binomtest(a_only, a_only + b_only, 0.5).pvalue))


def paired_comparison(a: Sequence[int] | np.ndarray, b: Sequence[int] | np.ndarray, groups: Sequence[Any] | np.ndarray,
                      n_boot: int = DEFAULT_BOOT, rng: np.random.Generator | int | None = None) -> dict[str, Any]:
    """One paired row of a table, learned ``a`` against baseline ``b`` over the same items (``groups``: each
    item's object), in percent: both rates, the difference with its object-bootstrap 95 % interval
    (:func:`paired_bootstrap`) and the discordant items with their exact McNemar p (:func:`mcnemar_exact`)."""
    a_arr, b_arr = np.asarray(a, bool), np.asarray(b, bool)
    boot = paired_bootstrap(a_arr, b_arr, groups, n_boot=n_boot, rng=rng)
    test = mcnemar_exact(a_arr, b_arr)
    return {"learned_rate": 100 * float(a_arr.mean()), "baseline_rate": 100 * float(b_arr.mean()),
            "difference": 100 * boot.difference, "ci95": [100 * v for v in boot.interval],
            "learned_only": test.a_only, "baseline_only": test.b_only, "mcnemar_p": test.p_value}
