"""Touch localization: ScanWorkspace line-scans the box with one finger as a probe; Localize reads the
belief out. The particle filter and the scan planner come from :mod:`gws.planners`."""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status

from gws.behaviors.base import HardwareBehaviour, blackboard
from gws.hal.types import GraspPose, GripperMode
from gws.planners.particle_filter import ParticleFilter, ScanResult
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
    rear: float = 0.0
    """m from the probe's leading surface back to the rearmost part of the hand, along the scan."""
    half_width: float = 0.0
    """m from the scan line to the hand's side, across the scan."""
    touch_points: tuple[tuple[float, float], ...] = ()
    """Per finger A, B, C: where (forward, left) in the palm frame a touch felt by its sensor is, for the
    fingers beside and behind the probe; empty = only the probe finger locates contacts."""
    push_axes: tuple[tuple[float, float, float], ...] = ()
    """Per finger A, B, C: the unit vector, in that sensor's frame, of the force it reads when it pushes an
    object ahead along the scan (the posture fixes it): the axis of the push detector; empty = none."""

    def palm_yaw(self, direction: tuple[float, float]) -> float:
        return math.atan2(direction[1], direction[0]) - self.lead

    def palm_for_tip(self, x: float, y: float, z: float, yaw: float) -> GraspPose:
        """The palm pose that puts the probe tip at (x, y, z) with palm yaw ``yaw``."""
        fx, fy, down = self.offset
        c, s = math.cos(yaw), math.sin(yaw)
        return GraspPose(x - (c * fx - s * fy), y - (s * fx + c * fy), z + down, yaw)

    def tip_of(self, palm: GraspPose, finger: int | None = None) -> tuple[float, float]:
        """World (x, y) of the probe tip, or of where finger ``finger``'s sensor touches."""
        fx, fy = self.offset[:2] if finger is None or not self.touch_points else self.touch_points[finger]
        c, s = math.cos(palm.theta), math.sin(palm.theta)
        return (palm.x + c * fx - s * fy, palm.y + s * fx + c * fy)


@dataclass(frozen=True)
class ProbeMotion:
    """How the probe moves and what counts as a touch (``scan:`` in config), and when to stop scanning."""

    hover_height: float = 0.15
    """m of the probe tip above the floor where each line's descent starts (above the tallest object)."""
    descent_speed: float = 0.05
    """m/s of the guarded descent to the scan plane: slow, as the fingertips' undersides have no sensor
    and the hand's momentum is what hits an object under it."""
    rise_speed: float = 0.2
    """m/s of the rise back to the hover height after a line."""
    backoff: float = 0.01
    """m the hand backs off along the line after a touch (or a block) before it rises, so it does not
    drag the object up with it."""
    stop_force: float = 5.0
    """N: the guarded moves of the scan stop when a pad's force or the arm's effort on the links without
    a sensor rises by this much (the arm's own contact monitoring, behind the fingertip threshold)."""
    light_threshold: float = 0.35
    """N: a touch is also a mean force (vector) above this over the last ``light_window`` samples, against
    the sensors' rest reading at the hover: a light object slides ahead of the probe on a push of its
    friction (0.2-0.5 N for 50-80 g), below the one-sample ``force_threshold``."""
    light_window: int = 15
    """Samples of that mean (at 100 Hz, 0.15 s); with the 0.2 N sensor noise it has 0.05 N of noise."""
    rest_s: float = 0.2
    """s the hand rests at the hover after the tare; those samples and the descent's make the rest reading."""
    push_drift: float = 0.1
    """N: the push detector, a one-sided CUSUM per finger on the force along its push axis (less the rest
    reading), S = max(0, S + f - push_drift); about half the smallest push to detect."""
    push_alarm: float = 0.0
    """N: a touch when that sum passes this (0 = no push detector). With the simulator's 0.2 N sensor
    noise, 2.0 N feels a steady 0.2 N push after 0.18 s (median) and gives one false touch per 760-910 s
    of sweeping per finger (``bench/bench_push_detector.py``)."""
    target_spread: float = 0.0
    """m: after the planned lines, keep scanning (the most informative line each time) while the belief's
    spread is above this, e.g. when the object rolled away after a touch; 0 = never."""
    max_scans: int = 0
    """The most lines of a localization, the extra ones included."""


def push_cusum(total: np.ndarray, push: np.ndarray, drift: float) -> np.ndarray:
    """One step of the push detector, a one-sided CUSUM per finger: S = max(0, S + push - drift), with
    ``push`` the force along each finger's push axis less its rest reading (N)."""
    return np.maximum(0.0, total + push - drift)


def clip_line(line: ScanLine, lo: tuple[float, float], hi: tuple[float, float], probe: ProbeGeometry,
              clearance: float = 0.005) -> ScanLine | None:
    """The part of ``line`` the probe can sweep with the whole hand inside the box ``lo``..``hi``
    (shrunk by ``clearance``): the hand's footprint trails the probe by ``probe.rear`` and spans
    ``probe.half_width`` to each side. None when no part of it is reachable."""
    (sx, sy), (ex, ey) = line.start, line.end
    length = math.hypot(ex - sx, ey - sy)
    if length <= 0:
        return None
    ux, uy = (ex - sx) / length, (ey - sy) / length
    t_lo, t_hi = 0.0, length
    corners = [(-probe.rear, -probe.half_width), (-probe.rear, probe.half_width),
               (0.0, -probe.half_width), (0.0, probe.half_width)]
    for back, side in corners:
        # corner(t) = start + t u + back u + side n, with n = (-uy, ux); keep it inside on both axes
        for axis, (p0, u, n) in enumerate(((sx, ux, -uy), (sy, uy, ux))):
            c0 = p0 + back * u + side * n
            lo_a, hi_a = lo[axis] + clearance, hi[axis] - clearance
            if abs(u) < 1e-12:
                if not lo_a <= c0 <= hi_a:
                    return None
                continue
            a, b = (lo_a - c0) / u, (hi_a - c0) / u
            t_lo, t_hi = max(t_lo, min(a, b)), min(t_hi, max(a, b))
    if t_hi - t_lo < 1e-3:
        return None
    return ScanLine((sx + t_lo * ux, sy + t_lo * uy), (sx + t_hi * ux, sy + t_hi * uy), line.z)


def _forces(sample: Any) -> np.ndarray:
    """(Fx, Fy, Fz) of each finger A, B, C, (3, 3), from a 12-value sample (F, Fx, Fy, Fz per finger)."""
    return sample.values.reshape(3, 4)[:, 1:]


class ScanWorkspace(HardwareBehaviour):
    """Scan: line scans of the scan plane until contact (fingertip force above the threshold) or the end
    of the line, each folded into the particle filter. The next line comes from the planner (the paper's
    fixed pattern, or the most informative line for the current belief).

    Each line: move_to above its start at ``hover_height`` (probe tip above the floor), tare the sensors,
    a slow guarded descent, the sweep until a touch or the line's end, a short back-off along the line,
    then straight up. A descent that meets something (a touch, or the arm stopped short by its force
    limit) rises and sweeps the line the other way instead. A touch felt by the probe finger is a contact
    at the probe tip, one felt by another finger a contact where that finger's sensor is
    (``ProbeGeometry.touch_points``; without them, the line ends as free up to that point); a sweep the
    arm stopped short without a touch (a phalanx or the palm met the object) is free up to there.
    Guarded moves pass ``force_limit=motion.stop_force`` to the arm's ``move_linear``.

    HAL: gripper.set_mode/go_to (probe posture), arm.move_to / move_linear / stop / pose,
    sensors.tare / read.
    Blackboard: writes belief (the ParticleFilter), probes (list of dicts: start, end, contact, palm path),
    beliefs (a BeliefSnapshot after each scan), estimate, spread."""

    def __init__(self, scan_cfg: ScanConfig, make_filter: Callable[[np.random.Generator], ParticleFilter],
                 box_center: tuple[float, float], box_size: tuple[float, float], floor_z: float,
                 probe: ProbeGeometry, motion: ProbeMotion | None = None, name: str = "Scan") -> None:
        super().__init__(name)
        self.cfg, self.make_filter, self.probe = scan_cfg, make_filter, probe
        self.motion = motion or ProbeMotion()
        self.box_center, self.box_size, self.floor_z = box_center, box_size, floor_z
        self.probe_index = "ABC".index(scan_cfg.probe_finger)
        use_push = bool(probe.push_axes) and self.motion.push_alarm > 0
        self.push_axes = np.asarray(probe.push_axes, float) if use_push else None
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
        # lines run at least the hand's half width from the side walls; clip_line shortens them lengthwise
        lateral = 1 if self.cfg.fixed_axis == "x" else 0
        size = list(self.box_size)
        size[lateral] = max(size[lateral] - 2 * self.probe.half_width, 1e-3)
        self.planner = ScanPlanner(self.cfg, self.box_center, (size[0], size[1]), floor_z=self.floor_z,
                                   rng=self.rng)
        self.extra = ScanPlanner(dataclasses.replace(self.cfg, pattern="info_gain", allow_repeats=True),
                                 self.box_center, (size[0], size[1]), floor_z=self.floor_z, rng=self.rng)
        self.extra_scans = 0
        self.bb.belief = self.pf
        self.bb.probes, self.bb.beliefs = [], []
        self.skipped = 0
        self.pending: ScanLine | None = None
        self.reversed = False
        half = np.asarray(self.box_size) / 2
        self.box_lo = (self.box_center[0] - half[0], self.box_center[1] - half[1])
        self.box_hi = (self.box_center[0] + half[0], self.box_center[1] + half[1])
        self.phase = "posture"
        self.line: ScanLine | None = None
        self.feedback_message = ""

    # one phase per tick at most; each phase only issues commands or polls
    def step(self) -> Status:
        assert self.robot is not None
        arm, gripper, sensors = self.robot.arm, self.robot.gripper, self.robot.sensors
        if self.phase == "posture":
            gripper.set_mode(self.probe.mode)
            self.phase = "posture-mode"
        elif self.phase == "posture-mode":
            status = gripper.status()
            if status.ready and status.mode is self.probe.mode:
                gripper.go_to(self.probe.position)
                self.phase = "posture-wait"
        elif self.phase == "posture-wait":
            status = gripper.status()
            if status.ready and not status.moving:
                self.phase = "next"
        elif self.phase == "next":
            if self.pending is not None:  # the reverse of a line whose start was blocked
                self.line, self.pending, self.reversed = self.pending, None, True
            else:
                planned = self.planner.next_line(self.pf.particles, self.pf.weights)
                if planned is None and self._more_needed():
                    planned = self.extra.best_line(self.pf.particles, self.pf.weights)
                    self.extra_scans += 1
                if planned is None:
                    return self._finish()
                self.planned = planned
                self.line = clip_line(planned, self.box_lo, self.box_hi, self.probe)
                self.reversed = False
                if self.line is None:
                    self.skipped += 1
                    return Status.RUNNING
            self.yaw = self.probe.palm_yaw(self.line.direction)
            sx, sy = self.line.start
            self.hover = self.probe.palm_for_tip(sx, sy, self.floor_z + self.motion.hover_height, self.yaw)
            arm.move_to(self.hover)
            self.phase = "hover"
        elif self.phase == "hover":
            if not arm.is_moving():
                sensors.tare()  # in the air: zero the sensors before any touch
                sensors.read()
                self.rest: list[np.ndarray] = []
                self.rest_until = self.robot.clock.now() + self.motion.rest_s
                self.phase = "rest"
        elif self.phase == "rest":  # the rest reading: what the sensors read with nothing touching
            self.rest += [_forces(smp) for smp in sensors.read()]
            if self.robot.clock.now() >= self.rest_until:
                self.baseline = self._rest_reading(np.zeros((3, 3)))
                self.window: deque[np.ndarray] = deque(maxlen=max(1, self.motion.light_window))
                assert self.line is not None
                self.goal = self._palm_xyz(*self.line.start)
                self._move(self.goal, self.motion.descent_speed)
                self.phase = "descend"
        elif self.phase == "descend":
            touched = self._touch(rest=True) is not None
            if touched or (not arm.is_moving() and not self._reached()):
                # something under the hand: sweep this line the other way
                arm.stop()
                if not self.reversed:
                    p = self.planned
                    self.pending = clip_line(ScanLine(p.end, p.start, p.z), self.box_lo, self.box_hi, self.probe)
                self.skipped += self.pending is None
                self._rise()
            elif not arm.is_moving():
                assert self.line is not None
                # nothing touched on the way down: those samples join the rest reading
                self.baseline = self._rest_reading(self.baseline)
                self.cusum = np.zeros(3)
                self.path = [self._tip()]
                self.goal = self._palm_xyz(*self.line.end)
                self._move(self.goal, self.cfg.speed)
                self.phase = "probe"
        elif self.phase == "probe":
            finger = self._touch()
            tip = self._tip()
            self.path.append(tip)
            if finger is not None:
                arm.stop()
                if finger == self.probe_index or self.probe.touch_points:
                    where = self.probe.tip_of(self.robot.arm.pose(), finger)
                    self._book(where, stop=tip, finger=finger)
                else:  # the hand ran into the object beside the probe: free up to here, location unknown
                    self._book(None, stop=tip)
            elif not arm.is_moving():
                # at the end: free; stopped short by the arm's force limit: free up to here
                self._book(None, stop=None if self._reached() else tip)
        elif self.phase == "backoff":
            if not arm.is_moving():
                self._rise()
        elif self.phase == "retreat":
            if not arm.is_moving():
                self.phase = "next"
        return Status.RUNNING

    def _move(self, xyz: tuple[float, float, float], speed: float) -> None:
        """A guarded straight line: the arm stops on a force rise of ``motion.stop_force``."""
        assert self.robot is not None
        self.robot.arm.move_linear(*xyz, speed=speed, force_limit=self.motion.stop_force)

    def _reached(self, tol: float = 0.004) -> bool:
        """Whether the palm is within ``tol`` of the current motion's goal (else it was stopped short)."""
        assert self.robot is not None
        p = self.robot.arm.pose()
        gx, gy, gz = self.goal
        return math.sqrt((p.x - gx) ** 2 + (p.y - gy) ** 2 + (p.z - gz) ** 2) < tol

    def _more_needed(self) -> bool:
        """Past the planned lines: another one while the belief is still wide and lines are left."""
        m = self.motion
        lines = self.planner.n_planned + self.extra_scans
        return m.target_spread > 0 and self.pf.spread > m.target_spread and lines < m.max_scans

    def _touch(self, rest: bool = False) -> int | None:
        """The finger touched in the samples since the last call: one sample's force magnitude above
        ``force_threshold``, the mean force over the last ``light_window`` samples (less the rest
        reading) above ``light_threshold``, or the push detector's sum past ``push_alarm``; the finger
        with the larger force when several are. ``rest``: the samples also join the rest reading."""
        assert self.robot is not None
        samples = self.robot.sensors.read()
        if not samples:
            return None
        mags = np.stack([s.values[0::4] for s in samples]).max(axis=0)
        finger = int(np.argmax(mags))
        if mags[finger] > self.cfg.force_threshold:
            return finger
        k = self.window.maxlen or 1
        m = self.motion
        for smp in samples:
            vec = _forces(smp)
            if rest:
                self.rest.append(vec)
            rel = vec - self.baseline
            self.window.append(rel)
            if len(self.window) >= k:
                mean = np.linalg.norm(np.mean(self.window, axis=0), axis=1)
                finger = int(np.argmax(mean))
                if mean[finger] > m.light_threshold:
                    return finger
            if self.push_axes is not None and not rest:
                self.cusum = push_cusum(self.cusum, np.einsum("fk,fk->f", rel, self.push_axes), m.push_drift)
                finger = int(np.argmax(self.cusum))
                if self.cusum[finger] > m.push_alarm:
                    return finger
        return None

    def _rest_reading(self, default: np.ndarray) -> np.ndarray:
        """The mean of the samples taken with nothing touching (the rest, then the descent), per finger."""
        return np.mean(self.rest, axis=0) if self.rest else default

    def _tip(self) -> tuple[float, float]:
        assert self.robot is not None
        return self.probe.tip_of(self.robot.arm.pose())

    def _palm_xyz(self, x: float, y: float) -> tuple[float, float, float]:
        """The palm position that puts the probe tip at (x, y) in the scan plane."""
        assert self.line is not None
        p = self.probe.palm_for_tip(x, y, self.line.z, self.yaw)
        return (p.x, p.y, p.z)

    def _rise(self) -> None:
        """Straight up to the hover height: off the object and clear of the walls."""
        assert self.robot is not None
        here = self.robot.arm.pose()
        self.robot.arm.move_linear(here.x, here.y, self.hover.z, speed=self.motion.rise_speed)
        self.phase = "retreat"

    def _back_off(self) -> None:
        """Back along the line by ``motion.backoff`` (the swept, free side), then rise: the hand leaves a
        touch without dragging the object up."""
        assert self.robot is not None and self.line is not None
        here = self.robot.arm.pose()
        ux, uy = self.line.direction
        sx, sy = self._palm_xyz(*self.line.start)[:2]
        back = min(self.motion.backoff, max(0.0, (here.x - sx) * ux + (here.y - sy) * uy))
        if back < 1e-3:
            self._rise()
            return
        self.robot.arm.move_linear(here.x - back * ux, here.y - back * uy, here.z, speed=self.motion.descent_speed)
        self.phase = "backoff"

    def _book(self, contact: tuple[float, float] | None, stop: tuple[float, float] | None,
              finger: int | None = None) -> None:
        assert self.robot is not None and self.line is not None
        end = self.line.end if stop is None or contact is not None else stop
        result = ScanResult(self.line.start, end, contact, 0 if finger is None else finger)
        self.pf.update(result)
        snap = self.pf.snapshot()
        self.bb.probes = [*self.bb.probes, {"start": self.line.start, "end": end, "z": self.line.z,
                                            "contact": contact, "path": np.asarray(self.path, np.float32),
                                            "finger": "" if finger is None else "ABC"[finger]}]
        self.bb.beliefs = [*self.bb.beliefs, snap]
        self.bb.estimate, self.bb.spread = snap.estimate, snap.spread
        n = len(self.bb.probes)
        what = "contact" if contact else ("stopped short" if stop is not None else "free")
        self.feedback_message = f"scan {n}/{self.cfg.n_scans}: {what}, spread {100 * snap.spread:.1f} cm"
        if stop is None:
            self._rise()
        else:
            self._back_off()

    def _finish(self) -> Status:
        snap = self.pf.snapshot()
        self.bb.estimate, self.bb.spread = snap.estimate, snap.spread
        hits = sum(p["contact"] is not None for p in self.bb.probes)
        skipped = f", {self.skipped} out of reach" if self.skipped else ""
        self.feedback_message = (f"{len(self.bb.probes)} scans, {hits} contacts{skipped}, "
                                 f"spread {100 * snap.spread:.1f} cm")
        return Status.SUCCESS


class Localize(py_trees.behaviour.Behaviour):
    """Localize: the estimate is the mean of the resampled particles, with its spread.

    Blackboard: reads belief; writes estimate, spread."""

    def __init__(self, name: str = "Localize") -> None:
        super().__init__(name)
        self.bb = blackboard(self, read=("belief",), write=("estimate", "spread"))

    def update(self) -> Status:
        pf: ParticleFilter = self.bb.belief
        self.bb.estimate, self.bb.spread = pf.estimate, pf.spread
        x, y = self.bb.estimate
        self.feedback_message = f"({x:.3f}, {y:.3f}) ± {100 * self.bb.spread:.1f} cm"
        return Status.SUCCESS
