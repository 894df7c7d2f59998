"""In-memory devices that mirror commands to state (ros2_control's mock components).

They conform to the HAL Protocols, advance with a :class:`ManualClock`, and let tests tick the whole tree
and inject faults without pybullet. Motion takes time proportional to the distance, so behaviours see
RUNNING before SUCCESS, as on the robot.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from gws.hal.errors import HalError, MotionError
from gws.hal.lifecycle import Lifecycle
from gws.hal.robot import Robot
from gws.hal.types import (
    FingerStatus,
    GraspPose,
    GripperMode,
    GripperStatus,
    InitStatus,
    MotionStatus,
    ObjectStatus,
    TactileSample,
)


class ManualClock:
    """A clock that advances only when slept on; listeners run after each advance (the fake devices)."""

    def __init__(self) -> None:
        self._t = 0.0
        self.listeners: list[Callable[[float], None]] = []

    def now(self) -> float:
        return self._t

    def sleep(self, dt: float) -> None:
        self._t += max(0.0, dt)
        for fn in self.listeners:
            fn(self._t)


class Faulty:
    """Mixin: ``fail_next[name] = error`` makes the next call of method ``name`` raise ``error``."""

    def __init__(self) -> None:
        self.fail_next: dict[str, HalError] = {}
        self.calls: list[str] = []

    def _call(self, name: str) -> None:
        self.calls.append(name)
        err = self.fail_next.pop(name, None)
        if err is not None:
            raise err


class FakeArm(Lifecycle, Faulty):
    """A wrist that moves at ``speed`` m/s toward its target; ``blocked_below`` z raises MotionError."""

    def __init__(self, clock: ManualClock, speed: float = 0.25, start: GraspPose | None = None,
                 blocked_below: float = -math.inf) -> None:
        Lifecycle.__init__(self, "arm")
        Faulty.__init__(self)
        self.speed = speed
        self._move_speed = speed
        self._pose = start or GraspPose(0.7, 0.0, 1.0, 0.0)
        self._target: GraspPose | None = None
        self._t = clock.now()
        self.blocked_below = blocked_below
        self.stops = 0
        self.force_limits: list[float | None] = []
        clock.listeners.append(self._advance)

    def _advance(self, t: float) -> None:
        dt, self._t = t - self._t, t
        if self._target is None:
            return
        p, q = self._pose.as_array(), self._target.as_array()
        d = float(np.linalg.norm(q[:3] - p[:3]))
        step = self._move_speed * dt
        if d <= step:
            self._pose, self._target = self._target, None
        else:
            k = step / d
            self._pose = GraspPose(*(p[:3] + k * (q[:3] - p[:3])), q[3])

    def move_to(self, pose: GraspPose, speed: float | None = None) -> None:
        self.require_active()
        self._call("move_to")
        if pose.z < self.blocked_below:
            raise MotionError(f"target z {pose.z:.3f} below the table", device=self.name)
        self._move_speed = self.speed if speed is None else speed
        self._target = pose

    def move_linear(self, x: float, y: float, z: float, speed: float | None = None, *,
                    force_limit: float | None = None) -> None:
        """A straight line; the fake feels no force, so ``force_limit`` is only recorded."""
        self.force_limits.append(force_limit)
        self.move_to(GraspPose(x, y, z, self._pose.theta), speed)

    def stop(self) -> None:
        self.stops += 1
        self._target = None

    def is_moving(self) -> bool:
        self._call("is_moving")
        return self._target is not None

    def pose(self) -> GraspPose:
        self.require_connected()
        return self._pose


class FakeGripper(Lifecycle, Faulty):
    """Fingers move at a fixed rate toward the request; ``obstacle`` (0-255) stops them with contact."""

    def __init__(self, clock: ManualClock, rate: float = 500.0) -> None:
        Lifecycle.__init__(self, "gripper")
        Faulty.__init__(self)
        self.rate = rate
        self.mode = GripperMode.BASIC
        self.position = 0.0
        self.request = 0
        self.obstacle: int | None = None
        self.fault = 0
        self._t = clock.now()
        clock.listeners.append(self._advance)

    def _advance(self, t: float) -> None:
        dt, self._t = t - self._t, t
        limit = self.request if self.obstacle is None or self.request < self.obstacle else self.obstacle
        step = self.rate * dt
        if abs(limit - self.position) <= step:
            self.position = float(limit)
        else:
            self.position += math.copysign(step, limit - self.position)

    def set_mode(self, mode: GripperMode) -> None:
        self.require_active()
        self._call("set_mode")
        self.mode = mode

    def go_to(self, position: int, speed: int = 255, force: int = 150) -> None:
        self.require_active()
        self._call("go_to")
        if not 0 <= position <= 255:
            raise ValueError(f"position {position} outside 0..255")
        self.request = position

    def stop(self) -> None:
        self.request = int(round(self.position))

    def status(self) -> GripperStatus:
        self.require_connected()
        self._call("status")
        pos = int(round(self.position))
        blocked = self.obstacle is not None and self.request > self.obstacle and pos == self.obstacle
        if pos == self.request:
            obj, motion = ObjectStatus.AT_REQUEST, MotionStatus.AT_REQUEST
        elif blocked:
            obj, motion = ObjectStatus.CONTACT_CLOSING, MotionStatus.ALL_STOPPED_EARLY
        else:
            obj, motion = ObjectStatus.MOVING, MotionStatus.MOVING
        finger = FingerStatus(self.request, pos, 0, obj)
        return GripperStatus(self.is_active, self.mode, True,
                             InitStatus.READY if self.is_active else InitStatus.RESET, motion,
                             (finger, finger, finger), self.fault)


class FakeSensors(Lifecycle, Faulty):
    """Samples at ``rate_hz`` on an even clock; ``force`` (callable of time) gives the 12-D values."""

    def __init__(self, clock: ManualClock, rate_hz: float = 100.0,
                 force: Callable[[float], np.ndarray] | None = None) -> None:
        Lifecycle.__init__(self, "sensors")
        Faulty.__init__(self)
        self._rate = rate_hz
        self.force = force or (lambda t: np.zeros(12, np.float32))
        self._buf: list[TactileSample] = []
        self._k = 0
        self._clock = clock
        clock.listeners.append(self._advance)

    @property
    def rate_hz(self) -> float:
        return self._rate

    def _advance(self, t: float) -> None:
        while (self._k + 1) / self._rate <= t + 1e-12:
            self._k += 1
            ts = self._k / self._rate
            self._buf.append(TactileSample(ts, np.asarray(self.force(ts), np.float32)))
        del self._buf[:-1000]

    def read(self) -> list[TactileSample]:
        self.require_connected()
        self._call("read")
        out, self._buf = self._buf, []
        return out

    def latest(self) -> TactileSample:
        self.require_connected()
        t = self._k / self._rate
        return TactileSample(t, np.asarray(self.force(t), np.float32))

    def tare(self) -> None:
        self.require_connected()


def fake_robot(**kwargs: Any) -> Robot:
    """A Robot of fakes sharing one ManualClock."""
    clock = ManualClock()
    return Robot(arm=FakeArm(clock, **kwargs), gripper=FakeGripper(clock), sensors=FakeSensors(clock),
                 clock=clock)
