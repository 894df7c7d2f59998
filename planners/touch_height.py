"""Height by touch: the initial grasp's palm height from the object's top as a guarded descent measured it.

``policy.initial: {type: touch}`` (docs/method.md#height-by-touch). Before the first grasp the tree's
``Height by touch`` leaf (:class:`gws.behaviors.height.MeasureHeight`) lowers the probe finger over the
location estimate until a fingertip sensor or the arm's effort guard feels the object
(:class:`gws.skills.height_probe.HeightProbe`); :class:`TouchHeightPolicy` then draws the grasp as the
random policy does (x, y around the estimate, the yaw along an elongated footprint, the mode) and puts the
palm where the open fingertips end ``grip_depth`` below the measured top, never below the grasp floor
(:func:`~gws.planners.grasp_sampler.grasp_floor_z`). When the descent felt nothing (``top`` None: the object
is lower than the descent's end, or the probe missed it) the height is the random policy's draw, and the
trace says so.

The random draws are the random policy's, in its order (dx, dy, dz, yaw, mode), whether the height is
measured or not: with the same random stream, a touch grasp differs from the random grasp in its height alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from gws.config import spec
from gws.description.hand import FINGER_REACH
from gws.hal.types import GraspPose, GripperMode
from gws.planners.grasp_sampler import (
    OBJECT_TOP_CLEARANCE,
    RandomGraspPolicy,
    RandomInitialOptions,
)

HOVER_MARGIN = 0.02
"""m above the workspace's ``max_object_height`` where the probe tip starts the descent."""

DEFAULT_GRIP_DEPTH = 0.08
"""m: the open fingertips below the measured top (chosen on the validation objects: docs/protocol.md)."""

MAX_GRIP_DEPTH = FINGER_REACH - OBJECT_TOP_CLEARANCE
"""m: the deepest grip: the palm's underside stays ``OBJECT_TOP_CLEARANCE`` above the measured top."""


@dataclass(frozen=True)
class Descent:
    """Where the height probe goes: the probe tip's (x, y), the palm yaw, the tip's z at the start
    (``hover``) and at the lowest end (``bottom``), and the speed (m/s) of the descent."""

    x: float
    y: float
    yaw: float
    hover: float
    bottom: float
    speed: float


class TouchHeightPolicy:
    """The initial grasp from the estimate and the measured top (see the module docstring). ``random`` draws
    x, y, yaw and mode (and the fallback height); ``grip_depth`` m of the open fingertips below the top;
    ``hover`` / ``bottom`` the descent's probe-tip heights (m, world), ``speed`` its speed (m/s);
    ``box_center`` where the palm turns to, so that the hand trails the probe towards the box's inside."""

    measures_height = True
    """Read by the tree: a ``Height by touch`` leaf runs before the initial grasp."""

    def __init__(self, random: RandomGraspPolicy, *, grip_depth: float = DEFAULT_GRIP_DEPTH, hover: float,
                 bottom: float, speed: float, box_center: tuple[float, float]) -> None:
        if not 0.0 <= grip_depth <= MAX_GRIP_DEPTH:
            raise ValueError(f"grip_depth must lie in 0..{MAX_GRIP_DEPTH:.3f} m (got {grip_depth})")
        if bottom >= hover or speed <= 0:
            raise ValueError(f"the descent needs bottom < hover and speed > 0 (got {bottom}, {hover}, {speed})")
        self.random, self.grip_depth = random, float(grip_depth)
        self.hover, self.bottom, self.speed = float(hover), float(bottom), float(speed)
        self.box_center = (float(box_center[0]), float(box_center[1]))
        self.name = f"height by touch (grip {100 * self.grip_depth:.1f} cm below the top)"

    def descent(self, x: float, y: float, lead: float) -> Descent:
        """The descent over the estimate (x, y): the palm yawed so that the probe (``lead``: the palm-frame
        angle of the probe finger) points away from the box centre, the hand behind it on the inside."""
        cx, cy = self.box_center
        away = math.atan2(y - cy, x - cx) if math.hypot(x - cx, y - cy) > 1e-6 else 0.0
        return Descent(float(x), float(y), away - lead, self.hover, self.bottom, self.speed)

    def palm_z(self, top: float) -> float:
        """The palm underside's z for a measured top: the open fingertips (``FINGER_REACH`` below the palm)
        ``grip_depth`` below it, never below the grasp floor."""
        return max(float(top) - self.grip_depth + self.random.finger_reach, self.random.z_floor)

    def __call__(self, x: float, y: float, *, rng: np.random.Generator,
                 footprint: tuple[float, float, float] | None = None,
                 top: float | None = None) -> tuple[GraspPose, GripperMode]:
        s = self.random.sample(x, y, rng=rng, footprint=footprint)
        if top is None:  # nothing felt: the random height
            return s.pose, s.mode
        p = s.pose
        return GraspPose(p.x, p.y, self.palm_z(top), p.theta), s.mode


@dataclass(frozen=True)
class TouchInitialOptions(RandomInitialOptions):
    """``policy.initial: {type: touch}``: the palm height from the object's top, measured by a guarded descent
    over the estimate before the first grasp (docs/method.md#height-by-touch); x, y, yaw, mode and the
    fallback height (the descent felt nothing) as ``random``, with its options."""

    BACKEND: ClassVar[str] = "gws.planners.touch_height:build_touch_initial"
    type: str = "touch"
    grip_depth: float = spec(DEFAULT_GRIP_DEPTH, lo=0.0, hi=round(MAX_GRIP_DEPTH, 4),
                             doc="m of the open fingertips below the measured top (cut at the grasp floor; chosen on "
                                 "the validation objects: docs/protocol.md)")
    descent_speed: float = spec(0.05, lo=0.005, hi=0.2, doc="m/s of the guarded descent onto the object")


def build_touch_initial(options: TouchInitialOptions, config: Any) -> TouchHeightPolicy:
    ws = config.workspace
    random = RandomGraspPolicy(ws.table_height, align_aspect=options.align_aspect, align_sigma=options.align_sigma,
                               dz=(options.dz_low, options.dz_high))
    hover = ws.table_height + ws.max_object_height + HOVER_MARGIN
    bottom = ws.table_height + config.scan.probe_height  # the scan plane: a scanned object reaches it
    return TouchHeightPolicy(random, grip_depth=options.grip_depth, hover=hover, bottom=bottom,
                             speed=options.descent_speed, box_center=tuple(ws.center))
