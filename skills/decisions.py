"""The decisions the grasping tree delegates, as Protocols: the initial grasp, the haptic encoder, the
stability estimator and the re-grasp policy.

The paper's loop (docs/method.md): g1 from the initial policy; then per trial H = encoder(O) of the grasp's
record, p = stability(H); stop when p > threshold, else g <- g + regrasp(H). The baselines
(:mod:`gws.planners.policies`, :mod:`gws.planners.grasp_sampler`, :mod:`gws.planners.vision`) and the
learned models (:mod:`gws.models`) implement these, and ``policy:`` in the config picks one of each by its
``type:``. Every decision reads only what the robot observes: the :class:`GraspRecord` of the grasp (its
haptics, controls and events), never the simulator's state. The nodes call them inside :func:`deciding`,
where every channel to the simulator's truth raises :class:`TruthLeak` (:mod:`gws.hal.robot`, the truth
boundary).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, TypeVar, runtime_checkable

import numpy as np

from gws.hal.robot import TruthLeak, deciding, deciding_now, refuse_truth
from gws.hal.types import CameraFrame, GraspPose, GripperMode
from gws.skills.interaction import GraspRecord


@runtime_checkable
class InitialGraspPolicy(Protocol):
    """g1 around the location estimate (x, y): the paper's random policy, or a vision policy. ``footprint``
    is the estimated object footprint (semi-axes a >= b, yaw of a) where localization gives one."""

    def __call__(self, x: float, y: float, *, rng: np.random.Generator,
                 footprint: tuple[float, float, float] | None = None) -> tuple[GraspPose, GripperMode]: ...


@runtime_checkable
class CameraGraspPolicy(Protocol):
    """g1 from one camera frame, with no location estimate (the policy localizes the object itself):
    ``policy.initial: vision``, or a lab's own vision policy. ``None`` when the frame shows no object.
    ``attempt`` counts the draws of this trial whose pose the arm refused (e.g. fingers into a wall)."""

    name: str

    def from_frame(self, frame: CameraFrame, *, rng: np.random.Generator,
                   attempt: int = 0) -> tuple[GraspPose, GripperMode] | None: ...


@runtime_checkable
class HapticEncoder(Protocol):
    """Features H of one grasp interaction's haptics (and controls); ``None`` if the policy needs none."""

    name: str

    def encode(self, record: GraspRecord) -> np.ndarray | None: ...


@runtime_checkable
class StabilityEstimator(Protocol):
    """The probability that the current grasp holds the object. ``after_lift`` False (the learned
    estimator): it decides on the closed grasp before the lift; True (the observable lift test): the tree
    lifts first and it decides on what the lift showed. Either way it sees the record without its label
    (:meth:`~gws.skills.interaction.GraspRecord.observed`). ``threshold`` is its own p threshold, which
    ``policy.p_threshold: null`` asks for (:func:`stability_threshold`): a learned one's is chosen on held-out
    episodes, the lift test's 0.5 (its p is 0 or 1)."""

    name: str
    after_lift: bool
    threshold: float

    def probability(self, features: np.ndarray | None, record: GraspRecord) -> float: ...


@runtime_checkable
class RegraspPolicy(Protocol):
    """The adjustment (dx, dy, dz, dtheta) to apply to the current grasp."""

    name: str

    def adjustment(self, features: np.ndarray | None, record: GraspRecord,
                   rng: np.random.Generator) -> np.ndarray: ...


def stability_threshold(p_threshold: float | None, estimator: StabilityEstimator) -> float:
    """The threshold Stability? compares p with: ``policy.p_threshold``, or with None (``null``) the
    estimator's own. The one place that resolves ``null``."""
    return float(estimator.threshold if p_threshold is None else p_threshold)


# --- the truth guard ------------------------------------------------------------------------------------------
# The boundary itself lives in gws.hal.robot (the robot's backend handles refuse there too); these are its
# names for the decision makers' side.
__all__ = ["CameraGraspPolicy", "HapticEncoder", "InitialGraspPolicy", "RegraspPolicy", "StabilityEstimator",
           "TruthLeak", "deciding", "deciding_now", "refuse_truth", "stability_threshold", "truth_guarded"]

T = TypeVar("T")


def truth_guarded(judge: Callable[[], T], channel: str = "the success judge") -> Callable[[], T]:
    """``judge`` (the simulator's success label, or another zero-argument view of its truth such as the
    object's position), refusing to answer inside :func:`deciding` with :class:`TruthLeak` naming
    ``channel``: the truth is for the records and the evaluation, a decision must not see it."""

    def guarded() -> T:
        refuse_truth(channel)
        return judge()

    return guarded
