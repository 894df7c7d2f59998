"""The synthetic world the real cameras' tests (test_realsense.py, test_openni2.py) stream: the box floor (the
table plane) and a box lying on it, ray-cast in numpy through a pinhole camera at a known pose; the poses the
tests look from; and the checks that a frame of it lands where the scene is (the box corner back-projected,
the vision planner's centroid)."""

from __future__ import annotations

import math
import subprocess
import sys
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from gws.app.check import main as check_main
from gws.app.config import load_config
from gws.hal.builders import BuildContext, WallClock
from gws.hal.types import CameraFrame
from gws.planners.vision import VisionInitialOptions, build_vision_initial, segment_object

TABLE = 0.72
"""config.yaml's workspace.table_height (the box floor)."""


@dataclass
class Intrinsics:
    width: int
    height: int
    fx: float
    fy: float
    ppx: float
    ppy: float


@dataclass
class Scene:
    """The world the stand-in's camera sees: the table plane and a box (centre x, y; size; yaw) on it."""

    camera_to_base: np.ndarray
    box_xy: tuple[float, float] = (0.72, 0.04)
    box_size: tuple[float, float, float] = (0.12, 0.05, 0.04)
    box_yaw: float = 0.4

    def render(self, k: Intrinsics) -> np.ndarray:
        """Depth along the optical axis (m) per pixel: the nearest hit of the table plane or the box."""
        uu, vv = np.meshgrid(np.arange(k.width, dtype=np.float64), np.arange(k.height, dtype=np.float64))
        d_cam = np.stack([(uu - k.ppx) / k.fx, (vv - k.ppy) / k.fy, np.ones_like(uu)], axis=-1)  # z = 1
        r, t = self.camera_to_base[:3, :3], self.camera_to_base[:3, 3]
        d = d_cam @ r.T
        with np.errstate(divide="ignore", invalid="ignore"):
            s_floor = np.where(d[..., 2] < 0, (TABLE - t[2]) / d[..., 2], np.inf)
            c, sn = math.cos(-self.box_yaw), math.sin(-self.box_yaw)
            rot = np.array([[c, -sn, 0], [sn, c, 0], [0, 0, 1]])  # base -> box frame
            o = rot @ (t - np.array([*self.box_xy, TABLE]))
            db = d @ rot.T
            half = np.array([self.box_size[0] / 2, self.box_size[1] / 2, self.box_size[2]])
            lo = np.array([-half[0], -half[1], 0.0])
            t1, t2 = (lo - o) / db, (half - o) / db
            near = np.nanmax(np.minimum(t1, t2), axis=-1)
            far = np.nanmin(np.maximum(t1, t2), axis=-1)
            s_box = np.where((near <= far) & (near > 0), near, np.inf)
        return np.minimum(s_floor, s_box)  # d_cam's z is 1: the ray parameter is the depth

    def quantized(self, k: Intrinsics, scale: float) -> np.ndarray:
        """:meth:`render` in uint16 depth units of ``scale`` m; no hit is 0 (no measurement)."""
        depth = self.render(k)
        return np.where(np.isfinite(depth), np.round(depth / scale), 0).astype(np.uint16)


# --- the poses ----------------------------------------------------------------------------------------------
DOWN_XYZ = (0.70, 0.02, 1.30)
DOWN_RPY = (math.pi, 0.0, -math.pi / 2)
"""Looking straight down from 0.58 m above the floor: optical x = base -y, y = base -x, z = base -z."""
DOWN = np.array([[0.0, -1.0, 0.0, DOWN_XYZ[0]], [-1.0, 0.0, 0.0, DOWN_XYZ[1]], [0.0, 0.0, -1.0, DOWN_XYZ[2]],
                 [0.0, 0.0, 0.0, 1.0]])


def look_at(eye: tuple[float, float, float], target: tuple[float, float, float]) -> np.ndarray:
    """The optical frame (x right, y down, z forward) at ``eye`` looking at ``target``, world z up in the image."""
    z = np.subtract(target, eye) / np.linalg.norm(np.subtract(target, eye))
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    out = np.eye(4)
    out[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    out[:3, 3] = eye
    return out


HEAD = look_at((0.15, 0.0, 1.45), (0.70, 0.0, 0.72))
"""The Fetch head's view of the box (the simulated camera's eye and target)."""


GOOD = {"xyz": list(DOWN_XYZ), "rpy": list(DOWN_RPY)}
"""The pose keys of the view from :data:`DOWN`."""


class FixedClock:
    def now(self) -> float:
        return 100.0

    def sleep(self, dt: float) -> None:
        pass


# --- the cameras' harness ---------------------------------------------------------------------------------
def options_of(cls: type, size: tuple[int, int], **kw: Any) -> Any:
    """A camera's options (``cls``) of ``size`` (width, height) unless ``kw`` has one, looking from :data:`DOWN`
    unless ``camera_to_base`` is given."""
    base: dict[str, Any] = {"width": size[0], "height": size[1]}
    if "camera_to_base" not in kw:
        base |= GOOD
    return cls(**(base | kw))


def camera_of(build: Any, opts: Any, *, workspace: Any = None, clock: Any = None) -> Any:
    """The camera that ``build`` (the backend's builder) makes of ``opts``."""
    cfg = types.SimpleNamespace(workspace=workspace)
    return build(opts, BuildContext(config=cfg, clock=clock or WallClock(), rng=np.random.default_rng(0)))


def load_camera(tmp_path: Path, section: dict[str, Any]) -> Any:
    """The configuration of a file whose ``camera:`` section is ``section``."""
    path = tmp_path / "camera.yaml"
    path.write_text(yaml.safe_dump({"camera": section}))
    return load_config([str(path)])


def run_check(tmp_path: Path, capsys: Any, section: dict[str, Any], *args: str) -> tuple[int, str, list[str]]:
    """``gws-check --only camera`` on a file whose ``camera:`` section is ``section``: (exit status, stdout, the
    lines of stderr)."""
    path = tmp_path / "camera.yaml"
    path.write_text(yaml.safe_dump({"camera": section}))
    code = check_main(["--config", str(path), "--only", "camera", *args])
    out = capsys.readouterr()
    return code, out.out, out.err.strip().splitlines()


def assert_imports_lazily(module: str, sdk: str) -> None:
    """Importing the driver ``module`` loads nothing of the simulator, no ``sdk`` and no scipy."""
    code = (f"import sys, {module}; "
            f"bad = [m for m in ('pybullet', 'gws.sim_backend.world', '{sdk}', 'scipy') if m in sys.modules]; "
            "print(bad); sys.exit(1 if bad else 0)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr


# --- the checks ---------------------------------------------------------------------------------------------
def assert_known_floor_pixel(frame: CameraFrame, k: Intrinsics, tol: float) -> None:
    """A floor pixel of the view from :data:`DOWN` back-projects to where it is: optical (x, y, z) -> base
    (x0 - y, y0 - x, z0 - z)."""
    u, v = 150, 110
    z = DOWN_XYZ[2] - TABLE
    expected = [DOWN_XYZ[0] - (v - k.ppy) / k.fy * z, DOWN_XYZ[1] - (u - k.ppx) / k.fx * z, TABLE]
    np.testing.assert_allclose(frame.points()[v, u], expected, atol=tol)


def assert_head_view_corner(frame: CameraFrame, scene: Scene, k: Intrinsics) -> None:
    """An oblique view from :data:`HEAD`: the box's top corner nearest the camera, projected to its pixel and
    back-projected with the frame's depth, comes back within the pixel's footprint."""
    x0, y0 = scene.box_xy
    top = np.array([x0 - scene.box_size[0] / 2 + 0.005, y0, TABLE + scene.box_size[2]])  # 5 mm in from the edge
    p = np.linalg.inv(HEAD) @ [*top, 1.0]
    u, v = int(round(k.fx * p[0] / p[2] + k.ppx)), int(round(k.fy * p[1] / p[2] + k.ppy))
    assert float(frame.depth[v, u]) == pytest.approx(p[2], abs=0.01)
    assert np.linalg.norm(frame.points()[v, u] - top) < 0.01  # a pixel here is ~6 mm wide
    assert frame.points()[v, u][2] == pytest.approx(top[2], abs=2e-3)  # on the top face


def assert_vision_finds_box(down: CameraFrame, head: CameraFrame, scene: Scene) -> None:
    """The vision initial grasp, from the frame looking down, finds the box's centroid, axis, height and width,
    and aims the grasp at it; from the head's oblique view the visible side faces pull the centroid towards the
    camera a little."""
    cfg = load_config([])
    ws = cfg.workspace
    assert ws.table_height == TABLE
    view = segment_object(down, ws.table_height, tuple(ws.center), tuple(ws.size))
    assert view is not None
    assert math.dist(view.centroid, scene.box_xy) < 0.003
    diff = (view.axis - scene.box_yaw) % math.pi
    assert min(diff, math.pi - diff) < 0.05
    assert view.height == pytest.approx(scene.box_size[2], abs=0.003)
    assert view.minor == pytest.approx(scene.box_size[1], abs=0.01)
    policy = build_vision_initial(VisionInitialOptions(xy_sigma=0.0, theta_sigma=0.0, z_sigma=0.0), cfg)
    pose, _ = policy.from_frame(down, rng=np.random.default_rng(0))
    assert math.dist((pose.x, pose.y), scene.box_xy) < 0.003
    view = segment_object(head, ws.table_height, tuple(ws.center), tuple(ws.size))
    assert view is not None and math.dist(view.centroid, scene.box_xy) < 0.015
