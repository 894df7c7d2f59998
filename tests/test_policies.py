"""The paper's baselines behind the tree's decision Protocols."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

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
    assert LiftTest().probability(None, SimpleNamespace(success=True)) == 1.0
    assert LiftTest().probability(None, SimpleNamespace(success=False)) == 0.0
    assert NoEncoder().encode(SimpleNamespace()) is None
