"""The decisions the grasping tree delegates, as Protocols: the initial grasp, the haptic encoder, the
stability estimator and the re-grasp policy.

The paper's loop (docs/method.md): g1 from the initial policy; then per trial H = encoder(O) of the grasp's
record, p = stability(H); stop when p > threshold, else g <- g + regrasp(H). The baselines
(:mod:`gws.planners.policies`, :mod:`gws.planners.grasp_sampler`, :mod:`gws.planners.vision`) and the
learned models (:mod:`gws.models`) implement these, and ``policy:`` in the config picks one of each by its
``type:``. Every decision reads only what the robot observes: the :class:`GraspRecord` of the grasp (its
haptics, controls and events), never the simulator's state.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from gws.hal.types import GraspPose, GripperMode
from gws.skills.interaction import GraspRecord


@runtime_checkable
class InitialGraspPolicy(Protocol):
    """g1 around the location estimate (x, y): the paper's random policy, or a vision policy."""

    def __call__(self, x: float, y: float, *, rng: np.random.Generator) -> tuple[GraspPose, GripperMode]: ...


@runtime_checkable
class HapticEncoder(Protocol):
    """Features H of one grasp interaction's haptics (and controls); ``None`` if the policy needs none."""

    name: str

    def encode(self, record: GraspRecord) -> np.ndarray | None: ...


@runtime_checkable
class StabilityEstimator(Protocol):
    """The probability that the current grasp holds the object."""

    name: str

    def probability(self, features: np.ndarray | None, record: GraspRecord) -> float: ...


@runtime_checkable
class RegraspPolicy(Protocol):
    """The adjustment (dx, dy, dz, dtheta) to apply to the current grasp."""

    name: str

    def adjustment(self, features: np.ndarray | None, record: GraspRecord,
                   rng: np.random.Generator) -> np.ndarray: ...
