"""The options of ``camera: {type: openni2}``, beside their builder in :mod:`gws.hal.openni2.device`.

The pose keys (``xyz`` + ``rpy`` or ``camera_to_base``, required) and ``timeout_s`` are every real camera's
(:mod:`gws.hal.camera_common`): the pose is the optical frame's (OpenCV: x right, y down, z forward) of the
stream the depth is in: the colour camera's when ``registration`` is true (the device warps depth onto the colour
image), else the depth (IR) camera's (docs/devices.md#the-camera).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from gws.config import spec, spec_of
from gws.hal.camera_common import CameraPose, CameraPoseKeys

DEPTH_FORMATS = {"depth_1_mm": 0.001, "depth_100_um": 0.0001}
"""OpenNI2's depth pixel formats (``PIXEL_FORMAT_DEPTH_1_MM``, ``PIXEL_FORMAT_DEPTH_100_UM``): metres per unit."""


@dataclass(frozen=True)
class OpenNI2Config(CameraPose):
    """An OpenNI2 depth camera (PrimeSense Carmine 1.08/1.09, Asus Xtion, Kinect 1) through the ``openni`` package
    over the native libOpenNI2 and its PrimeSense (PS1080) driver; or a recorded ``.oni`` file."""

    BACKEND: ClassVar[str] = "gws.hal.openni2.device:build"
    COLOUR_FRAME_KEY: ClassVar[str] = "registration"
    type: str = "openni2"
    uri: str = spec("", doc="the device's URI (as OpenNI2 lists them, e.g. 1d27/0601@1/5) or the path of an .oni "
                            "recording; empty: the first device found")
    library_dir: str = spec("", doc="the directory holding libOpenNI2.so; empty: the system's (the openni "
                                    "package's search path and /usr/lib/<multiarch>, where libopenni2-0 puts it)")
    width: int = spec(640, lo=16, hi=1920, doc="of the depth and colour streams, pixels (a mode the sensor offers: "
                                               "320x240 or 640x480 on a Carmine)")
    height: int = spec(480, lo=16, hi=1080)
    fps: int = spec(30, lo=1, hi=120, doc="frames per second (30 on a Carmine; 60 at 320x240)")
    depth_format: str = spec("depth_1_mm", choices=tuple(DEPTH_FORMATS),
                             doc="the depth pixel format: 1 mm or 100 um units")
    color: bool = spec(True, doc="stream colour (RGB888) too; false: the frames' rgb is black")
    registration: bool = spec(True, doc="the device registers depth to the colour camera "
                                        "(IMAGE_REGISTRATION_DEPTH_TO_COLOR): the transform is then the colour "
                                        "camera's; needs color")
    xyz: list[float] | None = spec_of(CameraPoseKeys, "xyz")
    rpy: list[float] | None = spec_of(CameraPoseKeys, "rpy")
    camera_to_base: list[list[float]] | None = spec_of(CameraPoseKeys, "camera_to_base")
    timeout_s: float = spec_of(CameraPoseKeys, "timeout_s")

    @property
    def depth_scale(self) -> float:
        """Metres per depth unit of :attr:`depth_format`."""
        return DEPTH_FORMATS[self.depth_format]
