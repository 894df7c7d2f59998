"""Behaviours that grasp: InitialGrasp, Adjust (a re-grasp), LiftTest and LiftAndVerify, over one grasp
interaction per trial.

A trial's grasp (approach and close) pauses before the lift (``pause_before_lift``): the closed loop
decides on the closed grasp (docs/method.md#the-closed-loop). The paused interaction stays on the
blackboard (``interaction``) so that LiftTest (the observable lift-test baseline) or LiftAndVerify can
continue it with the lift and the hold; Adjust lets go (:meth:`gws.skills.release.Release.put_down`) and
grasps again. Each behaviour drives the interaction one control period per tick, so a tick never blocks.

Every trial is booked in ``records`` (what was recorded) and ``trace`` (what was decided: one dict per
trial with ``trial``, ``grasp``, ``mode``, ``adjustment``, ``bins``, ``p``, ``decision``, ``lifted``,
``held``, ``refused``: poses the arm refused before this one, each replaced by a fresh draw; for Adjust a
uniform adjustment after the policy's own was refused), which the live view, the log and the run record show.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Access, Status

from gws.behaviors.base import NAMESPACE, HardwareBehaviour
from gws.behaviors.trace import trace_line
from gws.hal.errors import HalError, MotionError
from gws.hal.types import GraspPose, GripperMode
from gws.planners.grasp_sampler import adjustment_bins, sample_adjustment
from gws.skills.decisions import CameraGraspPolicy, InitialGraspPolicy, RegraspPolicy, deciding
from gws.skills.interaction import GraspConfig, GraspInteraction, GraspRecord
from gws.skills.release import Release

log = logging.getLogger("gws.tree")

__all__ = ["Adjust", "GraspBehaviour", "InitialGrasp", "LiftAndVerify", "LiftTest", "trace_line"]

MAX_ATTEMPTS = 25
"""Poses drawn for one trial before giving up when the arm refuses them (fingers into a wall)."""

TRIAL_KEYS = ("grasp", "mode", "trial", "record", "records", "evaluated", "holding", "lifted", "adjustment",
              "interaction", "trace")


class GraspBehaviour(HardwareBehaviour):
    """Common part: runs one grasp (approach, close) to the pause before the lift and books it as the
    current trial.

    setup() needs ``robot``, ``judge`` (zero-argument success label: the labeller, never a decision's
    input; it refuses inside a decision, :func:`~gws.skills.decisions.deciding`) and ``rng`` (numpy
    Generator); optional ``on_event(name, record_so_far)`` for camera frames.

    Blackboard: writes the trial keys."""

    def __init__(self, name: str, grasp_cfg: GraspConfig) -> None:
        super().__init__(name)
        self.cfg = grasp_cfg
        self.keys(read=("estimate",), write=TRIAL_KEYS)
        self.interaction: GraspInteraction | None = None
        self.judge: Callable[[], bool] | None = None
        self.rng: np.random.Generator | None = None
        self.on_event: Callable[[str], None] | None = None

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        self.judge = kwargs.get("judge")
        self.rng = kwargs.get("rng")
        self.on_event = kwargs.get("on_event")
        if self.judge is None or self.rng is None:
            raise KeyError(f"{self.name}: setup() needs judge= and rng=")

    def initialise(self) -> None:
        self.interaction = None
        self.attempts = 0
        self.feedback_message = ""

    def start(self, pose: GraspPose, mode: GripperMode, adjustment: np.ndarray | None,
              bins: np.ndarray | None = None) -> None:
        assert self.robot is not None and self.judge is not None
        self.pose, self.mode, self.adjust, self.bins = pose, mode, adjustment, bins
        self.interaction = GraspInteraction(self.robot, pose, mode, self.cfg, self.judge, on_event=self.on_event,
                                            release=False, pause_before_lift=True)
        self.interaction.start()
        self.feedback_message = (f"g=({pose.x:.3f}, {pose.y:.3f}, {pose.z:.3f}, {np.degrees(pose.theta):.0f}°) "
                                 f"{mode.label}")

    def next_candidate(self) -> tuple[GraspPose, GripperMode, np.ndarray | None, np.ndarray | None]:
        """The next pose to try for this trial (subclasses draw from their policy)."""
        raise NotImplementedError

    def run_interaction(self) -> Status:
        """Advances the grasp; an unreachable pose is replaced by a fresh candidate."""
        assert self.interaction is not None
        if not self.interaction.update():
            return Status.RUNNING
        record = self.interaction.result
        if not record.reachable:
            self.attempts += 1
            if self.attempts >= MAX_ATTEMPTS:
                raise MotionError(f"no reachable grasp in {MAX_ATTEMPTS} draws (last: {record.note})",
                                  device="arm")
            self.start(*self.next_candidate())
            return Status.RUNNING
        records = list(self.get("records", []) or [])
        records.append(record)
        self.bb.records = records
        self.bb.record = record
        self.bb.interaction = self.interaction
        self.bb.grasp = self.pose
        self.bb.mode = self.mode
        self.bb.adjustment = None if self.adjust is None else tuple(float(v) for v in self.adjust)
        self.bb.trial = len(records)
        self.bb.evaluated = False
        self.bb.holding = True
        self.bb.lifted = False
        trace = list(self.get("trace", []) or [])
        trace.append({"trial": len(records), "grasp": [float(v) for v in self.pose.as_array()],
                      "mode": self.mode.label, "adjustment": self.bb.adjustment,
                      "bins": None if self.bins is None else [int(b) for b in self.bins],
                      "p": None, "decision": None, "lifted": False, "held": None, "refused": self.attempts})
        self.bb.trace = trace
        self.feedback_message += " -> closed"
        return Status.SUCCESS

    def halt(self) -> None:
        super().halt()
        self.interaction = None

    def _put_down(self) -> Release:
        assert self.robot is not None
        return Release.put_down(self.robot, self.bb.grasp, self.cfg.close_force, self.cfg.approach_height,
                                self.cfg.close_s)


class Grasped(py_trees.behaviour.Behaviour):
    """An episode resumed after its initial grasp (:func:`gws.app.episodes.run_episode` with a ``resume``
    of stage ``grasped``): the grasp is closed and its trial keys (record, interaction, grasp, trace) are on
    the blackboard, written by the InitialGrasp of the episode it goes on from; succeeds at once.

    Blackboard: reads holding."""

    def __init__(self, name: str = "Grasped") -> None:
        super().__init__(name)
        self.bb = self.attach_blackboard_client(name=name, namespace=NAMESPACE)
        self.bb.register_key("holding", access=Access.READ)

    def update(self) -> Status:
        if not self.bb.exists("holding"):
            self.feedback_message = "no grasp on the blackboard"
            return Status.FAILURE
        self.feedback_message = "grasped before"
        return Status.SUCCESS


class InitialGrasp(GraspBehaviour):
    """g1 from the initial-grasp policy: around the location estimate (the paper's random policy), or from
    one camera frame (a :class:`~gws.skills.decisions.CameraGraspPolicy`: ``policy.initial: vision``).

    With a policy that ``measures_height`` (``policy.initial: touch``) it hands the policy the top the
    ``Height by touch`` leaf measured (``top=``; None when it felt nothing) and books that leaf's outcome in the
    first trial's trace (``height``).

    Blackboard: reads estimate and footprint (location policies), height (a policy that measures it);
    writes the trial keys (trial = 1)."""

    def __init__(self, policy: InitialGraspPolicy | CameraGraspPolicy, grasp_cfg: GraspConfig,
                 limits: Callable[[GraspPose], GraspPose] | None = None, name: str = "InitialGrasp") -> None:
        super().__init__(name, grasp_cfg)
        self.policy = policy
        self.limits = limits
        self.uses_camera = isinstance(policy, CameraGraspPolicy)
        self.measures_height = bool(getattr(policy, "measures_height", False))
        self.keys(read=("footprint", "height") if self.measures_height else ("footprint",))

    def next_candidate(self) -> tuple[GraspPose, GripperMode, np.ndarray | None, np.ndarray | None]:
        assert self.robot is not None
        if self.uses_camera:
            camera = self.robot.camera
            if camera is None:
                raise HalError(f"{self.name}: policy.initial needs a camera, and the robot has none "
                                  "(camera.type: none)", device="camera")
            frame = camera.capture()
            with deciding(self.name):
                proposal = self.policy.from_frame(frame, rng=self.rng, attempt=self.attempts)  # type: ignore[union-attr]
            if proposal is None:
                raise HalError(f"{self.name}: the camera sees no object in the box", device="camera")
            pose, mode = proposal
        else:
            x, y = self.bb.estimate
            footprint = self.get("footprint")
            # height by touch: the measured top (None when the descent felt nothing: the policy's random height)
            top = {"top": (self.get("height") or {}).get("top")} if self.measures_height else {}
            with deciding(self.name):
                pose, mode = self.policy(float(x), float(y), rng=self.rng,  # type: ignore[operator]
                                         footprint=footprint, **top)
        if self.limits is not None:  # the box and height limits, the open fingers off the walls
            pose = self.limits(pose)
        return pose, mode, None, None

    def step(self) -> Status:
        if self.interaction is None:
            self.bb.records = []
            self.bb.trace = []
            self.start(*self.next_candidate())
        status = self.run_interaction()
        if status is Status.SUCCESS and self.measures_height:  # the descent's outcome, in the first trial's trace
            trace = [dict(e) for e in self.bb.trace]
            trace[-1]["height"] = dict(self.get("height") or {"felt": False, "why": "no descent ran"})
            self.bb.trace = trace
        return status


class Adjust(GraspBehaviour):
    """A re-grasp: let go (put down what is held and open), then g <- clip(g + delta) with delta from the
    re-grasp policy (random baseline or the learned pi_regrasp, on H of the grasp before), grasp again.

    Blackboard: reads grasp, mode, record, features, holding; writes the trial keys (trial + 1)."""

    def __init__(self, policy: RegraspPolicy, grasp_cfg: GraspConfig, limits: Callable[[GraspPose], GraspPose],
                 name: str = "Adjust") -> None:
        super().__init__(name, grasp_cfg)
        self.policy, self.limits = policy, limits
        self.keys(read=("features",))
        self.release: Release | None = None

    def initialise(self) -> None:
        super().initialise()
        self.release = None

    def step(self) -> Status:
        assert self.robot is not None
        if self.interaction is None:
            if self.release is None and self.get("holding", False):
                self.release = self._put_down()
                self.feedback_message = "letting go"
            if self.release is not None and not self.release.update():
                return Status.RUNNING
            self.bb.holding = False
            self.bb.interaction = None
            self.start(*self.next_candidate())
        return self.run_interaction()

    def next_candidate(self) -> tuple[GraspPose, GripperMode, np.ndarray | None, np.ndarray | None]:
        """The policy's adjustment; when the arm refused it (the fingers would meet a wall: a learned policy
        proposes the same adjustment again for the same H), a uniform one within the ranges instead."""
        record: GraspRecord = self.bb.record
        grasp, mode = self.bb.grasp, self.bb.mode
        if self.attempts == 0:
            features, observed = self.get("features"), record.observed()
            with deciding(self.name):
                delta = np.asarray(self.policy.adjustment(features, observed, self.rng), float)
            bins = getattr(self.policy, "last_bins", None)
            bins = adjustment_bins(delta) if bins is None else np.asarray(bins)
        else:
            with deciding(f"{self.name} (uniform fallback)"):
                delta = sample_adjustment(self.rng)
            bins = adjustment_bins(delta)
        return self.limits(grasp.offset(*delta)), mode, delta, bins


class _Lifting(GraspBehaviour):
    """Continues the trial's paused grasp with the lift and the hold (the interaction's judge labels the
    record at the end of the hold: for the records and the evaluation, no decision reads it)."""

    def lift_step(self) -> bool:
        """One period of the lift; True once the current trial's grasp has been lifted and held."""
        if self.get("lifted", False):
            return True
        ia: GraspInteraction = self.get("interaction")
        if ia is None:
            raise RuntimeError(f"{self.name}: no paused grasp on the blackboard to lift")
        if ia.grasped:
            ia.lift()
            self.feedback_message = "lifting"
        if not ia.update():
            return False
        record = ia.result
        records = list(self.bb.records)
        records[-1] = record
        self.bb.records = records
        self.bb.record = record
        self.bb.lifted = True
        self._set_trace(lifted=True, held=bool(record.success))
        return True

    def _set_trace(self, **values: Any) -> None:
        trace = [dict(e) for e in (self.get("trace", []) or [])]
        if trace:
            trace[-1].update(values)
            self.bb.trace = trace


class LiftTest(_Lifting):
    """The observable lift test's lift: lifts and holds the current grasp so that Stability? (with
    ``after_lift``) decides on what the lift showed; a re-grasp then puts the object down first.

    Blackboard: reads interaction, lifted; writes record, records, lifted, trace."""

    def __init__(self, grasp_cfg: GraspConfig, name: str = "LiftTest") -> None:
        super().__init__(name, grasp_cfg)

    def step(self) -> Status:
        return Status.SUCCESS if self.lift_step() else Status.RUNNING


class LiftAndVerify(_Lifting):
    """The end of an episode: lift the last grasp if it is not lifted yet, keep holding for ``verify_s``
    more (``run.verify_s``), take the success label, put the object back down and open.

    Blackboard: reads interaction, holding, lifted; writes success, trace."""

    def __init__(self, grasp_cfg: GraspConfig, verify_s: float, name: str = "LiftAndVerify") -> None:
        super().__init__(name, grasp_cfg)
        self.verify_s = verify_s
        self.keys(write=("success",))
        self.release: Release | None = None
        self.t_end: float | None = None

    def initialise(self) -> None:
        super().initialise()
        self.release, self.t_end = None, None

    def step(self) -> Status:
        assert self.robot is not None and self.judge is not None
        if not self.get("holding", False):
            self.bb.success = False
            self.feedback_message = "nothing held"
            return Status.SUCCESS
        if not self.lift_step():
            return Status.RUNNING
        if self.t_end is None:
            self.t_end = self.robot.clock.now() + self.verify_s
        if self.release is None:
            if self.robot.clock.now() < self.t_end:
                return Status.RUNNING
            self.bb.success = bool(self.judge())
            self._set_trace(held=self.bb.success, final=True)
            log.info("%s", trace_line(self.bb.trace[-1]) if self.get("trace") else "")
            self.feedback_message = "held: success" if self.bb.success else "dropped: failure"
            self.release = self._put_down()
        if not self.release.update():
            return Status.RUNNING
        self.bb.holding = False
        self.bb.interaction = None
        return Status.SUCCESS
