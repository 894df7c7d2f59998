"""The simulated 3F's state: what the HAL façade was told and the finger controller runs on.

:class:`GripperState` is set by :class:`~gws.sim_backend.gripper.SimGripper` from the HAL's commands, read
back as its status, and run by :class:`~gws.sim_backend.finger_control.FingerController` at every control
tick; the world's save / restore copies it whole.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from gws.hal.types import FINGERS, GripperMode, InitStatus, ObjectStatus


@dataclass
class FingerState:
    """Controller state of one finger."""

    stage: int = 3
    """Active phalanx 0..2 while closing; 3 when done (or idle)."""
    closing: bool = False
    opening: bool = False
    target_u: float = 0.0
    """Requested progress (rad)."""
    squeeze: list[bool] = field(default_factory=lambda: [False, False, False])
    """Per phalanx: keeps pushing at its torque limit (handed over on contact/stall)."""
    at_limit: list[bool] = field(default_factory=lambda: [False, False, False])
    hold: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """Position targets of held phalanges."""
    active_steps: int = 0
    """Control ticks the active phalanx (or the opening) has run ..."""
    still_steps: int = 0
    """... and of them the consecutive ones without motion (the ``*_steps`` counters count ticks)."""
    status: ObjectStatus = ObjectStatus.AT_REQUEST
    open_goal: tuple[float, float, float] = (0.0, 0.0, 0.0)
    best_err: float = float("inf")
    """Opening: the smallest distance (rad, worst joint) to the open goal so far ..."""
    stuck_steps: int = 0
    """... and the ticks since it last improved (a finger jammed against a wall jitters but gains nothing)."""
    best_u: float = 0.0
    """Closing, every stage done: the progress (rad) last counted as a gain
    (:data:`~gws.sim_backend.finger_control.STOP_SHARE`)."""
    locked: bool = False
    """Stopped by its motor's current limit: every joint held where it stopped
    (:meth:`~gws.sim_backend.finger_control.FingerController._stop_finger`) ..."""
    lost_ticks: int = 0
    """... and the control ticks since it last touched anything
    (:data:`~gws.sim_backend.finger_control.LOST_S`)."""


@dataclass
class GripperState:
    """The gripper's state: what the façade was told (mode, go-to, the pending command), the activation's and
    mode change's timing the controller runs out, and the fingers'."""

    init: InitStatus = InitStatus.RESET
    mode: GripperMode = GripperMode.BASIC
    scissor_from: float = 0.0
    scissor_to: float = 0.0
    busy_from: float = 0.0
    busy_until: float = 0.0
    go_to: bool = False
    requested: int = 0
    speed: int = 255
    force: int = 150
    pending: tuple[int, int, int] | None = None
    fingers: list[FingerState] = field(default_factory=lambda: [FingerState() for _ in FINGERS])
