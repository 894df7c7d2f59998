"""The simulated 3F's finger registers in joint space: position, current, speed and force.

The finger position 0..255 is the finger's progress along the staged closing of
:mod:`gws.sim_backend.finger_control` (:func:`progress`), so a finger closing on nothing ends at 255 and one
stopped by an object reads where it stopped.

Force 0..255 (capped by ``SafetyConfig.max_grip_force``) scales the torque limits :data:`MAX_TORQUE` from
25 % to 100 % (:func:`torque_scale`: the ratio of the 3F's 15-60 N; how counts map onto torques is a modelling
choice, docs/hardware.md#what-the-sources-do-not-give).

Speed 0..255 is the 3F's fingertip speed, 22 mm/s at 0 to 110 mm/s at 255 (:func:`fingertip_speed`,
docs/hardware.md#speed-and-force-in-physical-units). The fingertip is the centre of the sensor pad: each
closing phalanx turns at that speed over its lever to the pad (:data:`TIP_LEVERS`, :func:`joint_rates`), so
the medial and distal stages turn faster than the proximal and the pad moves at the commanded speed in
every stage. The rate is a velocity target under the torque (current) limit: the 3F's drive holds its set
speed until the current limit ("the force will fix the maximum current sent to the motors while in motion;
if the current limit is exceeded, the finger stops", 2014 manual p.47), which is what ``VELOCITY_CONTROL``
with a force cap does; no motor torque-speed droop is added. The opening is not sensed and keeps its
joint-space ramp (:func:`open_rate`).

Plain arithmetic on the description's dimensions (:mod:`gws.description.hand`): no simulator call here.
"""

from __future__ import annotations

import math

from gws.description.hand import (
    CLOSING_TRAVEL,
    J1_LIMITS,
    J2_LIMITS,
    J3_LIMITS,
    PAD_OFFSET,
    PHALANX_LENGTHS,
    closing_configuration,
    closing_progress,
)

MAX_TORQUE = (2.0, 1.2, 0.6)
"""Nm per phalanx at force 255."""
TIP_SPEED_MIN = 0.022
"""m/s of the fingertips at speed register 0 (0x00 is the minimum speed, not zero) ..."""
TIP_SPEED_MAX = 0.110
"""... and at 255: the Robotiq manuals' "Minimum speed: 22 mm/s, Maximum speed: 110 mm/s, Speed / count:
0.34 mm/s" (the speed register rSPA, linear in the count; docs/hardware.md#speed-and-force-in-physical-units)."""
def _medial_lever(q3: float) -> float:
    """m from the medial joint to the pad centre with the distal at ``q3`` (rad, relative to the medial)."""
    y, a = PAD_OFFSET  # the pad centre at (y, -a) in the distal's frame (the phalanges hang along -z)
    c, s = math.cos(q3), math.sin(q3)
    return math.hypot(y * c + a * s, PHALANX_LENGTHS[1] - y * s + a * c)


TIP_LEVERS = (
    PHALANX_LENGTHS[0] + PHALANX_LENGTHS[1],
    _medial_lever(-J1_LIMITS[1]),
    math.hypot(*PAD_OFFSET),
)
"""m from each closing joint to the pad centre, the lever the fingertip speed turns into a joint rate:

- proximal (stage 1), 95 mm: the distal is kept parallel to the palm normal (its angle -q1 - q2), so the pad
  translates with the distal joint, 57 + 38 mm from the proximal joint (the medial straight, at 0);
- medial (stage 2), 54 mm: the 38 mm medial and the pad offset, with the distal at -1.22 rad (where the
  free stage 1 leaves it; 53 mm when the proximal stopped early at -0.3, so one constant serves);
- distal (stage 3), 17 mm: :data:`PAD_OFFSET`.

``tests/test_sim_gripper.py`` measures the pad's speed in each stage of a finger closing on nothing."""

L1, Q1, Q2, Q3_HI = J1_LIMITS[0], J1_LIMITS[1], J2_LIMITS[1], J3_LIMITS[1]
TRAVEL = CLOSING_TRAVEL
"""Joint-space length of the free closing path (proximal, then medial, then the distal curl)."""

_POS_SCALE = 255.0 / TRAVEL
_CURRENT_SCALE = 255.0 / sum(MAX_TORQUE)


def fingertip_speed(speed: int) -> float:
    """m/s of the fingertips at speed register ``speed`` (0..255, clipped): 22 mm/s at 0 to 110 mm/s at 255."""
    return TIP_SPEED_MIN + (TIP_SPEED_MAX - TIP_SPEED_MIN) * min(max(int(speed), 0), 255) / 255.0


def joint_rates(speed: int) -> tuple[float, float, float]:
    """rad/s of the proximal, medial and distal phalanx closing at speed register ``speed``: the fingertip
    speed over each one's :data:`TIP_LEVERS` (0.23 / 0.41 / 1.29 rad/s at 0, 1.16 / 2.04 / 6.47 at 255)."""
    v = fingertip_speed(speed)
    return (v / TIP_LEVERS[0], v / TIP_LEVERS[1], v / TIP_LEVERS[2])


OPEN_MAX_RATE = 6.0
"""rad/s of every joint of an opening finger at speed 255 (the opening's joint-space ramp) ..."""


def open_rate(speed: int) -> float:
    """... and at ``speed``: 20 % to 100 % of :data:`OPEN_MAX_RATE` (the opening is not sensed: a modelling
    choice kept from before the closing followed the 3F's fingertip speed)."""
    return OPEN_MAX_RATE * (0.2 + 0.8 * min(max(int(speed), 0), 255) / 255.0)


def torque_scale(force: int) -> float:
    """The share of :data:`MAX_TORQUE` at force register ``force``: 25 % at 0 to 100 % at 255 (15-60 N)."""
    return (15.0 + 45.0 * force / 255.0) / 60.0


def progress(q1: float, q2: float, q3: float) -> float:
    """Progress (rad) along the staged closing path of a finger with joint angles q1..q3.

    The path starts open (q1 = L1, q2 = 0, q3 = -L1: distal vertical); then q1 L1->Q1 with q3 = -q1
    (distal parallel to the palm normal), then q2 0->Q2, then q3 -Q1->Q3_HI. The formula
    ``(q1 - L1) + q2 + (q1 + q3)`` counts each joint's travel and grows along any stage sequence."""
    return 2.0 * q1 + q2 + q3 - L1


free_configuration = closing_configuration
"""Joint angles at progress ``u`` (rad) along the free closing path; the inverse of :func:`progress`
(:func:`gws.description.hand.closing_configuration`)."""
position_to_progress = closing_progress


def finger_reading(a: tuple, b: tuple, c: tuple) -> tuple[int, int]:
    """A finger's gPOx position and gCUx current (0..255) from its three joints' ``getJointStates`` rows."""
    pos = int(round(min(max(progress(a[0], b[0], c[0]) * _POS_SCALE, 0.0), 255.0)))
    return pos, min(255, int(round((abs(a[3]) + abs(b[3]) + abs(c[3])) * _CURRENT_SCALE)))


def progress_to_position(u: float) -> int:
    return int(round(min(max(u / TRAVEL, 0.0), 1.0) * 255.0))
