"""Kinematics of the Fetch arm with the 3F gripper: forward kinematics, Jacobian, IK.

The joint table (docs/hardware.md#kinematic-table) and the tool frame's numbers are the robot description's
(:mod:`gws.description.fetch`); this module is the math on them.

Frames: ``base_link`` stands on the floor (z = 0) at ``base_xy`` in the world with yaw ``base_yaw``. The
torso is prismatic along z; the seven arm joints follow (``ARM_JOINTS``). The 3F is mounted on
``wrist_roll_link``, its palm facing along that link's +x; the *tool frame* is the centre of the palm's
underside, ``tool_length`` along +x of ``wrist_roll_link``, with the orientation of ``wrist_roll_link``.
A top-down grasp (:class:`~gws.hal.types.GraspPose` x, y, z, theta) is the tool frame at (x, y, z) with
the tool's x axis pointing down and its z axis (the palm's x axis) at yaw theta: ``R = Rz(theta) Ry(pi/2)``.

IK is damped least squares on position and orientation with a null-space pull towards a preferred
posture, joint limits enforced by clipping, and random restarts; it returns ``None`` rather than an
approximate answer.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gws.description.fetch import ARM, TOOL_LENGTH, TORSO
from gws.hal.types import GraspPose, wrap_angle

DOWN = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
"""``Ry(pi/2)``: the tool frame of a top-down grasp at yaw 0 (tool x down, tool z = world x)."""


def rot(axis: int, angle: float) -> np.ndarray:
    """Rotation matrix about the x (0), y (1) or z (2) axis."""
    c, s = math.cos(angle), math.sin(angle)
    if axis == 0:
        return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    if axis == 1:
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def top_down(theta: float) -> np.ndarray:
    """The tool orientation of a top-down grasp at yaw ``theta``: ``Rz(theta) Ry(pi/2)``."""
    return rot(2, theta) @ DOWN


def rotation_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """The rotation vector (world frame) that turns ``current`` into ``target``: log(target current^T)."""
    r = target @ current.T
    cos_a = max(-1.0, min(1.0, (r[0, 0] + r[1, 1] + r[2, 2] - 1.0) / 2.0))
    angle = math.acos(cos_a)
    v = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if angle < 1e-7:
        return 0.5 * v
    if math.pi - angle < 1e-4:  # near pi the skew part vanishes: the axis from the diagonal
        axis = np.sqrt(np.maximum((np.diag(r) + 1.0) / 2.0, 0.0))
        k = int(np.argmax(axis))
        for i in range(3):  # signs relative to the largest component
            if i != k:
                axis[i] = math.copysign(axis[i], r[k, i] + r[i, k])
        return angle * axis / np.linalg.norm(axis)
    return angle / (2.0 * math.sin(angle)) * v


class FetchKinematics:
    """Forward and inverse kinematics of the arm for a fixed torso height and base pose.

    ``q`` is always the seven arm joints in :data:`ARM_JOINTS` order (radians); the torso is fixed at
    ``torso_height`` (m, within its limits) while the arm moves, as on the robot where ``arm_controller``
    does not drive the torso."""

    def __init__(self, torso_height: float, base_xy: tuple[float, float] = (0.0, 0.0), base_yaw: float = 0.0,
                 tool_length: float = TOOL_LENGTH) -> None:
        if not TORSO.lower <= torso_height <= TORSO.upper:
            raise ValueError(f"torso height {torso_height} is outside [{TORSO.lower}, {TORSO.upper}] m")
        self.torso_height = float(torso_height)
        self.base_xy = (float(base_xy[0]), float(base_xy[1]))
        self.base_yaw = float(base_yaw)
        self.tool_length = float(tool_length)
        self.lower = np.array([j.lower for j in ARM])
        self.upper = np.array([j.upper for j in ARM])
        self.max_velocity = np.array([j.max_velocity for j in ARM])
        self.max_acceleration = np.array([j.max_acceleration for j in ARM])
        self._continuous = np.array([j.kind == "continuous" for j in ARM])
        self._origins = [j.origin for j in ARM]
        self._axes = [j.axis for j in ARM]
        # the shoulder_pan joint frame in the world: base pose, torso origin, torso lift, pan origin
        r0 = rot(2, self.base_yaw)
        p0 = np.array([*self.base_xy, 0.0]) + r0 @ (np.array(TORSO.origin) + np.array([0.0, 0.0, torso_height]))
        self._root = (r0, p0)

    # --- forward kinematics ----------------------------------------------------------------------------

    @classmethod
    def of(cls, options: Any) -> FetchKinematics:
        """The kinematics of a Fetch arm's options (:class:`~gws.hal.fetch.options.FetchArmOptions`): its torso
        height and where its base stands."""
        return cls(options.torso_height, (options.base_position[0], options.base_position[1]), options.base_yaw)
    def frames(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """World positions (7, 3) and unit axes (7, 3) of the joints, and the tool position and rotation.

        Written with plain floats on the columns of the rotation: every origin lies in the parent's x-z
        plane and every axis is a coordinate axis, so a step is a handful of products (numpy on 3 x 3
        matrices costs ten times more here)."""
        r0, p0 = self._root
        cx, cy, cz = list(r0[:, 0]), list(r0[:, 1]), list(r0[:, 2])
        px, py, pz = float(p0[0]), float(p0[1]), float(p0[2])
        positions, axes = [], []
        cos, sin = math.cos, math.sin
        for (ox, _, oz), axis, qi in zip(self._origins, self._axes, q, strict=True):
            px += cx[0] * ox + cz[0] * oz
            py += cx[1] * ox + cz[1] * oz
            pz += cx[2] * ox + cz[2] * oz
            positions.append((px, py, pz))
            c, s = cos(qi), sin(qi)
            if axis == 0:
                axes.append(tuple(cx))
                cy, cz = ([c * a + s * b for a, b in zip(cy, cz, strict=True)],
                          [c * b - s * a for a, b in zip(cy, cz, strict=True)])
            elif axis == 1:
                axes.append(tuple(cy))
                cx, cz = ([c * a - s * b for a, b in zip(cx, cz, strict=True)],
                          [s * a + c * b for a, b in zip(cx, cz, strict=True)])
            else:
                axes.append(tuple(cz))
                cx, cy = ([c * a + s * b for a, b in zip(cx, cy, strict=True)],
                          [c * b - s * a for a, b in zip(cx, cy, strict=True)])
        t = self.tool_length
        tool_p = np.array([px + t * cx[0], py + t * cx[1], pz + t * cx[2]])
        return np.array(positions), np.array(axes), tool_p, np.array([cx, cy, cz]).T

    def tool(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), rotation (3, 3)) of the tool frame in the world."""
        _, _, p, r = self.frames(q)
        return p, r

    def wrist(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(position, rotation) of ``wrist_roll_link`` in the world."""
        p, r = self.tool(q)
        return p - self.tool_length * r[:, 0], r

    def grasp_pose(self, q: np.ndarray) -> GraspPose:
        """The tool frame read as a top-down grasp: position and the yaw of the tool's z axis (exact only
        when the tool points down)."""
        p, r = self.tool(q)
        return GraspPose(float(p[0]), float(p[1]), float(p[2]), math.atan2(r[1, 2], r[0, 2]))

    def jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The 6 x 7 geometric Jacobian of the tool (rows: linear, angular velocity in the world), and the
        tool position and rotation."""
        positions, axes, tp, r = self.frames(q)
        jac = np.empty((6, 7))
        jac[:3] = np.cross(axes, tp - positions).T
        jac[3:] = axes.T
        return jac, tp, r

    # --- limits --------------------------------------------------------------------------------------
    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        q = np.asarray(q)
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    def clip(self, q: np.ndarray) -> np.ndarray:
        """Continuous joints beyond their bounds turned back by a full turn, then every joint clipped."""
        q = np.array(q, dtype=np.float64)
        turn = 2.0 * math.pi
        q = np.where(self._continuous & (q > self.upper), q - turn, q)
        q = np.where(self._continuous & (q < self.lower), q + turn, q)
        return np.clip(q, self.lower, self.upper)

    # --- inverse kinematics ----------------------------------------------------------------------------
    def ik(self, position: np.ndarray, rotation: np.ndarray, seed: np.ndarray, *,
           rng: np.random.Generator | None = None, restarts: int = 8, max_iter: int = 150,
           tol_position: float = 1e-4, tol_rotation: float = 1e-3) -> np.ndarray | None:
        """Joint angles that put the tool at ``position`` with ``rotation``, or None.

        Tries ``seed`` first, then ``restarts`` random postures drawn from ``rng``; each run is damped least
        squares with a null-space pull towards its own start, so a solution near the seed comes out when one
        exists there."""
        position = np.asarray(position, dtype=np.float64)
        starts = [np.asarray(seed, dtype=np.float64)]
        gen = rng if rng is not None else np.random.default_rng(0)
        starts += [gen.uniform(self.lower, self.upper) for _ in range(restarts)]
        for start in starts:
            q = self._dls(position, rotation, self.clip(start), max_iter, tol_position, tol_rotation)
            if q is not None:
                return q
        return None

    def planar_seed(self, pose: GraspPose) -> np.ndarray:
        """A first guess for a top-down pose: the arm in the plane of the pan (both roll joints at 0),
        elbow up, solved as a two-link arm for the wrist-flex joint above the tool; where that needs the
        shoulder beyond its limit the guess is clipped there (IK then bends the rolls)."""
        r0, p0 = self._root
        up = self.tool_length + ARM[-1].origin[0]  # wrist_flex joint above the tool point
        w = np.array([pose.x, pose.y, pose.z + up])
        local = r0.T @ (w - p0) - np.array(ARM[0].origin)  # in the pan joint's frame at pan 0
        pan = math.atan2(local[1], local[0])
        lift_x = ARM[1].origin[0]
        h = math.hypot(local[0], local[1]) - lift_x
        v = local[2] - ARM[1].origin[2]
        a = ARM[2].origin[0] + ARM[3].origin[0]  # shoulder_lift -> elbow_flex
        b = ARM[4].origin[0] + ARM[5].origin[0]  # elbow_flex -> wrist_flex
        d = min(max(math.hypot(h, v), abs(a - b) + 1e-6), a + b - 1e-6)
        inner = math.acos((a * a + b * b - d * d) / (2 * a * b))
        alpha = math.acos((a * a + d * d - b * b) / (2 * a * d))
        lift = -(math.atan2(v, h) + alpha)  # elbow up: the upper arm above the line to the wrist
        elbow = math.pi - inner
        flex = math.pi / 2 - (lift + elbow)
        roll = wrap_angle(pan + self.base_yaw - pose.theta)  # the tool's z axis turns against the roll
        return self.clip(np.array([pan, lift, 0.0, elbow, 0.0, flex, roll]))

    def _dls(self, pt: np.ndarray, rt: np.ndarray, q: np.ndarray, max_iter: int, tol_p: float,
             tol_r: float) -> np.ndarray | None:
        rest = q.copy()
        damping2 = 1e-4
        eye6, eye7 = np.eye(6), np.eye(7)
        for _ in range(max_iter):
            jac, p, r = self.jacobian(q)
            ep = pt - p
            er = rotation_error(rt, r)
            if np.linalg.norm(ep) < tol_p and np.linalg.norm(er) < tol_r:
                return q
            err = np.concatenate([ep, 0.3 * er])  # 0.3 m per rad: the tool's size
            jw = jac.copy()
            jw[3:] *= 0.3
            # the damped pseudo-inverse jw^T (jw jw^T + d^2 I)^-1, one solve per iteration
            pinv = jw.T @ np.linalg.solve(jw @ jw.T + damping2 * eye6, eye6)
            dq = pinv @ err
            # null space: stay near the start posture (keeps the elbow where it was)
            dq += (eye7 - pinv @ jw) @ (0.1 * (rest - q))
            step = float(np.max(np.abs(dq)))
            if step > 0.4:
                dq *= 0.4 / step
            q = self.clip(q + dq)
        return None

