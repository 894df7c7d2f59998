"""``policy.regrasp: {type: belief}``: the options of :class:`~gws.planners.belief_regrasp.BeliefRegrasp` and
its builder (pi_regrasp from its checkpoint, as ``{type: learned}``, under the belief re-grasp)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from gws.config import spec, spec_of
from gws.models.settings import LearnedRegraspOptions, step_options
from gws.planners.belief_regrasp import BeliefRegrasp
from gws.planners.measurement.grasp_outcome import GraspOutcomeModel


@dataclass(frozen=True)
class BeliefRegraspOptions:
    """``policy.regrasp: {type: belief}``: pi_regrasp's step (``checkpoint``, as ``{type: learned}``) combined
    with the touch belief, which every closed grasp updates (:class:`BeliefRegrasp`); the likelihood's
    parameters are :class:`~gws.planners.measurement.grasp_outcome.GraspOutcomeModel`'s. Without a touch
    belief (the oracle location, a camera grasp) it is the learned re-grasp."""

    BACKEND: ClassVar[str] = "gws.models.belief_options:build_belief_regrasp"
    type: str = "belief"
    checkpoint: str = spec("default", doc="pi_regrasp's checkpoint folder (gws-train regrasp --out), or default")
    step_xy: float = spec_of(LearnedRegraspOptions, "step_xy")
    step_z: float = spec_of(LearnedRegraspOptions, "step_z")
    step_yaw_deg: float = spec_of(LearnedRegraspOptions, "step_yaw_deg")
    recentre_distance: float = spec(0.025, lo=0.0, hi=0.5,
                                    doc="m: re-centre on the belief when it is further than this from the grasp")
    grasp_sigma: float = spec(0.005, lo=0.0, hi=0.05, doc="m: the motion model's std before a grasp is weighed")
    stall_sigma: float = spec(GraspOutcomeModel.stall_sigma, lo=1e-4, hi=0.1,
                              doc="m: std of a stalled finger's pad travel, its pad touched")
    link_sigma: float = spec(GraspOutcomeModel.link_sigma, lo=1e-4, hi=0.2,
                             doc="m: std of a stalled finger's pad travel, its pad not touched")
    curl_sigma: float = spec(GraspOutcomeModel.curl_sigma, lo=1e-4, hi=0.2,
                             doc="m: std of a stalled finger's travel beyond the predicted (the fingers curl on)")
    miss_weight: float = spec(GraspOutcomeModel.miss_weight, lo=0.0, hi=1.0,
                              doc="probability the free fingers passed over the object (too high, pushed aside)")
    stray_weight: float = spec(GraspOutcomeModel.stray_weight, lo=1e-6, hi=1.0,
                               doc="floor of a stalled finger's factor (the object slid while squeezed)")
    closed_position: float = spec(GraspOutcomeModel.closed_position, lo=1.0, hi=255.0,
                                  doc="a finger at or beyond this position (0-255) closed on nothing")
    contact_force: float = spec(GraspOutcomeModel.contact_force, lo=0.0, hi=100.0,
                                doc="N on a pad that counts as its touch")
    point_radius: float = spec(GraspOutcomeModel.point_radius, lo=1e-3, hi=0.2,
                               doc="m: the object's radius for a shape model without shapes (occupancy)")
    reset_level: float = spec(GraspOutcomeModel.reset_level, lo=0.0, hi=1.0,
                              doc="draw particles from the touch when the belief's mean factor is below this")
    reset_share: float = spec(GraspOutcomeModel.reset_share, lo=0.0, hi=0.99,
                              doc="the most mass the particles drawn from the touch get")

    def outcome_model(self) -> GraspOutcomeModel:
        """The likelihood these options describe."""
        return GraspOutcomeModel(stall_sigma=self.stall_sigma, link_sigma=self.link_sigma,
                                 curl_sigma=self.curl_sigma,
                                 miss_weight=self.miss_weight, stray_weight=self.stray_weight,
                                 closed_position=self.closed_position, contact_force=self.contact_force,
                                 point_radius=self.point_radius, reset_level=self.reset_level,
                                 reset_share=self.reset_share)


def build_belief_regrasp(options: BeliefRegraspOptions, config: Any) -> BeliefRegrasp:
    """``policy.regrasp: {type: belief}``: the checkpoint's pi_regrasp (as ``{type: learned}``) over the touch
    belief, which every closed grasp updates (:class:`~gws.planners.belief_regrasp.BeliefRegrasp`)."""
    from gws.models.decisions import build_learned_regrasp  # torch: only when the tree is built

    inner = build_learned_regrasp(LearnedRegraspOptions(checkpoint=options.checkpoint, **step_options(options)), config)
    return BeliefRegrasp(inner, options.outcome_model(), options.recentre_distance, options.grasp_sigma)
