"""Beyond the paper: the re-grasp that listens to its grasps (``policy.regrasp: {type: belief}``).

:class:`BeliefRegrasp` wraps a re-grasp policy (the shipped pi_regrasp: its arg-max step) and the touch
belief. After every closed grasp the tree's ``Grasp measurement`` leaf hands it the belief and the grasp's
record (:meth:`BeliefRegrasp.measure`): the grasp's outcome (per finger: stalled or closed, pad contact)
updates the particle filter through :class:`~gws.planners.measurement.grasp_outcome.GraspOutcomeModel`. The
next adjustment (:meth:`BeliefRegrasp.adjustment`) is the learned step taken from the grasp, or, when the
updated belief's estimate lies more than ``recentre_distance`` from the grasp's centre (the grasp missed the
object by more than a learned step can mend), the learned step taken from the belief's estimate instead
(docs/localization.md#the-grasp-as-a-measurement). ``last_reason`` says which, for the trace. Its options
and builder: :mod:`gws.models.belief_options` (``policy.regrasp: {type: belief}``).

Depends on numpy and the planners' filter and measurement models.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gws.planners.measurement.grasp_outcome import GraspOutcome, GraspOutcomeModel
from gws.planners.particle_filter import ParticleFilter
from gws.skills.decisions import RegraspPolicy
from gws.skills.interaction import GraspRecord


def belief_summary(belief: ParticleFilter) -> dict[str, Any]:
    """The belief in numbers for the trace: the mean ``xy`` (m), the footprint's ``yaw`` (rad; None without
    elongated shapes) and the ``spread`` (RMS radius, m)."""
    shape = belief.shape_estimate()
    x, y = belief.estimate
    return {"xy": [float(x), float(y)], "yaw": None if shape is None else float(shape[2]),
            "spread": float(belief.spread)}


class BeliefRegrasp:
    """The learned re-grasp combined with a belief that every grasp updates (the module's docstring)."""

    def __init__(self, inner: RegraspPolicy, model: GraspOutcomeModel, recentre_distance: float = 0.025,
                 grasp_sigma: float = 0.005) -> None:
        if recentre_distance < 0:
            raise ValueError(f"recentre_distance = {recentre_distance!r}: allowed >= 0")
        if grasp_sigma < 0:
            raise ValueError(f"grasp_sigma = {grasp_sigma!r}: allowed >= 0")
        self.inner, self.model = inner, model
        self.recentre_distance, self.grasp_sigma = float(recentre_distance), float(grasp_sigma)
        self.name = f"belief re-grasp over {inner.name}"
        self.last_bins: np.ndarray | None = None
        self.last_reason = ""
        self._estimate: tuple[float, float] | None = None

    def measure(self, belief: ParticleFilter, record: GraspRecord) -> dict[str, Any]:
        """Folds the closed grasp of ``record`` (observed: no label) into ``belief``; returns what the trace
        shows of it: the outcome (positions, pad contacts) and the belief before and after."""
        outcome = GraspOutcome.from_record(record)
        before = belief_summary(belief)
        belief.update_outcome(outcome, self.model, self.grasp_sigma)
        after = belief_summary(belief)
        self._estimate = (after["xy"][0], after["xy"][1])
        obs = self.model.fingers(outcome)
        return {"belief_before": before, "belief_after": after,
                "outcome": {"positions": [float(p) for p in outcome.positions],
                            "stalled": [bool(s) for s in obs["stalled"]], "pad": [bool(p) for p in obs["pad"]],
                            "pushed": [bool(p) for p in obs["pushed"]]}}

    def forget(self) -> None:
        """No belief for the next adjustment (a new episode)."""
        self._estimate = None

    def adjustment(self, features: np.ndarray | None, record: GraspRecord, rng: np.random.Generator) -> np.ndarray:
        """(dx, dy, dz, dtheta) from the grasp of ``record``: the inner policy's step, taken from the belief's
        estimate when that is more than ``recentre_distance`` from the grasp (the step's dz and dtheta
        either way)."""
        delta = np.asarray(self.inner.adjustment(features, record, rng), np.float64).copy()
        bins = getattr(self.inner, "last_bins", None)
        self.last_bins = None if bins is None else np.asarray(bins)
        pose = record.pose
        if self._estimate is None:
            self.last_reason = "learned step (no belief)"
            return delta
        ex, ey = self._estimate
        self._estimate = None
        off = math.hypot(ex - pose.x, ey - pose.y)
        if off > self.recentre_distance:
            delta[0] += ex - pose.x
            delta[1] += ey - pose.y
            self.last_reason = (f"re-centre: the belief is {100 * off:.1f} cm from the grasp "
                                f"(> {100 * self.recentre_distance:.1f} cm), learned step from its estimate")
        else:
            self.last_reason = (f"learned step: the belief is {100 * off:.1f} cm from the grasp "
                                f"(<= {100 * self.recentre_distance:.1f} cm)")
        return delta
