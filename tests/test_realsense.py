"""``camera: {type: realsense}`` against a stand-in for pyrealsense2 that serves a synthetic depth stream.

The stand-in follows the SDK's documented Python interface (librealsense's wrappers/python examples):
``rs.context().query_devices()``, ``rs.config().enable_device / enable_stream(rs.stream.depth, w, h,
rs.format.z16, fps)``, ``rs.pipeline().start(config)`` returning a profile whose device has
``first_depth_sensor().get_depth_scale()``, ``wait_for_frames(timeout_ms)`` raising
``RuntimeError("Frame didn't arrive within N")``, ``rs.align(rs.stream.color).process(frames)``, frames with
``get_depth_frame() / get_color_frame()``, ``get_data()`` (a buffer), ``profile.as_video_stream_profile()
.get_intrinsics()`` (fx, fy, ppx, ppy, width, height), ``get_timestamp()`` (ms) and its domain.

Its scene is ray-cast in numpy: the box floor (the table plane) and a box lying on it, seen through a pinhole
camera at a known pose, quantized to z16 at a known depth scale. The frame's depth, intrinsics and transform
are checked against that geometry, and the vision planner finds the box from the frame.
"""

from __future__ import annotations

import math
import sys
import time
import types
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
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

from gws.app.check import main as check_main
from gws.app.config import ConfigError
from gws.config import builder_of
from gws.hal.errors import DeviceConnectionError, DeviceTimeout, NotConnected
from gws.hal.realsense.device import INSTALL, RealSenseCamera, build
from gws.hal.realsense.options import RealSenseConfig

SCALE = 0.00025
"""The stand-in device's depth scale (m per z16 unit; not the D435's 0.001, so that a fixed scale is caught)."""
W, H = 160, 120


# --- the stand-in for pyrealsense2 ----------------------------------------------------------------------
class Frame:
    def __init__(self, data: np.ndarray, intr: Intrinsics, ts_ms: float, domain: str, number: int) -> None:
        self._data, self._intr, self._ts, self._domain, self._number = data, intr, ts_ms, domain, number
        self.profile = types.SimpleNamespace(
            as_video_stream_profile=lambda: types.SimpleNamespace(get_intrinsics=lambda: self._intr))

    def get_data(self) -> memoryview:
        return memoryview(self._data)

    def get_timestamp(self) -> float:
        return self._ts

    def get_frame_timestamp_domain(self) -> str:
        return self._domain

    def get_frame_number(self) -> int:
        return self._number

    def __bool__(self) -> bool:
        return True


class Frameset:
    def __init__(self, device: StandInDevice, aligned: bool) -> None:
        self.device, self.aligned = device, aligned

    def get_depth_frame(self) -> Frame | None:
        dev = self.device
        if not dev.streams_depth:
            return None
        intr = dev.color_intr if self.aligned else dev.depth_intr
        z16 = dev.scene.quantized(intr, dev.depth_scale)
        z16[dev.holes] = 0
        dev.frames += 1
        return Frame(z16, intr, dev.timestamp_ms(), dev.domain, dev.frames)

    def get_color_frame(self) -> Frame | None:
        dev = self.device
        if not dev.streams_color:
            return None
        rgb = np.zeros((dev.color_intr.height, dev.color_intr.width, 3), np.uint8)
        rgb[..., 1] = 200
        return Frame(rgb, dev.color_intr, dev.timestamp_ms(), dev.domain, dev.frames)


@dataclass
class StandInDevice:
    scene: Scene
    serial: str = "123622270001"
    depth_scale: float = SCALE
    streams_depth: bool = True
    streams_color: bool = True
    streams_anything: bool = True
    domain: str = "global_time"
    age_s: float = 0.04
    usb: str = "3.2"
    holes: tuple[slice, slice] = (slice(0, 2), slice(0, 3))
    """Pixels without a measurement (z16 = 0)."""
    frames: int = 0
    depth_intr: Intrinsics = field(default_factory=lambda: Intrinsics(W, H, 150.0, 150.0, 79.3, 60.8))
    color_intr: Intrinsics = field(default_factory=lambda: Intrinsics(W, H, 140.0, 141.0, 80.6, 59.2))

    def timestamp_ms(self) -> float:
        return (time.time() - self.age_s) * 1000.0

    def get_info(self, what: str) -> str:
        return {"name": "Intel RealSense D435 (stand-in)", "serial_number": self.serial,
                "firmware_version": "5.16.0.1", "usb_type_descriptor": self.usb}[what]

    def first_depth_sensor(self) -> Any:
        return types.SimpleNamespace(get_depth_scale=lambda: self.depth_scale)


def standin(devices: list[StandInDevice]) -> types.ModuleType:
    """A module with pyrealsense2's names, over ``devices`` (an empty list: no camera connected)."""
    rs = types.ModuleType("pyrealsense2")
    rs.stream = types.SimpleNamespace(depth="depth", color="color")
    rs.format = types.SimpleNamespace(z16="z16", rgb8="rgb8", bgr8="bgr8")
    rs.camera_info = types.SimpleNamespace(name="name", serial_number="serial_number",
                                           firmware_version="firmware_version",
                                           usb_type_descriptor="usb_type_descriptor")
    rs.timestamp_domain = types.SimpleNamespace(hardware_clock="hardware_clock", system_time="system_time",
                                                global_time="global_time")
    rs.log = []

    class context:  # noqa: N801 - the SDK's names
        def query_devices(self) -> list[StandInDevice]:
            return list(devices)

    class config:  # noqa: N801
        def __init__(self) -> None:
            self.serial, self.streams = None, []

        def enable_device(self, serial: str) -> None:
            self.serial = serial

        def enable_stream(self, stream: str, width: int, height: int, fmt: str, fps: int) -> None:
            self.streams.append((stream, width, height, fmt, fps))

    class pipeline:  # noqa: N801
        def __init__(self) -> None:
            self.device: StandInDevice | None = None

        def start(self, cfg: config) -> Any:
            if not devices:
                raise RuntimeError("No device connected")
            dev = next((d for d in devices if d.serial == cfg.serial), None) if cfg.serial else devices[0]
            if dev is None:
                raise RuntimeError("Couldn't resolve requests")
            for stream, w, h, _, _ in cfg.streams:
                intr = dev.depth_intr if stream == "depth" else dev.color_intr
                if (w, h) != (intr.width, intr.height):
                    raise RuntimeError("Couldn't resolve requests")
            rs.log.append(("start", cfg.serial, list(cfg.streams)))
            self.device = dev
            return types.SimpleNamespace(get_device=lambda: dev)

        def wait_for_frames(self, timeout_ms: int = 5000) -> Frameset:
            assert self.device is not None, "wait_for_frames before start"
            if not self.device.streams_anything:
                raise RuntimeError(f"Frame didn't arrive within {timeout_ms}")
            time.sleep(0.002)
            return Frameset(self.device, aligned=False)

        def stop(self) -> None:
            rs.log.append(("stop",))
            self.device = None

    class align:  # noqa: N801
        def __init__(self, to: str) -> None:
            assert to == "color"

        def process(self, frames: Frameset) -> Frameset:
            return Frameset(frames.device, aligned=True)

    rs.context, rs.config, rs.pipeline, rs.align = context, config, pipeline, align
    return rs


def options(**kw: Any) -> RealSenseConfig:
    return options_of(RealSenseConfig, (W, H), **kw)


@pytest.fixture
def sdk(monkeypatch):
    """Installs a stand-in pyrealsense2 with one camera looking down; returns (module, device)."""
    dev = StandInDevice(Scene(DOWN))
    rs = standin([dev])
    monkeypatch.setitem(sys.modules, "pyrealsense2", rs)
    return rs, dev


def camera(opts: RealSenseConfig, *, workspace: Any = None, clock: Any = None) -> RealSenseCamera:
    return camera_of(build, opts, workspace=workspace, clock=clock)


# --- frames ------------------------------------------------------------------------------------------------
def test_the_frame_holds_depth_in_metres_at_the_device_scale_with_the_stream_intrinsics(sdk) -> None:
    rs, dev = sdk
    with camera(options(align_depth=False)) as cam:
        assert cam.depth_scale == SCALE
        frame = cam.capture()
    assert rs.log[0] == ("start", dev.serial, [("depth", W, H, "z16", 30), ("color", W, H, "rgb8", 30)])
    assert rs.log[-1] == ("stop",)
    assert frame.depth.dtype == np.float32 and frame.depth.shape == (H, W)
    assert frame.rgb.dtype == np.uint8 and frame.rgb.shape == (H, W, 3) and frame.rgb[0, 0, 1] == 200
    k = dev.depth_intr
    np.testing.assert_allclose(frame.intrinsics, [[k.fx, 0, k.ppx], [0, k.fy, k.ppy], [0, 0, 1]])
    truth = dev.scene.render(k)
    finite = np.isfinite(frame.depth)
    assert np.abs(frame.depth[finite] - truth[finite]).max() <= SCALE / 2 + 1e-6
    assert abs(float(frame.depth[H - 1, W - 1]) - (DOWN_XYZ[2] - TABLE)) < 1e-3  # a floor pixel: 0.58 m
    assert float(np.nanmin(frame.depth)) == pytest.approx(DOWN_XYZ[2] - TABLE - 0.04, abs=1e-3)  # the box top
    assert np.isnan(frame.depth[dev.holes]).all() and finite.sum() == W * H - 6  # z16 = 0: no measurement
    np.testing.assert_allclose(frame.camera_to_world, DOWN, atol=1e-12)


def test_aligned_depth_takes_the_colour_streams_intrinsics(sdk) -> None:
    _, dev = sdk
    with camera(options()) as cam:
        frame = cam.capture()
    k = dev.color_intr
    np.testing.assert_allclose(frame.intrinsics, [[k.fx, 0, k.ppx], [0, k.fy, k.ppy], [0, 0, 1]])
    finite = np.isfinite(frame.depth)
    assert np.abs(frame.depth - dev.scene.render(k))[finite].max() <= SCALE / 2 + 1e-6


def test_a_configured_depth_scale_replaces_the_devices(sdk) -> None:
    _, dev = sdk
    with camera(options(depth_scale=2 * SCALE)) as cam:
        frame = cam.capture()
    assert cam.depth_scale == 2 * SCALE
    floor = dev.scene.render(dev.color_intr)[H - 1, W - 1]
    assert float(frame.depth[H - 1, W - 1]) == pytest.approx(2 * floor, abs=1e-3)


def test_xyz_rpy_is_the_fixed_axis_roll_pitch_yaw_pose_and_equals_the_4x4() -> None:
    np.testing.assert_allclose(options().pose(), DOWN, atol=1e-12)
    np.testing.assert_array_equal(options(camera_to_base=DOWN.tolist()).pose(), DOWN)
    # pitch then yaw: rotate about the base's y, then about its z
    pose = options(xyz=[0.0, 0.0, 0.0], rpy=[0.0, math.pi / 2, math.pi / 2]).pose()
    np.testing.assert_allclose(pose[:3, :3] @ [0, 0, 1], [0, 1, 0], atol=1e-12)  # optical z: +x, then +y


def test_a_known_pixel_maps_to_the_expected_base_point(sdk) -> None:
    _, dev = sdk
    with camera(options(align_depth=False)) as cam:
        frame = cam.capture()
    assert_known_floor_pixel(frame, dev.depth_intr, 2 * SCALE)


def test_the_head_views_box_corner_lands_where_it_is(monkeypatch) -> None:
    scene = Scene(HEAD, box_yaw=0.0)
    dev = StandInDevice(scene)
    monkeypatch.setitem(sys.modules, "pyrealsense2", standin([dev]))
    with camera(options(camera_to_base=HEAD.tolist(), align_depth=False)) as cam:
        assert_head_view_corner(cam.capture(), scene, dev.depth_intr)


def test_the_vision_initial_grasp_finds_the_synthetic_box() -> None:
    scene = Scene(DOWN)
    dev = StandInDevice(scene)
    rs = standin([dev])
    with RealSenseCamera(options(), rs) as cam:
        down = cam.capture()
    dev.scene = Scene(HEAD)
    with RealSenseCamera(options(camera_to_base=HEAD.tolist()), rs) as cam:
        head = cam.capture()
    assert_vision_finds_box(down, head, scene)


def test_timestamps_are_the_robot_clock_less_the_frames_age_when_on_the_host_clock(sdk) -> None:
    _, dev = sdk
    with camera(options(), clock=FixedClock()) as cam:
        assert cam.capture().t == pytest.approx(100.0 - dev.age_s, abs=0.02)
        assert cam.last_frame_number == dev.frames and cam.last_timestamp_ms > 0
        dev.domain = "hardware_clock"  # the camera's own counter: not on the host's clock
        assert cam.capture().t == 100.0
        dev.domain, dev.age_s = "system_time", -5.0  # a stamp in the future is not believed
        assert cam.capture().t == 100.0


def test_capture_needs_connect(sdk) -> None:
    with pytest.raises(NotConnected):
        camera(options()).capture()


# --- the errors: one line each -------------------------------------------------------------------------------
def test_a_missing_package_is_one_line_naming_the_extra(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)  # import raises ImportError
    with pytest.raises(DeviceConnectionError) as e:
        camera(options())
    assert str(e.value) == f"camera.type realsense needs pyrealsense2, which is not installed: {INSTALL}"
    assert "gws[realsense]" in INSTALL


def test_an_absent_camera_and_a_wrong_serial(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "pyrealsense2", standin([]))
    with pytest.raises(DeviceConnectionError, match="the first RealSense: no RealSense camera is connected"):
        camera(options()).connect()
    monkeypatch.setitem(sys.modules, "pyrealsense2", standin([StandInDevice(Scene(DOWN), serial="A1")]))
    with pytest.raises(DeviceConnectionError, match="RealSense B2: no camera with this serial number; connected: A1"):
        camera(options(serial="B2")).connect()


def test_a_mode_the_camera_refuses_names_it(sdk) -> None:
    with pytest.raises(DeviceConnectionError, match=r"cannot start depth z16 and colour rgb8 at 640x480 30 fps: "
                                                    "Couldn't resolve requests"):
        camera(options(width=640, height=480)).connect()


def test_no_frames_and_frames_without_depth_are_timeouts(sdk) -> None:
    _, dev = sdk
    cam = camera(options(timeout_s=0.1))
    cam.connect()
    dev.streams_anything = False
    with pytest.raises(DeviceTimeout, match=r"no frame within 0.1 s .*Frame didn't arrive within \d+\): expected "
                                            "a 160x120 depth stream at 30 fps"):
        cam.capture()
    dev.streams_anything, dev.streams_depth = True, False
    t0 = time.monotonic()
    with pytest.raises(DeviceTimeout, match="frames but no depth frame within 0.1 s"):
        cam.capture()
    assert 0.09 < time.monotonic() - t0 < 1.0
    dev.streams_depth, dev.streams_color = True, False
    with pytest.raises(DeviceTimeout, match="depth but no colour frame within 0.1 s"):
        cam.capture()
    cam.disconnect()
    with camera(options(timeout_s=0.1, color=False, align_depth=False)) as cam:  # no colour asked for: black
        frame = cam.capture()
    assert not frame.rgb.any() and frame.rgb.shape == (H, W, 3) and np.isfinite(frame.depth).any()


# --- options --------------------------------------------------------------------------------------------------
def _load(tmp_path: Path, camera_section: dict[str, Any]) -> Any:
    return load_camera(tmp_path, {"type": "realsense", **camera_section})


@pytest.mark.parametrize(("section", "words"), [
    ({}, "camera.type = 'realsense' has no camera pose: expected the camera's pose in the base frame: xyz"),
    ({"xyz": [0.7, 0.0, 1.3]}, "camera.xyz = [0.7, 0.0, 1.3] is given without rpy: expected"),
    ({**GOOD, "camera_to_base": DOWN.tolist()},
     "camera.xyz = [0.7, 0.02, 1.3] is given with camera_to_base: expected either"),
    ({"camera_to_base": (2 * DOWN).tolist()}, "is not allowed: expected a rigid transform"),
    ({"camera_to_base": DOWN[:3].tolist()}, "camera.camera_to_base = [[0.0, -1.0, 0.0, 0.7], "),
    ({**GOOD, "xyz": [0.7, 1.3]}, "camera.xyz = [0.7, 1.3] has the wrong shape: expected a list of 3 numbers"),
    ({**GOOD, "fps": 0}, "camera.fps = 0 is out of range: expected an integer in [1, 300]"),
    ({**GOOD, "color": False}, "camera.color = False is not allowed with align_depth true: expected true, or"),
    ({**GOOD, "timeout": 5}, "camera.timeout = 5 is an unknown key"),
    ({**GOOD, "serial": 123}, "camera.serial = 123 has the wrong type: expected a string"),
])
def test_bad_options_are_refused_in_one_line_naming_file_and_key(tmp_path: Path, section: dict, words: str) -> None:
    with pytest.raises(ConfigError) as e:
        _load(tmp_path, section)
    text = str(e.value)
    assert "\n" not in text and text.startswith(str(tmp_path / "camera.yaml")) and words in text


def test_good_options_load_and_name_the_realsense_builder(tmp_path: Path) -> None:
    cfg = _load(tmp_path, {**GOOD, "serial": "123622270001", "fps": 15, "align_depth": False})
    assert isinstance(cfg.camera, RealSenseConfig) and cfg.camera.fps == 15 and cfg.camera.serial == "123622270001"
    assert builder_of(cfg.camera) is build
    np.testing.assert_allclose(cfg.camera.pose(), DOWN, atol=1e-12)
    assert _load(tmp_path, {"camera_to_base": DOWN.tolist()}).camera.pose()[2, 3] == DOWN_XYZ[2]


# --- gws-check ------------------------------------------------------------------------------------------------
def _check(tmp_path: Path, capsys, section: dict[str, Any], *args: str) -> tuple[int, str, list[str]]:
    return run_check(tmp_path, capsys, {"type": "realsense", "width": W, "height": H, **section}, *args)


def test_check_passes_with_the_camera_streaming_depth_onto_the_box_floor(sdk, tmp_path: Path, capsys) -> None:
    code, out, err = _check(tmp_path, capsys, GOOD)
    assert (code, err) == (0, [])
    assert "camera (realsense, the first RealSense)" in out
    assert "device: Intel RealSense D435 (stand-in), serial 123622270001, firmware 5.16.0.1, USB 3.2" in out
    assert f"depth z16 {W}x{H} at 30 fps, scale 0.00025 m, colour rgb8, depth aligned to it" in out
    assert "ok  box floor (workspace.table_height 0.72 m):" in out and "(+0.000 m)" in out
    assert "all checks passed (1 device)" in out


def test_check_fails_in_one_line_when_the_transform_misses_the_floor(sdk, tmp_path: Path, capsys) -> None:
    code, _, err = _check(tmp_path, capsys, {**GOOD, "xyz": [0.70, 0.02, 1.36]})  # 6 cm too high
    assert code == 1 and len(err) == 1
    assert err[0].startswith("gws-check: camera (realsense, the first RealSense): box floor (workspace.table_height")
    assert "(+0.060 m): expected within 0.03 m with the box empty" in err[0]
    code, _, err = _check(tmp_path, capsys, {**GOOD, "xyz": [2.0, 0.02, 1.30]})  # looking beside the box
    assert code == 1 and len(err) == 1 and "no depth pixel falls inside the box at (0.7, 0)" in err[0]


def test_check_fails_in_one_line_without_a_camera(monkeypatch, tmp_path: Path, capsys) -> None:
    monkeypatch.setitem(sys.modules, "pyrealsense2", standin([]))
    code, _, err = _check(tmp_path, capsys, GOOD)
    assert code == 1 and err == ["gws-check: camera (realsense, the first RealSense): no RealSense camera is "
                                 "connected (expected one on a USB 3 port: rs-enumerate-devices lists what "
                                 "librealsense sees)"]


def test_check_fails_in_one_line_when_no_depth_streams(sdk, tmp_path: Path, capsys) -> None:
    _, dev = sdk
    dev.streams_depth = False
    code, _, err = _check(tmp_path, capsys, {**GOOD, "timeout_s": 0.1, "serial": dev.serial})
    assert code == 1 and err == [f"gws-check: camera (realsense, RealSense {dev.serial}): depth stream: "
                                 "frames but no depth frame within 0.1 s (camera.timeout_s): "
                                 f"expected a {W}x{H} depth stream at 30 fps"]
    dev.streams_depth, dev.holes = True, (slice(None), slice(None))  # every pixel 0
    code, _, err = _check(tmp_path, capsys, GOOD)
    assert code == 1 and len(err) == 1 and "depth: a frame with no valid depth (every pixel 0)" in err[0]


def test_check_fails_in_one_line_without_the_package(monkeypatch, tmp_path: Path, capsys) -> None:
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)
    code, _, err = _check(tmp_path, capsys, GOOD)
    assert code == 1 and err == ["gws-check: camera (realsense): camera.type realsense needs pyrealsense2, which is "
                                 f"not installed: {INSTALL}"]


def test_check_refuses_bad_options_in_one_line(sdk, tmp_path: Path, capsys) -> None:
    code, _, err = _check(tmp_path, capsys, {"xyz": [0.7, 0.0, 1.3]})
    assert code == 2 and len(err) == 1 and "camera.xyz = [0.7, 0.0, 1.3] is given without rpy" in err[0]


def test_check_skips_camera_none(tmp_path: Path, capsys) -> None:
    path = tmp_path / "none.yaml"
    path.write_text(yaml.safe_dump({"camera": {"type": "none"}}))
    assert check_main(["--config", str(path), "--only", "camera"]) == 2  # nothing else to check
    out = capsys.readouterr()
    assert "camera: none: skipped" in out.out and "nothing to check" in out.err


def test_the_driver_imports_nothing_of_the_simulator_and_no_sdk_until_built() -> None:
    assert_imports_lazily("gws.hal.realsense.device", "pyrealsense2")


def test_the_real_sdk_without_a_camera_is_the_absent_camera_line() -> None:
    """Where pyrealsense2 is installed (the extra): the real module, with no camera on this machine."""
    rs = pytest.importorskip("pyrealsense2")
    if len(list(rs.context().query_devices())):
        pytest.skip("a RealSense camera is connected")
    cam = RealSenseCamera(options(), rs)
    with pytest.raises(DeviceConnectionError, match="the first RealSense: no RealSense camera is connected"):
        cam.connect()
