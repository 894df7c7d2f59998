"""A simulated head-mounted RGB-D camera: pybullet's TinyRenderer (works in DIRECT mode, no GPU).

:class:`SimCamera` implements the :class:`~gws.hal.protocols.Camera` Protocol. ``capture()`` renders from
``camera.eye`` towards ``camera.target`` and returns a :class:`~gws.hal.types.CameraFrame` whose depth
is in metres along the optical axis (z of the OpenCV camera frame), with pinhole intrinsics and the
``camera_to_world`` pose in the OpenCV convention (x right, y down, z forward).

Pixel convention: (u, v) = (column, row), row 0 at the top. The principal point is where the
TinyRenderer really samples, measured against known planes: column u is rendered along the ray of
normalised x = 2u/W - 1 and row v along y = 1 - 2(v + 1)/H, i.e. ``cx = W / 2`` and ``cy = H / 2 - 1``
(not the textbook pixel centres ``(W - 1) / 2``, ``(H - 1) / 2``, which leave a half-pixel bias: 2-4 mm
on the box floor at 160x120). :func:`pixel_to_world` and :func:`world_to_pixel` convert between pixels
and world points with a frame's own intrinsics and pose.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from gws.hal.errors import DeviceConnectionError
from gws.hal.lifecycle import Lifecycle
from gws.hal.protocols import Clock
from gws.hal.types import CameraFrame
from gws.planners.bullet import BulletClient, pybullet
from gws.sim_backend.options import SimCameraConfig

_GL_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])
"""OpenGL camera axes (x right, y up, z backward) to OpenCV axes (x right, y down, z forward)."""


def up_vector(eye: Sequence[float], target: Sequence[float]) -> list[float]:
    """World z as the image's up direction, or world x when the camera looks (almost) straight down/up."""
    forward = np.asarray(target, float) - np.asarray(eye, float)
    norm = np.linalg.norm(forward)
    if norm == 0:
        raise ValueError("camera eye and target coincide")
    return [1.0, 0.0, 0.0] if abs(forward[2] / norm) > 0.999 else [0.0, 0.0, 1.0]


def intrinsics_matrix(width: int, height: int, fov_deg: float) -> np.ndarray:
    """3x3 pinhole intrinsics of a square-pixel TinyRenderer image with vertical field of view ``fov_deg``
    (principal point as the renderer samples it; see the module docstring)."""
    f = 0.5 * height / math.tan(math.radians(fov_deg) / 2.0)
    return np.array([[f, 0.0, width / 2.0], [0.0, f, height / 2.0 - 1.0], [0.0, 0.0, 1.0]])


def depth_buffer_to_metres(buffer: np.ndarray, near: float, far: float) -> np.ndarray:
    """OpenGL depth-buffer values in [0, 1] to metric z along the optical axis (float32).

    Pixels where nothing was drawn (buffer 1.0) come out as ``far``."""
    d = np.asarray(buffer, dtype=np.float64)
    z = far * near / (far - (far - near) * d)
    return z.astype(np.float32)


def pixel_to_world(frame: CameraFrame, u: float, v: float, depth: float | None = None) -> np.ndarray:
    """Back-projects pixel (u, v) (column, row) with ``depth`` (metres along z; default: the frame's depth
    at the nearest pixel) to a world point (3,)."""
    if depth is None:
        h, w = frame.depth.shape
        row, col = int(round(v)), int(round(u))
        if not (0 <= row < h and 0 <= col < w):
            raise ValueError(f"pixel ({u}, {v}) is outside the {w}x{h} image")
        depth = float(frame.depth[row, col])
    k = frame.intrinsics
    x = (u - k[0, 2]) / k[0, 0] * depth
    y = (v - k[1, 2]) / k[1, 1] * depth
    p_cam = np.array([x, y, depth, 1.0])
    return (frame.camera_to_world @ p_cam)[:3]


def depth_to_points(frame: CameraFrame) -> np.ndarray:
    """Every pixel back-projected to the world: float64 array (H, W, 3) (:meth:`CameraFrame.points`)."""
    return frame.points()


def world_to_pixel(frame: CameraFrame, point: Sequence[float]) -> tuple[float, float, float]:
    """Projects a world point to (u, v, z): column, row and depth along the optical axis (metres)."""
    world_to_cam = np.linalg.inv(frame.camera_to_world)
    p = world_to_cam @ np.array([*point, 1.0])
    if p[2] <= 0:
        raise ValueError(f"point {tuple(point)} is behind the camera")
    k = frame.intrinsics
    return (float(k[0, 0] * p[0] / p[2] + k[0, 2]), float(k[1, 1] * p[1] / p[2] + k[1, 2]), float(p[2]))


class SimCamera(Lifecycle):
    """The head camera in a pybullet world: renders RGB-D with the TinyRenderer.

    ``client`` is the world's :class:`BulletClient`; ``camera_cfg`` a
    :class:`SimCameraConfig`; ``clock`` (optional) stamps frames with simulated time,
    else ``time.monotonic()``. Capturing needs ``connect()`` (reads are allowed when connected)."""

    name = "camera"

    def __init__(self, client: BulletClient, camera_cfg: SimCameraConfig, clock: Clock | None = None) -> None:
        super().__init__()
        if camera_cfg.near <= 0 or camera_cfg.far <= camera_cfg.near:
            raise ValueError(f"camera near {camera_cfg.near} / far {camera_cfg.far}: need 0 < near < far")
        self._client = client
        self._cfg = camera_cfg
        self._clock = clock
        eye, target = list(camera_cfg.eye), list(camera_cfg.target)
        self._view = client.computeViewMatrix(eye, target, up_vector(eye, target))
        self._proj = client.computeProjectionMatrixFOV(
            fov=camera_cfg.fov_deg, aspect=camera_cfg.width / camera_cfg.height,
            nearVal=camera_cfg.near, farVal=camera_cfg.far)
        view = np.asarray(self._view, dtype=np.float64).reshape(4, 4).T  # column-major -> world->GL camera
        self._camera_to_world = np.linalg.inv(view) @ _GL_TO_CV
        self._intrinsics = intrinsics_matrix(camera_cfg.width, camera_cfg.height, camera_cfg.fov_deg)

    @property
    def config(self) -> SimCameraConfig:
        return self._cfg

    @property
    def intrinsics(self) -> np.ndarray:
        """3x3 pinhole intrinsics (a copy)."""
        return self._intrinsics.copy()

    @property
    def camera_to_world(self) -> np.ndarray:
        """4x4 pose of the OpenCV camera frame in the world (a copy)."""
        return self._camera_to_world.copy()

    def _on_connect(self) -> None:
        try:
            connected = self._client.getConnectionInfo()["isConnected"]
        except pybullet.error as e:
            raise DeviceConnectionError(f"pybullet client unusable: {e}", device=self.name) from e
        if not connected:
            raise DeviceConnectionError("pybullet client is not connected", device=self.name)

    def capture(self) -> CameraFrame:
        """Renders one RGB-D frame (TinyRenderer, shadows off)."""
        self.require_connected()
        w, h = self._cfg.width, self._cfg.height
        try:
            _, _, rgba, depth_buf, _ = self._client.getCameraImage(
                w, h, viewMatrix=self._view, projectionMatrix=self._proj,
                renderer=pybullet.ER_TINY_RENDERER, shadow=0,
                flags=pybullet.ER_NO_SEGMENTATION_MASK)
        except pybullet.error as e:
            raise DeviceConnectionError(f"rendering failed: {e}", device=self.name) from e
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3].copy()
        depth = depth_buffer_to_metres(np.asarray(depth_buf, dtype=np.float64).reshape(h, w),
                                       self._cfg.near, self._cfg.far)
        t = self._clock.now() if self._clock is not None else time.monotonic()
        return CameraFrame(t=t, rgb=rgb, depth=depth, intrinsics=self._intrinsics.copy(),
                           camera_to_world=self._camera_to_world.copy())


# --- options and builder (``camera: {type: sim}``) --------------------------------------------------------
def build_camera(options: SimCameraConfig, ctx: Any) -> SimCamera:
    world = ctx.need_world("camera", options)
    return SimCamera(world.client, options, clock=ctx.clock)
