"""The Fetch as we model it: the joint table, link inertias, postures, the tool frame, and the URDF text.

The numbers are those of docs/hardware.md#kinematic-table, read from ``fetch_description/robots/fetch.urdf``
([FR] ZebraDevs/fetch_ros@9c38de6): joint origins (every rpy is 0), axes, limits, velocity limits,
efforts and link masses; the velocity/acceleration limits used for trajectories are MoveIt's
``joint_limits.yaml`` of the same repository. No file of fetch_description is copied: the chain below is
written out from that table (the kinematics are :mod:`gws.planners.kinematics`), and :func:`fetch_urdf`
writes our own URDF from it.

The URDF: that file is CC BY-NC-SA and none of it is copied: no meshes, our own primitive shapes
(cylinders and boxes, sized from the robot's published outline), our own text.

- ``base_link``: a cylinder, 0.56 m across and 0.36 m high, standing on the floor at the base pose;
- ``torso_lift_link``: the column (it slides 0.386 m out of the base), with the neck and a head box as
  fixed extra shapes (the head does not move here);
- the seven arm links, each a cylinder along its x axis from its joint to the next one;
- the 3F mounts on ``wrist_roll_link`` (C.2: the stock gripper is a fixed link on it), its palm facing
  along +x, :data:`FLANGE_OFFSET` from the roll joint.

Two variants: for the live world the arm only (the simulated 3F is its own body, carried by a constraint
as the wrist does, see :mod:`gws.sim_backend.fetch_arm`); for the planner's collision model the arm plus
an *envelope* of the open gripper on ``wrist_roll_link``: the palm box and one box per finger covering
the open fingers (``palm_env``, ``finger_env_A/B/C``), so that a planned path keeps the whole hand clear.

Plain numbers and text only: no simulator is imported here (the real Fetch driver, the planners and the
simulator read these).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from gws.description.hand import FINGER_BASES, FINGER_REACH, PALM_SIZE, PHALANX_WIDTH
from gws.description.urdf import cached_urdf


@dataclass(frozen=True)
class JointSpec:
    """One joint of the chain, as in the URDF: ``axis`` is 0, 1 or 2 (x, y, z of the parent frame after the
    origin offset), ``lower``/``upper`` the limits (continuous joints: the planning bounds, +-pi for the
    two roll joints of the arm and +-2 pi for the wrist roll, so that a change of yaw never needs the long
    way round),
    ``velocity``/``effort`` the URDF limits and ``max_velocity``/``max_acceleration`` MoveIt's."""

    name: str
    kind: str  # "prismatic", "revolute" or "continuous"
    parent: str
    child: str
    origin: tuple[float, float, float]
    axis: int
    lower: float
    upper: float
    velocity: float
    effort: float
    damping: float
    max_velocity: float
    max_acceleration: float


@dataclass(frozen=True)
class LinkInertial:
    """URDF ``<inertial>``: mass (kg), centre of mass in the link frame (m), inertia diagonal (kg m^2);
    ``None`` where docs/hardware.md#masses-and-inertias has no value (the URDF writer then uses a box estimate)."""

    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[float, float, float] | None = None


_PI = math.pi
# name, kind, parent -> child, origin xyz, axis, lower, upper, URDF velocity, effort, damping,
# MoveIt max velocity, MoveIt max acceleration  (docs/hardware.md#kinematic-table and
# docs/hardware.md#joint-limits-for-trajectories)
JOINTS: tuple[JointSpec, ...] = (
    JointSpec("torso_lift_joint", "prismatic", "base_link", "torso_lift_link", (-0.086875, 0.0, 0.37743), 2,
              0.0, 0.38615, 0.1, 450.0, 100.0, 0.1, 0.5),
    JointSpec("shoulder_pan_joint", "revolute", "torso_lift_link", "shoulder_pan_link", (0.119525, 0.0, 0.34858), 2,
              -1.6056, 1.6056, 1.256, 33.82, 1.0, 1.256, 1.5),
    JointSpec("shoulder_lift_joint", "revolute", "shoulder_pan_link", "shoulder_lift_link", (0.117, 0.0, 0.06), 1,
              -1.221, 1.518, 1.454, 131.76, 1.0, 1.0, 1.0),
    JointSpec("upperarm_roll_joint", "continuous", "shoulder_lift_link", "upperarm_roll_link", (0.219, 0.0, 0.0), 0,
              -_PI, _PI, 1.571, 76.94, 5.0, 1.57, 1.5),
    JointSpec("elbow_flex_joint", "revolute", "upperarm_roll_link", "elbow_flex_link", (0.133, 0.0, 0.0), 1,
              -2.251, 2.251, 1.521, 66.18, 1.0, 1.5, 1.5),
    JointSpec("forearm_roll_joint", "continuous", "elbow_flex_link", "forearm_roll_link", (0.197, 0.0, 0.0), 0,
              -_PI, _PI, 1.571, 29.35, 5.0, 1.57, 1.5),
    JointSpec("wrist_flex_joint", "revolute", "forearm_roll_link", "wrist_flex_link", (0.1245, 0.0, 0.0), 1,
              -2.16, 2.16, 2.268, 25.7, 1.0, 2.26, 2.5),
    JointSpec("wrist_roll_joint", "continuous", "wrist_flex_link", "wrist_roll_link", (0.1385, 0.0, 0.0), 0,
              -2 * _PI, 2 * _PI, 2.268, 7.36, 5.0, 2.26, 2.5),
)
"""The torso and the seven arm joints, base to wrist (C.2; velocity/acceleration: MoveIt joint_limits.yaml)."""

TORSO = JOINTS[0]
ARM = JOINTS[1:]
ARM_JOINTS: tuple[str, ...] = tuple(j.name for j in ARM)
"""The seven joints of ``arm_controller`` in its order (docs/hardware.md#controllers-and-topics)."""

LINK_INERTIALS: dict[str, LinkInertial] = {
    "base_link": LinkInertial(70.1294),
    "torso_lift_link": LinkInertial(10.7796, (-0.0013, -0.0009, 0.2935)),
    "shoulder_pan_link": LinkInertial(2.5587, (0.0927, -0.0056, 0.0564), (0.0043, 0.0087, 0.0087)),
    "shoulder_lift_link": LinkInertial(2.6615, (0.1432, 0.0072, -0.0001), (0.0028, 0.0111, 0.0112)),
    "upperarm_roll_link": LinkInertial(2.3311, (0.1165, 0.0014, 0.0), (0.0019, 0.0045, 0.0047)),
    "elbow_flex_link": LinkInertial(2.1299, (0.1279, 0.0073, 0.0), (0.0024, 0.0082, 0.0084)),
    "forearm_roll_link": LinkInertial(1.6563, (0.1097, -0.0266, 0.0), (0.0016, 0.003, 0.0035)),
    "wrist_flex_link": LinkInertial(1.725, (0.0882, 0.0009, -0.0001), (0.0018, 0.0042, 0.0042)),
    "wrist_roll_link": LinkInertial(0.1354, (0.0095, 0.0004, -0.0002), (0.0001, 0.0001, 0.0001)),
}
"""Masses, centres of mass and inertia diagonals of C.2 (none were collected for base and torso)."""

TUCK: tuple[float, ...] = (1.32, 1.40, -0.2, 1.72, 0.0, 1.66, 0.0)
"""The arm's tuck pose, from fetch_teleop ``tuck_arm.py`` (C.1; its torso value 0.05 is not used here)."""

STOW: tuple[float, ...] = (1.32, 1.40, -0.2, 1.72, 0.0, 1.40, 0.0)
"""Our tuck for the 3F: the stock tuck with the wrist flexed 1.40 rad instead of 1.66, so that the open
3F (larger than the stock gripper the tuck was made for) clears the torso and the shoulder."""

HOME: tuple[float, ...] = (0.0, -1.0, 0.0, 1.6, 0.0, 0.971, 0.0)
"""Elbow up, the arm in the plane of the pan, the tool pointing down 0.6 m in front of the pan axis and
0.13 m below the shoulder (near the box centre in the default set-up): the posture the planner's IK
prefers (its null-space pull and posture cost lean towards it) and sim_fetch's ``start: home``."""

FLANGE_OFFSET = 0.06
"""m from the ``wrist_roll_link`` origin to the top face of the 3F palm: the roll link's flange plus the
adapter. Not in the URDF (docs/hardware.md#the-3f-mount); our assumption, to be measured on the robot."""

PALM_THICKNESS = PALM_SIZE[2]
"""m, the 3F palm's height along the tool axis (the hand description's palm: ``PALM_SIZE[2]``)."""

TOOL_LENGTH = FLANGE_OFFSET + PALM_THICKNESS
"""m from ``wrist_roll_link`` to the palm's underside centre: the tool frame of every GraspPose."""


# --- the URDF ---------------------------------------------------------------------------------------------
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
FINGER_ENV_DEPTH = FINGER_REACH + 0.005
"""m the finger envelope reaches below the palm's underside: the open fingertips and 5 mm."""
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
    depth = FINGER_ENV_DEPTH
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
