"""Readings and commands exchanged with the devices: frozen dataclasses and enums.

Gripper enums mirror the Robotiq 3-Finger status fields (docs/hardware.md#status-registers) so that the real driver
maps registers onto them one to one and the simulator reports the same states.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from gws.description.hand import FINGERS  # the hand's finger names, defined once

TACTILE_CHANNELS = tuple(f"{f}_{c}" for f in FINGERS for c in ("F", "Fx", "Fy", "Fz"))
"""Names of the 12 haptic channels, in the order of :attr:`TactileSample.values`."""


class GripperMode(IntEnum):
    """rMOD / gMOD. ``BASIC`` is the paper's "normal" mode."""

    BASIC = 0
    PINCH = 1
    WIDE = 2
    SCISSOR = 3

    @classmethod
    def parse(cls, name: str | int | GripperMode) -> GripperMode:
        """Accepts ``pinch``, ``normal`` (= basic), ``basic``, ``wide``, ``scissor`` or the enum/int."""
        if isinstance(name, GripperMode):
            return name
        if isinstance(name, int):
            return cls(name)
        key = name.strip().lower()
        if key == "normal":
            return cls.BASIC
        try:
            return cls[key.upper()]
        except KeyError:
            raise ValueError(f"unknown gripper mode {name!r}: expected pinch, normal, wide or scissor") from None

    @property
    def label(self) -> str:
        return "normal" if self is GripperMode.BASIC else self.name.lower()


GRASP_MODES = (GripperMode.PINCH, GripperMode.BASIC, GripperMode.WIDE)
"""The three modes the method uses, in the order of the one-hot condition vector."""


MATERIAL_CLASSES = ("metal", "hard_plastic", "elastic_plastic", "stuffed_fabric", "wood", "glass", "ceramic")
"""The paper's seven material labels (docs/method.md#material-classes), in the order of material indices in datasets."""


def material_index(name: str, unknown: int | None = None) -> int:
    """The class label (0..6) of a material name; for a name that is none of them ``unknown`` when given,
    else ``KeyError`` with the allowed names."""
    try:
        return MATERIAL_CLASSES.index(name)
    except ValueError:
        if unknown is not None:
            return unknown
        raise KeyError(f"unknown material {name!r}: expected one of {', '.join(MATERIAL_CLASSES)}") from None


def mode_index(mode: GripperMode) -> int:
    """The position of ``mode`` in :data:`GRASP_MODES` (the controls' mode channel and the one-hot index)."""
    return GRASP_MODES.index(GripperMode.parse(mode))


class InitStatus(IntEnum):
    """gIMC: activation and mode-change state."""

    RESET = 0
    ACTIVATING = 1
    MODE_CHANGE = 2
    READY = 3


class MotionStatus(IntEnum):
    """gSTA: motion state of the fingers (meaningful when go-to is set)."""

    MOVING = 0
    SOME_STOPPED_EARLY = 1
    ALL_STOPPED_EARLY = 2
    AT_REQUEST = 3


class ObjectStatus(IntEnum):
    """gDTx: per-finger object detection."""

    MOVING = 0
    CONTACT_OPENING = 1
    CONTACT_CLOSING = 2
    AT_REQUEST = 3

    @property
    def in_contact(self) -> bool:
        """Stopped by an object, opening or closing."""
        return self in (ObjectStatus.CONTACT_OPENING, ObjectStatus.CONTACT_CLOSING)


def motion_status(objects: Iterable[ObjectStatus]) -> MotionStatus:
    """gSTA from the fingers' gDTx: moving while any finger moves, else at the request, or all / some fingers
    stopped early (in contact)."""
    objs = list(objects)
    if ObjectStatus.MOVING in objs:
        return MotionStatus.MOVING
    early = sum(o.in_contact for o in objs)
    return (MotionStatus.AT_REQUEST if early == 0 else
            MotionStatus.ALL_STOPPED_EARLY if early == len(objs) else MotionStatus.SOME_STOPPED_EARLY)


@dataclass(frozen=True)
class FingerStatus:
    """One finger's status triplet (gPRx echo, gPOx position, gCUx current) and its gDTx flag."""

    requested: int
    position: int
    current: int
    object: ObjectStatus

    @property
    def in_contact(self) -> bool:
        return self.object.in_contact


@dataclass(frozen=True)
class GripperStatus:
    """Robotiq 3F status: activation, mode, motion, per-finger status and the gFLT fault code."""

    activated: bool
    mode: GripperMode
    go_to: bool
    init: InitStatus
    motion: MotionStatus
    fingers: tuple[FingerStatus, FingerStatus, FingerStatus]
    fault: int = 0

    @property
    def ready(self) -> bool:
        return self.activated and self.init is InitStatus.READY

    @property
    def moving(self) -> bool:
        return self.go_to and self.motion is MotionStatus.MOVING

    @property
    def positions(self) -> tuple[int, int, int]:
        a, b, c = self.fingers
        return (a.position, b.position, c.position)

    @property
    def contacts(self) -> tuple[bool, bool, bool]:
        a, b, c = self.fingers
        return (a.in_contact, b.in_contact, c.in_contact)


@dataclass(frozen=True)
class GraspPose:
    """A planar top-down grasp: palm centre at (x, y, z) in metres in the robot/world frame, yaw theta
    in radians about the vertical, the fingers pointing down. z is the height of the palm's underside."""

    x: float
    y: float
    z: float
    theta: float

    def offset(self, dx: float = 0.0, dy: float = 0.0, dz: float = 0.0, dtheta: float = 0.0) -> GraspPose:
        return GraspPose(self.x + dx, self.y + dy, self.z + dz, wrap_angle(self.theta + dtheta))

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.z, self.theta], dtype=np.float64)


def wrap_angle(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class TactileSample:
    """One 100 Hz sample of the three fingertip sensors.

    ``t`` is the sample time in seconds on the device clock; ``values`` is float32 of shape (12,): per finger
    A, B, C the magnitude F and the components Fx, Fy, Fz in newtons, in that fingertip's frame (z along
    the pad's outward normal; Fz > 0 when the pad is pushed)."""

    t: float
    values: np.ndarray = field(repr=False)

    def finger(self, i: int) -> np.ndarray:
        return self.values[4 * i : 4 * i + 4]

    @property
    def magnitudes(self) -> np.ndarray:
        return self.values[0::4]


@dataclass(frozen=True)
class CameraFrame:
    """An RGB-D frame: ``rgb`` uint8 (H, W, 3), ``depth`` float32 metres (H, W), the 3x3 ``intrinsics`` and
    the 4x4 ``camera_to_world`` transform (OpenCV convention: x right, y down, z forward)."""

    t: float
    rgb: np.ndarray = field(repr=False)
    depth: np.ndarray = field(repr=False)
    intrinsics: np.ndarray = field(repr=False)
    camera_to_world: np.ndarray = field(repr=False)

    def points(self) -> np.ndarray:
        """Every pixel back-projected to the world with its depth: float64 (H, W, 3)."""
        h, w = self.depth.shape
        k = self.intrinsics
        uu, vv = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        z = self.depth.astype(np.float64)
        pts = np.stack([(uu - k[0, 2]) / k[0, 0] * z, (vv - k[1, 2]) / k[1, 1] * z, z], axis=-1)
        return pts @ self.camera_to_world[:3, :3].T + self.camera_to_world[:3, 3]
