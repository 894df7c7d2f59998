"""The decisions the grasping tree delegates, as Protocols, and the paper's baselines for them.

The tree's behaviours (InitialGrasp, Encode, Stability?, Adjust) call these; the learned models of
``gws.models`` implement the same Protocols and plug into the same behaviours. numpy only.

SPEC section 5: g1 from the initial policy; then per trial H = encoder(O), p = stability(H); stop when
p > threshold, else g <- g + regrasp(H).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from gws.planners.grasp_sampler import REGRASP_LIMITS, sample_adjustment


@runtime_checkable
class InitialGraspPolicy(Protocol):
    """g1 around the location estimate (x, y): the paper's random policy, or a vision policy."""

    def __call__(self, x: float, y: float, *, rng: np.random.Generator) -> tuple[Any, Any]: ...


@runtime_checkable
class HapticEncoder(Protocol):
    """Features H of one grasp interaction's haptics (and controls); ``None`` if the policy needs none."""

    name: str

    def encode(self, record: Any) -> np.ndarray | None: ...


@runtime_checkable
class StabilityEstimator(Protocol):
    """The probability that the current grasp holds the object."""

    name: str

    def probability(self, features: np.ndarray | None, record: Any) -> float: ...


@runtime_checkable
class RegraspPolicy(Protocol):
    """The adjustment (dx, dy, dz, dtheta) to apply to the current grasp."""

    name: str

    def adjustment(self, features: np.ndarray | None, record: Any, rng: np.random.Generator) -> np.ndarray: ...


@dataclass(frozen=True)
class NoEncoder:
    """Baseline: the paper's baselines decide without haptic features."""

    name: str = "none (baseline)"

    def encode(self, record: Any) -> np.ndarray | None:
        return None


@dataclass(frozen=True)
class LiftTest:
    """Baseline stability: the grasp interaction's own lift test, p = 1 if the object was still held."""

    name: str = "lift test (baseline)"

    def probability(self, features: np.ndarray | None, record: Any) -> float:
        return 1.0 if record.success else 0.0


@dataclass(frozen=True)
class RandomRegrasp:
    """Baseline re-grasp: an adjustment drawn uniformly within the SPEC ranges (+-``limits``)."""

    limits: tuple[float, float, float, float] = tuple(REGRASP_LIMITS)  # type: ignore[assignment]
    name: str = "random re-grasp (baseline)"

    def adjustment(self, features: np.ndarray | None, record: Any, rng: np.random.Generator) -> np.ndarray:
        return sample_adjustment(rng, np.asarray(self.limits))
