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

from gws.config import spec
from gws.planners.grasp_sampler import REGRASP_LIMITS, sample_adjustment
from gws.skills.interaction import GraspRecord
from gws.skills.lift_check import LiftCheck


@dataclass(frozen=True)
class NoEncoder:
    """Baseline: the paper's baselines decide without haptic features."""

    name: str = "none (baseline)"

    def encode(self, record: GraspRecord) -> np.ndarray | None:
        return None


@dataclass(frozen=True)
class LiftTest:
    """Baseline stability: the observable lift test. The tree lifts and holds first (``after_lift``), then
    p = 1 if :meth:`LiftCheck.held_in_record <gws.skills.lift_check.LiftCheck.held_in_record>` says the
    object is still held (from the finger positions and the fingertip forces at the end of the hold), else 0.
    It never reads the record's label."""

    check: LiftCheck = LiftCheck()
    name: str = "lift test (baseline)"
    after_lift = True  # not a field: the lift test always decides after the lift
    threshold = 0.5  # not a field: p is 0 or 1, so any threshold in (0, 1) decides alike

    def probability(self, features: np.ndarray | None, record: GraspRecord) -> float:
        return 1.0 if self.check.held_in_record(record) else 0.0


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
    """``policy.stability: {type: lift_test}``: the observable lift test, with the thresholds of
    :class:`~gws.skills.lift_check.LiftCheck` (defaults calibrated on the training collection against the
    simulator's truth, docs/lift_check.md)."""

    BACKEND: ClassVar[str] = "gws.planners.policies:build_lift_test"
    type: str = "lift_test"
    window_s: float = spec(LiftCheck.window_s, lo=0.01, hi=10.0,
                           doc="s at the end of the hold the forces are averaged over")
    closed_position: float = spec(LiftCheck.closed_position, lo=1.0, hi=255.0,
                                  doc="a finger at or beyond this position (0-255) closed on nothing")
    min_fingers: int = spec(LiftCheck.min_fingers, lo=1, hi=3, doc="fingers that must stop short of closed_position")
    finger_force: float = spec(LiftCheck.finger_force, lo=0.0, hi=100.0,
                               doc="N a short finger's pad must feel to count (0: its position suffices)")
    min_force: float = spec(LiftCheck.min_force, lo=0.0, hi=300.0,
                            doc="N the three pads must feel together (0: no floor)")
    max_rise: float = spec(LiftCheck.max_rise, lo=0.0, hi=255.0,
                           doc="counts a finger may close over the last window_s and still count as stopped")

    def check(self) -> LiftCheck:
        """The :class:`~gws.skills.lift_check.LiftCheck` these options describe."""
        return LiftCheck(window_s=self.window_s, closed_position=self.closed_position, min_fingers=self.min_fingers,
                         finger_force=self.finger_force, min_force=self.min_force, max_rise=self.max_rise)


@dataclass(frozen=True)
class RandomRegraspOptions:
    """``policy.regrasp: {type: random}``: uniform adjustments within the re-grasp ranges."""

    BACKEND: ClassVar[str] = "gws.planners.policies:build_random_regrasp"
    type: str = "random"


def build_no_encoder(options: NoEncoderOptions, config: Any) -> NoEncoder:
    return NoEncoder()


def build_lift_test(options: LiftTestOptions, config: Any) -> LiftTest:
    return LiftTest(check=options.check())


def build_random_regrasp(options: RandomRegraspOptions, config: Any) -> RandomRegrasp:
    return RandomRegrasp()
