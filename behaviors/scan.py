"""Touch localization: ScanWorkspace line-scans the box with one finger as a probe; Localize reads the
belief out. The particle filter and the scan planner come from :mod:`gws.planners`."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Access, Status

from gws.behaviors.base import NAMESPACE, HardwareBehaviour
from gws.hal.types import GraspPose, GripperMode
from gws.planners.particle_filter import ParticleFilter
from gws.planners.scan import ScanConfig, ScanLine, ScanPlanner


@dataclass(frozen=True)
class ProbeGeometry:
    """Where the probe (a fingertip) is relative to the palm, with the gripper in its probe posture.

    ``offset`` is (forward, left, down) in the palm frame, metres; ``lead`` the palm-frame angle (rad)
    of the probe finger's direction from the palm centre: the palm is yawed so that this direction points
    along the scan, and the probe finger leads. ``mode``/``position`` set the probe posture."""

    offset: tuple[float, float, float]
    lead: float
    mode: GripperMode = GripperMode.PINCH
    position: int = 0

    def palm_yaw(self, direction: tuple[float, float]) -> float:
        return math.atan2(direction[1], direction[0]) - self.lead

    def palm_for_tip(self, x: float, y: float, z: float, yaw: float) -> GraspPose:
        """The palm pose that puts the probe tip at (x, y, z) with palm yaw ``yaw``."""
        fx, fy, down = self.offset
        c, s = math.cos(yaw), math.sin(yaw)
        return GraspPose(x - (c * fx - s * fy), y - (s * fx + c * fy), z + down, yaw)

    def tip_of(self, palm: GraspPose) -> tuple[float, float]:
        fx, fy, _ = self.offset
        c, s = math.cos(palm.theta), math.sin(palm.theta)
        return (palm.x + c * fx - s * fy, palm.y + s * fx + c * fy)


class ScanWorkspace(HardwareBehaviour):
    """Scan: line scans of the scan plane until contact (fingertip force above the threshold) or the end
    of the line, each folded into the particle filter. The next line comes from the planner (the paper's
    fixed pattern, or the most informative line for the current belief).

    HAL: gripper.set_mode/go_to (probe posture), arm.move_to / move_linear / stop / pose,
    sensors.tare / read.
    Blackboard: writes belief (the ParticleFilter), probes (list of dicts: start, end, contact, palm path),
    beliefs (a BeliefSnapshot after each scan), estimate, spread."""

    def __init__(self, scan_cfg: ScanConfig, make_filter: Callable[[np.random.Generator], ParticleFilter],
                 box_center: tuple[float, float], box_size: tuple[float, float], floor_z: float,
                 probe: ProbeGeometry, retreat: float = 0.02, name: str = "Scan") -> None:
        super().__init__(name)
        self.cfg, self.make_filter, self.probe = scan_cfg, make_filter, probe
        self.box_center, self.box_size, self.floor_z = box_center, box_size, floor_z
        self.retreat = retreat
        self.keys(write=("belief", "probes", "beliefs", "estimate", "spread"))
        self.rng: np.random.Generator | None = None

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        self.rng = kwargs.get("rng")
        if self.rng is None:
            raise KeyError(f"{self.name}: setup() needs rng=")

    def initialise(self) -> None:
        assert self.rng is not None
        self.pf = self.make_filter(self.rng)
        self.planner = ScanPlanner(self.cfg, self.box_center, self.box_size, floor_z=self.floor_z, rng=self.rng)
        self.bb.belief = self.pf
        self.bb.probes, self.bb.beliefs = [], []
        self.phase = "posture"
        self.line: ScanLine | None = None
        self.feedback_message = ""

    # one phase per tick at most; each phase only issues commands or polls
    def step(self) -> Status:
        assert self.robot is not None
        arm, gripper, sensors = self.robot.arm, self.robot.gripper, self.robot.sensors
        if self.phase == "posture":
            gripper.set_mode(self.probe.mode)
            gripper.go_to(self.probe.position)
            self.phase = "posture-wait"
        elif self.phase == "posture-wait":
            status = gripper.status()
            if status.ready and not status.moving:
                self.phase = "next"
        elif self.phase == "next":
            self.line = self.planner.next_line(self.pf.particles, self.pf.weights)
            if self.line is None:
                return self._finish()
            self.yaw = self.probe.palm_yaw(self.line.direction)
            arm.move_to(self.probe.palm_for_tip(*self.line.start, self.line.z, self.yaw))
            self.phase = "approach"
        elif self.phase == "approach":
            if not arm.is_moving():
                sensors.tare()
                sensors.read()
                self.path = [self._tip()]
                x, y = self.line.end
                arm.move_linear(*self._palm_xyz(x, y), speed=self.cfg.speed)
                self.phase = "probe"
        elif self.phase == "probe":
            forces = [s.values[0::4].max() for s in sensors.read()]
            tip = self._tip()
            self.path.append(tip)
            if forces and max(forces) > self.cfg.force_threshold:
                arm.stop()
                self._book(tip)
            elif not arm.is_moving():
                self._book(None)
        elif self.phase == "retreat":
            if not arm.is_moving():
                self.phase = "next"
        return Status.RUNNING

    def _tip(self) -> tuple[float, float]:
        assert self.robot is not None
        return self.probe.tip_of(self.robot.arm.pose())

    def _palm_xyz(self, x: float, y: float) -> tuple[float, float, float]:
        assert self.line is not None
        p = self.probe.palm_for_tip(x, y, self.line.z, self.yaw)
        return (p.x, p.y, p.z)

    def _book(self, contact: tuple[float, float] | None) -> None:
        assert self.robot is not None and self.line is not None
        result = self.line.result(contact)
        self.pf.update(result)
        snap = self.pf.snapshot()
        self.bb.probes = [*self.bb.probes, {"start": self.line.start, "end": self.line.end, "z": self.line.z,
                                            "contact": contact, "path": np.asarray(self.path, np.float32)}]
        self.bb.beliefs = [*self.bb.beliefs, snap]
        self.bb.estimate, self.bb.spread = snap.estimate, snap.spread
        n = len(self.bb.probes)
        self.feedback_message = (f"scan {n}/{self.cfg.n_scans}: {'contact' if contact else 'free'}, "
                                 f"spread {100 * snap.spread:.1f} cm")
        ux, uy = self.line.direction
        here = contact if contact is not None else self.line.end
        back = (here[0] - ux * self.retreat, here[1] - uy * self.retreat) if contact else here
        self.robot.arm.move_linear(*self._palm_xyz(*back), speed=self.cfg.speed)
        self.phase = "retreat"

    def _finish(self) -> Status:
        snap = self.pf.snapshot()
        self.bb.estimate, self.bb.spread = snap.estimate, snap.spread
        hits = sum(p["contact"] is not None for p in self.bb.probes)
        self.feedback_message = f"{len(self.bb.probes)} scans, {hits} contacts, spread {100 * snap.spread:.1f} cm"
        return Status.SUCCESS


class Localize(py_trees.behaviour.Behaviour):
    """Localize: the estimate is the mean of the resampled particles, with its spread.

    Blackboard: reads belief; writes estimate, spread."""

    def __init__(self, name: str = "Localize") -> None:
        super().__init__(name)
        self.bb = self.attach_blackboard_client(name=name, namespace=NAMESPACE)
        self.bb.register_key("belief", access=Access.READ)
        for k in ("estimate", "spread"):
            self.bb.register_key(k, access=Access.WRITE)

    def update(self) -> Status:
        pf: ParticleFilter = self.bb.belief
        self.bb.estimate, self.bb.spread = pf.estimate, pf.spread
        x, y = self.bb.estimate
        self.feedback_message = f"({x:.3f}, {y:.3f}) ± {100 * self.bb.spread:.1f} cm"
        return Status.SUCCESS
