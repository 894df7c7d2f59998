"""Behaviours that decide without moving: Encode, Stability?, and the "fresh grasp?" check."""

from __future__ import annotations

import py_trees
from py_trees.common import Status

from gws.behaviors.base import blackboard
from gws.skills.decisions import HapticEncoder, StabilityEstimator


class _Deciding(py_trees.behaviour.Behaviour):
    def __init__(self, name: str, read: tuple[str, ...], write: tuple[str, ...]) -> None:
        super().__init__(name)
        self.bb = blackboard(self, read, write)


class Encode(_Deciding):
    """H = encoder(O) of the current grasp's haptics and controls (the conditional auto-encoder, or no
    features for the baselines).

    Blackboard: reads record; writes features."""

    def __init__(self, encoder: HapticEncoder, name: str = "Encode") -> None:
        super().__init__(name, read=("record",), write=("features",))
        self.encoder = encoder

    def update(self) -> Status:
        features = self.encoder.encode(self.bb.record)
        self.bb.features = features
        self.feedback_message = self.encoder.name if features is None else f"H: {features.shape[-1]}-D"
        return Status.SUCCESS


class Stability(_Deciding):
    """Stability?: SUCCESS when p = estimator(H) exceeds ``threshold`` (the current grasp is kept),
    FAILURE otherwise (the loop re-grasps).

    Blackboard: reads features, record; writes p_stable, evaluated."""

    def __init__(self, estimator: StabilityEstimator, threshold: float = 0.5, name: str = "Stability?") -> None:
        super().__init__(name, read=("features", "record"), write=("p_stable", "evaluated"))
        self.estimator, self.threshold = estimator, threshold

    def update(self) -> Status:
        p = float(self.estimator.probability(self.bb.features, self.bb.record))
        self.bb.p_stable = p
        self.bb.evaluated = True
        stable = p > self.threshold
        self.feedback_message = f"p={p:.2f} {'>' if stable else '<='} {self.threshold:.2f}"
        return Status.SUCCESS if stable else Status.FAILURE


class FreshGrasp(_Deciding):
    """SUCCESS while the current grasp has not been judged yet (so the loop judges it before adjusting).

    Blackboard: reads evaluated."""

    def __init__(self, name: str = "Fresh grasp?") -> None:
        super().__init__(name, read=("evaluated",), write=())

    def update(self) -> Status:
        return Status.FAILURE if self.bb.evaluated else Status.SUCCESS
