"""The simulated RGB-D head camera (sim_backend/camera.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient

from gws.app.config import SimCameraConfig
from gws.hal.errors import NotConnected
from gws.hal.protocols import Camera
from gws.sim_backend.camera import (
    SimCamera,
    depth_buffer_to_metres,
    depth_to_points,
    pixel_to_world,
    world_to_pixel,
)
from gws.sim_backend.object_set import load_object_set
from gws.sim_backend.spawn import spawn_object

FLOOR_Z = 0.72


@pytest.fixture()
def client():
    c = BulletClient(connection_mode=pybullet.DIRECT)
    half = [1.0, 1.0, 0.05]
    c.createMultiBody(0, c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half),
                      c.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=[0.4, 0.4, 0.4, 1]),
                      basePosition=[0.7, 0.0, FLOOR_Z - 0.05])
    yield c
    c.disconnect()


def test_camera_conforms_and_needs_connect(client):
    cam = SimCamera(client, SimCameraConfig())
    assert isinstance(cam, Camera) and cam.name == "camera"
    with pytest.raises(NotConnected):
        cam.capture()
    with cam:
        assert cam.is_connected
    assert not cam.is_connected


def test_frame_shapes_types_and_pose(client):
    cfg = SimCameraConfig()
    with SimCamera(client, cfg) as cam:
        frame = cam.capture()
    assert frame.rgb.shape == (cfg.height, cfg.width, 3) and frame.rgb.dtype == np.uint8
    assert frame.depth.shape == (cfg.height, cfg.width) and frame.depth.dtype == np.float32
    assert frame.intrinsics.shape == (3, 3) and frame.camera_to_world.shape == (4, 4)
    r, t = frame.camera_to_world[:3, :3], frame.camera_to_world[:3, 3]
    assert np.allclose(r.T @ r, np.eye(3), atol=1e-6) and np.linalg.det(r) == pytest.approx(1.0, abs=1e-6)
    assert t == pytest.approx(cfg.eye, abs=1e-6)
    forward = np.subtract(cfg.target, cfg.eye) / np.linalg.norm(np.subtract(cfg.target, cfg.eye))
    assert r[:, 2] == pytest.approx(forward, abs=1e-6)       # z forward
    assert r[2, 1] < 0                                        # y down (image rows go down the world)
    assert abs(r[2, 0]) < 1e-6                                # x right, level with the floor
    assert world_to_pixel(frame, cfg.target)[:2] == pytest.approx(
        (frame.intrinsics[0, 2], frame.intrinsics[1, 2]), abs=1e-6)
    # the floor is grey, the empty sky the renderer's background
    assert frame.rgb[-1, cfg.width // 2].std() < 5 and 60 < frame.rgb[-1, cfg.width // 2].mean() < 160


def test_depth_is_metres_along_the_optical_axis(client):
    cfg = SimCameraConfig(eye=[0.7, 0.0, 1.5], target=[0.7, 0.0, FLOOR_Z])
    with SimCamera(client, cfg) as cam:
        frame = cam.capture()
    h, w = frame.depth.shape
    assert float(frame.depth[h // 2, w // 2]) == pytest.approx(1.5 - FLOOR_Z, abs=1e-4)
    assert np.allclose(frame.depth, 1.5 - FLOOR_Z, atol=1e-4)     # z-depth, not ray length, is constant
    assert depth_buffer_to_metres(np.array([0.0, 1.0]), 0.1, 4.0) == pytest.approx([0.1, 4.0])


@pytest.mark.parametrize("size", [(160, 120), (97, 61)])
def test_floor_back_projects_onto_the_floor(client, size):
    """Every floor pixel of the oblique head view back-projects to z = FLOOR_Z (tests the principal point)."""
    cfg = SimCameraConfig(width=size[0], height=size[1], eye=[0.3, 0.35, 1.45])
    with SimCamera(client, cfg) as cam:
        frame = cam.capture()
    floor = frame.depth < cfg.far - 0.01
    assert floor.mean() > 0.5
    z = depth_to_points(frame)[..., 2][floor]
    assert np.abs(z - FLOOR_Z).max() < 1e-3
    # a half-pixel error in the principal point would show as millimetres here
    k = frame.intrinsics.copy()
    k[1, 2] += 0.5
    shifted = dataclasses.replace(frame, intrinsics=k)
    assert np.abs(depth_to_points(shifted)[..., 2][floor] - FLOOR_Z).max() > 2e-3


def test_vertical_wall_back_projects_onto_the_wall(client):
    """A wall seen at an angle across the image fixes the principal point's column."""
    client.createMultiBody(0, client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[0.05, 3, 3]),
                           client.createVisualShape(pybullet.GEOM_BOX, halfExtents=[0.05, 3, 3]),
                           basePosition=[1.25, 0.0, 1.0])
    with SimCamera(client, SimCameraConfig(eye=[0.2, 0.4, 1.0], target=[1.2, -0.3, 1.0])) as cam:
        frame = cam.capture()
    pts = depth_to_points(frame)
    wall = (np.abs(pts[..., 0] - 1.2) < 0.05) & (pts[..., 2] > FLOOR_Z + 0.01)   # not the floor
    assert wall.mean() > 0.3
    assert np.abs(pts[..., 0][wall] - 1.2).max() < 1e-3


def test_top_of_a_box_back_projects_within_mm(client):
    spec = load_object_set("set_b").by_name("wood-box")              # 5 x 6 x 8 cm block
    x, y, yaw = 0.74, 0.05, 0.4
    obj = spawn_object(client, spec, x, y, yaw, FLOOR_Z)
    top = np.array([x, y, FLOOR_Z + obj.height])
    with SimCamera(client, SimCameraConfig(width=320, height=240)) as cam:
        frame = cam.capture()
    u, v, z = world_to_pixel(frame, top)
    depth_here = float(frame.depth[int(round(v)), int(round(u))])
    assert depth_here == pytest.approx(z, abs=0.01)                   # it sees the box top, not the floor
    p = pixel_to_world(frame, u, v, depth=depth_here)
    assert np.linalg.norm(p - top) < 0.004, p - top
    # the nearest pixel itself lies on the top face
    q = pixel_to_world(frame, round(u), round(v))
    assert q[2] == pytest.approx(FLOOR_Z + obj.height, abs=1e-3)
    assert np.linalg.norm(q[:2] - top[:2]) < 0.005
    # and the box shows in the RGB image against the grey floor
    assert not np.allclose(frame.rgb[int(round(v)), int(round(u))], frame.rgb[-1, 0], atol=10)


def test_frames_use_the_clock(client):
    class Clock:
        def now(self) -> float:
            return 12.5

        def sleep(self, dt: float) -> None:
            pass

    with SimCamera(client, SimCameraConfig(), clock=Clock()) as cam:
        assert cam.capture().t == 12.5
