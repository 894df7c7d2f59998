"""``camera: {type: openni2}`` against a stand-in for the ``openni`` package's ``openni2`` module that serves a
synthetic depth stream (tests/camera_scene.py: a box on the floor, ray-cast, here in OpenNI2's depth units).

The stand-in follows the package's source (openni 2.3.0, ``openni/openni2.py`` over ``_openni2.py``):
``initialize(dll_directories)`` raising ``InitializationError("OpenNI2 could not be loaded:\\n    DIR: reason...")``,
``unload()``, ``wait_for_any_stream(streams, timeout_s)`` returning the ready stream or None on a timeout,
``Device(uri)`` / ``Device.open_any()`` / ``Device.open_file(path)`` taking ``char*`` (bytes: a str is a ctypes
``ArgumentError``), ``Device.enumerate_uris()`` (bytes), ``get_device_info()`` (bytes ``uri``, ``vendor``, ``name``;
``usbVendorId``, ``usbProductId``), ``create_depth_stream()`` / ``create_color_stream()`` (None without the sensor),
``is_image_registration_mode_supported / set_image_registration_mode / get_image_registration_mode``, ``is_file()``;
streams with ``set_video_mode(VideoMode(pixelFormat=, resolutionX=, resolutionY=, fps=))`` failing with an
``OpenNIError(code, message bytes, logfile)`` for a mode the sensor lacks, ``get_video_mode()``,
``get_sensor_info().videoModes``, ``get_horizontal_fov() / get_vertical_fov()`` (rad), ``set_mirroring_enabled``,
``start / stop / close``, ``read_frame()``; frames with ``width, height, stride`` (bytes), ``timestamp`` (us),
``frameIndex``, ``get_buffer_as_uint16() / get_buffer_as_uint8()`` (ctypes arrays over OpenNI2's buffer, which
``close()`` releases).
"""

from __future__ import annotations

import ctypes
import math
import os
import sys
import time
import types
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from camera_scene import (
    DOWN,
    DOWN_XYZ,
    GOOD,
    HEAD,
    TABLE,
    FixedClock,
    Intrinsics,
    Scene,
    assert_head_view_corner,
    assert_imports_lazily,
    assert_known_floor_pixel,
    assert_vision_finds_box,
    camera_of,
    load_camera,
    options_of,
    run_check,
)

from gws.app.config import ConfigError
from gws.app.registry import type_listing
from gws.config import builder_of
from gws.hal.errors import DeviceConnectionError, DeviceTimeout, NotConnected
from gws.hal.openni2.device import APT, INSTALL, OpenNI2Camera, build, library_dirs
from gws.hal.openni2.options import OpenNI2Config

W, H = 160, 120
DEPTH_FX, COLOR_FX = 150.0, 140.0
"""The stand-in's depth and colour cameras' focal lengths (px), as OpenNI2 gives them: fields of view."""
URI = b"1d27/0601@2/5"


def fov(f: float, n: int) -> float:
    """The field of view (rad) over ``n`` pixels of focal length ``f``."""
    return 2 * math.atan(n / 2 / f)


# --- the stand-in for openni.openni2 -------------------------------------------------------------------------
class OpenNIError(Exception):
    def __init__(self, code: int, message: bytes, logfile: bytes | None) -> None:
        self.code, self.logfile = code, logfile
        Exception.__init__(self, code, message, logfile)


class InitializationError(Exception):
    pass


STATUS_ERROR, STATUS_BAD_PARAMETER, STATUS_NOT_SUPPORTED = 1, 4, 3
DEPTH_1_MM, DEPTH_100_UM, SHIFT_9_2, RGB888 = 100, 101, 102, 200
REGISTRATION_OFF, REGISTRATION_DEPTH_TO_COLOR = 0, 1
SCALES = {DEPTH_1_MM: 0.001, DEPTH_100_UM: 0.0001}


@dataclass
class VideoMode:
    pixelFormat: int = 0  # noqa: N815 - the package's names
    resolutionX: int = 0  # noqa: N815
    resolutionY: int = 0  # noqa: N815
    fps: int = 0


class Frame:
    """A VideoFrame over a buffer that ``close()`` releases (here: zeroes, as OpenNI2 reuses it)."""

    def __init__(self, pixels: np.ndarray, mode: VideoMode, timestamp: int, index: int, pad: int) -> None:
        h, w = pixels.shape[:2]
        rows = pixels.reshape(h, -1)
        padded = np.zeros((h, rows.shape[1] + pad), dtype=pixels.dtype)
        padded[:, :rows.shape[1]] = rows
        self._buf = bytearray(padded.tobytes())
        self.width, self.height, self.stride = w, h, padded.shape[1] * pixels.itemsize
        self.dataSize, self.timestamp, self.frameIndex, self.videoMode = len(self._buf), timestamp, index, mode

    def get_buffer_as_uint16(self) -> Any:
        return (ctypes.c_uint16 * (self.dataSize // 2)).from_buffer(self._buf)

    def get_buffer_as_uint8(self) -> Any:
        return (ctypes.c_uint8 * self.dataSize).from_buffer(self._buf)

    def close(self) -> None:
        self._buf[:] = bytes(len(self._buf))


@dataclass
class StandInDevice:
    """One OpenNI2 device (or recording) and the world its sensors see."""

    scene: Scene
    uri: bytes = URI
    has_color: bool = True
    registers: bool = True
    streams_depth: bool = True
    streams_color: bool = True
    recorded: bool = False
    depth_modes: list[tuple[int, int, int]] = field(default_factory=lambda: [(W, H, 30), (W, H, 60), (640, 480, 30)])
    color_modes: list[tuple[int, int, int]] = field(default_factory=lambda: [(W, H, 30), (640, 480, 30)])
    holes: tuple[slice, slice] = (slice(0, 2), slice(0, 3))
    """Pixels without a measurement (0)."""
    pad: int = 0
    """Pixels of padding at the end of each row (the frame's stride is longer than its width)."""
    mirrored: bool = True
    registration: int = REGISTRATION_OFF
    frames: int = 0
    depth_intr: Intrinsics = field(default_factory=lambda: Intrinsics(W, H, DEPTH_FX, DEPTH_FX, W / 2, H / 2))
    color_intr: Intrinsics = field(default_factory=lambda: Intrinsics(W, H, COLOR_FX, COLOR_FX, W / 2, H / 2))
    log: list[Any] = field(default_factory=list)


def standin(devices: list[StandInDevice], *, loads_from: tuple[str, ...] = ("/usr/lib/x86_64-linux-gnu",),
            recordings: dict[bytes, StandInDevice] | None = None) -> types.ModuleType:
    """A module with openni2's names over ``devices`` (an empty list: none connected), whose native library loads
    from ``loads_from``; ``recordings``: .oni files by path."""
    ni = types.ModuleType("openni.openni2")
    ni.OpenNIError, ni.InitializationError, ni.VideoMode = OpenNIError, InitializationError, VideoMode
    ni.PIXEL_FORMAT_DEPTH_1_MM, ni.PIXEL_FORMAT_DEPTH_100_UM, ni.PIXEL_FORMAT_SHIFT_9_2 = DEPTH_1_MM, DEPTH_100_UM, \
        SHIFT_9_2
    ni.PIXEL_FORMAT_RGB888 = RGB888
    ni.IMAGE_REGISTRATION_OFF, ni.IMAGE_REGISTRATION_DEPTH_TO_COLOR = REGISTRATION_OFF, REGISTRATION_DEPTH_TO_COLOR
    ni.log, ni.state = [], {"initialized": False, "dirs": None}
    files = recordings or {}

    def initialize(dll_directories: Any = ("/usr/lib",)) -> None:
        dirs = [dll_directories] if isinstance(dll_directories, str) else list(dll_directories)
        ni.state["dirs"] = dirs
        errors = []
        for d in (os.path.normpath(os.path.abspath(d)) for d in dirs):
            if d in loads_from:
                ni.state["initialized"] = True
                ni.log.append(("initialize", d))
                return
            full = os.path.join(d, "libOpenNI2.so")
            errors.append((d, "Directory does not exist") if not os.path.isdir(d) else
                          (full, "file does not exist") if not os.path.isfile(full) else
                          (full, OSError(f"{full}: wrong ELF class: ELFCLASS32")))
        lines = "\n    ".join(f"{p}: {r}" for p, r in errors)
        raise InitializationError(f"OpenNI2 could not be loaded:\n    {lines}")

    def unload() -> None:
        ni.state["initialized"] = False
        ni.log.append(("unload",))

    def wait_for_any_stream(streams: list[Any], timeout: float | None = None) -> Any:
        assert ni.state["initialized"]
        for s in streams:
            if s.started and s.produces():
                return s
        time.sleep(timeout)
        return None

    class VideoStream:
        def __init__(self, dev: StandInDevice, what: str) -> None:
            self.dev, self.what, self.started, self.mirrored = dev, what, False, dev.mirrored
            modes = dev.depth_modes if what == "depth" else dev.color_modes
            formats = (DEPTH_1_MM, DEPTH_100_UM) if what == "depth" else (RGB888,)
            self.modes = [VideoMode(f, w, h, r) for f in formats for w, h, r in modes]
            self.mode = self.modes[-1]  # a recording's: as recorded; a device's: until set

        def produces(self) -> bool:
            return self.dev.streams_depth if self.what == "depth" else self.dev.streams_color

        def set_video_mode(self, mode: VideoMode) -> None:
            if self.dev.recorded:
                raise OpenNIError(STATUS_NOT_SUPPORTED, b"Stream setProperty(3) failed: not supported", None)
            if mode not in self.modes:
                raise OpenNIError(STATUS_BAD_PARAMETER, b"Stream setProperty(3) failed", None)
            self.mode = mode
            self.dev.log.append(("mode", self.what, (mode.pixelFormat, mode.resolutionX, mode.resolutionY, mode.fps)))

        def get_video_mode(self) -> VideoMode:
            return self.mode

        def get_sensor_info(self) -> Any:
            return types.SimpleNamespace(sensorType=3 if self.what == "depth" else 2, videoModes=list(self.modes))

        def _intr(self, registered: bool) -> Intrinsics:
            """The pinhole of this stream's camera (the colour camera's when registered) at its mode's size."""
            k = self.dev.color_intr if registered or self.what == "colour" else self.dev.depth_intr
            w, h = self.mode.resolutionX, self.mode.resolutionY
            return Intrinsics(w, h, k.fx * w / k.width, k.fy * h / k.height, w / 2, h / 2)

        def get_horizontal_fov(self) -> float:
            k = self._intr(False)
            return fov(k.fx, k.width)

        def get_vertical_fov(self) -> float:
            k = self._intr(False)
            return fov(k.fy, k.height)

        def set_mirroring_enabled(self, enabled: bool) -> None:
            self.mirrored = bool(enabled)

        def start(self) -> None:
            self.started = True
            self.dev.log.append(("start", self.what))

        def stop(self) -> None:
            self.started = False

        def close(self) -> None:
            self.stop()
            self.dev.log.append(("close", self.what))

        def read_frame(self) -> Frame:
            assert self.started, "read_frame before start"
            dev, m = self.dev, self.mode
            dev.frames += 1
            if self.what == "depth":
                k = self._intr(dev.registration == REGISTRATION_DEPTH_TO_COLOR)
                px = dev.scene.quantized(k, SCALES[m.pixelFormat])
                px[dev.holes] = 0
            else:
                px = np.zeros((m.resolutionY, m.resolutionX, 3), np.uint8)
                px[..., 1] = 200
                px[:, : m.resolutionX // 2, 0] = 50  # the left half reddish: a mirrored frame shows
            if self.mirrored:
                px = px[:, ::-1].copy()
            return Frame(px, m, timestamp=33_333 * dev.frames, index=dev.frames, pad=dev.pad)

    class Device:
        def __init__(self, uri: bytes | None, mode: Any = None) -> None:
            if uri is not None and not isinstance(uri, bytes):
                raise ctypes.ArgumentError("argument 1: TypeError: wrong type")  # char*, as the package's
            assert ni.state["initialized"], "Device before initialize"
            if uri in files:
                self.dev = files[uri]
            elif not devices:
                raise OpenNIError(STATUS_ERROR, b"DeviceOpen using default: no devices found", None)
            else:
                match = [d for d in devices if uri is None or d.uri == uri]
                if not match:
                    raise OpenNIError(STATUS_ERROR, b"Device not found", None)
                self.dev = match[0]
            ni.log.append(("open", uri))

        @classmethod
        def enumerate_uris(cls) -> list[bytes]:
            return [d.uri for d in devices]

        @classmethod
        def open_any(cls) -> Device:
            return cls(None)

        @classmethod
        def open_file(cls, filename: bytes) -> Device:
            return cls(filename)

        def is_file(self) -> bool:
            return self.dev.recorded

        def get_device_info(self) -> Any:
            return types.SimpleNamespace(uri=self.dev.uri, vendor=b"PrimeSense", name=b"PS1080", usbVendorId=0x1D27,
                                         usbProductId=0x0601)

        def create_depth_stream(self) -> VideoStream:
            return VideoStream(self.dev, "depth")

        def create_color_stream(self) -> VideoStream | None:
            return VideoStream(self.dev, "colour") if self.dev.has_color else None

        def is_image_registration_mode_supported(self, mode: int) -> bool:
            return self.dev.registers or mode == REGISTRATION_OFF

        def set_image_registration_mode(self, mode: int) -> None:
            self.dev.registration = mode
            self.dev.log.append(("registration", mode))

        def get_image_registration_mode(self) -> int:
            return self.dev.registration

        def close(self) -> None:
            self.dev.log.append(("close", "device"))

    ni.initialize, ni.unload, ni.wait_for_any_stream, ni.Device = initialize, unload, wait_for_any_stream, Device
    return ni


def install(monkeypatch, ni: types.ModuleType | None) -> None:
    """``from openni import openni2`` gives ``ni`` (None: the package is not installed)."""
    if ni is None:
        monkeypatch.setitem(sys.modules, "openni", None)
        monkeypatch.setitem(sys.modules, "openni.openni2", None)
        return
    pkg = types.ModuleType("openni")
    pkg.openni2 = ni
    monkeypatch.setitem(sys.modules, "openni", pkg)
    monkeypatch.setitem(sys.modules, "openni.openni2", ni)


@pytest.fixture
def sdk(monkeypatch):
    """Installs a stand-in openni2 with one PrimeSense looking down; returns (module, device)."""
    dev = StandInDevice(Scene(DOWN))
    ni = standin([dev])
    install(monkeypatch, ni)
    return ni, dev


@pytest.fixture(autouse=True)
def _multiarch(monkeypatch):
    """The system's directories as on Debian amd64, whatever this machine's Python says."""
    import sysconfig

    real = sysconfig.get_config_var
    monkeypatch.setattr(sysconfig, "get_config_var", lambda k: "x86_64-linux-gnu" if k == "MULTIARCH" else real(k))
    monkeypatch.delenv("OPENNI2_REDIST64", raising=False)
    monkeypatch.delenv("OPENNI2_REDIST", raising=False)


def options(**kw: Any) -> OpenNI2Config:
    return options_of(OpenNI2Config, (W, H), **kw)


def camera(opts: OpenNI2Config, *, workspace: Any = None, clock: Any = None) -> OpenNI2Camera:
    return camera_of(build, opts, workspace=workspace, clock=clock)


def k_of(intr: Intrinsics) -> list[list[float]]:
    return [[intr.fx, 0, intr.ppx], [0, intr.fy, intr.ppy], [0, 0, 1]]


# --- frames ------------------------------------------------------------------------------------------------
def test_the_frame_holds_depth_in_metres_from_millimetres_with_intrinsics_from_the_fields_of_view(sdk) -> None:
    ni, dev = sdk
    with camera(options(registration=False)) as cam:
        assert cam.depth_scale == 0.001
        frame = cam.capture()
    assert ni.log[0] == ("initialize", "/usr/lib/x86_64-linux-gnu") and ni.log[1] == ("open", None)  # open_any
    assert ni.log[-1] == ("unload",)
    assert dev.log[:4] == [("mode", "depth", (DEPTH_1_MM, W, H, 30)), ("mode", "colour", (RGB888, W, H, 30)),
                           ("start", "depth"), ("start", "colour")]
    assert ("registration", REGISTRATION_DEPTH_TO_COLOR) not in dev.log and ("close", "device") in dev.log
    assert frame.depth.dtype == np.float32 and frame.depth.shape == (H, W)
    assert frame.rgb.dtype == np.uint8 and frame.rgb.shape == (H, W, 3) and frame.rgb[0, 0, 1] == 200
    assert frame.rgb[0, 0, 0] == 50 and frame.rgb[0, W - 1, 0] == 0  # not mirrored: the left half is on the left
    # fx = (W/2) / tan(hfov/2), the principal point at the image centre: OpenNI2's own converter
    np.testing.assert_allclose(frame.intrinsics, [[DEPTH_FX, 0, W / 2], [0, DEPTH_FX, H / 2], [0, 0, 1]], atol=1e-9)
    truth = dev.scene.render(dev.depth_intr)  # unmirrored
    finite = np.isfinite(frame.depth)
    assert np.abs(frame.depth[finite] - truth[finite]).max() <= 0.0005 + 1e-6
    assert abs(float(frame.depth[H - 1, W - 1]) - (DOWN_XYZ[2] - TABLE)) < 1e-3  # a floor pixel: 0.58 m
    assert float(np.nanmin(frame.depth)) == pytest.approx(DOWN_XYZ[2] - TABLE - 0.04, abs=1e-3)  # the box top
    assert np.isnan(frame.depth[dev.holes]).all() and finite.sum() == W * H - 6  # 0: no measurement
    np.testing.assert_allclose(frame.camera_to_world, DOWN, atol=1e-12)


def test_registered_depth_takes_the_colour_streams_field_of_view(sdk) -> None:
    _, dev = sdk
    with camera(options()) as cam:
        frame = cam.capture()
        assert cam.registered
    assert ("registration", REGISTRATION_DEPTH_TO_COLOR) in dev.log
    np.testing.assert_allclose(frame.intrinsics, k_of(dev.color_intr), atol=1e-9)
    finite = np.isfinite(frame.depth)
    assert np.abs(frame.depth - dev.scene.render(dev.color_intr))[finite].max() <= 0.0005 + 1e-6


def test_100_um_depth_and_a_padded_stride(sdk) -> None:
    _, dev = sdk
    dev.pad = 8
    with camera(options(depth_format="depth_100_um", registration=False)) as cam:
        assert cam.depth_scale == 0.0001
        frame = cam.capture()
    assert ("mode", "depth", (DEPTH_100_UM, W, H, 30)) in dev.log
    finite = np.isfinite(frame.depth)
    assert np.abs(frame.depth - dev.scene.render(dev.depth_intr))[finite].max() <= 0.00005 + 1e-6
    assert frame.rgb.shape == (H, W, 3) and frame.rgb[0, 0, 0] == 50


def test_a_known_pixel_maps_to_the_expected_base_point(sdk) -> None:
    _, dev = sdk
    with camera(options(registration=False)) as cam:
        assert_known_floor_pixel(cam.capture(), dev.depth_intr, 0.002)


def test_the_head_views_box_corner_lands_where_it_is(monkeypatch) -> None:
    scene = Scene(HEAD, box_yaw=0.0)
    dev = StandInDevice(scene)
    install(monkeypatch, standin([dev]))
    with camera(options(camera_to_base=HEAD.tolist(), registration=False)) as cam:
        assert_head_view_corner(cam.capture(), scene, dev.depth_intr)


def test_the_vision_initial_grasp_finds_the_synthetic_box(monkeypatch) -> None:
    scene = Scene(DOWN)
    dev = StandInDevice(scene)
    install(monkeypatch, standin([dev]))
    with camera(options()) as cam:
        down = cam.capture()
    dev.scene = Scene(HEAD)
    with camera(options(camera_to_base=HEAD.tolist())) as cam:
        head = cam.capture()
    assert_vision_finds_box(down, head, scene)


def test_the_frames_time_is_the_robot_clock_and_the_devices_stamps_are_kept(sdk) -> None:
    with camera(options(), clock=FixedClock()) as cam:
        assert cam.capture().t == 100.0
        first = cam.last_frame_index
        cam.capture()
        assert cam.last_frame_index == first + 2  # a depth and a colour frame in between
        assert cam.last_timestamp_us == 33_333 * cam.last_frame_index


def test_a_configured_device_uri_opens_that_device(monkeypatch) -> None:
    other = StandInDevice(Scene(DOWN), uri=b"1d27/0601@3/7")
    ni = standin([StandInDevice(Scene(DOWN)), other])
    install(monkeypatch, ni)
    with camera(options(uri="1d27/0601@3/7")) as cam:
        cam.capture()
        assert cam.device_info["uri"] == "1d27/0601@3/7" and cam.where == "OpenNI2 1d27/0601@3/7"
    assert ("open", b"1d27/0601@3/7") in ni.log and other.log


def test_a_recording_plays_in_its_own_modes(monkeypatch, tmp_path: Path) -> None:
    path = tmp_path / "box.oni"
    path.write_bytes(b"")
    rec = StandInDevice(Scene(DOWN), uri=str(path).encode(), recorded=True, registration=REGISTRATION_OFF)
    ni = standin([], recordings={str(path).encode(): rec})
    install(monkeypatch, ni)
    with camera(options(uri=str(path))) as cam:  # registration: true asked, the recording has none
        frame = cam.capture()
        assert cam.is_recording and not cam.registered
        assert "a recording" in cam.device_line()
    assert not [e for e in rec.log if e[0] in ("mode", "registration")]
    assert frame.depth.shape == (480, 640)  # as recorded
    np.testing.assert_allclose(frame.intrinsics[0, 0], (640 / 2) / (W / 2 / DEPTH_FX), rtol=1e-9)


def test_capture_needs_connect(sdk) -> None:
    with pytest.raises(NotConnected):
        camera(options()).capture()


# --- the errors: one line each -------------------------------------------------------------------------------
def test_a_missing_package_is_one_line_naming_the_extra(monkeypatch) -> None:
    install(monkeypatch, None)
    with pytest.raises(DeviceConnectionError) as e:
        camera(options())
    assert str(e.value) == f"camera.type openni2 needs the openni package, which is not installed: {INSTALL}"
    assert "gws[openni2]" in INSTALL


def test_a_missing_native_library_names_the_apt_packages_and_the_option(monkeypatch, tmp_path: Path) -> None:
    install(monkeypatch, standin([StandInDevice(Scene(DOWN))], loads_from=()))
    with pytest.raises(DeviceConnectionError) as e:
        camera(options()).connect()
    text = str(e.value)
    assert "\n" not in text
    assert text == ("camera: the first OpenNI2 device: the OpenNI2 library libOpenNI2.so is not in "
                    "/usr/lib/x86_64-linux-gnu, /usr/local/lib, /usr/lib, /lib (camera.library_dir empty: the "
                    "system's): apt install libopenni2-0 libopenni2-dev, or give its directory as camera.library_dir")
    assert APT == "apt install libopenni2-0 libopenni2-dev"
    (tmp_path / "libOpenNI2.so.0").write_bytes(b"")  # libopenni2-0 without libopenni2-dev
    with pytest.raises(DeviceConnectionError) as e:
        camera(options(library_dir=str(tmp_path))).connect()
    assert str(e.value) == (f"camera: the first OpenNI2 device: the OpenNI2 library libOpenNI2.so is not in {tmp_path} "
                            f"(camera.library_dir); {tmp_path} has only libOpenNI2.so.0: the link libOpenNI2.so comes "
                            f"with libopenni2-dev: {APT}, or give its directory as camera.library_dir")
    (tmp_path / "libOpenNI2.so").write_bytes(b"")  # there, but it does not load
    with pytest.raises(DeviceConnectionError) as e:
        camera(options(library_dir=str(tmp_path))).connect()
    assert str(e.value) == (f"camera: the first OpenNI2 device: cannot load {tmp_path}/libOpenNI2.so: wrong ELF "
                            "class: ELFCLASS32")


def test_library_dir_is_where_the_library_is_loaded_from(monkeypatch, tmp_path: Path) -> None:
    ni = standin([StandInDevice(Scene(DOWN))], loads_from=(str(tmp_path),))
    install(monkeypatch, ni)
    with camera(options(library_dir=str(tmp_path))):
        pass
    assert ni.state["dirs"] == [str(tmp_path)] and ni.log[0] == ("initialize", str(tmp_path))
    monkeypatch.setenv("OPENNI2_REDIST64", "/opt/OpenNI2/Redist")
    assert library_dirs("") == ["/opt/OpenNI2/Redist", "/usr/lib/x86_64-linux-gnu", "/usr/local/lib", "/usr/lib",
                                "/lib"]


def test_an_absent_camera_and_a_uri_not_found(monkeypatch, tmp_path: Path) -> None:
    ni = standin([])
    install(monkeypatch, ni)
    with pytest.raises(DeviceConnectionError, match="the first OpenNI2 device: no OpenNI2 device is connected "
                                                    r"\(expected a PrimeSense Carmine, Asus Xtion or Kinect 1 on USB: "
                                                    "NiViewer2, from openni2-utils, shows what OpenNI2 sees\\)$"):
        camera(options()).connect()
    assert ni.log[-1] == ("unload",)
    install(monkeypatch, standin([StandInDevice(Scene(DOWN))]))
    missing = tmp_path / "nothing.oni"
    with pytest.raises(DeviceConnectionError) as e:
        camera(options(uri=str(missing))).connect()
    assert str(e.value) == (f"camera: OpenNI2 {missing}: no device with this URI and no recording at this path; "
                            "connected: 1d27/0601@2/5")


def test_a_mode_the_sensor_refuses_names_the_modes_it_offers(sdk) -> None:
    with pytest.raises(DeviceConnectionError) as e:
        camera(options(width=320, height=240)).connect()
    assert str(e.value) == ("camera: the first OpenNI2 device: cannot set depth depth_1_mm at 320x240 30 fps: Stream "
                            "setProperty(3) failed; the sensor offers 160x120@30, 160x120@60, 640x480@30")
    with pytest.raises(DeviceConnectionError, match="cannot set colour rgb888 at 160x120 60 fps: Stream setProperty"
                                                    r"\(3\) failed; the sensor offers 160x120@30, 640x480@30$"):
        camera(options(fps=60)).connect()


def test_a_device_without_colour_or_registration(sdk) -> None:
    _, dev = sdk
    dev.registers = False
    with pytest.raises(DeviceConnectionError, match="does not register depth to colour: registration: false"):
        camera(options()).connect()
    dev.has_color = False
    with pytest.raises(DeviceConnectionError, match="the device has no colour sensor: color: false and "
                                                    "registration: false"):
        camera(options(registration=False)).connect()
    with camera(options(color=False, registration=False)) as cam:  # no colour asked for: black
        frame = cam.capture()
    assert not frame.rgb.any() and frame.rgb.shape == (H, W, 3) and np.isfinite(frame.depth).any()


def test_no_depth_frame_and_no_colour_frame_are_timeouts(sdk) -> None:
    _, dev = sdk
    cam = camera(options(timeout_s=0.1))
    cam.connect()
    dev.streams_depth = False
    t0 = time.monotonic()
    with pytest.raises(DeviceTimeout) as e:
        cam.capture()
    assert str(e.value) == ("camera: the first OpenNI2 device: no depth frame within 0.1 s (camera.timeout_s): "
                            f"expected a {W}x{H} depth stream at 30 fps")
    assert 0.09 < time.monotonic() - t0 < 1.0
    dev.streams_depth, dev.streams_color = True, False
    with pytest.raises(DeviceTimeout, match="depth but no colour frame within 0.1 s"):
        cam.capture()
    cam.disconnect()


# --- options --------------------------------------------------------------------------------------------------
def _load(tmp_path: Path, camera_section: dict[str, Any]) -> Any:
    return load_camera(tmp_path, {"type": "openni2", **camera_section})


@pytest.mark.parametrize(("section", "words"), [
    ({}, "camera.type = 'openni2' has no camera pose: expected the camera's pose in the base frame: xyz"),
    ({"rpy": [0.0, 0.0, 0.0]}, "camera.rpy = [0.0, 0.0, 0.0] is given without xyz: expected"),
    ({"camera_to_base": (2 * DOWN).tolist()}, "is not allowed: expected a rigid transform"),
    ({**GOOD, "depth_format": "shift_9_2"}, "camera.depth_format = 'shift_9_2' is not allowed: expected one of "
                                            "depth_1_mm, depth_100_um"),
    ({**GOOD, "color": False}, "camera.color = False is not allowed with registration true: expected true, or"),
    ({**GOOD, "library_dir": 5}, "camera.library_dir = 5 has the wrong type: expected a string"),
    ({**GOOD, "serial": "x"}, "camera.serial = 'x' is an unknown key"),
])
def test_bad_options_are_refused_in_one_line_naming_file_and_key(tmp_path: Path, section: dict, words: str) -> None:
    with pytest.raises(ConfigError) as e:
        _load(tmp_path, section)
    text = str(e.value)
    assert "\n" not in text and text.startswith(str(tmp_path / "camera.yaml")) and words in text


def test_good_options_load_and_name_the_openni2_builder(tmp_path: Path) -> None:
    cfg = _load(tmp_path, {**GOOD, "uri": "1d27/0601@2/5", "library_dir": "/opt/OpenNI2/Redist", "registration": False})
    assert isinstance(cfg.camera, OpenNI2Config) and cfg.camera.uri == "1d27/0601@2/5"
    assert cfg.camera.library_dir == "/opt/OpenNI2/Redist" and cfg.camera.depth_scale == 0.001
    assert builder_of(cfg.camera) is build
    np.testing.assert_allclose(cfg.camera.pose(), DOWN, atol=1e-12)
    assert ("camera", "openni2", "shipped") in type_listing()


# --- gws-check ------------------------------------------------------------------------------------------------
def _check(tmp_path: Path, capsys, section: dict[str, Any], *args: str) -> tuple[int, str, list[str]]:
    return run_check(tmp_path, capsys, {"type": "openni2", "width": W, "height": H, **section}, *args)


def test_check_passes_with_the_camera_streaming_depth_onto_the_box_floor(sdk, tmp_path: Path, capsys) -> None:
    code, out, err = _check(tmp_path, capsys, GOOD)
    assert (code, err) == (0, [])
    assert "camera (openni2, the first OpenNI2 device)" in out
    assert "device: PrimeSense PS1080, URI 1d27/0601@2/5, USB 1d27:0601" in out
    assert (f"depth {W}x{H} at 30 fps, 1 mm per unit, colour rgb888 {W}x{H}, depth registered to it; field of view "
            f"{math.degrees(fov(COLOR_FX, W)):.1f} x {math.degrees(fov(COLOR_FX, H)):.1f} deg; fx 140.0 fy 140.0 "
            "ppx 80.0 ppy 60.0") in out
    assert "ok  box floor (workspace.table_height 0.72 m):" in out and "(+0.000 m)" in out
    assert "all checks passed (1 device)" in out


def test_check_fails_in_one_line_when_the_transform_misses_the_floor(sdk, tmp_path: Path, capsys) -> None:
    code, _, err = _check(tmp_path, capsys, {**GOOD, "xyz": [0.70, 0.02, 1.36]})  # 6 cm too high
    assert code == 1 and len(err) == 1
    assert err[0].startswith("gws-check: camera (openni2, the first OpenNI2 device): box floor (workspace.table_height")
    assert "(+0.060 m): expected within 0.03 m with the box empty" in err[0]


def test_check_fails_in_one_line_without_a_camera_or_its_library(monkeypatch, tmp_path: Path, capsys) -> None:
    install(monkeypatch, standin([]))
    code, _, err = _check(tmp_path, capsys, GOOD)
    assert code == 1 and err == ["gws-check: camera (openni2, the first OpenNI2 device): no OpenNI2 device is "
                                 "connected (expected a PrimeSense Carmine, Asus Xtion or Kinect 1 on USB: NiViewer2, "
                                 "from openni2-utils, shows what OpenNI2 sees)"]
    install(monkeypatch, standin([], loads_from=()))
    code, _, err = _check(tmp_path, capsys, GOOD)
    assert code == 1 and len(err) == 1 and err[0].startswith(
        "gws-check: camera (openni2, the first OpenNI2 device): the OpenNI2 library libOpenNI2.so is not in ")
    install(monkeypatch, None)
    code, _, err = _check(tmp_path, capsys, GOOD)
    assert code == 1 and err == ["gws-check: camera (openni2): camera.type openni2 needs the openni package, which is "
                                 f"not installed: {INSTALL}"]


def test_check_fails_in_one_line_when_no_depth_streams(sdk, tmp_path: Path, capsys) -> None:
    _, dev = sdk
    dev.streams_depth = False
    code, _, err = _check(tmp_path, capsys, {**GOOD, "timeout_s": 0.1, "uri": "1d27/0601@2/5"})
    assert code == 1 and err == ["gws-check: camera (openni2, OpenNI2 1d27/0601@2/5): depth stream: no depth frame "
                                 f"within 0.1 s (camera.timeout_s): expected a {W}x{H} depth stream at 30 fps"]
    dev.streams_depth, dev.holes = True, (slice(None), slice(None))  # every pixel 0
    code, _, err = _check(tmp_path, capsys, GOOD)
    assert code == 1 and len(err) == 1 and "depth: a frame with no valid depth (every pixel 0)" in err[0]


def test_the_driver_imports_nothing_of_the_simulator_and_no_sdk_until_built() -> None:
    assert_imports_lazily("gws.hal.openni2.device", "openni")


def test_the_real_package_without_its_native_library_is_the_library_line(tmp_path: Path) -> None:
    """Where the openni package is installed (the extra): the real module, pointed at a directory without
    libOpenNI2.so, fails in the library's one line (the package imports without the native library)."""
    pytest.importorskip("openni.openni2")
    from openni import openni2

    if openni2.is_initialized():
        pytest.skip("OpenNI2 is already loaded in this process")
    cam = OpenNI2Camera(options(library_dir=str(tmp_path)), openni2)
    with pytest.raises(DeviceConnectionError) as e:
        cam.connect()
    assert str(e.value) == (f"camera: the first OpenNI2 device: the OpenNI2 library libOpenNI2.so is not in {tmp_path} "
                            f"(camera.library_dir): {APT}, or give its directory as camera.library_dir")


def test_the_real_package_and_library_without_a_camera_is_the_absent_camera_line() -> None:
    """Where the extra and the OS's libopenni2 are installed: the real module and library, no camera here."""
    pytest.importorskip("openni.openni2")
    from openni import openni2

    dirs = [d for d in library_dirs("") if os.path.isfile(os.path.join(d, "libOpenNI2.so"))]
    if not dirs or openni2.is_initialized():
        pytest.skip("no libOpenNI2.so on this machine (apt install libopenni2-0 libopenni2-dev), or already loaded")
    cam = OpenNI2Camera(options(library_dir=dirs[0]), openni2)
    try:
        cam.connect()
    except DeviceConnectionError as e:
        assert str(e) == ("camera: the first OpenNI2 device: no OpenNI2 device is connected (expected a PrimeSense "
                          "Carmine, Asus Xtion or Kinect 1 on USB: NiViewer2, from openni2-utils, shows what OpenNI2 "
                          "sees)")
    else:
        cam.disconnect()
        pytest.skip("an OpenNI2 device is connected")
