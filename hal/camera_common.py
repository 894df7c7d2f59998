"""What every real RGB-D camera backend shares (``camera: realsense``, ``camera: openni2``), whatever its SDK.

- The options' pose keys: ``xyz`` + ``rpy`` (metres; roll, pitch, yaw in radians about the base's fixed x, y, z
  axes, as in a URDF ``<origin>`` or ``tf2_ros static_transform_publisher``) or the 4x4 ``camera_to_base``, of
  the optical frame (OpenCV: x right, y down, z forward) of the stream the depth is in; and ``timeout_s``. Each
  camera's options dataclass repeats the keys of :class:`CameraPoseKeys` with :func:`~gws.config.spec_of` (each
  default and range written once) and inherits :class:`CameraPose` for their checks and the transform. The pose
  has no usable default (any number would put the object somewhere else without a word).
- :func:`to_metres`: depth units to float32 metres, 0 (no measurement) NaN, so that it back-projects to no point
  (the vision planner's comparisons drop it) rather than to the camera's centre.
- :class:`DepthCamera`: the driver's common part: the transform, the errors naming the camera, and
  ``self_check()`` (what ``gws-check`` runs: the device, one frame with depth within ``timeout_s``, its valid
  depth, and the box floor through the configured transform).
"""

from __future__ import annotations

import importlib
import math
import time
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from gws.config import ConfigError, check_fields, spec
from gws.hal.errors import DeviceConnectionError, HalError
from gws.hal.lifecycle import Lifecycle
from gws.hal.protocols import Clock
from gws.hal.types import CameraFrame

RIGID_TOLERANCE = 1e-3
"""How far a 4x4 ``camera_to_base``'s rotation may be from orthonormal (its entries are typed by hand)."""
FLOOR_TOLERANCE = 0.03
"""m: ``gws-check`` fails when the box floor, seen through the configured transform, is farther than this from
``workspace.table_height`` (a transform that is wrong by more would send the arm elsewhere than the object)."""
WALL_MARGIN = 0.02
"""m inside the box walls: the floor check's points (the walls' tops and faces stay out)."""


# --- the options ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CameraPoseKeys:
    """The keys every real camera's options have (the cameras repeat them with ``spec_of``)."""

    xyz: list[float] | None = spec(None, length=3, lo=-10.0, hi=10.0,
                                   doc="the camera's optical frame in the base frame: position, m")
    rpy: list[float] | None = spec(None, length=3, lo=-2 * math.pi, hi=2 * math.pi,
                                   doc="... and orientation: roll, pitch, yaw about the fixed x, y, z axes, rad")
    camera_to_base: list[list[float]] | None = spec(None, length=4, lo=-10.0, hi=10.0,
                                                    doc="or the same pose as a 4x4 matrix, rows (instead of xyz/rpy)")
    timeout_s: float = spec(5.0, lo=0.05, hi=60.0, doc="a frame with depth must arrive within this")


class CameraPose:
    """Mixin of a camera's options dataclass (which has ``type``, ``color`` and the keys of
    :class:`CameraPoseKeys`): the checks of ``__post_init__`` and the transform."""

    COLOUR_FRAME_KEY: ClassVar[str] = ""
    """The camera's boolean key that puts depth in the colour camera's frame (so needs ``color``)."""
    type: str
    color: bool
    xyz: list[float] | None
    rpy: list[float] | None
    camera_to_base: list[list[float]] | None

    def __post_init__(self) -> None:
        check_fields(self, "camera")
        self.check_pose()
        key = self.COLOUR_FRAME_KEY
        if key and getattr(self, key) and not self.color:
            raise ConfigError("", "camera.color", False, f"true, or {key}: false (depth is then in the colour "
                              "camera's frame)", f"is not allowed with {key} true")

    def check_pose(self) -> None:
        """One form of the pose, complete, and a rigid 4x4; else a :class:`ConfigError` naming a key the file has."""
        pose = self.camera_to_base is not None
        euler = (self.xyz is not None, self.rpy is not None)
        if pose and any(euler):
            key = "camera.xyz" if euler[0] else "camera.rpy"
            raise ConfigError("", key, self.xyz if euler[0] else self.rpy,
                              "either camera_to_base or xyz + rpy, not both", "is given with camera_to_base")
        if not pose and not all(euler):  # the error names a key the file has, so that it names the file
            expected = ("the camera's pose in the base frame: xyz [m] + rpy [rad], or a 4x4 camera_to_base "
                        "(docs/devices.md#the-camera)")
            if not any(euler):
                raise ConfigError("", "camera.type", self.type, expected, "has no camera pose")
            key, value = ("camera.xyz", self.xyz) if euler[0] else ("camera.rpy", self.rpy)
            raise ConfigError("", key, value, expected, f"is given without {'rpy' if euler[0] else 'xyz'}")
        if pose:
            m = np.asarray(self.camera_to_base, dtype=np.float64)
            r = m[:3, :3]
            if not np.allclose(m[3], [0, 0, 0, 1]) or not np.allclose(r @ r.T, np.eye(3), atol=RIGID_TOLERANCE) \
                    or np.linalg.det(r) < 0:
                raise ConfigError("", "camera.camera_to_base", self.camera_to_base,
                                  "a rigid transform: an orthonormal rotation (det +1) and a last row 0, 0, 0, 1",
                                  "is not allowed")

    def pose(self) -> np.ndarray:
        """The 4x4 camera-to-base transform (of the optical frame the depth is in)."""
        if self.camera_to_base is not None:
            return np.asarray(self.camera_to_base, dtype=np.float64)
        from scipy.spatial.transform import Rotation  # here: loading a config imports no scipy

        out = np.eye(4)
        out[:3, :3] = Rotation.from_euler("xyz", np.asarray(self.rpy, dtype=np.float64)).as_matrix()
        out[:3, 3] = np.asarray(self.xyz, dtype=np.float64)
        return out


def import_sdk(module: str, camera_type: str, package: str, install: str) -> Any:
    """The SDK's ``module``, or a :class:`DeviceConnectionError` of one line naming ``install`` (the extra)."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise DeviceConnectionError(f"camera.type {camera_type} needs {package}, which is not installed: {install}"
                                    ) from e


# --- the frames -------------------------------------------------------------------------------------------------
def to_metres(raw: np.ndarray, scale: float) -> np.ndarray:
    """Depth units (uint16) to float32 metres; 0 (no measurement) becomes NaN."""
    depth = raw.astype(np.float32) * np.float32(scale)
    depth[raw == 0] = np.nan
    return depth


def intrinsics_matrix(fx: float, fy: float, ppx: float, ppy: float) -> np.ndarray:
    """The 3x3 pinhole matrix."""
    return np.array([[float(fx), 0.0, float(ppx)], [0.0, float(fy), float(ppy)], [0.0, 0.0, 1.0]])


class DepthCamera(Lifecycle):
    """The part of a real camera's driver that is the same for every SDK. A subclass connects in
    ``_on_connect`` / ``_on_disconnect``, captures in :meth:`capture`, and describes itself for ``gws-check``
    in :attr:`where`, :meth:`device_line` and :meth:`streams_line`. ``workspace`` (the config's section,
    optional) is for the floor check of :meth:`self_check`."""

    name = "camera"

    def __init__(self, options: Any, clock: Clock | None = None, workspace: Any = None) -> None:
        super().__init__()
        self.options = options
        self._clock = clock
        self._workspace = workspace
        self._pose = options.pose()

    @property
    def where(self) -> str:
        """The camera's identity for messages."""
        raise NotImplementedError

    @property
    def camera_to_base(self) -> np.ndarray:
        return self._pose.copy()

    def _fail(self, text: str) -> DeviceConnectionError:
        return DeviceConnectionError(f"{self.where}: {text}", device=self.name)

    def _now(self) -> float:
        """The robot's clock (the monotonic clock without one)."""
        return self._clock.now() if self._clock is not None else time.monotonic()

    def capture(self) -> CameraFrame:
        raise NotImplementedError

    def device_line(self) -> str:
        """``gws-check``'s description of the connected device (name, serial, ...)."""
        raise NotImplementedError

    def streams_line(self, frame: CameraFrame) -> str:
        """``gws-check``'s description of the streams (modes, depth scale), before the intrinsics."""
        raise NotImplementedError

    # --- gws-check ---------------------------------------------------------------------------------------
    def self_check(self) -> list[tuple[str, bool, str]]:
        """Start-up checks for ``gws-check``, (what, passed, detail): the device, the streams, one frame's
        depth (a frame must come within ``timeout_s`` and hold valid depth), and, given the workspace, where
        the box floor lies through the configured transform. Needs ``connect()``; nothing moves."""
        out = [("device", True, self.device_line())]
        try:
            frame = self.capture()
        except HalError as e:
            out.append(("depth stream", False, str(e).removeprefix(f"{self.name}: ").removeprefix(f"{self.where}: ")))
            return out
        valid = np.isfinite(frame.depth)
        k = frame.intrinsics
        out.append(("streams", True, f"{self.streams_line(frame)}; fx {k[0, 0]:.1f} fy {k[1, 1]:.1f} "
                                     f"ppx {k[0, 2]:.1f} ppy {k[1, 2]:.1f}"))
        if not valid.any():
            out.append(("depth", False, "a frame with no valid depth (every pixel 0): expected depth of the scene "
                                        "(the lenses covered, or the emitter off?)"))
            return out
        d = frame.depth[valid]
        out.append(("depth", True, f"{valid.mean():.0%} of the pixels valid, {d.min():.3f} to {d.max():.3f} m "
                                   f"(median {np.median(d):.3f} m)"))
        if self._workspace is not None:
            out.append(floor_check(frame, self._workspace))
        return out


def floor_check(frame: CameraFrame, ws: Any) -> tuple[str, bool, str]:
    """Where the box floor lies through the frame's transform: the median height of the points inside the walls
    of the workspace ``ws`` (center, size, table_height), against ``table_height``."""
    pts = frame.points().reshape(-1, 3)
    rel = pts[:, :2] - np.asarray(ws.center, dtype=np.float64)
    half = np.asarray(ws.size, dtype=np.float64) / 2 - WALL_MARGIN
    inside = np.isfinite(pts[:, 2]) & (np.abs(rel[:, 0]) < half[0]) & (np.abs(rel[:, 1]) < half[1])
    what = f"box floor (workspace.table_height {ws.table_height:g} m)"
    if not inside.any():
        return what, False, (f"no depth pixel falls inside the box at ({ws.center[0]:g}, {ws.center[1]:g}): "
                             "expected the box in view; check the camera's xyz/rpy (camera_to_base)")
    z = float(np.median(pts[inside, 2]))
    off = round(z - float(ws.table_height), 4) + 0.0  # + 0.0: no "-0.000"
    ok = abs(off) <= FLOOR_TOLERANCE
    detail = (f"{int(inside.sum())} points inside the walls, median height {z:.3f} m ({off:+.3f} m)"
              + ("" if ok else f": expected within {FLOOR_TOLERANCE} m with the box empty; check the camera's "
                               "xyz/rpy (camera_to_base)"))
    return what, ok, detail
