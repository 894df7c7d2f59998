"""The paper's random grasp policy and random re-grasp adjustments (numpy only).

:class:`RandomGraspPolicy` samples a top-down grasp around an (x, y) estimate of the object: a uniform
yaw, a uniform mode among pinch / normal / wide, and offsets dx, dy uniform within +-2.5 cm (the size
of the re-grasp adjustments) and dz uniform in -2.5..+8.5 cm (configurable). The nominal palm height
is the height at which the open fingertips stop ``clearance`` above the table
(docs/sim-physics.md#the-nominal-grasp-height:
1.8 cm above the table plus the finger length), or 5 mm above the object's top when its height is known
and that is higher. No palm height is drawn below :data:`~gws.description.hand.MIN_GRASP_PALM_HEIGHT`
above the table (12.35 cm: below it the closing fingertips reach the box floor and stall there), so the
lower end of the dz range is cut at that floor. The grasp is deliberately poor: re-grasping is what
corrects it.

:func:`random_regrasp` samples the paper's adjustment uniformly within the ranges of docs/method.md#re-grasping
(dx, dy, dz in +-0.025 m, dtheta in +-pi/4) and applies it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from gws.config import ConfigError, spec
from gws.description.hand import FINGER_REACH, MIN_GRASP_PALM_HEIGHT
from gws.hal.types import GRASP_MODES, GraspPose, GripperMode, wrap_angle

REGRASP_LIMITS = np.array([0.025, 0.025, 0.025, math.pi / 4])
"""Half-ranges of the re-grasp adjustment (dx, dy, dz in m, dtheta in rad), docs/method.md#re-grasping."""

REGRASP_BINS = 5
"""Bins per adjustment dimension of the learned re-grasp policy (docs/method.md#re-grasping): the range
[-limit, +limit] of each dimension cut into this many equal bins."""


def bin_centres(limits: np.ndarray = REGRASP_LIMITS, bins: int = REGRASP_BINS) -> np.ndarray:
    """(4, bins): the centre of each bin of each dimension, lowest first."""
    width = 2 * np.asarray(limits, float) / bins
    return -np.asarray(limits, float)[:, None] + width[:, None] * (np.arange(bins)[None, :] + 0.5)


def adjustment_bins(adjustment: np.ndarray, limits: np.ndarray = REGRASP_LIMITS,
                    bins: int = REGRASP_BINS) -> np.ndarray:
    """The bin index (0..bins-1) of each dimension of an adjustment (..., 4); values at or past a limit
    fall into the outermost bin."""
    lim = np.asarray(limits, float)
    frac = (np.asarray(adjustment, float) + lim) / (2 * lim)
    return np.clip(np.floor(frac * bins).astype(np.int64), 0, bins - 1)


def bins_adjustment(indices: np.ndarray, limits: np.ndarray = REGRASP_LIMITS, bins: int = REGRASP_BINS) -> np.ndarray:
    """The adjustment (..., 4) at the centres of the bins ``indices`` (..., 4)."""
    idx = np.asarray(indices, np.int64)
    if np.any(idx < 0) or np.any(idx >= bins):
        raise ValueError(f"bin indices must lie in 0..{bins - 1}, got {idx.tolist()}")
    return np.take_along_axis(np.broadcast_to(bin_centres(limits, bins), (*idx.shape[:-1], 4, bins)),
                              idx[..., None], axis=-1)[..., 0]

DEFAULT_DZ_RANGE = (-0.025, 0.085)
"""m: the z offset about the nominal height (see :class:`RandomGraspPolicy`)."""

DEFAULT_CLEARANCE = 0.018
"""m above the table where the open fingertips stop at the nominal height
(docs/sim-physics.md#the-nominal-grasp-height)."""

OBJECT_TOP_CLEARANCE = 0.005
"""m between a known object's top and the palm underside at the nominal height."""


def grasp_floor_z(table_height: float) -> float:
    """The lowest palm-underside z of any grasp over a table at ``table_height``: the closing fingertips clear
    the floor (:data:`~gws.description.hand.MIN_GRASP_PALM_HEIGHT`)."""
    return float(table_height) + MIN_GRASP_PALM_HEIGHT


def nominal_palm_z(table_height: float, finger_reach: float, clearance: float,
                   object_height: float | None = None) -> float:
    """The nominal palm-underside height of a top-down grasp: the open fingertips (``finger_reach`` below
    the palm) ``clearance`` above the table, or the palm ``OBJECT_TOP_CLEARANCE`` above the object's top
    when its height is known and that is higher; never below :func:`grasp_floor_z`. Shared by the random
    and the vision grasp policies. ``object_height`` is what the robot measured (the vision policy's depth
    image), never the simulator's object."""
    z = table_height + finger_reach + clearance
    if object_height is not None:
        z = max(z, table_height + float(object_height) + OBJECT_TOP_CLEARANCE)
    return max(z, grasp_floor_z(table_height))


@dataclass(frozen=True)
class GraspSample:
    """One sampled grasp and the offsets it was drawn with (dx, dy, dz from the nominal pose)."""

    pose: GraspPose
    mode: GripperMode
    offsets: tuple[float, float, float]


class RandomGraspPolicy:
    """Random top-down grasps around an object estimate, from a seeded numpy Generator.

    ``table_height`` is the z of the box floor; ``finger_reach`` the open fingertips' reach below the
    palm underside; ``clearance`` how far above the table the fingertips stop at the nominal height;
    ``dxy`` the half-range of the uniform x/y offsets; ``dz`` the half-range of the z offset or its
    (lo, hi) range, its lower end cut at the floor (dz is drawn uniform in max(lo, floor - nominal)..hi,
    with the floor :func:`grasp_floor_z`); ``modes`` the modes drawn from; ``z_limits`` optional (lo, hi)
    absolute bounds the palm height is clipped to (never below the floor).

    The default z range, -2.5 to +8.5 cm about the nominal height, is wider upwards than the re-grasp
    step: the paper samples the initial grasp from "the rest of the parameter space" (height included),
    and a random grasp only a re-grasp step from the nominal one succeeds far more often in simulation than
    the paper's 24 % (docs/simulator.md#realism).

    Beyond the paper, the policy receives the estimated footprint (semi-axes a >= b and the yaw of a, from
    the ellipse model of touch localization): when a / b is at least ``align_aspect`` (0 = never, the
    paper's uniform yaw), the palm's yaw is the footprint's major axis plus N(0, ``align_sigma``), so that
    the fingers (which close along the palm's y axis) close across the short side, as the vision policy's
    grasp does (:mod:`gws.planners.vision`)."""

    def __init__(self, table_height: float, *, finger_reach: float = FINGER_REACH,
                 clearance: float = DEFAULT_CLEARANCE, dxy: float = 0.025,
                 dz: float | tuple[float, float] = DEFAULT_DZ_RANGE,
                 modes: tuple[GripperMode, ...] = GRASP_MODES, rng: np.random.Generator | None = None,
                 seed: int | None = None, z_limits: tuple[float, float] | None = None,
                 align_aspect: float = 0.0, align_sigma: float = 0.3) -> None:
        dz_range = (-float(dz), float(dz)) if isinstance(dz, int | float) else (float(dz[0]), float(dz[1]))
        if dxy < 0 or dz_range[0] > dz_range[1]:
            raise ValueError(f"offset ranges must be non-empty (dxy={dxy}, dz={dz})")
        if not modes:
            raise ValueError("modes must name at least one gripper mode")
        self.table_height = float(table_height)
        self.finger_reach = float(finger_reach)
        self.clearance = float(clearance)
        self.dxy = float(dxy)
        self.dz_range = dz_range
        self.modes = tuple(GripperMode.parse(m) for m in modes)
        self.rng = rng if rng is not None else np.random.default_rng(seed)
        self.z_limits = z_limits
        self.z_floor = grasp_floor_z(self.table_height)
        if align_aspect != 0 and align_aspect < 1 or align_sigma < 0:
            raise ValueError(f"align_aspect must be 0 (never) or >= 1, align_sigma >= 0 (got {align_aspect}, "
                             f"{align_sigma})")
        self.align_aspect, self.align_sigma = float(align_aspect), float(align_sigma)

    def nominal_z(self, object_height: float | None = None) -> float:
        """The palm-underside height before the dz offset (:func:`nominal_palm_z`)."""
        return nominal_palm_z(self.table_height, self.finger_reach, self.clearance, object_height)

    def aligned(self, footprint: tuple[float, float, float] | None) -> bool:
        """Whether a grasp on this estimated footprint (a, b, yaw) follows its major axis."""
        if footprint is None or self.align_aspect <= 0:
            return False
        a, b, _ = footprint
        return a >= self.align_aspect * max(b, 1e-6)

    def sample(self, x: float, y: float, object_height: float | None = None, *,
               rng: np.random.Generator | None = None,
               footprint: tuple[float, float, float] | None = None) -> GraspSample:
        """A random grasp around (x, y), drawn from ``rng`` (default: the policy's own Generator); with an
        elongated ``footprint`` (a, b, yaw), the palm along its major axis (see the class docstring)."""
        rng = self.rng if rng is None else rng
        dx, dy = rng.uniform(-self.dxy, self.dxy, 2)
        nominal = self.nominal_z(object_height)
        lo = max(self.dz_range[0], self.z_floor - nominal)
        dz = rng.uniform(lo, max(self.dz_range[1], lo))
        theta = rng.uniform(-math.pi, math.pi)
        if self.aligned(footprint):
            assert footprint is not None
            theta = footprint[2] + self.align_sigma * float(rng.standard_normal())
        mode = self.modes[int(rng.integers(len(self.modes)))]
        z = nominal + dz
        if self.z_limits is not None:
            z = min(max(z, self.z_limits[0], self.z_floor), max(self.z_limits[1], self.z_floor))
        pose = GraspPose(float(x + dx), float(y + dy), float(z), wrap_angle(float(theta)))
        return GraspSample(pose, mode, (float(dx), float(dy), float(dz)))

    def __call__(self, x: float, y: float, object_height: float | None = None, *,
                 rng: np.random.Generator | None = None,
                 footprint: tuple[float, float, float] | None = None) -> tuple[GraspPose, GripperMode]:
        s = self.sample(x, y, object_height, rng=rng, footprint=footprint)
        return s.pose, s.mode


def sample_adjustment(rng: np.random.Generator, limits: np.ndarray = REGRASP_LIMITS) -> np.ndarray:
    """A re-grasp adjustment (dx, dy, dz, dtheta) uniform within +-``limits``, shape (4,)."""
    return rng.uniform(-limits, limits)


def random_regrasp(pose: GraspPose, rng: np.random.Generator, limits: np.ndarray = REGRASP_LIMITS, *,
                   table_height: float | None = None) -> tuple[GraspPose, np.ndarray]:
    """``pose`` moved by a uniform random adjustment within the re-grasp ranges (docs/method.md#re-grasping);
    returns (new pose, delta). With ``table_height`` the new palm height is kept at or above the grasp floor
    (:func:`grasp_floor_z`); without, the caller clips it (``gws.app.wiring.pose_limits`` does)."""
    d = sample_adjustment(rng, limits)
    new = pose.offset(float(d[0]), float(d[1]), float(d[2]), float(d[3]))
    if table_height is not None and new.z < grasp_floor_z(table_height):
        new = GraspPose(new.x, new.y, grasp_floor_z(table_height), new.theta)
    return new, d


@dataclass(frozen=True)
class RandomInitialOptions:
    """``policy.initial: {type: random}``: the paper's random initial grasp around the location estimate."""

    BACKEND: ClassVar[str] = "gws.planners.grasp_sampler:build_random_initial"
    type: str = "random"
    align_aspect: float = spec(1.5, lo=0.0, hi=100.0,
                               doc="estimated footprint a / b from which the palm follows its major axis (0 = never, "
                                   "the paper's uniform yaw; 1.5 chosen on the validation objects: docs/protocol.md, "
                                   "docs/localization.md#the-footprint-for-the-grasp)")
    align_sigma: float = spec(0.3, lo=0.0, hi=3.2, doc="rad of noise on that yaw")
    dz_low: float = spec(DEFAULT_DZ_RANGE[0], lo=-0.1, hi=0.2,
                         doc="m: the lower end of the palm height offset about the nominal (cut at the grasp floor; "
                             "chosen on the validation objects: docs/protocol.md)")
    dz_high: float = spec(DEFAULT_DZ_RANGE[1], lo=-0.1, hi=0.2, doc="m: its upper end")

    def __post_init__(self) -> None:
        if self.dz_low > self.dz_high:
            raise ConfigError("", "policy.initial.dz_low", self.dz_low,
                              f"at most policy.initial.dz_high ({self.dz_high})")


def build_random_initial(options: RandomInitialOptions, config: Any) -> RandomGraspPolicy:
    return RandomGraspPolicy(config.workspace.table_height, align_aspect=options.align_aspect,
                             align_sigma=options.align_sigma, dz=(options.dz_low, options.dz_high))
