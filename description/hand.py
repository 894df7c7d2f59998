"""The Robotiq 3-Finger gripper as we model it: dimensions, joint limits, the probe posture, URDF text, and the
objects it can grasp.

Layout, in the palm frame (origin at the palm's centre, z up, the fingers hanging along -z); the numbers
come from the 3F's published outline and the simulator prototype (docs/sim-physics.md):

- palm: a 0.11 x 0.14 x 0.05 m box; its inertial origin is the link origin (pybullet's base frame is the
  COM, so anything else shifts every pose the wrist commands);
- thumb finger A at y = +0.055 closing towards -y; fingers B (x = +0.033) and C (x = -0.033) at
  y = -0.055 closing towards +y, each on a scissor joint about z: +angle turns B and C towards each
  other (pinch, +28 deg), -angle spreads them (wide, -25 deg), 0 is basic/normal (scissor mode maps to
  basic geometry);
- per finger three revolute phalanges (57 / 38 / 22 mm long, 30 mm wide, 20 mm thick) about the finger's
  local x axis, positive = closing; open (position 0) is proximal -0.3 rad (splayed), distal vertical;
  and a fingertip pad on a FIXED joint (the sensor): a 26 x 22 x 6 mm rubber pad on the distal's inner
  face, flush with the tip. The pad frame has z along the pad's outward normal (into the grasp), y along
  the finger towards the tip, x = y cross z.

Masses are realistic (palm 0.6 kg; per finger knuckle 0.1, proximal 0.5, medial 0.35, distal 0.2, pad
0.05 kg: 4.2 kg in all, a real 3F is 2.3 kg): 5-50 g links were chaotic at 240 Hz with 50 solver iterations.

Plain numbers and text only: no simulator is imported here (the real Fetch driver and the planners read
these too).
"""

from __future__ import annotations

import math
from pathlib import Path

from gws.description.urdf import cached_urdf

FINGERS = ("A", "B", "C")
"""Finger names of the 3F: A is the thumb, opposite B and C (which share one side)."""

# --- dimensions (m, kg) --------------------------------------------------------------------------------
PALM_SIZE = (0.11, 0.14, 0.05)
PALM_MASS = 0.6
FINGER_BASES = {"A": (0.0, 0.055), "B": (0.033, -0.055), "C": (-0.033, -0.055)}
PHALANX_LENGTHS = (0.057, 0.038, 0.022)
PHALANX_MASSES = (0.5, 0.35, 0.2)
PHALANX_WIDTH = 0.030
PHALANX_THICKNESS = 0.020
KNUCKLE_MASS = 0.1
PAD_SIZE = (0.026, 0.022, 0.006)  # across the finger, along the finger, thickness
PAD_MASS = 0.05
CAP_THICKNESS = 0.004
"""The sensor also covers the distal's back (outer) face with a 4 mm shell, as a fingertip-mounted
OptoForce dome is loaded by a touch from behind: the finger used as a scanning probe leads with it."""

FINGER_REACH = sum(PHALANX_LENGTHS)
"""How far the open fingertips reach below the palm's underside (m)."""

PALM_HALF_HEIGHT = PALM_SIZE[2] / 2
"""The palm link origin sits this far above the palm's underside (the GraspPose z)."""

# Joint limits (rad). j1 proximal, j2 medial, j3 distal (negative keeps the distal parallel to the palm
# normal while j1 closes). These are also the controller's software end-stops.
J1_LIMITS = (-0.30, 1.22)
"""The open posture (position 0) splays the proximal 0.3 rad outwards, distal vertical: the pads then
stand about 13.5 cm apart (a real 3F opens to 155 mm)."""
J2_LIMITS = (0.0, 1.57)
J3_LIMITS = (-1.25, 1.05)
SCISSOR_LIMITS = (-0.5, 0.5)
OPEN_POSTURE = (J1_LIMITS[0], 0.0, -J1_LIMITS[0])
"""Joint angles (proximal, medial, distal) of an open finger: position 0."""
PAD_OFFSET = (PHALANX_THICKNESS / 2 + PAD_SIZE[2] / 2, PHALANX_LENGTHS[2] - PAD_SIZE[1] / 2)
"""m: the pad centre from the distal joint, across the distal (towards the grasp) and along it: (13, 11) mm
(the pad on the distal's inner face, flush with the tip)."""
CLOSING_TRAVEL = (J1_LIMITS[1] - J1_LIMITS[0]) + J2_LIMITS[1] + (J3_LIMITS[1] + J1_LIMITS[1])
"""rad: the joint-space length of a finger's free closing path (position 0 to 255): the proximal with the
distal kept parallel to the palm normal, then the medial, then the distal curl."""


def closing_configuration(u: float) -> tuple[float, float, float]:
    """Joint angles (q1, q2, q3) at progress ``u`` (rad) along the free closing path, the stages in turn."""
    lo, q1_hi, q2_hi, q3_hi = J1_LIMITS[0], J1_LIMITS[1], J2_LIMITS[1], J3_LIMITS[1]
    u1 = min(max(u, 0.0), q1_hi - lo)
    rem = u - u1
    u2 = min(max(rem, 0.0), q2_hi)
    rem -= u2
    u3 = min(max(rem, 0.0), q3_hi + q1_hi)
    q1 = lo + u1
    return (q1, u2, -q1 + u3)


def closing_progress(position: float) -> float:
    """Progress (rad) along the free closing path at finger position ``position`` (0-255, clipped)."""
    return CLOSING_TRAVEL * min(max(position, 0), 255) / 255.0

SCISSOR_ANGLES = {
    "basic": 0.0,
    "pinch": math.radians(28.0),
    "wide": math.radians(-25.0),
    "scissor": 0.0,
}
"""Scissor angle of B per mode name (C mirrors it); scissor mode uses the basic geometry."""

FRICTION_PAD = 1.0
"""Pads carry 1.0 so the product with a material's coefficient is that coefficient (materials.py)."""
FRICTION_LINK = 0.8
FRICTION_PALM = 0.5


def _box_inertia(m: float, sx: float, sy: float, sz: float) -> tuple[float, float, float]:
    return (m * (sy * sy + sz * sz) / 12.0, m * (sx * sx + sz * sz) / 12.0, m * (sx * sx + sy * sy) / 12.0)


def _inertial(m: float, size: tuple[float, float, float], xyz: tuple[float, float, float]) -> str:
    ixx, iyy, izz = _box_inertia(m, *size)
    return (f'<inertial><origin xyz="{xyz[0]:.6f} {xyz[1]:.6f} {xyz[2]:.6f}" rpy="0 0 0"/>'
            f'<mass value="{m}"/><inertia ixx="{ixx:.3e}" ixy="0" ixz="0" iyy="{iyy:.3e}" iyz="0" '
            f'izz="{izz:.3e}"/></inertial>')


def _box_geom(tag: str, size: tuple[float, float, float], xyz: tuple[float, float, float],
              rgba: str | None = None) -> str:
    mat = (f'<material name="c{rgba.replace(" ", "_").replace(".", "")}"><color rgba="{rgba}"/></material>'
           if rgba else "")
    return (f'<{tag}><origin xyz="{xyz[0]:.6f} {xyz[1]:.6f} {xyz[2]:.6f}" rpy="0 0 0"/>'
            f'<geometry><box size="{size[0]:.6f} {size[1]:.6f} {size[2]:.6f}"/></geometry>{mat}</{tag}>')


def _link(name: str, mass: float, size: tuple[float, float, float], xyz: tuple[float, float, float],
          rgba: str, collide: bool = True) -> str:
    body = _inertial(mass, size, xyz) + _box_geom("visual", size, xyz, rgba)
    if collide:
        body += _box_geom("collision", size, xyz)
    return f'<link name="{name}">{body}</link>'


def _joint(name: str, kind: str, parent: str, child: str, xyz: tuple[float, float, float],
           rpy: tuple[float, float, float] = (0.0, 0.0, 0.0), axis: str = "1 0 0",
           limits: tuple[float, float] | None = None, effort: float = 10.0, velocity: float = 5.0) -> str:
    lim = (f'<limit lower="{limits[0]:.6f}" upper="{limits[1]:.6f}" effort="{effort}" velocity="{velocity}"/>'
           if limits else "")
    ax = f'<axis xyz="{axis}"/>' if kind != "fixed" else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz[0]:.6f} {xyz[1]:.6f} {xyz[2]:.6f}" rpy="{rpy[0]:.6f} {rpy[1]:.6f} '
            f'{rpy[2]:.6f}"/>{ax}{lim}<dynamics damping="0.0" friction="0.0"/></joint>')


def _pad_link(name: str) -> str:
    """The sensor link: the pad on the distal's inner face and a thin shell on its back face. In the pad
    frame (z out of the inner face) the back face of the distal lies at z = -(pad/2 + phalanx thickness)."""
    back_z = -(PAD_SIZE[2] / 2 + PHALANX_THICKNESS + CAP_THICKNESS / 2)
    cap = (PAD_SIZE[0], PAD_SIZE[1], CAP_THICKNESS)
    body = _inertial(PAD_MASS, PAD_SIZE, (0.0, 0.0, 0.0))
    for xyz, size in (((0.0, 0.0, 0.0), PAD_SIZE), ((0.0, 0.0, back_z), cap)):
        body += _box_geom("visual", size, xyz, "0.1 0.1 0.1 1") + _box_geom("collision", size, xyz)
    return f'<link name="{name}">{body}</link>'


def gripper_urdf() -> str:
    """The URDF text of the gripper (deterministic: the same text on every call)."""
    parts = ['<?xml version="1.0"?>', '<robot name="gws_robotiq_3f">']
    parts.append(_link("palm", PALM_MASS, PALM_SIZE, (0.0, 0.0, 0.0), "0.25 0.25 0.28 1"))
    for f in FINGERS:
        bx, by = FINGER_BASES[f]
        yaw0 = math.pi if f == "A" else 0.0  # each finger's local +y is its closing direction
        base = f"{f}_base"
        parts.append(_link(base, KNUCKLE_MASS, (0.03, 0.02, 0.01), (0.0, 0.0, 0.0), "0.2 0.2 0.2 1",
                           collide=False))
        kind = "fixed" if f == "A" else "revolute"
        parts.append(_joint(f"{f}_scissor", kind, "palm", base, (bx, by, -PALM_HALF_HEIGHT),
                            (0.0, 0.0, yaw0), axis="0 0 1", limits=SCISSOR_LIMITS, effort=20.0))
        parent, origin = base, (0.0, 0.0, 0.0)
        limits = (J1_LIMITS, J2_LIMITS, J3_LIMITS)
        for k, (length, mass) in enumerate(zip(PHALANX_LENGTHS, PHALANX_MASSES, strict=True)):
            link = f"{f}_phalanx{k + 1}"
            size = (PHALANX_WIDTH, PHALANX_THICKNESS, length)
            parts.append(_link(link, mass, size, (0.0, 0.0, -length / 2), "0.55 0.55 0.6 1"))
            parts.append(_joint(f"{f}_joint{k + 1}", "revolute", parent, link, origin, limits=limits[k]))
            parent, origin = link, (0.0, 0.0, -length)
        # pad on the distal's inner (+y) face, flush with the tip; pad z = distal +y, pad y = distal -z
        pad_xyz = (0.0, PHALANX_THICKNESS / 2 + PAD_SIZE[2] / 2, -PHALANX_LENGTHS[2] + PAD_SIZE[1] / 2)
        parts.append(_pad_link(f"{f}_pad"))
        parts.append(_joint(f"{f}_pad_joint", "fixed", parent, f"{f}_pad", pad_xyz, (-math.pi / 2, 0.0, 0.0)))
    parts.append("</robot>")
    return "\n".join(parts)


def gripper_urdf_path(cache_dir: str | Path | None = None) -> Path:
    """The 3F's URDF written (once per content) to ``cache_dir``; its path."""
    return cached_urdf(gripper_urdf(), "robotiq3f", cache_dir)


# --- the probe posture of the scan ----------------------------------------------------------------------
# The 3F at position 15 in basic mode, fingers hanging vertical (open, position 0, splays them 0.3 rad),
# in the palm frame: finger A's sensor shell on the back of its distal leads at y = +73 mm, 118 mm below
# the palm's underside; the pads of B and C face forward at y = -43 mm, x = +-33 mm; the hand ends at
# y = -75 mm and is 110 mm wide. With the fingers vertical, the 4 mm shell and the 6 mm pads stand proud
# of the phalanges, so a scan touches sensors first. Measured on the simulated gripper
# (gws.sim_backend.gripper_model).
PROBE_POSITION = 15
"""The finger position (0-255) of the probe posture."""
PROBE_LEAD = 0.073
"""m: finger A's sensor shell ahead of the palm centre (palm +y) in the probe posture."""
PROBE_DEPTH = 0.118
"""m: the probe point (A's shell at position 15) below the palm's underside; 1 mm below the open
fingertips' :data:`FINGER_REACH` as the shell stands proud of the distal's tip."""
HAND_REAR = 0.150
"""m from the probe's leading surface back to the rearmost part of the hand."""
HAND_HALF_WIDTH = 0.055
"""m from the palm centre line to the hand's side."""
TOUCH_POINTS = ((0.0, PROBE_LEAD), (0.033, -0.043), (-0.033, -0.043))
"""Where each finger's sensor is touched during a scan: A on its back shell, B and C on their pads, which
face forward (towards A) and sweep the bands beside the probe."""
PUSH_AXES = ((0.0, 0.0, -1.0), (0.0, 0.0, 1.0), (0.0, 0.0, 1.0))
"""In each sensor's frame (z = the dome's outward normal), the force it reads pushing an object ahead: A
meets it with the shell on its back (-z), B and C with their pads (+z)."""
SENSOR_REACH = 0.01
"""m: how far from a sensor's centre line an object is touched by it (the shell's and pads' half width)."""


# --- the lowest grasp: the closing fingertips clear the box floor -----------------------------------------------
CLOSING_SWEEP_DEPTH = 0.1175
"""m: the deepest the fingertips reach below the palm's underside while the fingers close from open (position
0) to closed (255), the same in pinch, basic (normal) and wide mode: the distal links, splayed 0.3 rad open
(their tips 11.3 cm down), pass through vertical (:data:`FINGER_REACH`, 11.7 cm) with their 20 mm thickness
turned a little further down. Measured on the simulated gripper (:mod:`gws.sim_backend.gripper_model`) by
``python tests/test_floor_clearance.py``: the empty hand, in each mode, approaches the bare box floor and
closes (speed 255, force 150: 110 mm/s at the pads) at palm heights from 11.85 cm down to 11.40 cm above the
table: no gripper link touches the table at 11.75 cm and above, one does at 11.70 cm and below (the close still
ends at 255), and at 11.40 cm every finger stops at position 0-1, the tips locked on the floor. (The faster
closing of an earlier speed mapping, 0.13-0.47 m/s, dipped 1 mm deeper: 11.85 / 11.80 cm.)"""

FLOOR_MARGIN = 0.006
"""m kept between that sweep and the floor: the arm's settling tolerance (3 mm) and a guarded stop's 3 mm
back-off, and a real table's unevenness; it keeps the floor where the faster closing's sweep put it (12.35 cm)."""

MIN_GRASP_PALM_HEIGHT = CLOSING_SWEEP_DEPTH + FLOOR_MARGIN
"""m: the lowest palm underside above the table a grasp may take (12.35 cm): the physical floor of the grasp
heights, used by the random sampler's lower z bound and its re-grasps, the vision policy and ``pose_limits``
(which clips every re-grasp). Below it the closing fingertips reach the box floor, and the 3F, real or
simulated, stalls on the table instead of closing on the object."""


OPEN_HALF_EXTENTS = (0.066, 0.100)
"""m: half extents (x, y in the palm frame) of the open hand's fingers seen from above, in any mode (pinch turns B
and C out furthest in x, 6.6 cm; the splayed fingers reach 9.8-10.0 cm in y): the links' bounding boxes in the open
posture on the simulated gripper, which ``tests/test_wall_clearance.py`` measures again. The fingers hang 13.9 cm
below the palm's centre, so at every grasp height they reach below the box walls' top: a grasp whose footprint
crosses a wall drives the open fingers onto it."""


# --- what an object must be for the hand (and the box it stands in) -----------------------------------------
HAND_OPENING = 0.14
"""m: the fingers open to about 14 cm, so an object's narrower footprint side must be below this."""
MAX_FOOTPRINT_DIAMETER = 0.25
"""m: twice the footprint bounding radius; the box is 0.40 x 0.30 m and the fingers need room around."""
MAX_HEIGHT = 0.20
"""m: taller objects tip over under a top-down grasp and exceed the approach height."""
MIN_SIZE = 0.005
"""m: thinner than this (in every dimension that matters) the pads cannot close on it."""
MASS_RANGE = (0.05, 1.0)
"""kg: lighter objects fly off on contact, heavier ones exceed a fingertip grasp."""
