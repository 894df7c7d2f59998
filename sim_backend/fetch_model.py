"""Our simplified Fetch: a URDF generated from the joint table of :mod:`gws.planners.kinematics`.

The kinematic numbers (joint origins, axes, limits, velocity limits, efforts, damping, link masses,
centres of mass and inertias) are HARDWARE.md section C.2's, read from [FR]
``fetch_description/robots/fetch.urdf``; that file is CC BY-NC-SA and none of it is copied: no meshes,
our own primitive shapes (cylinders and boxes, sized from the robot's published outline), our own text.

- ``base_link``: a cylinder, 0.56 m across and 0.36 m high, standing on the floor at the base pose;
- ``torso_lift_link``: the column (it slides 0.386 m out of the base), with the neck and a head box as
  fixed extra shapes (the head does not move here);
- the seven arm links, each a cylinder along its x axis from its joint to the next one;
- the 3F mounts on ``wrist_roll_link`` (C.2: the stock gripper is a fixed link on it), its palm facing
  along +x, :data:`~gws.planners.kinematics.FLANGE_OFFSET` from the roll joint.

Two variants: for the live world the arm only (the simulated 3F is its own body, carried by a constraint
as the wrist does, see :mod:`gws.sim_backend.fetch_arm`); for the planner's collision model the arm plus
an *envelope* of the open gripper on ``wrist_roll_link``: the palm box and one box per finger covering
the open fingers (``palm_env``, ``finger_env_A/B/C``), so that a planned path keeps the whole hand clear.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pybullet_utils.bullet_client import BulletClient

from gws.planners.kinematics import ARM, FLANGE_OFFSET, JOINTS, LINK_INERTIALS, PALM_THICKNESS, TORSO
from gws.planners.motion import RobotDescription
from gws.sim_backend.gripper_model import FINGER_BASES, FINGER_REACH, PALM_SIZE, PHALANX_WIDTH, cached_urdf

if abs(PALM_SIZE[2] - PALM_THICKNESS) > 1e-12:  # the tool frame of the kinematics is the simulated palm's
    raise ImportError("planners.kinematics.PALM_THICKNESS must equal gripper_model.PALM_SIZE[2]")

BASE_RADIUS = 0.28
BASE_HEIGHT = 0.36
TORSO_COLUMN = ((0.21, 0.26, 0.66), (-0.065, 0.0, -0.03))
"""(size, centre in torso_lift_link) of the column: reaches 0.36 m down into the base so it stays whole
with the torso raised, ends under the shoulder, and its front face stays 4 cm behind the hand in the tuck
pose (the 3F is larger than the stock gripper the tuck pose was made for)."""
NECK = ((0.10, 0.14, 0.32), (0.02, 0.0, 0.44))
HEAD = ((0.16, 0.26, 0.16), (0.073, 0.0, 0.70))
"""The head (pan/tilt at 0.053 / 0.603 m in the torso frame, C.2), kept behind the simulated camera's eye."""
SHOULDER_PAN = ((0.22, 0.14, 0.15), (0.05, 0.0, 0.03))

ARM_SHAPES: dict[str, tuple[float, float, float]] = {
    # link: (x start, x end, radius) of a cylinder along the link's x axis
    "shoulder_lift_link": (-0.03, 0.219, 0.060),
    "upperarm_roll_link": (0.0, 0.133, 0.055),
    "elbow_flex_link": (-0.03, 0.197, 0.055),
    "forearm_roll_link": (0.0, 0.1245, 0.050),
    "wrist_flex_link": (-0.02, 0.1385, 0.050),
    "wrist_roll_link": (0.0, FLANGE_OFFSET, 0.045),
}

PALM_CENTRE = FLANGE_OFFSET + PALM_SIZE[2] / 2
"""m along wrist_roll_link's x from the roll joint to the palm's centre (the 3F body's base frame)."""
PALM_IN_WRIST = ((PALM_CENTRE, 0.0, 0.0), (0.0, -math.sin(math.pi / 4), 0.0, math.cos(math.pi / 4)))
"""(position, quaternion xyzw) of the 3F palm frame (z up out of the back of the palm) in wrist_roll_link:
``Ry(-pi/2)``, so the palm's -z (where the fingers hang) is the wrist's +x."""

ENVELOPE_LINKS = ("palm_env", "finger_env_A", "finger_env_B", "finger_env_C")
FINGER_ENV_THICKNESS = 0.05
"""m across each open finger's envelope (phalanx 20 mm, pad 6 mm and the open posture's outward splay)."""

_GREY = "0.55 0.57 0.60 1"
_DARK = "0.25 0.26 0.28 1"


def _origin(xyz: tuple[float, float, float], rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> str:
    return (f'<origin xyz="{xyz[0]:.6f} {xyz[1]:.6f} {xyz[2]:.6f}" '
            f'rpy="{rpy[0]:.6f} {rpy[1]:.6f} {rpy[2]:.6f}"/>')


def _material(rgba: str) -> str:
    return "c" + rgba.replace(" ", "_").replace(".", "")


def _box(size: tuple[float, float, float], xyz: tuple[float, float, float], rgba: str) -> str:
    geom = f'<geometry><box size="{size[0]:.6f} {size[1]:.6f} {size[2]:.6f}"/></geometry>'
    return (f'<visual>{_origin(xyz)}{geom}<material name="{_material(rgba)}"><color rgba="{rgba}"/>'
            f'</material></visual><collision>{_origin(xyz)}{geom}</collision>')


def _cylinder(radius: float, length: float, xyz: tuple[float, float, float], rpy: tuple[float, float, float],
              rgba: str) -> str:
    geom = f'<geometry><cylinder radius="{radius:.6f}" length="{length:.6f}"/></geometry>'
    return (f'<visual>{_origin(xyz, rpy)}{geom}<material name="{_material(rgba)}"><color rgba="{rgba}"/>'
            f'</material></visual><collision>{_origin(xyz, rpy)}{geom}</collision>')


def _inertial(mass: float, com: tuple[float, float, float], inertia: tuple[float, float, float]) -> str:
    return (f'<inertial>{_origin(com)}<mass value="{mass}"/><inertia ixx="{inertia[0]:.6g}" ixy="0" ixz="0" '
            f'iyy="{inertia[1]:.6g}" iyz="0" izz="{inertia[2]:.6g}"/></inertial>')


def _box_inertia(mass: float, size: tuple[float, float, float]) -> tuple[float, float, float]:
    sx, sy, sz = size
    return (mass * (sy * sy + sz * sz) / 12, mass * (sx * sx + sz * sz) / 12, mass * (sx * sx + sy * sy) / 12)


def _link(name: str, shapes: str) -> str:
    spec = LINK_INERTIALS.get(name)
    if spec is None:  # the gripper envelope: planning only, nearly massless
        inertial = _inertial(0.01, (0.0, 0.0, 0.0), (1e-6, 1e-6, 1e-6))
    else:
        inertia = spec.inertia
        if inertia is None:  # C.2 has none for base and torso: a uniform box of the collision size
            size = (2 * BASE_RADIUS, 2 * BASE_RADIUS, BASE_HEIGHT) if name == "base_link" else TORSO_COLUMN[0]
            inertia = _box_inertia(spec.mass, size)
        com = spec.com if name != "base_link" else (0.0, 0.0, BASE_HEIGHT / 2)
        inertial = _inertial(spec.mass, com, inertia)
    return f'<link name="{name}">{inertial}{shapes}</link>'


def _arm_shape(name: str) -> str:
    if name == "shoulder_pan_link":
        size, centre = SHOULDER_PAN
        return _box(size, centre, _GREY)
    x0, x1, radius = ARM_SHAPES[name]
    return _cylinder(radius, x1 - x0, ((x0 + x1) / 2, 0.0, 0.0), (0.0, math.pi / 2, 0.0),
                     _GREY if name != "wrist_roll_link" else _DARK)


def _envelope() -> list[str]:
    """The open 3F around the tool axis, in wrist_roll_link coordinates: palm frame (px, py, pz) maps to
    wrist (PALM_CENTRE - pz, py, px)."""
    parts = []
    palm = (PALM_SIZE[2], PALM_SIZE[1], PALM_SIZE[0])
    parts.append(_link("palm_env", _box(palm, (0.0, 0.0, 0.0), _DARK)))
    parts.append(_fixed("palm_env_joint", "wrist_roll_link", "palm_env", (PALM_CENTRE, 0.0, 0.0)))
    depth = FINGER_REACH + 0.005
    x = FLANGE_OFFSET + PALM_SIZE[2] + depth / 2
    for f, (bx, by) in FINGER_BASES.items():
        outward = math.copysign(0.01, by)  # the open posture splays each finger away from the palm centre
        size = (depth, FINGER_ENV_THICKNESS, PHALANX_WIDTH + 0.01)
        parts.append(_link(f"finger_env_{f}", _box(size, (0.0, 0.0, 0.0), _GREY)))
        parts.append(_fixed(f"finger_env_{f}_joint", "wrist_roll_link", f"finger_env_{f}", (x, by + outward, bx)))
    return parts


def _fixed(name: str, parent: str, child: str, xyz: tuple[float, float, float]) -> str:
    return (f'<joint name="{name}" type="fixed"><parent link="{parent}"/><child link="{child}"/>'
            f'{_origin(xyz)}</joint>')


def fetch_urdf(*, gripper_envelope: bool = False) -> str:
    """The URDF text (deterministic). ``gripper_envelope`` adds the open-3F boxes for planning."""
    out = ['<?xml version="1.0"?>', '<robot name="gws_fetch">']
    base = _cylinder(BASE_RADIUS, BASE_HEIGHT, (0.0, 0.0, BASE_HEIGHT / 2), (0.0, 0.0, 0.0), "0.85 0.85 0.85 1")
    out.append(_link("base_link", base))
    torso = "".join(_box(size, centre, "0.9 0.9 0.9 1") for size, centre in (TORSO_COLUMN, NECK, HEAD))
    out.append(_link("torso_lift_link", torso))
    for joint in JOINTS:
        if joint is not TORSO:
            out.append(_link(joint.child, _arm_shape(joint.child)))
        axis = ("1 0 0", "0 1 0", "0 0 1")[joint.axis]
        limit = (f'<limit effort="{joint.effort}" velocity="{joint.velocity}"/>' if joint.kind == "continuous" else
                 f'<limit lower="{joint.lower}" upper="{joint.upper}" effort="{joint.effort}" '
                 f'velocity="{joint.velocity}"/>')
        out.append(f'<joint name="{joint.name}" type="{joint.kind}"><parent link="{joint.parent}"/>'
                   f'<child link="{joint.child}"/>{_origin(joint.origin)}<axis xyz="{axis}"/>{limit}'
                   f'<dynamics damping="{joint.damping}" friction="0.0"/></joint>')
    if gripper_envelope:
        out += _envelope()
    out.append("</robot>")
    return "\n".join(out)


def fetch_urdf_path(*, gripper_envelope: bool = False) -> Path:
    """Writes the URDF (once per content) to the temp dir and returns its path."""
    return cached_urdf(fetch_urdf(gripper_envelope=gripper_envelope), "fetch")


def planning_robot() -> RobotDescription:
    """The planner's view of our Fetch: the URDF with the open-3F envelope; base and torso do not move."""
    return RobotDescription(fetch_urdf_path(gripper_envelope=True),
                            ("base_link", "torso_lift_link"), ENVELOPE_LINKS[1:], FINGER_REACH + 0.005)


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
    import pybullet as p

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
    import pybullet as p

    client.resetJointState(body.body_id, body.torso, torso_height, 0.0)
    for j, qi in zip(body.arm, q, strict=True):
        client.resetJointState(body.body_id, j, float(qi), 0.0)
    joints = [body.torso, *body.arm]
    client.setJointMotorControlArray(body.body_id, joints, p.POSITION_CONTROL,
                                     targetPositions=[torso_height, *[float(v) for v in q]],
                                     forces=[j.effort for j in JOINTS])
