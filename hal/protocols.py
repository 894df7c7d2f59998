"""One ``typing.Protocol`` per device. Real drivers, the simulator and test fakes conform structurally.

Every command is non-blocking: it starts an action and returns; progress is read by polling (``status()``,
``is_moving()``), so a behaviour-tree tick never blocks. Blocking helpers live in :mod:`gws.hal.wait`.
Time passes through a :class:`Clock`: on the robot it is the wall clock, in simulation sleeping steps
the physics.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from gws.hal.lifecycle import DeviceState
from gws.hal.types import CameraFrame, GraspPose, GripperMode, GripperStatus, TactileSample


@runtime_checkable
class Device(Protocol):
    """connect -> activate -> deactivate -> disconnect; reads need connect, motion needs activate."""

    name: str

    @property
    def state(self) -> DeviceState: ...

    @property
    def is_connected(self) -> bool: ...

    @property
    def is_active(self) -> bool: ...

    def connect(self) -> None: ...

    def activate(self) -> None: ...

    def deactivate(self) -> None: ...

    def disconnect(self) -> None: ...


@runtime_checkable
class Clock(Protocol):
    """Time of the robot. ``sleep`` advances the simulation by ``dt`` or waits ``dt`` on the robot."""

    def now(self) -> float: ...

    def sleep(self, dt: float) -> None: ...


@runtime_checkable
class Arm(Device, Protocol):
    """Moves the gripper in planar top-down poses and along straight Cartesian lines.

    ``move_to`` reaches a grasp pose by a collision-free route (over the box walls); ``move_linear``
    moves the palm in a straight line at ``speed`` (m/s) keeping the yaw, and stops early when a contact
    force rises above ``force_limit`` (N; default and ceiling: the safety limit), which makes it a
    guarded move. Both raise :class:`~gws.hal.errors.MotionError` for targets outside the workspace or
    the safety limits."""

    def move_to(self, pose: GraspPose, speed: float | None = None) -> None: ...

    def move_linear(self, x: float, y: float, z: float, speed: float | None = None, *,
                    force_limit: float | None = None) -> None: ...

    def stop(self) -> None: ...

    def is_moving(self) -> bool: ...

    def pose(self) -> GraspPose: ...


@runtime_checkable
class Gripper(Device, Protocol):
    """A Robotiq 3-Finger Adaptive Gripper: mode, position 0 (open) to 255 (closed), speed and force 0-255.

    With nothing enclosed a closed finger reads the maximum position; a finger stopped by an object reads
    where it stopped and flags the contact."""

    def set_mode(self, mode: GripperMode) -> None: ...

    def go_to(self, position: int, speed: int = 255, force: int = 150) -> None: ...

    def stop(self) -> None: ...

    def status(self) -> GripperStatus: ...


@runtime_checkable
class TactileSensors(Device, Protocol):
    """Three 3-axis fingertip force sensors sampled on an even clock (100 Hz by default).

    ``read()`` returns the samples taken since the previous call, oldest first; ``latest()`` the newest."""

    @property
    def rate_hz(self) -> float: ...

    def read(self) -> list[TactileSample]: ...

    def latest(self) -> TactileSample: ...

    def tare(self) -> None: ...


@runtime_checkable
class Camera(Device, Protocol):
    """An RGB-D camera looking at the workspace."""

    def capture(self) -> CameraFrame: ...
