"""The height-probe skill: a guarded descent of the hand over a point until it feels the object's top.

Height by touch (``policy.initial: {type: touch}``, docs/method.md#height-by-touch): before the first grasp the
gripper, in the scan's probe posture (:class:`~gws.skills.probe.ProbeGeometry`: fingers hanging vertical,
finger A's sensor shell the lowest point of the hand), puts the probe tip above the location estimate at
``hover`` (above the tallest object the box is specified for), tares the sensors, rests (the rest reading),
and descends straight down at ``speed`` with the arm's guard (``move_linear(..., force_limit=stop_force)``)
to ``bottom``. It stops at the first touch and rises back to the hover height.

A touch is the scan's (:class:`gws.skills.probe.ProbeLine`'s test with the same ``scan:`` thresholds): a
fingertip force above ``force_threshold`` in one sample, or a mean force over ``light_window`` samples, less
the rest reading, above ``light_threshold``; or the arm stopped short of ``bottom`` (its effort guard felt
something the fingertips did not). Each stop is confirmed: the descent goes on down, and a real top stops it
again within ``CONFIRM_DISTANCE`` (the fingertip still on it, or the arm's guard after its back-off); one
that is not felt again was noise (both senses have false stops: a single fingertip sample over the
threshold, an unlucky baseline of the effort estimate) and the descent goes on. The :class:`HeightOutcome`
says where the probe tip was at the confirmed stop (its z is the measured top), which sensor (``A``, ``B``,
``C`` or ``arm``) and the largest fingertip force it read; ``felt`` False when the descent reached
``bottom`` untouched.

HAL calls: arm.move_to / move_linear / stop / is_moving / pose, sensors.tare / read, clock.now.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from enum import Enum

import numpy as np

from gws.hal.limits import StallWatch
from gws.hal.robot import Robot
from gws.skills.probe import ProbeGeometry, ProbeSettings, _forces

REACHED_TOL = 0.004
"""m: a descent that ended this close to ``bottom`` reached it (the probe-line skill's tolerance)."""
CONFIRM_DISTANCE = 0.01
"""m: a stop is confirmed when the descent, sent on down, stops again within this of it; past it untouched, the
stop was noise (a fingertip sample over the threshold, or the arm's effort estimate)."""
MAX_STOPS = 4
"""Unconfirmed stops after which the next stop is taken as it is."""


class HeightPhase(Enum):
    HOVER = "hover"
    REST = "rest"
    DESCEND = "descend"
    RISE = "rise"
    DONE = "done"


@dataclass(frozen=True)
class HeightOutcome:
    """What one descent found: ``felt`` whether anything stopped it; ``top`` the probe tip's z when it
    stopped (m, world; the object's top when felt, ``bottom`` when not); ``sensor`` which one felt it (``A``,
    ``B``, ``C``: a fingertip; ``arm``: the arm's effort guard stopped the move; ``""``: nothing); ``force``
    the largest fingertip force (N) read while the stop was confirmed (during the descent when nothing was
    felt); ``xy`` the probe tip's (x, y); ``false_stops`` the stops not felt again (noise)."""

    felt: bool
    top: float
    sensor: str
    force: float
    xy: tuple[float, float]
    false_stops: int = 0

    def as_dict(self) -> dict[str, object]:
        return {"felt": self.felt, "top": float(self.top), "sensor": self.sensor, "force": float(self.force),
                "xy": [float(self.xy[0]), float(self.xy[1])], "false_stops": int(self.false_stops)}


class HeightProbe:
    """One guarded descent (see the module docstring), ticked with :meth:`update` like the probe line. The
    first command (``move_to`` above the point) is sent when it is made. ``x, y`` the point under the probe
    tip; ``hover`` and ``bottom`` the probe tip's z at the start and the lowest end of the descent; ``speed``
    m/s of the descent; ``yaw`` the palm's; ``settings`` the scan's (thresholds, rest, rise speed,
    ``stop_force``)."""

    def __init__(self, robot: Robot, x: float, y: float, *, hover: float, bottom: float, speed: float,
                 probe: ProbeGeometry, settings: ProbeSettings, yaw: float = 0.0) -> None:
        if bottom >= hover:
            raise ValueError(f"the descent's bottom ({bottom:.3f} m) must lie below its hover ({hover:.3f} m)")
        self.robot, self.probe, self.cfg = robot, probe, settings
        self.x, self.y, self.bottom, self.speed, self.yaw = float(x), float(y), float(bottom), float(speed), yaw
        self.hover = probe.palm_for_tip(self.x, self.y, float(hover), yaw)
        bottom_palm = probe.palm_for_tip(self.x, self.y, self.bottom, yaw)
        self.goal = (bottom_palm.x, bottom_palm.y, bottom_palm.z)
        self.rest: list[np.ndarray] = []
        self.watch = StallWatch(robot.clock.now())
        self.peak = 0.0
        self.candidate: tuple[float, float, float, str] | None = None
        self.stops = self.false_stops = 0
        self.outcome: HeightOutcome | None = None
        robot.arm.move_to(self.hover)
        self.phase = HeightPhase.HOVER

    @property
    def done(self) -> bool:
        return self.phase is HeightPhase.DONE

    def update(self) -> bool:
        """One phase step per call (each only issues commands or polls); True once the hand is back up."""
        arm, sensors, cfg = self.robot.arm, self.robot.sensors, self.cfg
        if self.phase is HeightPhase.HOVER:
            if not arm.is_moving():
                sensors.tare()  # in the air: zero the sensors before any touch
                sensors.read()
                self.watch = StallWatch(self.robot.clock.now())
                self.rest = []
                self.rest_until = self.robot.clock.now() + cfg.rest_s
                self.phase = HeightPhase.REST
        elif self.phase is HeightPhase.REST:
            self.rest += [_forces(smp) for smp in self.watch.feed(sensors.read(), self.robot.clock.now())]
            if self.robot.clock.now() >= self.rest_until:
                self.baseline = np.mean(self.rest, axis=0) if self.rest else np.zeros((3, 3))
                self.window: deque[np.ndarray] = deque(maxlen=max(1, cfg.light_window))
                self.robot.arm.move_linear(*self.goal, speed=self.speed, force_limit=cfg.stop_force)
                self.phase = HeightPhase.DESCEND
        elif self.phase is HeightPhase.DESCEND:
            finger = self._touch()
            if finger is not None:
                arm.stop()
            elif arm.is_moving():
                if self.candidate is not None and self._tip()[0] < self.candidate[0] - CONFIRM_DISTANCE:
                    self.candidate = None  # not felt again where it stopped: a false stop (noise), go on
                    self.false_stops += 1
                return False
            sensor = "ABC"[finger] if finger is not None else ("" if self._reached() else "arm")
            if not sensor:  # down to the bottom untouched
                self._found(None)
            elif self.candidate is not None or self.stops >= MAX_STOPS:
                self._found(self.candidate or (*self._tip(), sensor))
            else:  # a stop: confirm it by going on down, which meets a real top again at once
                self.candidate = (*self._tip(), sensor)
                self.stops += 1
                self.peak = 0.0
                self.window.clear()
                self.robot.arm.move_linear(*self.goal, speed=self.speed, force_limit=cfg.stop_force)
        elif self.phase is HeightPhase.RISE:
            if not arm.is_moving():
                self.phase = HeightPhase.DONE
        return self.phase is HeightPhase.DONE

    def _touch(self) -> int | None:
        """The finger touched in the samples since the last call (the larger force when several are), by
        the probe line's test; keeps the largest fingertip force seen."""
        samples = self.watch.feed(self.robot.sensors.read(), self.robot.clock.now())
        if not samples:
            return None
        mags = np.stack([s.values[0::4] for s in samples]).max(axis=0)
        self.peak = max(self.peak, float(mags.max()))
        finger = int(np.argmax(mags))
        if mags[finger] > self.cfg.force_threshold:
            return finger
        for smp in samples:
            self.window.append(_forces(smp) - self.baseline)
            if len(self.window) >= (self.window.maxlen or 1):
                mean = np.linalg.norm(np.mean(self.window, axis=0), axis=1)
                finger = int(np.argmax(mean))
                if mean[finger] > self.cfg.light_threshold:
                    return finger
        return None

    def _reached(self) -> bool:
        p = self.robot.arm.pose()
        return bool(np.linalg.norm(np.subtract((p.x, p.y, p.z), self.goal)) < REACHED_TOL)

    def _tip(self) -> tuple[float, float, float]:
        """The probe tip's z and (x, y) now."""
        pose = self.robot.arm.pose()
        x, y = self.probe.tip_of(pose)
        return (pose.z - self.probe.offset[2], x, y)

    def _found(self, stop: tuple[float, float, float, str] | None) -> None:
        """Books the outcome (``stop``: the tip's z, x, y and the sensor of the confirmed stop; None: nothing
        felt) and rises back to the hover height."""
        pose = self.robot.arm.pose()
        if stop is None:
            z, x, y = self._tip()
            self.outcome = HeightOutcome(False, self.bottom, "", self.peak, (x, y), self.false_stops)
        else:
            z, x, y, sensor = stop
            self.outcome = HeightOutcome(True, float(z), sensor, self.peak, (x, y), self.false_stops)
        self.robot.arm.move_linear(pose.x, pose.y, self.hover.z, speed=self.cfg.rise_speed)
        self.phase = HeightPhase.RISE
