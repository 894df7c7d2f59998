"""The simulated Robotiq 3-Finger gripper: its body loaded from the description's URDF, and the handles
(joint and link indices) the controller and the sensors use.

The dimensions, limits and the URDF text are the robot description's (:mod:`gws.description.hand`).
Self-collision stays off (the fingers interleave when closing on nothing, as A passes between B and C).

The pads carry the compliance of the fingertip sensor they stand for (by default :data:`PAD_STIFFNESS`,
:data:`PAD_DAMPING`, whose reasons are in :mod:`gws.sim_backend.options`; ``gripper.pad_stiffness`` and
``gripper.pad_damping`` change them as another sensor's dome would, :func:`set_pad_dynamics`): Bullet
combines it in series with the touched body's (docs/sim-physics.md#contact-parameters-and-materials), so
what the sensor feels is the dome and the material together.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from gws.description.hand import (
    FINGERS,
    FRICTION_LINK,
    FRICTION_PAD,
    FRICTION_PALM,
    OPEN_POSTURE,
    gripper_urdf_path,
)
from gws.planners.bullet import BulletClient
from gws.sim_backend.options import PAD_DAMPING, PAD_STIFFNESS

__all__ = ["PAD_DAMPING", "PAD_STIFFNESS", "GripperBody", "load_gripper", "set_pad_dynamics"]



@dataclass(frozen=True)
class GripperBody:
    """A loaded gripper: the body id and the joint/link indices the controller and sensors use.

    ``joints[f]`` is (joint1, joint2, joint3) of finger f; ``scissor[f]`` the scissor joint (-1 for A);
    ``pads[f]`` the pad link (also its fixed joint's index); ``finger_links[f]`` every link of finger f
    that can touch (phalanges and pad)."""

    body_id: int
    joints: dict[str, tuple[int, int, int]]
    scissor: dict[str, int]
    pads: dict[str, int]
    finger_links: dict[str, frozenset[int]]
    link_finger: dict[int, int]
    """Link index -> finger index 0..2 (A, B, C) for every finger link; the palm (-1) is absent."""

    @property
    def all_finger_joints(self) -> list[int]:
        return [j for f in FINGERS for j in self.joints[f]]

    @property
    def pad_links(self) -> tuple[int, int, int]:
        return (self.pads["A"], self.pads["B"], self.pads["C"])


def load_gripper(client: BulletClient, position: tuple[float, float, float],
                 orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0),
                 cache_dir: str | Path | None = None) -> GripperBody:
    """Loads the gripper with its palm link origin at ``position`` and sets friction per link and the pads'
    compliance (the OptoForce dome's, :data:`PAD_STIFFNESS` and :data:`PAD_DAMPING`; another sensor's through
    :func:`set_pad_dynamics`).

    The fingers start open (:data:`OPEN_POSTURE`); joint motors are disabled here (velocity motors at
    zero force) so the controller starts from a clean slate."""
    from gws.planners.bullet import pybullet as p

    body = client.loadURDF(str(gripper_urdf_path(cache_dir)), position, orientation,
                           useFixedBase=False, flags=p.URDF_USE_INERTIA_FROM_FILE)
    names = {client.getJointInfo(body, j)[1].decode(): j for j in range(client.getNumJoints(body))}
    joints = {f: (names[f"{f}_joint1"], names[f"{f}_joint2"], names[f"{f}_joint3"]) for f in FINGERS}
    scissor = {f: (names[f"{f}_scissor"] if f != "A" else -1) for f in FINGERS}
    pads = {f: names[f"{f}_pad_joint"] for f in FINGERS}
    finger_links = {f: frozenset((*joints[f], pads[f])) for f in FINGERS}
    link_finger = {link: i for i, f in enumerate(FINGERS) for link in finger_links[f]}
    client.changeDynamics(body, -1, lateralFriction=FRICTION_PALM)
    for f in FINGERS:
        for j in joints[f]:
            client.changeDynamics(body, j, lateralFriction=FRICTION_LINK)
        client.changeDynamics(body, pads[f], lateralFriction=FRICTION_PAD, contactStiffness=PAD_STIFFNESS,
                              contactDamping=PAD_DAMPING)
    for j in range(client.getNumJoints(body)):
        client.setJointMotorControl2(body, j, p.VELOCITY_CONTROL, targetVelocity=0.0, force=0.0)
    for f in FINGERS:
        for j, q in zip(joints[f], OPEN_POSTURE, strict=True):
            client.resetJointState(body, j, q, 0.0)
    return GripperBody(body, joints, scissor, pads, finger_links, link_finger)


def set_pad_dynamics(client: BulletClient, body: GripperBody, stiffness: float, damping: float) -> None:
    """Gives the three pads of a loaded gripper the contact ``stiffness`` (N/m) and ``damping`` (N s/m) of
    another fingertip sensor (the gripper's builder does, from ``gripper.pad_stiffness`` / ``pad_damping``)."""
    for link in body.pad_links:
        client.changeDynamics(body.body_id, link, contactStiffness=float(stiffness), contactDamping=float(damping))
