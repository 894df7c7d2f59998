"""Behaviours that grasp: InitialGrasp, Adjust (a re-grasp) and LiftAndVerify, over one grasp interaction.

Each drives the grasp skill (:class:`gws.skills.interaction.GraspInteraction`) one control period per tick,
so a tick never blocks, and records every interaction on the blackboard for the run record; a held object
is put down by the release skill (:meth:`gws.skills.release.Release.put_down`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from py_trees.common import Status

from gws.behaviors.base import HardwareBehaviour
from gws.hal.errors import MotionError
from gws.hal.types import GraspPose, GripperMode
from gws.skills.decisions import RegraspPolicy
from gws.skills.interaction import GraspConfig, GraspInteraction
from gws.skills.release import Release

MAX_ATTEMPTS = 25
"""Poses drawn for one trial before giving up when the arm refuses them (fingers into a wall)."""

TRIAL_KEYS = ("grasp", "mode", "trial", "record", "records", "evaluated", "holding", "adjustment")


class GraspBehaviour(HardwareBehaviour):
    """Common part: runs one grasp interaction to completion and books it as the current trial.

    setup() needs ``robot``, ``judge`` (zero-argument success label) and ``rng`` (numpy Generator);
    optional ``on_event(name, record_so_far)`` for camera frames.

    Blackboard: writes grasp, mode, trial, record, records, evaluated, holding, adjustment."""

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

    def start(self, pose: GraspPose, mode: GripperMode, adjustment: np.ndarray | None) -> None:
        assert self.robot is not None and self.judge is not None
        self.pose, self.mode, self.adjust = pose, mode, adjustment
        self.interaction = GraspInteraction(self.robot, pose, mode, self.cfg, self.judge,
                                            on_event=self.on_event, release=False)
        self.interaction.start()
        self.feedback_message = (f"g=({pose.x:.3f}, {pose.y:.3f}, {pose.z:.3f}, {np.degrees(pose.theta):.0f}°) "
                                 f"{mode.label}")

    def next_candidate(self) -> tuple[GraspPose, GripperMode, np.ndarray | None]:
        """The next pose to try for this trial (subclasses draw from their policy)."""
        raise NotImplementedError

    def run_interaction(self) -> Status:
        """Advances the interaction; an unreachable pose is replaced by a fresh candidate."""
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
        self.bb.grasp = self.pose
        self.bb.mode = self.mode
        self.bb.adjustment = None if self.adjust is None else tuple(float(v) for v in self.adjust)
        self.bb.trial = len(records)
        self.bb.evaluated = False
        self.bb.holding = True
        self.feedback_message += f" -> {'held' if record.success else 'not held'}"
        return Status.SUCCESS

    def halt(self) -> None:
        super().halt()
        self.interaction = None

    def _put_down(self) -> Release:
        assert self.robot is not None
        return Release.put_down(self.robot, self.bb.grasp, self.cfg.close_force, self.cfg.approach_height,
                                self.cfg.close_s)


class InitialGrasp(GraspBehaviour):
    """g1 from the initial-grasp policy around the location estimate (the paper's random policy, or a
    vision policy), executed as one grasp interaction.

    Blackboard: reads estimate; writes the trial keys (trial = 1)."""

    def __init__(self, policy: Any, grasp_cfg: GraspConfig, name: str = "InitialGrasp") -> None:
        super().__init__(name, grasp_cfg)
        self.policy = policy

    def next_candidate(self) -> tuple[GraspPose, GripperMode, np.ndarray | None]:
        x, y = self.bb.estimate
        pose, mode = self.policy(float(x), float(y), rng=self.rng)
        return pose, mode, None

    def step(self) -> Status:
        if self.interaction is None:
            self.bb.records = []
            self.start(*self.next_candidate())
        return self.run_interaction()


class Adjust(GraspBehaviour):
    """A re-grasp: put the object down and open, then g <- clip(g + delta) with delta from the re-grasp
    policy (random baseline or the learned pi_regrasp), executed as one grasp interaction.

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
                self.feedback_message = "putting the object down"
            if self.release is not None and not self.release.update():
                return Status.RUNNING
            self.bb.holding = False
            self.start(*self.next_candidate())
        return self.run_interaction()

    def next_candidate(self) -> tuple[GraspPose, GripperMode, np.ndarray | None]:
        delta = np.asarray(self.policy.adjustment(self.get("features"), self.bb.record, self.rng), float)
        return self.limits(self.bb.grasp.offset(*delta)), self.bb.mode, delta


class LiftAndVerify(GraspBehaviour):
    """The end of an episode: keep holding for ``verify_s`` more, take the success label, put the object
    back down and open.

    Blackboard: reads grasp, holding; writes success."""

    def __init__(self, grasp_cfg: GraspConfig, verify_s: float = 0.5, name: str = "LiftAndVerify") -> None:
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
        if self.t_end is None:
            self.t_end = self.robot.clock.now() + self.verify_s
        if self.release is None:
            if self.robot.clock.now() < self.t_end:
                return Status.RUNNING
            self.bb.success = bool(self.judge())
            self.feedback_message = "held: success" if self.bb.success else "dropped: failure"
            self.release = self._put_down()
        if not self.release.update():
            return Status.RUNNING
        self.bb.holding = False
        return Status.SUCCESS
