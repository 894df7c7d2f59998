"""The probe-line skill: one line scan of touch localization, as a tickable state machine.

The gripper is in its probe posture (:class:`ProbeGeometry`); one fingertip is the probe. A line is swept
in phases (:class:`ProbePhase`): ``move_to`` above the line's start at the hover height, tare the sensors and
rest (the rest reading), a slow guarded descent to the scan plane, the sweep until a touch or the line's
end, a short back-off along the line after a touch, then straight up to the hover height.

What the line found is its :class:`LineOutcome`, known as soon as it is found (the caller books it into the
belief in the same tick): ``blocked`` when the descent met something (nothing was swept; the caller may
sweep the line the other way), else the contact (where and which finger) or free up to where the sweep
stopped. A touch is a fingertip force above ``force_threshold`` in one sample, a mean force over
``light_window`` samples (less the rest reading) above ``light_threshold``, or the push detector's
(:class:`~gws.skills.push_detector.PushDetector`) whitened sum past its alarm, which is set from the noise of
the rest reading (at least ``push_alarm``). Guarded moves pass ``force_limit=stop_force`` to the arm's ``move_linear``.

HAL calls: arm.move_to / move_linear / stop / is_moving / pose, sensors.tare / read / rate_hz, clock.now.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import Enum
from typing import Any, Protocol

import numpy as np

from gws.config import check_fields, spec
from gws.hal.limits import StallWatch
from gws.hal.protocols import Gripper
from gws.hal.robot import Robot
from gws.hal.types import GraspPose, GripperMode
from gws.skills.push_detector import PushDetector

POSTURE_STAGES = ("posture", "posture-mode", "posture-wait")
"""The stages of :meth:`ProbeGeometry.posture_step` before the hand is ``ready``."""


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

    def posture_step(self, gripper: Gripper, stage: str) -> str:
        """One step of putting the hand in the probe posture, a command or a poll (once per tick, from
        ``posture``): the next stage of ``posture`` -> ``posture-mode`` (the mode set) -> ``posture-wait``
        (the fingers sent to ``position``) -> ``ready`` (the gripper still, in the posture)."""
        if stage == "posture":
            gripper.set_mode(self.mode)
            return "posture-mode"
        status = gripper.status()
        if stage == "posture-mode":
            if status.ready and status.mode is self.mode:
                gripper.go_to(self.position)
                return "posture-wait"
            return stage
        return "ready" if status.ready and not status.moving else stage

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


class Line(Protocol):
    """A line to sweep (:class:`gws.planners.scan.ScanLine` is one): (x, y) ends in the plane at ``z``."""

    start: tuple[float, float]
    end: tuple[float, float]
    z: float

    @property
    def direction(self) -> tuple[float, float]: ...


@dataclass(frozen=True)
class ProbeSettings:
    """The keys of the ``scan:`` section that the skill reads: how the probe moves along a line and what
    counts as a touch. :class:`gws.planners.scan.ScanSettings`, the whole section, extends it.

    Settings made in code are checked against these fields' ranges as the loader checks config.yaml
    (:func:`~gws.config.check_fields`), with the same errors."""

    speed: float = spec(0.07, lo=0.005, hi=1.0, doc="m/s along the line")
    force_threshold: float = spec(1.0, lo=0.05, hi=50.0, doc="N on one sample of a fingertip: contact")
    hover_height: float = spec(0.15, lo=0.0, hi=0.4, doc="m, probe tip above the floor at a descent's start")
    descent_speed: float = spec(0.05, lo=0.005, hi=1.0, doc="m/s of the guarded descent to the scan plane")
    rise_speed: float = spec(0.2, lo=0.005, hi=1.0, doc="m/s of the rise after a line")
    backoff: float = spec(0.01, lo=0.0, hi=0.1, doc="m back along the line after a touch, before the rise")
    stop_force: float = spec(5.0, lo=0.1, hi=60.0,
                              doc="N: the guarded moves' force limit (the arm floors it at its effort noise floor)")
    light_threshold: float = spec(0.35, lo=0.01, hi=50.0, doc="N: a touch, as the mean over light_window samples")
    light_window: int = spec(15, lo=1, hi=1000, doc="samples of that mean")
    rest_s: float = spec(0.2, lo=0.0, hi=5.0, doc="s at the hover after the tare: the sensors' rest reading")
    push_drift: float = spec(0.1, lo=0.0, hi=10.0, doc="N: push detector (CUSUM) drift, about half the push")
    push_alarm: float = spec(2.0, lo=0.0, hi=100.0,
                             doc="N: push detector alarm with no noise, raised to fit the noise at rest (0 = off)")
    push_false_touch_s: float = spec(1800.0, lo=1.0, hi=1e7,
                                     doc="s of sweeping per false push touch per finger that the alarm is set for")

    def __post_init__(self) -> None:
        check_fields(self, "scan")


def _forces(sample: Any) -> np.ndarray:
    """(Fx, Fy, Fz) of each finger A, B, C, (3, 3), from a 12-value sample (F, Fx, Fy, Fz per finger)."""
    return sample.values.reshape(3, 4)[:, 1:]


class ProbePhase(Enum):
    HOVER = "hover"
    REST = "rest"
    DESCEND = "descend"
    SWEEP = "sweep"
    BACKOFF = "backoff"
    RISE = "rise"
    DONE = "done"


@dataclass(frozen=True)
class LineOutcome:
    """What one line found. ``blocked``: the descent met something, nothing was swept. Otherwise
    ``contact`` is where the touch was (None: free) with the ``finger`` (0-2) that felt it, and ``stop`` the
    probe tip where the sweep stopped short (None: it reached the line's end); ``path`` the probe tip's
    (x, y) along the sweep."""

    blocked: bool
    contact: tuple[float, float] | None = None
    stop: tuple[float, float] | None = None
    finger: int | None = None
    path: np.ndarray | None = None


class ProbeLine:
    """Sweeps ``line`` with the probe (see the module docstring); the first command (``move_to`` above the
    line's start) is sent when it is made. ``probe_index`` is the probe finger (0-2); ``push_axes`` (3, 3)
    the push detector's axes, or None for no push detector."""

    def __init__(self, robot: Robot, line: Line, probe: ProbeGeometry, settings: ProbeSettings, floor_z: float,
                 *, probe_index: int, push_axes: np.ndarray | None) -> None:
        self.robot, self.line, self.probe, self.cfg = robot, line, probe, settings
        self.probe_index, self.push_axes = probe_index, push_axes
        self.outcome: LineOutcome | None = None
        self.yaw = probe.palm_yaw(line.direction)
        sx, sy = line.start
        self.hover = probe.palm_for_tip(sx, sy, floor_z + settings.hover_height, self.yaw)
        self.rest: list[np.ndarray] = []
        self.path: list[tuple[float, float]] = []
        self.push: PushDetector | None = None
        self.watch = StallWatch(robot.clock.now())
        robot.arm.move_to(self.hover)
        self.phase = ProbePhase.HOVER

    @property
    def done(self) -> bool:
        return self.phase is ProbePhase.DONE

    def update(self) -> bool:
        """One phase step per call (each only issues commands or polls); True once the hand is back up."""
        arm, sensors, cfg = self.robot.arm, self.robot.sensors, self.cfg
        if self.phase is ProbePhase.HOVER:
            if not arm.is_moving():
                sensors.tare()  # in the air: zero the sensors before any touch
                sensors.read()
                self.watch = StallWatch(self.robot.clock.now())  # from here on, the stream is watched
                self.rest = []
                self.rest_until = self.robot.clock.now() + cfg.rest_s
                self.phase = ProbePhase.REST
        elif self.phase is ProbePhase.REST:  # the rest reading: what the sensors read with nothing touching
            self.rest += [_forces(smp) for smp in self.watch.feed(sensors.read(), self.robot.clock.now())]
            if self.robot.clock.now() >= self.rest_until:
                self.baseline = self._rest_reading(np.zeros((3, 3)))
                self.window: deque[np.ndarray] = deque(maxlen=max(1, cfg.light_window))
                self.goal = self._palm_xyz(*self.line.start)
                self._move(self.goal, cfg.descent_speed)
                self.phase = ProbePhase.DESCEND
        elif self.phase is ProbePhase.DESCEND:
            touched = self._touch(rest=True) is not None
            if touched or (not arm.is_moving() and not self._reached()):
                arm.stop()  # something under the hand: nothing to sweep here
                self.outcome = LineOutcome(blocked=True)
                self._rise()
            elif not arm.is_moving():
                # nothing touched on the way down: those samples join the rest reading
                self.baseline = self._rest_reading(self.baseline)
                self.push = self._push_detector()
                self.path = [self._tip()]
                self.goal = self._palm_xyz(*self.line.end)
                self._move(self.goal, cfg.speed)
                self.phase = ProbePhase.SWEEP
        elif self.phase is ProbePhase.SWEEP:
            finger = self._touch()
            tip = self._tip()
            self.path.append(tip)
            if finger is not None:
                arm.stop()
                if finger == self.probe_index or self.probe.touch_points:
                    where = self.probe.tip_of(self.robot.arm.pose(), finger)
                    self._found(where, stop=tip, finger=finger)
                else:  # the hand ran into the object beside the probe: free up to here, location unknown
                    self._found(None, stop=tip)
            elif not arm.is_moving():
                # at the end: free; stopped short by the arm's force limit: free up to here
                self._found(None, stop=None if self._reached() else tip)
        elif self.phase is ProbePhase.BACKOFF:
            if not arm.is_moving():
                self._rise()
        elif self.phase is ProbePhase.RISE:
            if not arm.is_moving():
                self.phase = ProbePhase.DONE
        return self.phase is ProbePhase.DONE

    # --- internals -----------------------------------------------------------------------------------------
    def _found(self, contact: tuple[float, float] | None, stop: tuple[float, float] | None,
               finger: int | None = None) -> None:
        self.outcome = LineOutcome(blocked=False, contact=contact, stop=stop, finger=finger,
                                   path=np.asarray(self.path, np.float32))
        if stop is None:
            self._rise()
        else:
            self._back_off()

    def _move(self, xyz: tuple[float, float, float], speed: float) -> None:
        """A guarded straight line: the arm stops on a force rise of ``stop_force``."""
        self.robot.arm.move_linear(*xyz, speed=speed, force_limit=self.cfg.stop_force)

    def _reached(self, tol: float = 0.004) -> bool:
        """Whether the palm is within ``tol`` of the current motion's goal (else it was stopped short)."""
        p = self.robot.arm.pose()
        gx, gy, gz = self.goal
        return math.sqrt((p.x - gx) ** 2 + (p.y - gy) ** 2 + (p.z - gz) ** 2) < tol

    def _touch(self, rest: bool = False) -> int | None:
        """The finger touched in the samples since the last call (see the module docstring); the finger
        with the larger force when several are. ``rest``: the samples also join the rest reading."""
        samples = self.watch.feed(self.robot.sensors.read(), self.robot.clock.now())
        if not samples:
            return None
        mags = np.stack([s.values[0::4] for s in samples]).max(axis=0)
        finger = int(np.argmax(mags))
        if mags[finger] > self.cfg.force_threshold:
            return finger
        k = self.window.maxlen or 1
        m = self.cfg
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
            if not rest and self.push is not None:
                finger = self.push.update(np.einsum("fk,fk->f", rel, self.push_axes))
                if finger is not None:
                    return finger
        return None

    def _push_detector(self) -> PushDetector | None:
        """The push detector of this sweep, its whitening and alarm from the rest reading's samples."""
        if self.push_axes is None:
            return None
        cfg = self.cfg
        rest = np.einsum("nfk,fk->nf", np.reshape(self.rest, (-1, 3, 3)), self.push_axes)
        return PushDetector(rest, drift=cfg.push_drift, alarm=cfg.push_alarm, false_touch_s=cfg.push_false_touch_s,
                            rate_hz=float(self.robot.sensors.rate_hz))

    def _rest_reading(self, default: np.ndarray) -> np.ndarray:
        """The mean of the samples taken with nothing touching (the rest, then the descent), per finger."""
        return np.mean(self.rest, axis=0) if self.rest else default

    def _tip(self) -> tuple[float, float]:
        return self.probe.tip_of(self.robot.arm.pose())

    def _palm_xyz(self, x: float, y: float) -> tuple[float, float, float]:
        """The palm position that puts the probe tip at (x, y) in the scan plane."""
        p = self.probe.palm_for_tip(x, y, self.line.z, self.yaw)
        return (p.x, p.y, p.z)

    def _rise(self) -> None:
        """Straight up to the hover height: off the object and clear of the walls."""
        here = self.robot.arm.pose()
        self.robot.arm.move_linear(here.x, here.y, self.hover.z, speed=self.cfg.rise_speed)
        self.phase = ProbePhase.RISE

    def _back_off(self) -> None:
        """Back along the line by ``backoff`` (the swept, free side), then rise: the hand leaves a touch
        without dragging the object up."""
        here = self.robot.arm.pose()
        ux, uy = self.line.direction
        sx, sy = self._palm_xyz(*self.line.start)[:2]
        back = min(self.cfg.backoff, max(0.0, (here.x - sx) * ux + (here.y - sy) * uy))
        if back < 1e-3:
            self._rise()
            return
        self.robot.arm.move_linear(here.x - back * ux, here.y - back * uy, here.z, speed=self.cfg.descent_speed)
        self.phase = ProbePhase.BACKOFF
