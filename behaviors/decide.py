"""Behaviours that decide without moving: Encode, Stability?, and the "fresh grasp?" check."""

from __future__ import annotations

import logging

import py_trees
from py_trees.common import Status

from gws.behaviors.base import blackboard
from gws.behaviors.trace import trace_line
from gws.skills.decisions import HapticEncoder, StabilityEstimator, deciding

log = logging.getLogger("gws.tree")


class _Deciding(py_trees.behaviour.Behaviour):
    def __init__(self, name: str, read: tuple[str, ...], write: tuple[str, ...]) -> None:
        super().__init__(name)
        self.bb = blackboard(self, read, write)


class Encode(_Deciding):
    """H = encoder(O) of the current grasp's haptics and controls (the conditional auto-encoder over the
    pre-lift window, or no features for the baselines).

    Blackboard: reads record; writes features."""

    def __init__(self, encoder: HapticEncoder, name: str = "Encode") -> None:
        super().__init__(name, read=("record",), write=("features",))
        self.encoder = encoder

    def update(self) -> Status:
        record = self.bb.record.observed()  # read here: the blackboard is closed to the decision
        with deciding(self.name):
            features = self.encoder.encode(record)
        self.bb.features = features
        self.feedback_message = self.encoder.name if features is None else f"H: {features.shape[-1]}-D"
        return Status.SUCCESS


class Stability(_Deciding):
    """Stability?: SUCCESS when p = estimator(H) exceeds ``threshold`` (the current grasp is kept: lift it),
    FAILURE otherwise (the loop re-grasps). ``threshold`` is resolved by the caller
    (:func:`~gws.skills.decisions.stability_threshold`: ``policy.p_threshold``, or the estimator's own);
    ``max_trials`` is T_max (``policy.max_trials``). The estimator sees the record without its label.

    Blackboard: reads features, record, trial, trace; writes p_stable, evaluated, trace."""

    def __init__(self, estimator: StabilityEstimator, threshold: float, max_trials: int,
                 name: str = "Stability?") -> None:
        super().__init__(name, read=("features", "record", "trial"), write=("p_stable", "evaluated", "trace"))
        self.estimator = estimator
        self.threshold = float(threshold)
        self.max_trials = max_trials

    def update(self) -> Status:
        features, record = self.bb.features, self.bb.record.observed()
        with deciding(self.name):
            p = float(self.estimator.probability(features, record))
        self.bb.p_stable = p
        self.bb.evaluated = True
        stable = p > self.threshold
        last = int(self.bb.trial if self.bb.exists("trial") else 0) >= self.max_trials
        decision = "lift" if stable else ("lift (T_max reached)" if last else "re-grasp")
        trace = [dict(e) for e in (self.bb.trace if self.bb.exists("trace") else []) or []]
        if trace:
            trace[-1].update(p=p, decision=decision)
            self.bb.trace = trace
            if not stable and not last:
                log.info("%s", trace_line(trace[-1]))
        self.feedback_message = f"p={p:.2f} {'>' if stable else '<='} {self.threshold:.2f}: {decision}"
        return Status.SUCCESS if stable else Status.FAILURE


class FreshGrasp(_Deciding):
    """SUCCESS while the current grasp has not been judged yet (so the loop judges it before adjusting).

    Blackboard: reads evaluated."""

    def __init__(self, name: str = "Fresh grasp?") -> None:
        super().__init__(name, read=("evaluated",), write=())

    def update(self) -> Status:
        return Status.FAILURE if self.bb.evaluated else Status.SUCCESS
