"""The OpenNI2 driver: :class:`OpenNI2Camera` (a :class:`~gws.hal.protocols.Camera`) over the ``openni`` package.

``connect()`` loads the native libOpenNI2 (``openni2.initialize``: from ``library_dir``, else the system's
directories), opens the device (``uri``: a device URI, or an ``.oni`` recording; empty: the first device), creates
a depth stream in the configured mode and depth format (and an RGB888 colour stream), turns mirroring off (the
image as the lens sees it: x right), sets depth-to-colour registration when ``registration`` is set, and starts
the streams. A recording plays in the modes it was recorded in: the configured modes and registration are not
applied to it. ``capture()`` waits for a depth frame (and a colour frame), at most ``timeout_s`` in all
(``openni2.wait_for_any_stream``), and returns a :class:`~gws.hal.types.CameraFrame`:

- ``depth``: float32 metres, the depth units x 1 mm (``depth_1_mm``) or 0.1 mm (``depth_100_um``), along the
  optical axis; a pixel without a measurement (0) is NaN;
- ``rgb``: uint8 (H, W, 3), black when ``color`` is false;
- ``intrinsics``: OpenNI2 gives fields of view, not focal lengths: fx = (W/2) / tan(hfov/2), fy = (H/2) /
  tan(vfov/2), the principal point at (W/2, H/2), as OpenNI2's own depth-to-world converter has them; the
  fields of view are the depth stream's, or the colour stream's when depth is registered to it; no distortion;
- ``camera_to_world``: the configured camera-to-base transform;
- ``t``: the robot's clock when the frame arrived (an OpenNI2 timestamp counts microseconds on the device's own
  clock). :attr:`last_timestamp_us` and :attr:`last_frame_index` keep the device's stamps.

Errors are the HAL's, one line each naming the camera: the native library missing (naming the apt packages and
``camera.library_dir``), no device, a URI that is neither a connected device nor a recording, a mode the sensor
refuses (naming the modes it offers) are :class:`~gws.hal.errors.DeviceConnectionError`; no depth frame within
``timeout_s`` is a :class:`~gws.hal.errors.DeviceTimeout`. :meth:`OpenNI2Camera.self_check` is what ``gws-check``
runs (:class:`~gws.hal.camera_common.DepthCamera`).
"""

from __future__ import annotations

import math
import os
import sysconfig
import time
from typing import Any

import numpy as np

from gws.hal import camera_common
from gws.hal.camera_common import DepthCamera, intrinsics_matrix, to_metres
from gws.hal.errors import DeviceConnectionError, DeviceTimeout
from gws.hal.openni2.options import DEPTH_FORMATS, OpenNI2Config
from gws.hal.protocols import Clock
from gws.hal.types import CameraFrame

INSTALL = "pip install 'gws[openni2]'"
"""The extra that brings the ``openni`` package (the Python side; the native library is the OS's)."""
APT = "apt install libopenni2-0 libopenni2-dev"
"""Debian's and Ubuntu's OpenNI2: libopenni2-0 has libOpenNI2.so.0 and the PrimeSense driver, libopenni2-dev the
unversioned link libOpenNI2.so, the name the ``openni`` package loads."""
LIBRARY = "libOpenNI2.so"


def import_sdk() -> Any:
    """``openni.openni2``, or a :class:`DeviceConnectionError` of one line naming the extra to install."""
    return camera_common.import_sdk("openni.openni2", "openni2", "the openni package", INSTALL)


def library_dirs(library_dir: str) -> list[str]:
    """Where libOpenNI2.so is looked for: ``library_dir``, else the ``openni`` package's own places
    (``OPENNI2_REDIST64`` / ``OPENNI2_REDIST``, /usr/local/lib, /usr/lib, /lib) with the multiarch directory where
    Debian's libopenni2-0 puts it first."""
    if library_dir:
        return [library_dir]
    dirs = [os.environ[k] for k in ("OPENNI2_REDIST64", "OPENNI2_REDIST") if os.environ.get(k)]
    multiarch = sysconfig.get_config_var("MULTIARCH")
    if multiarch:
        dirs.append(f"/usr/lib/{multiarch}")
    return dirs + ["/usr/local/lib", "/usr/lib", "/lib"]


def _text(e: BaseException) -> str:
    """An OpenNIError's message (its second argument, bytes from oniGetExtendedError) or any error's, on one line."""
    args = getattr(e, "args", ())
    msg = args[1] if len(args) >= 2 else str(e)
    if isinstance(msg, bytes):
        msg = msg.decode(errors="replace")
    return " ".join(str(msg).split()) or type(e).__name__


def _load_reason(e: BaseException, path: str) -> str:
    """Why ``path`` did not load, from ``openni2.initialize``'s error (a line ``PATH: reason`` per directory
    tried; dlopen's reason names the path again)."""
    for line in str(e).splitlines():
        line = line.strip()
        if line.startswith(f"{path}: "):
            return line.removeprefix(f"{path}: ").removeprefix(f"{path}: ")
    return _text(e)


def _modes(modes: list[Any], fmt: Any) -> str:
    """A sensor's video modes of pixel format ``fmt``, e.g. ``320x240@30, 640x480@30``."""
    seen = sorted({(int(m.resolutionX), int(m.resolutionY), int(m.fps)) for m in modes if m.pixelFormat == fmt})
    return ", ".join(f"{w}x{h}@{f}" for w, h, f in seen) or "none in this format"


class OpenNI2Camera(DepthCamera):
    """A PrimeSense-class camera through OpenNI2 (``sdk``: the ``openni.openni2`` module, given so that tests can
    give a stand-in). ``workspace`` (the config's section, optional) is for the floor check of :meth:`self_check`."""

    def __init__(self, options: OpenNI2Config, sdk: Any, clock: Clock | None = None, workspace: Any = None) -> None:
        super().__init__(options, clock, workspace)
        self._sdk = sdk
        self._device: Any = None
        self._depth: Any = None
        self._color: Any = None
        self.is_recording = False
        self.registered = False
        """Depth is registered to the colour camera (the frames are in its geometry)."""
        self.depth_scale = 0.0
        self.depth_mode: Any = None
        self.color_mode: Any = None
        self.fov = (0.0, 0.0)
        """rad: the horizontal and vertical fields of view the intrinsics come from."""
        self.device_info: dict[str, str] = {}
        self.last_timestamp_us = 0
        self.last_frame_index = -1

    @property
    def where(self) -> str:
        """The camera's identity for messages: its URI, or the first one."""
        return f"OpenNI2 {self.options.uri}" if self.options.uri else "the first OpenNI2 device"

    # --- the lifecycle -----------------------------------------------------------------------------------
    def _initialize(self) -> None:
        sdk, dirs = self._sdk, library_dirs(self.options.library_dir)
        try:
            sdk.initialize(dirs)
        except (sdk.InitializationError, sdk.OpenNIError) as e:
            loadable = [os.path.join(d, LIBRARY) for d in dirs if os.path.isfile(os.path.join(d, LIBRARY))]
            if loadable:  # there, but it did not load (a missing dependency, another architecture)
                raise self._fail(f"cannot load {loadable[0]}: {_load_reason(e, loadable[0])}") from e
            versioned = [d for d in dirs if os.path.isfile(os.path.join(d, LIBRARY + ".0"))]
            where = ("camera.library_dir" if self.options.library_dir else "camera.library_dir empty: the system's")
            hint = (f"; {versioned[0]} has only {LIBRARY}.0: the link {LIBRARY} comes with libopenni2-dev"
                    if versioned else "")
            raise self._fail(f"the OpenNI2 library {LIBRARY} is not in {', '.join(dirs)} ({where}){hint}: {APT}, "
                             "or give its directory as camera.library_dir") from e

    def _open_device(self) -> Any:
        sdk, uri = self._sdk, self.options.uri
        try:
            uris = [u.decode(errors="replace") if isinstance(u, bytes) else str(u) for u in sdk.Device.enumerate_uris()]
        except sdk.OpenNIError as e:
            raise self._fail(f"cannot list the devices: {_text(e)}") from e
        if uri and uri not in uris:
            if not os.path.isfile(uri):
                raise self._fail("no device with this URI and no recording at this path; connected: "
                                 + (", ".join(uris) or "none"))
            try:
                device = sdk.Device.open_file(uri.encode())
            except sdk.OpenNIError as e:
                raise self._fail(f"cannot open the recording: {_text(e)}") from e
            self.is_recording = True
            return device
        if not uris:
            raise self._fail("no OpenNI2 device is connected (expected a PrimeSense Carmine, Asus Xtion or Kinect 1 "
                             "on USB: NiViewer2, from openni2-utils, shows what OpenNI2 sees)")
        try:
            return sdk.Device(uri.encode()) if uri else sdk.Device.open_any()
        except sdk.OpenNIError as e:
            raise self._fail(f"cannot open {uri or uris[0]}: {_text(e)} (libopenni2-0's udev rule gives access to "
                             "the USB device: re-plug the camera after installing it)") from e

    def _stream(self, device: Any, what: str, fmt_name: str, fmt: Any) -> Any:
        """A started-to-be stream of ``what`` (depth, colour) in the configured mode (a recording's own)."""
        sdk, o = self._sdk, self.options
        stream = device.create_depth_stream() if what == "depth" else device.create_color_stream()
        if stream is None:
            raise self._fail(f"the device has no {what} sensor" + ("" if what == "depth" else
                                                                    ": color: false and registration: false"))
        if not self.is_recording:
            wanted = (o.width, o.height, o.fps)
            try:
                stream.set_video_mode(sdk.VideoMode(pixelFormat=fmt, resolutionX=o.width, resolutionY=o.height,
                                                    fps=o.fps))
                mode = stream.get_video_mode()
                got = (int(mode.resolutionX), int(mode.resolutionY), int(mode.fps))
                refused = "" if got == wanted and mode.pixelFormat == fmt else f"the sensor gives {got[0]}x{got[1]}@" \
                                                                              f"{got[2]} instead"
            except sdk.OpenNIError as e:
                refused = _text(e)
            if refused:
                info = stream.get_sensor_info()
                raise self._fail(f"cannot set {what} {fmt_name} at {o.width}x{o.height} {o.fps} fps: {refused}; the "
                                 f"sensor offers {_modes(info.videoModes if info else [], fmt)}")
        try:
            stream.set_mirroring_enabled(False)  # PrimeSense firmware may mirror; a driver without the property
        except sdk.OpenNIError:  # does not mirror
            pass
        return stream

    def _on_connect(self) -> None:
        self.is_recording = self.registered = False
        self._initialize()
        try:
            self._connect_streams(self._open_device())
        except BaseException:
            try:
                self._close_all()
            except DeviceConnectionError:
                pass  # the error that matters is the one on the way in
            raise

    def _connect_streams(self, device: Any) -> None:
        sdk, o = self._sdk, self.options
        self._device = device
        info = device.get_device_info()
        field = lambda v: v.decode(errors="replace") if isinstance(v, bytes) else str(v)  # noqa: E731
        self.device_info = {"vendor": field(info.vendor), "name": field(info.name), "uri": field(info.uri),
                            "usb": f"{int(info.usbVendorId):04x}:{int(info.usbProductId):04x}"}
        self._depth = self._stream(device, "depth", o.depth_format,
                                   getattr(sdk, f"PIXEL_FORMAT_{o.depth_format.upper()}"))
        self.depth_mode = self._depth.get_video_mode()
        fmt = next((name for name in DEPTH_FORMATS
                    if self.depth_mode.pixelFormat == getattr(sdk, f"PIXEL_FORMAT_{name.upper()}")), None)
        if fmt is None:
            raise self._fail(f"the depth stream is in pixel format {self.depth_mode.pixelFormat!r}: expected "
                             "DEPTH_1_MM or DEPTH_100_UM")
        self.depth_scale = DEPTH_FORMATS[fmt]
        if o.color:
            self._color = self._stream(device, "colour", "rgb888", sdk.PIXEL_FORMAT_RGB888)
            self.color_mode = self._color.get_video_mode()
        registered = sdk.IMAGE_REGISTRATION_DEPTH_TO_COLOR
        if self.is_recording:  # as recorded
            try:
                self.registered = self._color is not None and device.get_image_registration_mode() == registered
            except sdk.OpenNIError:
                self.registered = False
        elif o.registration:
            if not device.is_image_registration_mode_supported(registered):
                raise self._fail("the device does not register depth to colour: registration: false (the pose is "
                                 "then the depth camera's)")
            try:
                device.set_image_registration_mode(registered)
            except sdk.OpenNIError as e:
                raise self._fail(f"cannot register depth to colour: {_text(e)}") from e
            self.registered = True
        fov_stream = self._color if self.registered else self._depth
        try:
            self.fov = (float(fov_stream.get_horizontal_fov()), float(fov_stream.get_vertical_fov()))
        except sdk.OpenNIError as e:
            raise self._fail(f"cannot read the field of view: {_text(e)}") from e
        if not all(0.0 < f < math.pi for f in self.fov):
            raise self._fail(f"the device reports a field of view of {self.fov[0]:g} x {self.fov[1]:g} rad: "
                             "expected each in (0, pi)")
        for what, stream in (("depth", self._depth), ("colour", self._color)):
            if stream is not None:
                try:
                    stream.start()
                except sdk.OpenNIError as e:
                    raise self._fail(f"cannot start the {what} stream: {_text(e)}") from e

    def _close_all(self) -> None:
        """Stops and closes the streams and the device, and unloads OpenNI2; the first error is raised."""
        sdk = self._sdk
        first: BaseException | None = None
        for handle in (self._color, self._depth, self._device):
            if handle is not None:
                try:
                    handle.close()  # a stream's close() stops it
                except sdk.OpenNIError as e:
                    first = first or e
        self._color = self._depth = self._device = None
        sdk.unload()
        if first is not None:
            raise self._fail(f"closing the device: {_text(first)}") from first

    def _on_disconnect(self) -> None:
        self._close_all()

    # --- frames ------------------------------------------------------------------------------------------
    def _read(self, stream: Any, deadline: float, got: str) -> Any:
        """The next frame of ``stream`` before ``deadline``; ``got``: what came before, for the timeout's text."""
        o, sdk = self.options, self._sdk
        left = deadline - time.monotonic()
        try:
            ready = sdk.wait_for_any_stream([stream], max(left, 0.001)) if left > 0 else None
        except sdk.OpenNIError as e:
            raise self._fail(f"waiting for a frame: {_text(e)}") from e
        if ready is None:
            mode = self.depth_mode
            raise DeviceTimeout(f"{self.where}: {got} within {o.timeout_s:g} s (camera.timeout_s): expected a "
                                f"{mode.resolutionX}x{mode.resolutionY} depth stream at {mode.fps} fps",
                                device=self.name)
        try:
            return stream.read_frame()
        except sdk.OpenNIError as e:
            raise self._fail(f"reading a frame: {_text(e)}") from e

    def _pixels(self, frame: Any, channels: int) -> np.ndarray:
        """A frame's pixels, copied out of OpenNI2's buffer (which is released here): uint16 (H, W) depth, or
        uint8 (H, W, 3) colour; rows are ``stride`` bytes apart."""
        try:
            h, w, stride = int(frame.height), int(frame.width), int(frame.stride)
            depth = channels == 1
            buf = np.frombuffer(frame.get_buffer_as_uint16() if depth else frame.get_buffer_as_uint8(),
                                dtype=np.uint16 if depth else np.uint8)
            row = stride // buf.itemsize if stride else w * channels
            if row < w * channels or buf.size < h * row:
                raise DeviceConnectionError(f"{self.where}: a {w}x{h} frame of {buf.size * buf.itemsize} bytes, "
                                            f"stride {stride}", device=self.name)
            px = buf[:h * row].reshape(h, row)[:, :w * channels].copy()
        finally:
            frame.close()
        return px if depth else px.reshape(h, w, channels)

    def capture(self) -> CameraFrame:
        """The next RGB-D frame (module docstring)."""
        self.require_connected()
        deadline = time.monotonic() + self.options.timeout_s
        depth_frame = self._read(self._depth, deadline, "no depth frame")
        now = self._now()
        self.last_timestamp_us, self.last_frame_index = int(depth_frame.timestamp), int(depth_frame.frameIndex)
        raw = self._pixels(depth_frame, 1)
        h, w = raw.shape
        if self._color is not None:
            rgb = self._pixels(self._read(self._color, deadline, "depth but no colour frame"), 3)
            if rgb.shape != (h, w, 3):
                raise DeviceConnectionError(f"{self.where}: a colour frame of shape {rgb.shape}, the depth's is "
                                            f"{raw.shape} (registration needs both in one mode)", device=self.name)
        else:
            rgb = np.zeros((h, w, 3), dtype=np.uint8)
        fx, fy = (w / 2) / math.tan(self.fov[0] / 2), (h / 2) / math.tan(self.fov[1] / 2)
        return CameraFrame(t=now, rgb=rgb, depth=to_metres(raw, self.depth_scale),
                           intrinsics=intrinsics_matrix(fx, fy, w / 2, h / 2), camera_to_world=self._pose.copy())

    # --- gws-check ---------------------------------------------------------------------------------------
    def device_line(self) -> str:
        info = self.device_info
        return (f"{info.get('vendor', '?')} {info.get('name', '?')}, URI {info.get('uri', '?')}, USB "
                f"{info.get('usb', '?')}" + (", a recording (its own modes and registration)"
                                              if self.is_recording else ""))

    def streams_line(self, frame: CameraFrame) -> str:
        d, c = self.depth_mode, self.color_mode
        colour = (f", colour rgb888 {c.resolutionX}x{c.resolutionY}" + (", depth registered to it"
                                                                       if self.registered else "")
                  if c is not None else ", no colour")
        return (f"depth {d.resolutionX}x{d.resolutionY} at {d.fps} fps, {self.depth_scale * 1000:g} mm per unit"
                f"{colour}; field of view {math.degrees(self.fov[0]):.1f} x {math.degrees(self.fov[1]):.1f} deg")


def build(options: OpenNI2Config, ctx: Any) -> OpenNI2Camera:
    """``camera: {type: openni2}``: the camera (created, not connected); the openni package is imported now."""
    return OpenNI2Camera(options, import_sdk(), clock=ctx.clock, workspace=getattr(ctx.config, "workspace", None))
