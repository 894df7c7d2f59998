"""The options of ``camera: {type: realsense}``, beside their builder in :mod:`gws.hal.realsense.device`.

The camera's pose in the robot's base frame has no usable default (any number would put the object somewhere
else without a word): give it as ``xyz`` + ``rpy`` (metres; roll, pitch, yaw in radians about the base's fixed
x, y, z axes, as in a URDF ``<origin>`` or ``tf2_ros static_transform_publisher``) or as the 4x4 ``camera_to_base``,
of the optical frame (OpenCV: x right, y down, z forward) of the stream the depth is in: the colour camera's when
``align_depth`` is true, else the depth camera's (docs/devices.md#the-camera).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from gws.config import ConfigError, check_fields, spec

RIGID_TOLERANCE = 1e-3
"""How far a 4x4 ``camera_to_base``'s rotation may be from orthonormal (its entries are typed by hand)."""


@dataclass(frozen=True)
class RealSenseConfig:
    """An Intel RealSense D400-series depth camera over USB 3, through pyrealsense2 (librealsense 2)."""

    BACKEND: ClassVar[str] = "gws.hal.realsense.device:build"
    type: str = "realsense"
    serial: str = spec("", doc="the camera's serial number (rs-enumerate-devices); empty: the first RealSense found")
    width: int = spec(640, lo=16, hi=1920, doc="of the depth and colour streams, pixels (a mode the camera offers)")
    height: int = spec(480, lo=16, hi=1080)
    fps: int = spec(30, lo=1, hi=300, doc="frames per second (6, 15, 30, 60, 90: a mode the camera offers)")
    color: bool = spec(True, doc="stream colour (rgb8) too; false: the frames' rgb is black")
    align_depth: bool = spec(True, doc="align depth to the colour camera (rs.align): the transform is then the "
                                       "colour camera's; needs color")
    depth_scale: float = spec(0.0, lo=0.0, hi=1.0, doc="metres per z16 unit; 0: the device's own "
                                                       "(first_depth_sensor().get_depth_scale(), 0.001 on a D435)")
    xyz: list[float] | None = spec(None, length=3, lo=-10.0, hi=10.0,
                                   doc="the camera's optical frame in the base frame: position, m")
    rpy: list[float] | None = spec(None, length=3, lo=-2 * math.pi, hi=2 * math.pi,
                                   doc="... and orientation: roll, pitch, yaw about the fixed x, y, z axes, rad")
    camera_to_base: list[list[float]] | None = spec(None, length=4, lo=-10.0, hi=10.0,
                                                    doc="or the same pose as a 4x4 matrix, rows (instead of xyz/rpy)")
    timeout_s: float = spec(5.0, lo=0.05, hi=60.0, doc="a frame with depth must arrive within this")

    def __post_init__(self) -> None:
        check_fields(self, "camera")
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
        if self.align_depth and not self.color:
            raise ConfigError("", "camera.color", False, "true, or align_depth: false (depth is aligned to the colour "
                              "camera)", "is not allowed with align_depth true")

    def pose(self) -> np.ndarray:
        """The 4x4 camera-to-base transform (of the optical frame the depth is in)."""
        if self.camera_to_base is not None:
            return np.asarray(self.camera_to_base, dtype=np.float64)
        from scipy.spatial.transform import Rotation  # here: loading a config imports no scipy

        out = np.eye(4)
        out[:3, :3] = Rotation.from_euler("xyz", np.asarray(self.rpy, dtype=np.float64)).as_matrix()
        out[:3, 3] = np.asarray(self.xyz, dtype=np.float64)
        return out
