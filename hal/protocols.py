"""One ``typing.Protocol`` per device. Real drivers, the simulator and test fakes conform structurally.

Every command is non-blocking: it starts an action and returns; progress is read by polling (``status()``,
``is_moving()``), so a behaviour-tree tick never blocks. Blocking helpers live in :mod:`gws.hal.wait`.
Time passes through a :class:`Clock`: on the robot it is the wall clock, in simulation sleeping steps
the physics.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np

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
class TrajectoryExecutor(Device, Protocol):
    """Runs the timed joint trajectories of an arm whose motions are planned above the HAL: a planned arm
    (:class:`gws.planners.planned_arm.PlannedArm`) puts the motion planner in front of one and is then an
    :class:`Arm`. The simulated and the real Fetch each implement it.

    Joint vectors are the arm's joints in the planner's order (the Fetch: ``ARM_JOINTS``); a trajectory is
    a :class:`gws.planners.trajectory.JointTrajectory` (``times``, ``positions``, ``velocities``, at rest at
    both ends). ``execute`` starts it and returns; ``is_moving()`` is polled and ``last_stop`` says why the
    last motion ended (``done``, ``force``, ``stopped``). The executor also knows the limits and the place:
    ``safety`` and ``workspace`` (the config sections), ``table_extent`` (x of the table's far edge and its
    width, m, for the planner's scene) and :meth:`transit_z`."""

    safety: Any
    workspace: Any
    table_extent: tuple[float, float]
    last_stop: str

    def require_connected(self) -> None: ...

    def require_active(self) -> None: ...

    def current_q(self) -> np.ndarray:
        """The joints now (where the arm is, or is commanded to be)."""
        ...

    def start_q(self) -> np.ndarray:
        """Where a new motion starts: a running one is stopped first."""
        ...

    def execute(self, trajectory: Any, what: str, *, guarded: bool = False, force_limit: float = 0.0,
                jacobian: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        """Starts ``trajectory`` (``what`` it does, for the log). ``guarded``: it stops when a contact
        force rises by more than ``force_limit`` (N); ``jacobian(q)`` (the tool's 6 x 7 Jacobian) is there
        for an executor that estimates the force from joint efforts."""
        ...

    def is_moving(self) -> bool: ...

    def stop(self) -> None: ...

    def transit_z(self) -> float:
        """The palm-underside height (m) for crossing the box."""
        ...

    def measured_pose(self) -> GraspPose | None:
        """The tool pose as measured, or None where only the joints are (the pose is then theirs)."""
        ...

    def close(self) -> None: ...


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
