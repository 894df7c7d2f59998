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


class GraspMeasurement(_Deciding):
    """Beyond the paper: the closed grasp as a measurement. After each grasp closes, the re-grasp policy folds
    its observed outcome into the touch belief (``policy.measure(belief, record)``,
    :class:`~gws.planners.belief_regrasp.BeliefRegrasp`), and the trial's trace gets the belief before and
    after (``belief_before``, ``belief_after``: mean xy, yaw, spread), the ``outcome`` it read (per finger the
    position, stalled, pad contact) and, from the second trial on, why the policy chose this grasp
    (``choice``). Without a belief on the blackboard (no touch localization) it does nothing.

    Blackboard: reads belief, record, trace; writes trace."""

    def __init__(self, policy: object, name: str = "Grasp measurement") -> None:
        super().__init__(name, read=("belief", "record"), write=("trace",))
        self.policy = policy

    def update(self) -> Status:
        trace = [dict(e) for e in (self.bb.trace if self.bb.exists("trace") else []) or []]
        belief = self.bb.belief if self.bb.exists("belief") else None
        if trace and len(trace) > 1:
            trace[-1]["choice"] = str(getattr(self.policy, "last_reason", "") or "")
        elif len(trace) == 1:
            self.policy.forget()  # type: ignore[attr-defined]
        if belief is None or not trace:
            if trace:
                self.bb.trace = trace
            self.feedback_message = "no belief to update"
            return Status.SUCCESS
        record = self.bb.record.observed()
        with deciding(self.name):
            fields = self.policy.measure(belief, record)  # type: ignore[attr-defined]
        trace[-1].update(fields)
        self.bb.trace = trace
        (bx, by), (ax, ay) = fields["belief_before"]["xy"], fields["belief_after"]["xy"]
        self.feedback_message = (f"belief ({bx:.3f}, {by:.3f}) -> ({ax:.3f}, {ay:.3f}) "
                                 f"± {100 * fields['belief_after']['spread']:.1f} cm")
        return Status.SUCCESS
