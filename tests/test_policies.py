"""The paper's baselines behind the tree's decision Protocols."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from gws.planners.policies import LiftTest, NoEncoder, RandomRegrasp
from gws.skills.decisions import HapticEncoder, RegraspPolicy, StabilityEstimator


def test_random_regrasp_is_uniform_within_the_spec_ranges() -> None:
    policy = RandomRegrasp()
    assert isinstance(policy, RegraspPolicy)
    rng = np.random.default_rng(0)
    d = np.array([policy.adjustment(None, None, rng) for _ in range(4000)])
    limits = np.array([0.025, 0.025, 0.025, math.pi / 4])
    assert d.shape == (4000, 4)
    assert np.all(np.abs(d) <= limits)
    np.testing.assert_allclose(np.abs(d).max(axis=0), limits, rtol=0.01)  # reaches the ends
    np.testing.assert_allclose(d.mean(axis=0), 0.0, atol=0.05 * limits.max())
    np.testing.assert_allclose(d.std(axis=0), limits / math.sqrt(3), rtol=0.05)  # uniform


def test_lift_test_and_no_encoder() -> None:
    assert isinstance(LiftTest(), StabilityEstimator) and isinstance(NoEncoder(), HapticEncoder)
    assert LiftTest().after_lift  # it decides on what the lift showed (tests/test_lift_check.py)
    assert NoEncoder().encode(SimpleNamespace()) is None


# --- the re-grasp bins, defined once beside the adjustment limits ---------------------------------------------
def test_bins_cut_each_dimension_into_five_and_round_trip() -> None:
    from gws.planners.grasp_sampler import REGRASP_BINS, REGRASP_LIMITS, adjustment_bins, bin_centres, bins_adjustment

    centres = bin_centres()
    assert centres.shape == (4, REGRASP_BINS) == (4, 5)
    np.testing.assert_allclose(centres[0], [-0.02, -0.01, 0.0, 0.01, 0.02])
    np.testing.assert_allclose(centres[3], np.pi / 4 * np.array([-0.8, -0.4, 0.0, 0.4, 0.8]))
    idx = np.array([[0, 1, 2, 3], [4, 4, 0, 2]])
    assert (adjustment_bins(bins_adjustment(idx)) == idx).all()
    # the limits themselves fall into the outer bins, and each bin's edges into the bin above
    assert adjustment_bins(-REGRASP_LIMITS).tolist() == [0, 0, 0, 0]
    assert adjustment_bins(REGRASP_LIMITS).tolist() == [4, 4, 4, 4]
    assert adjustment_bins(np.array([-0.015, 0.005, 0.0049, 0.0])).tolist() == [1, 3, 2, 2]
    with pytest.raises(ValueError, match="0..4"):
        bins_adjustment(np.array([0, 5, 0, 0]))
