"""app/stats.py: Wilson intervals, the paired bootstrap over objects, the exact McNemar test, against
hand-computed cases."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from gws.app.stats import mcnemar_exact, paired_bootstrap, paired_comparison, wilson


# --- Wilson ----------------------------------------------------------------------------------------------------
def _wilson_by_hand(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    p = k / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return centre - half, centre + half


def test_wilson_matches_the_formula():
    assert wilson(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    for k, n in [(1, 10), (7, 40), (33, 80), (139, 160)]:
        assert wilson(k, n) == pytest.approx(_wilson_by_hand(k, n), abs=1e-12)


def test_wilson_edges_and_level():
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0
    assert wilson(0, 0) == (0.0, 1.0)
    lo90, hi90 = wilson(20, 50, level=0.90)
    lo95, hi95 = wilson(20, 50)
    assert lo95 < lo90 < 0.4 < hi90 < hi95
    assert (lo90, hi90) == pytest.approx(_wilson_by_hand(20, 50, z=1.6448536269514722), abs=1e-12)
    for bad in [(11, 10), (-1, 5)]:
        with pytest.raises(ValueError, match="expected 0 <= k <= n"):
            wilson(*bad)
    with pytest.raises(ValueError, match="level"):
        wilson(1, 2, level=95)


# --- McNemar ---------------------------------------------------------------------------------------------------
def test_mcnemar_28_vs_2_discordant():
    # 30 discordant pairs split 28 : 2, plus concordant ones that must not matter
    a = [1] * 28 + [0] * 2 + [1] * 40 + [0] * 90
    b = [0] * 28 + [1] * 2 + [1] * 40 + [0] * 90
    m = mcnemar_exact(a, b)
    assert (m.a_only, m.b_only) == (28, 2)
    # two-sided: 2 * P(X <= 2), X ~ Bin(30, 1/2) = 2 * (1 + 30 + 435) / 2**30
    assert m.p_value == pytest.approx(2 * (1 + 30 + 435) / 2 ** 30, rel=1e-12)
    assert mcnemar_exact(b, a) == (2, 28, m.p_value)


def test_mcnemar_small_and_empty():
    # 3 : 1 discordant: 2 * P(X <= 1), X ~ Bin(4, 1/2) = 2 * 5 / 16
    assert mcnemar_exact([1, 1, 1, 0, 1], [0, 0, 0, 1, 1]).p_value == pytest.approx(10 / 16)
    assert mcnemar_exact([1, 0, 1], [1, 0, 1]) == (0, 0, 1.0)
    assert mcnemar_exact([True, False], [False, False]) == (1, 0, 1.0)
    with pytest.raises(ValueError, match="lengths 2, 3"):
        mcnemar_exact([1, 0], [1, 0, 1])
    with pytest.raises(ValueError, match="0/1 outcomes"):
        mcnemar_exact([1, 2], [1, 0])


# --- the paired bootstrap --------------------------------------------------------------------------------------
def test_bootstrap_two_objects_by_hand():
    # two objects of 4 episodes: object x gains on every episode (+1), object y on none (0). Resampling the
    # two objects gives {x, x} (1/4: +1), {x, y} (1/2: +0.5), {y, y} (1/4: 0): the 95 % interval is [0, 1]
    a = [1] * 4 + [0] * 4
    b = [0] * 8
    groups = ["x"] * 4 + ["y"] * 4
    r = paired_bootstrap(a, b, groups, n_boot=4000, rng=1)
    assert r.difference == pytest.approx(0.5)
    assert r.interval == (0.0, 1.0)
    assert r.groups == 2 and r.n_boot == 4000 and r.level == 0.95


def test_bootstrap_interval_widens_when_episodes_cluster_by_object():
    n_obj, per = 10, 8
    groups = np.repeat(np.arange(n_obj), per)
    b = np.zeros(n_obj * per, int)
    # clustered: half the objects gain on all their episodes, the other half on none
    clustered = np.repeat([1, 0] * (n_obj // 2), per)
    # spread: every object gains on half its episodes (same 0.5 mean difference)
    spread = np.tile([1, 0] * (per // 2), n_obj)
    rc = paired_bootstrap(clustered, b, groups, rng=0)
    rs = paired_bootstrap(spread, b, groups, rng=0)
    # the same episodes, each its own group (what an independent-episode interval assumes)
    ri = paired_bootstrap(clustered, b, np.arange(n_obj * per), rng=0)
    assert rc.difference == rs.difference == ri.difference == pytest.approx(0.5)
    assert rs.interval == pytest.approx((0.5, 0.5))  # every object shows the same gain
    width = {k: r.interval[1] - r.interval[0] for k, r in {"c": rc, "s": rs, "i": ri}.items()}
    assert width["c"] > 2 * width["i"] > 0
    # clustered by objects: about +-1.96 * sqrt(0.25 / 10) = +-0.31
    assert rc.interval == pytest.approx((0.2, 0.8), abs=0.05)
    assert ri.interval == pytest.approx((0.5 - 1.96 * math.sqrt(0.25 / 80), 0.5 + 1.96 * math.sqrt(0.25 / 80)),
                                        abs=0.03)


def test_bootstrap_unequal_groups_reproducible_and_level():
    a = [1, 1, 1, 0, 1, 0, 0, 1, 1, 1, 0]
    b = [0, 1, 0, 0, 0, 0, 1, 1, 0, 0, 0]
    groups = ["m", "m", "m", "m", "m", "c", "c", "d", "d", "d", "d"]
    r1 = paired_bootstrap(a, b, groups, rng=np.random.default_rng(7))
    r2 = paired_bootstrap(a, b, groups, rng=np.random.default_rng(7))
    assert r1 == r2
    assert r1.difference == pytest.approx((7 - 3) / 11)
    lo, hi = r1.interval
    assert lo <= r1.difference <= hi
    r80 = paired_bootstrap(a, b, groups, rng=7, level=0.8)
    assert lo <= r80.interval[0] <= r80.interval[1] <= hi
    with pytest.raises(ValueError, match="lengths 11, 11, 3"):
        paired_bootstrap(a, b, groups[:3])
    with pytest.raises(ValueError, match="n_boot"):
        paired_bootstrap(a, b, groups, n_boot=0)


def test_bootstrap_costs_milliseconds_on_1040_episodes():
    rng = np.random.default_rng(3)
    n = 1040
    groups = rng.integers(0, 20, n)
    a, b = rng.integers(0, 2, n), rng.integers(0, 2, n)
    t0 = time.perf_counter()
    for _ in range(6):  # the report's pairs
        paired_bootstrap(a, b, groups, n_boot=10_000, rng=rng)
    assert time.perf_counter() - t0 < 5.0


def test_a_paired_row_is_the_bootstrap_and_mcnemar_in_percent() -> None:
    a = [1, 1, 0, 1, 0, 1, 1, 0]
    b = [0, 1, 0, 0, 0, 1, 0, 1]
    objects = ["x", "x", "y", "y", "z", "z", "w", "w"]
    row = paired_comparison(a, b, objects, n_boot=500, rng=3)
    boot = paired_bootstrap(a, b, objects, n_boot=500, rng=3)
    test = mcnemar_exact(a, b)
    assert row["learned_rate"] == 62.5 and row["baseline_rate"] == 37.5
    assert row["difference"] == pytest.approx(25.0) and row["ci95"] == [100 * v for v in boot.interval]
    assert (row["learned_only"], row["baseline_only"], row["mcnemar_p"]) == (3, 1, test.p_value)
