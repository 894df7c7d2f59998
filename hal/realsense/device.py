"""The RealSense driver: :class:`RealSenseCamera` (a :class:`~gws.hal.protocols.Camera`) over pyrealsense2.

``connect()`` finds the camera (``serial``, or the first one), starts a pipeline with a z16 depth stream (and an
rgb8 colour stream) of the configured size and rate, and reads the depth scale from the device's depth sensor
(or takes the configured one). ``capture()`` waits for a frameset that holds depth (and colour), at most
``timeout_s``, aligns depth to colour when ``align_depth`` is set, and returns a
:class:`~gws.hal.types.CameraFrame`:

- ``depth``: float32 metres, z16 x depth scale; a pixel without a measurement (z16 = 0) is NaN, so that it
  back-projects to no point (the vision planner's comparisons drop it) rather than to the camera's centre;
- ``rgb``: uint8 (H, W, 3), black when ``color`` is false;
- ``intrinsics``: fx, fy, ppx, ppy of the depth frame's own stream profile (after alignment: the colour
  camera's); the lens distortion is not applied (the D400's depth stream has none; its colour stream's is small);
- ``camera_to_world``: the configured camera-to-base transform;
- ``t``: the robot's clock when the frame arrived, less the frame's age where the SDK stamps it on the host's
  clock (timestamp domain global or system time). :attr:`last_timestamp_ms` and :attr:`last_frame_number`
  keep the device's own stamps.

Errors are the HAL's: no camera, a serial not found, a stream mode the camera refuses are
:class:`~gws.hal.errors.DeviceConnectionError`; no frame with depth within ``timeout_s`` is a
:class:`~gws.hal.errors.DeviceTimeout`; each names the camera. :meth:`RealSenseCamera.self_check` is what
``gws-check`` runs.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from gws.hal import camera_common
from gws.hal.camera_common import DepthCamera, intrinsics_matrix, to_metres
from gws.hal.errors import DeviceConnectionError, DeviceTimeout
from gws.hal.protocols import Clock
from gws.hal.realsense.options import RealSenseConfig
from gws.hal.types import CameraFrame

INSTALL = "pip install 'gws[realsense]'"
"""The extra that brings pyrealsense2."""
MAX_AGE_S = 1.0
"""A host-clock timestamp older than this (or in the future) is not believed: ``t`` is then the arrival time."""


def import_sdk() -> Any:
    """pyrealsense2, or a :class:`DeviceConnectionError` of one line naming the extra to install."""
    return camera_common.import_sdk("pyrealsense2", "realsense", "pyrealsense2", INSTALL)


class RealSenseCamera(DepthCamera):
    """An Intel RealSense camera through pyrealsense2 (``rs``: the module, given so that tests can give a
    stand-in). ``workspace`` (the config's section, optional) is for the floor check of :meth:`self_check`."""

    name = "camera"

    def __init__(self, options: RealSenseConfig, rs: Any, clock: Clock | None = None, workspace: Any = None) -> None:
        super().__init__(options, clock, workspace)
        self._rs = rs
        self._pipeline: Any = None
        self._align: Any = None
        self.depth_scale = 0.0
        self.device_info: dict[str, str] = {}
        self.last_timestamp_ms = 0.0
        self.last_frame_number = -1

    @property
    def where(self) -> str:
        """The camera's identity for messages: its serial, or the first one."""
        return f"RealSense {self.options.serial}" if self.options.serial else "the first RealSense"

    def _info(self, device: Any, what: str) -> str:
        try:
            return str(device.get_info(getattr(self._rs.camera_info, what)))
        except (RuntimeError, AttributeError):
            return "?"

    # --- the lifecycle -----------------------------------------------------------------------------------
    def _on_connect(self) -> None:
        rs, o = self._rs, self.options
        try:
            devices = list(rs.context().query_devices())
        except RuntimeError as e:
            raise self._fail(f"cannot list the cameras: {e}") from e
        serials = [self._info(d, "serial_number") for d in devices]
        if not devices:
            raise self._fail("no RealSense camera is connected (expected one on a USB 3 port: rs-enumerate-devices "
                             "lists what librealsense sees)")
        if o.serial and o.serial not in serials:
            raise self._fail(f"no camera with this serial number; connected: {', '.join(serials)}")
        device = devices[serials.index(o.serial)] if o.serial else devices[0]
        self.device_info = {k: self._info(device, k) for k in ("name", "serial_number", "firmware_version",
                                                                 "usb_type_descriptor")}
        cfg = rs.config()
        cfg.enable_device(self.device_info["serial_number"])
        cfg.enable_stream(rs.stream.depth, o.width, o.height, rs.format.z16, o.fps)
        if o.color:
            cfg.enable_stream(rs.stream.color, o.width, o.height, rs.format.rgb8, o.fps)
        pipeline = rs.pipeline()
        try:
            profile = pipeline.start(cfg)
        except RuntimeError as e:
            streams = "depth z16" + (" and colour rgb8" if o.color else "")
            raise self._fail(f"cannot start {streams} at {o.width}x{o.height} {o.fps} fps: {e}") from e
        try:
            scale = o.depth_scale or float(profile.get_device().first_depth_sensor().get_depth_scale())
        except RuntimeError as e:
            pipeline.stop()
            raise self._fail(f"cannot read the depth scale: {e}") from e
        if not scale > 0:
            pipeline.stop()
            raise self._fail(f"the device reports a depth scale of {scale}: expected > 0 m per unit")
        self.depth_scale = scale
        self._pipeline = pipeline
        self._align = rs.align(rs.stream.color) if o.align_depth else None

    def _on_disconnect(self) -> None:
        pipeline, self._pipeline = self._pipeline, None
        if pipeline is not None:
            try:
                pipeline.stop()
            except RuntimeError as e:
                raise self._fail(f"stopping the stream: {e}") from e

    # --- frames ------------------------------------------------------------------------------------------
    def _frameset(self) -> tuple[Any, Any]:
        """The depth frame and the colour frame (None without colour) of the next frameset that has them."""
        timeout = self.options.timeout_s
        deadline = time.monotonic() + timeout
        got = "no frame"
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise DeviceTimeout(f"{self.where}: {got} within {timeout:g} s (camera.timeout_s): expected a "
                                    f"{self.options.width}x{self.options.height} depth stream at {self.options.fps} "
                                    "fps", device=self.name)
            try:
                frames = self._pipeline.wait_for_frames(max(1, round(left * 1000)))
            except RuntimeError as e:  # "Frame didn't arrive within N"
                raise DeviceTimeout(f"{self.where}: no frame within {timeout:g} s (camera.timeout_s; the SDK: {e}): "
                                    f"expected a {self.options.width}x{self.options.height} depth stream at "
                                    f"{self.options.fps} fps", device=self.name) from e
            if self._align is not None:
                frames = self._align.process(frames)
            depth = frames.get_depth_frame()
            color = frames.get_color_frame() if self.options.color else None
            if not depth:
                got = "frames but no depth frame"
            elif self.options.color and not color:
                got = "depth but no colour frame"
            else:
                return depth, color

    def _stamp(self, depth: Any) -> float:
        """The frame's time on the robot's clock (module docstring)."""
        now = self._now()
        ts = float(depth.get_timestamp())
        self.last_timestamp_ms, self.last_frame_number = ts, int(depth.get_frame_number())
        domain = self._rs.timestamp_domain
        if depth.get_frame_timestamp_domain() in (domain.global_time, domain.system_time):
            age = time.time() - ts / 1000.0
            if 0.0 <= age <= MAX_AGE_S:
                return now - age
        return now

    def capture(self) -> CameraFrame:
        """The next RGB-D frame (module docstring)."""
        self.require_connected()
        depth, color = self._frameset()
        intr = depth.profile.as_video_stream_profile().get_intrinsics()
        z16 = np.asarray(depth.get_data(), dtype=np.uint16)
        if z16.shape != (int(intr.height), int(intr.width)):
            raise DeviceConnectionError(f"{self.where}: a depth frame of shape {z16.shape}, its profile says "
                                        f"{intr.width}x{intr.height}", device=self.name)
        if color is not None:
            rgb = np.array(np.asarray(color.get_data(), dtype=np.uint8), copy=True)
            if rgb.shape != (*z16.shape, 3):
                raise DeviceConnectionError(f"{self.where}: a colour frame of shape {rgb.shape}, the depth's is "
                                            f"{z16.shape} (align_depth aligns them)", device=self.name)
        else:
            rgb = np.zeros((*z16.shape, 3), dtype=np.uint8)
        return CameraFrame(t=self._stamp(depth), rgb=rgb, depth=to_metres(z16, self.depth_scale),
                           intrinsics=intrinsics_matrix(intr.fx, intr.fy, intr.ppx, intr.ppy),
                           camera_to_world=self._pose.copy())

    # --- gws-check ---------------------------------------------------------------------------------------
    def device_line(self) -> str:
        info = self.device_info
        return (f"{info.get('name', '?')}, serial {info.get('serial_number', '?')}, firmware "
                f"{info.get('firmware_version', '?')}, USB {info.get('usb_type_descriptor', '?')}")

    def streams_line(self, frame: CameraFrame) -> str:
        o = self.options
        return (f"depth z16 {o.width}x{o.height} at {o.fps} fps, scale {self.depth_scale:g} m"
                + (", colour rgb8" + (", depth aligned to it" if o.align_depth else "") if o.color else ", no colour"))


def build(options: RealSenseConfig, ctx: Any) -> RealSenseCamera:
    """``camera: {type: realsense}``: the camera (created, not connected); pyrealsense2 is imported now."""
    return RealSenseCamera(options, import_sdk(), clock=ctx.clock, workspace=getattr(ctx.config, "workspace", None))
