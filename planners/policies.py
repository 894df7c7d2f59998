"""The paper's baselines for the decisions the tree delegates (:mod:`gws.skills.decisions`), each with its
``policy:`` options dataclass and builder.

``policy.encoder: {type: none}`` (:class:`NoEncoder`), ``policy.stability: {type: lift_test}``
(:class:`LiftTest`) and ``policy.regrasp: {type: random}`` (:class:`RandomRegrasp`); the initial grasp's
random baseline is :class:`gws.planners.grasp_sampler.RandomGraspPolicy`. The learned models of
``gws.models`` implement the same Protocols and plug in through the same ``type:`` mechanism.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from gws.planners.grasp_sampler import REGRASP_LIMITS, sample_adjustment
from gws.skills.interaction import GraspRecord


@dataclass(frozen=True)
class NoEncoder:
    """Baseline: the paper's baselines decide without haptic features."""

    name: str = "none (baseline)"

    def encode(self, record: GraspRecord) -> np.ndarray | None:
        return None


@dataclass(frozen=True)
class LiftTest:
    """Baseline stability: the grasp interaction's own lift test, p = 1 if the object was still held."""

    name: str = "lift test (baseline)"

    def probability(self, features: np.ndarray | None, record: GraspRecord) -> float:
        return 1.0 if record.success else 0.0


@dataclass(frozen=True)
class RandomRegrasp:
    """Baseline re-grasp: an adjustment drawn uniformly within the paper's ranges, +-``limits``
    (docs/method.md#re-grasping)."""

    limits: tuple[float, float, float, float] = tuple(REGRASP_LIMITS)  # type: ignore[assignment]
    name: str = "random re-grasp (baseline)"

    def adjustment(self, features: np.ndarray | None, record: GraspRecord, rng: np.random.Generator) -> np.ndarray:
        return sample_adjustment(rng, np.asarray(self.limits))


# --- policy options and builders (the ``policy:`` section's types) -------------------------------------------
@dataclass(frozen=True)
class NoEncoderOptions:
    """``policy.encoder: {type: none}``: no haptic features (the baselines decide without them)."""

    BACKEND: ClassVar[str] = "gws.planners.policies:build_no_encoder"
    type: str = "none"


@dataclass(frozen=True)
class LiftTestOptions:
    """``policy.stability: {type: lift_test}``: the lift test of the grasp interaction."""

    BACKEND: ClassVar[str] = "gws.planners.policies:build_lift_test"
    type: str = "lift_test"


@dataclass(frozen=True)
class RandomRegraspOptions:
    """``policy.regrasp: {type: random}``: uniform adjustments within the re-grasp ranges."""

    BACKEND: ClassVar[str] = "gws.planners.policies:build_random_regrasp"
    type: str = "random"


def build_no_encoder(options: NoEncoderOptions, config: Any) -> NoEncoder:
    return NoEncoder()


def build_lift_test(options: LiftTestOptions, config: Any) -> LiftTest:
    return LiftTest()


def build_random_regrasp(options: RandomRegraspOptions, config: Any) -> RandomRegrasp:
    return RandomRegrasp()
