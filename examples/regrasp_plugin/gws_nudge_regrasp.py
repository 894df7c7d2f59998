"""A re-grasp policy as a gws plugin: ``policy.regrasp: {type: nudge, turn: 0.3, drop: 0.01}``.

The policy (the ``RegraspPolicy`` Protocol of gws.skills.decisions) is asked for an adjustment
(dx, dy, dz, dtheta) of a grasp that the stability estimator judged unstable; this one turns the hand by
``turn`` and lowers it by ``drop``, whatever the grasp felt (a lab's own would read ``features``, the
haptic features H, or ``record``, the grasp's forces and finger positions). Its options dataclass is what
the entry point names: its keys are checked like the shipped types' (``spec`` ranges), and ``BACKEND``
names the builder that makes the policy from them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from gws.config import spec


@dataclass(frozen=True)
class NudgeOptions:
    """``policy.regrasp: {type: nudge}``: a fixed turn and drop per re-grasp."""

    BACKEND: ClassVar[str] = "gws_nudge_regrasp:build_nudge"
    type: str = "nudge"
    turn: float = spec(0.3, lo=-1.0, hi=1.0, doc="rad the hand turns per re-grasp")
    drop: float = spec(0.01, lo=0.0, hi=0.03, doc="m the hand goes down per re-grasp")


@dataclass(frozen=True)
class Nudge:
    """The policy the tree's Adjust leaf asks."""

    turn: float
    drop: float
    name: str = "nudge (examples/regrasp_plugin)"

    def adjustment(self, features: np.ndarray | None, record: Any, rng: np.random.Generator) -> np.ndarray:
        return np.array([0.0, 0.0, -self.drop, self.turn])


def build_nudge(options: NudgeOptions, config: Any) -> Nudge:
    """The builder: the options and the whole configuration in, the policy out."""
    return Nudge(turn=options.turn, drop=options.drop)
