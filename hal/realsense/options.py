"""The options of ``camera: {type: realsense}``, beside their builder in :mod:`gws.hal.realsense.device`.

The camera's pose in the robot's base frame has no usable default (any number would put the object somewhere
else without a word): give it as ``xyz`` + ``rpy`` (metres; roll, pitch, yaw in radians about the base's fixed
x, y, z axes, as in a URDF ``<origin>`` or ``tf2_ros static_transform_publisher``) or as the 4x4 ``camera_to_base``,
of the optical frame (OpenCV: x right, y down, z forward) of the stream the depth is in: the colour camera's when
``align_depth`` is true, else the depth camera's (docs/devices.md#the-camera). The pose keys and their checks are
every real camera's (:mod:`gws.hal.camera_common`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from gws.config import spec, spec_of
from gws.hal.camera_common import CameraPose, CameraPoseKeys


@dataclass(frozen=True)
class RealSenseConfig(CameraPose):
    """An Intel RealSense D400-series depth camera over USB 3, through pyrealsense2 (librealsense 2)."""

    BACKEND: ClassVar[str] = "gws.hal.realsense.device:build"
    COLOUR_FRAME_KEY: ClassVar[str] = "align_depth"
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
    xyz: list[float] | None = spec_of(CameraPoseKeys, "xyz")
    rpy: list[float] | None = spec_of(CameraPoseKeys, "rpy")
    camera_to_base: list[list[float]] | None = spec_of(CameraPoseKeys, "camera_to_base")
    timeout_s: float = spec_of(CameraPoseKeys, "timeout_s")
