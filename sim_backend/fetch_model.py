"""Our simplified Fetch in a pybullet world: the URDF of :mod:`gws.description.fetch` loaded with a fixed
base, and its posture set.

The URDF (our own primitive shapes from the docs/hardware.md#kinematic-table numbers; the arm only, or with the
open-3F envelope for the planner) is the robot description's; here is only what needs pybullet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gws.description.fetch import ARM, JOINTS, TORSO, fetch_urdf_path
from gws.planners.bullet import BulletClient


@dataclass(frozen=True)
class FetchBody:
    """A loaded Fetch: body id, the torso joint, the seven arm joints (``ARM_JOINTS`` order) and link
    indices by name (a link's index is that of the joint that ends in it; ``base_link`` is -1)."""

    body_id: int
    torso: int
    arm: tuple[int, ...]
    links: dict[str, int]

    @property
    def wrist_link(self) -> int:
        return self.links["wrist_roll_link"]


def load_fetch(client: BulletClient, base_xy: tuple[float, float], base_yaw: float, torso_height: float,
               q: np.ndarray, *, gripper_envelope: bool = False) -> FetchBody:
    """Loads the Fetch with a fixed base at ``base_xy``/``base_yaw``, the torso at ``torso_height`` and the
    arm at ``q``; the joint motors hold that posture (position control at the URDF efforts)."""
    from gws.planners.bullet import pybullet as p

    path = fetch_urdf_path(gripper_envelope=gripper_envelope)
    orn = (0.0, 0.0, math.sin(base_yaw / 2), math.cos(base_yaw / 2))
    body = client.loadURDF(str(path), [base_xy[0], base_xy[1], 0.0], orn, useFixedBase=True,
                           flags=p.URDF_USE_INERTIA_FROM_FILE)
    names = {client.getJointInfo(body, j)[1].decode(): j for j in range(client.getNumJoints(body))}
    links = {client.getJointInfo(body, j)[12].decode(): j for j in range(client.getNumJoints(body))}
    links["base_link"] = -1
    fb = FetchBody(body, names[TORSO.name], tuple(names[j.name] for j in ARM), links)
    set_posture(client, fb, torso_height, q)
    return fb


def set_posture(client: BulletClient, body: FetchBody, torso_height: float, q: np.ndarray) -> None:
    """Puts the torso and arm at these positions at rest, and the motors holding them there."""
    from gws.planners.bullet import pybullet as p

    client.resetJointState(body.body_id, body.torso, torso_height, 0.0)
    for j, qi in zip(body.arm, q, strict=True):
        client.resetJointState(body.body_id, j, float(qi), 0.0)
    joints = [body.torso, *body.arm]
    client.setJointMotorControlArray(body.body_id, joints, p.POSITION_CONTROL,
                                     targetPositions=[torso_height, *[float(v) for v in q]],
                                     forces=[j.effort for j in JOINTS])
