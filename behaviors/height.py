"""Height by touch: MeasureHeight lowers the probe finger over the location estimate until it feels the
object's top, for an initial-grasp policy that sets the palm height from it (``policy.initial: {type:
touch}``, :class:`gws.planners.touch_height.TouchHeightPolicy`; docs/method.md#height-by-touch)."""

from __future__ import annotations

import logging
from typing import Any

from py_trees.common import Status

from gws.behaviors.base import HardwareBehaviour
from gws.hal.errors import MotionError
from gws.skills.decisions import deciding
from gws.skills.height_probe import HeightOutcome, HeightProbe
from gws.skills.probe import POSTURE_STAGES, ProbeGeometry, ProbeSettings

log = logging.getLogger("gws.tree")


def height_note(height: dict[str, Any] | None) -> str:
    """One line for the log and the view: the measured top, or the fallback and why."""
    if not height:
        return ""
    if height.get("felt"):
        return (f"top at {100 * height['above_floor']:.1f} cm by {height['sensor']} "
                f"({height['force']:.1f} N)")
    return f"nothing felt ({height.get('why', 'down to the descent end')}): random height"


class MeasureHeight(HardwareBehaviour):
    """Height by touch: the probe posture (the scan's: ``probe.mode`` at ``probe.position``), then one guarded
    descent (:class:`~gws.skills.height_probe.HeightProbe`) over the estimate, where ``policy.descent``
    puts it (inside a decision: it reads the estimate only). A descent the arm refuses (the hand would meet
    a wall) counts as nothing felt.

    HAL: gripper.set_mode / go_to / status, arm.move_to / move_linear / stop / is_moving / pose,
    sensors.tare / read.
    Blackboard: reads estimate; writes height (a dict: felt, top (m, world), above_floor, sensor ``A``/``B``/
    ``C``/``arm`` or ``""``, force (N), xy, and ``why`` when nothing was felt), which InitialGrasp hands to
    the policy and books in the first trial's trace."""

    def __init__(self, policy: Any, probe: ProbeGeometry, settings: ProbeSettings, floor_z: float,
                 name: str = "Height by touch") -> None:
        super().__init__(name)
        self.policy, self.probe, self.cfg, self.floor_z = policy, probe, settings, float(floor_z)
        self.keys(read=("estimate",), write=("height",))

    def initialise(self) -> None:
        self.stage = "posture"
        self.descent: HeightProbe | None = None
        self.feedback_message = ""

    def step(self) -> Status:
        assert self.robot is not None
        gripper = self.robot.gripper
        if self.stage in POSTURE_STAGES:
            self.stage = self.probe.posture_step(gripper, self.stage)
            if self.stage == "ready":
                x, y = self.bb.estimate
                with deciding(self.name):
                    d = self.policy.descent(float(x), float(y), self.probe.lead)
                try:
                    self.descent = HeightProbe(self.robot, d.x, d.y, hover=d.hover, bottom=d.bottom, speed=d.speed,
                                               probe=self.probe, settings=self.cfg, yaw=d.yaw)
                except MotionError as e:  # the hand over the estimate is out of reach: the random height
                    return self._book(None, why=f"refused by the arm: {e}")
                self.stage = "descend"
        elif self.stage == "descend":
            assert self.descent is not None
            if self.descent.update():
                return self._book(self.descent.outcome)
        return Status.RUNNING

    def _book(self, outcome: HeightOutcome | None, why: str = "") -> Status:
        if outcome is not None and outcome.felt:
            height = {**outcome.as_dict(), "above_floor": float(outcome.top - self.floor_z)}
        else:
            height = {"felt": False, "top": None, "above_floor": None, "sensor": "",
                      "force": 0.0 if outcome is None else float(outcome.force),
                      "xy": None if outcome is None else [float(v) for v in outcome.xy],
                      "why": why or f"down to {100 * (self.policy.bottom - self.floor_z):.1f} cm above the floor"}
        self.bb.height = height
        self.feedback_message = height_note(height)
        log.info("%s: %s", self.name, self.feedback_message)
        return Status.SUCCESS
