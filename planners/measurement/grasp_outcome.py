"""Beyond the paper: a closed grasp as a measurement of the object's pose and footprint (:class:`GraspOutcomeModel`).

A grasp closes the 3F's three fingers on whatever lies between them. What the robot observes of it, per finger
(:class:`GraspOutcome`, from the grasp's pre-lift record): the finger position 0-255 where it stopped (the
3F's gPOx: a finger that met nothing closes to the end, one that met the object stalls where its pad met it)
and whether its fingertip pad felt a force above ``contact_force`` (the OptoForce magnitude).

The hand's kinematics (:mod:`gws.description.hand`) turn a position into where the pad is: the position is the
finger's progress along its staged closing (the proximal phalanx first, the distal kept parallel to the palm
normal, then the medial, then the distal curl; 0 open, 255 closed: how the simulated 3F reports it,
``gws.sim_backend.finger_model``), so in the palm's plane each finger's pad moves along one line, from its open
place towards the opposite finger(s), by :func:`pad_travel` (position). A particle (an object centre and, from
the filter's shape model, its footprint: an ellipse (a, b, yaw), a disk, or ``point_radius`` for the occupancy
model's points) predicts, per finger, how far along that line the pad travels before it meets the footprint
grown by the finger's half width (:func:`line_entry`), or that it meets nothing. The likelihood of the outcome:

* a stalled finger: a normal of the observed travel minus the predicted one, of std ``stall_sigma`` when the
  pad felt the touch and ``link_sigma`` when it did not (a phalanx met the object, further out on the finger),
  over a floor ``stray_weight`` (the object slid while the hand squeezed it). The 3F is under-actuated: once
  the proximal phalanx meets the object the medial and distal curl on, and the position counts that curl too
  (the simulated gripper as the real one), so the observed travel is only an upper bound of where the pad met
  the object: an observed travel *beyond* the predicted one has the wider std ``curl_sigma`` (at least the
  stall's), one short of it the stall's;
* the fingers that closed freely rule out the particles whose footprint lay in their paths, but a grasp may
  have passed over the object (the grasp too high, the object pushed aside): ``miss_weight`` is the
  probability of that, the factor of the free fingers ``miss + (1 - miss) * [no free path crosses the
  footprint]``. A free finger whose pad felt a touch on its way (its peak force over the record above
  ``contact_force``: ``pushed``, in the trace) pushed the object aside; it rules out its path all the same
  (letting it rule out nothing did worse on the validation objects, docs/protocol.md).

When the belief explains a grasp that touched poorly (its weighted mean factor below ``reset_level``), a share
``reset_share`` of the mass goes to particles drawn where the touch says the object is (sensor resetting, as
the scan models do): a random stalled finger's pad, the object's centre beyond it along the finger's closing
line by the footprint's extent in that direction.

Vectorised numpy in float32 where the particles are; depends on numpy and the hand's description only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from gws.description.hand import (
    FINGER_BASES,
    FINGERS,
    PAD_OFFSET,
    PAD_SIZE,
    PHALANX_LENGTHS,
    PHALANX_WIDTH,
    SCISSOR_ANGLES,
    closing_configuration,
    closing_progress,
)
from gws.planners.measurement.model import Injection, ShapeState, TouchModel

FloatArray = npt.NDArray[np.float32]

FINGER_HALF_WIDTH = PHALANX_WIDTH / 2
"""m: half the finger's width, by which the footprint is grown (the finger's line is its centre line)."""
PAD_HALF = PAD_SIZE[2] / 2
"""m: the pad's surface ahead of its centre along the closing direction: the footprint grown by the finger's
half width is met that much less early than by the pad's face (``measure`` adds back the difference)."""


_configuration = np.vectorize(lambda p: closing_configuration(closing_progress(p)), otypes=[float, float, float])


def configuration(position: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint angles (q1, q2, q3) of a finger at ``position`` (0-255) along its free closing path
    (:func:`gws.description.hand.closing_configuration`: the proximal with the distal kept vertical, the
    medial, the distal), element by element."""
    return _configuration(np.asarray(position, np.float64))


def pad_offset(position: npt.ArrayLike) -> np.ndarray:
    """m: the pad centre's horizontal offset from the finger's base along its closing direction at
    ``position`` (forward kinematics of the three phalanges in the finger's plane; negative: outwards)."""
    q1, q2, q3 = configuration(position)
    t2, t3 = q1 + q2, q1 + q2 + q3
    across, along = PAD_OFFSET
    return (PHALANX_LENGTHS[0] * np.sin(q1) + PHALANX_LENGTHS[1] * np.sin(t2)
            + across * np.cos(t3) + along * np.sin(t3))


def pad_travel(position: npt.ArrayLike) -> np.ndarray:
    """m the pad has moved inwards from its open place at ``position`` (0-255): the furthest it has been
    on the way there (past the proximal stage the curling pad moves back out and up, but the finger's
    links still sweep the ground it covered)."""
    return np.interp(np.asarray(position, np.float64), _GRID, _REACH)


_GRID = np.arange(256, dtype=np.float64)
_REACH = np.maximum.accumulate(pad_offset(_GRID) - pad_offset(0.0))
"""The pad's inward travel at every position 0-255 (:func:`pad_travel`'s table)."""
_OPEN_OFFSET = float(pad_offset(0.0))


def travel_position(travel: npt.ArrayLike) -> np.ndarray:
    """The finger position (0-255, float) at which the pad has travelled ``travel`` m inwards (the inverse of
    :func:`pad_travel` over the proximal stage, where it rises; 255 beyond its reach)."""
    top = int(np.argmax(_REACH >= _REACH[-1] - 1e-12))
    t = np.asarray(travel, np.float64)
    return np.where(t >= _REACH[top], 255.0, np.interp(t, _REACH[:top + 1], _GRID[:top + 1]))


def finger_lines(pose: tuple[float, float, float, float], mode: str,
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Per finger (A, B, C) of a grasp at ``pose`` (x, y, z, theta) in ``mode`` (pinch, basic/normal, wide,
    scissor): where its pad starts in the world's plane (3, 2) and its unit closing direction (3, 2)."""
    x, y, _, theta = pose
    s = SCISSOR_ANGLES.get("basic" if mode == "normal" else mode)
    if s is None:
        raise ValueError(f"mode {mode!r}: expected one of {', '.join(sorted(SCISSOR_ANGLES))} or normal")
    palm_dirs = {"A": (0.0, -1.0), "B": (-math.sin(s), math.cos(s)), "C": (math.sin(s), math.cos(s))}
    c, sn = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -sn], [sn, c]])
    o0 = _OPEN_OFFSET
    starts, dirs = [], []
    for f in FINGERS:
        d = np.asarray(palm_dirs[f])
        starts.append(np.array([x, y]) + rot @ (np.asarray(FINGER_BASES[f]) + o0 * d))
        dirs.append(rot @ d)
    return np.array(starts), np.array(dirs)


@dataclass(frozen=True)
class GraspOutcome:
    """What one closed grasp showed the robot: its ``pose`` (x, y, z, theta), ``mode``, and per finger A, B,
    C the final ``positions`` (0-255) and the pad force magnitudes ``forces`` (N) when it stopped."""

    pose: tuple[float, float, float, float]
    mode: str
    positions: tuple[float, float, float]
    forces: tuple[float, float, float]
    peaks: tuple[float, float, float] | None = None
    """The largest pad force magnitude (N) per finger over the whole record (None: not known, the final
    ``forces`` stand in): a finger that closed freely after a touch pushed the object aside on its way."""

    @classmethod
    def from_record(cls, record: object, window_s: float = 0.1) -> GraspOutcome:
        """From a grasp record (:class:`~gws.skills.interaction.GraspRecord`, pre-lift): the positions of its
        last controls row and the mean pad force magnitudes of its last ``window_s`` of samples."""
        t = np.asarray(record.t, np.float64)  # type: ignore[attr-defined]
        if t.size == 0:
            raise ValueError("the grasp record holds no samples: nothing was observed")
        haptics = np.asarray(record.haptics, np.float64)  # type: ignore[attr-defined]
        controls = np.asarray(record.controls, np.float64)  # type: ignore[attr-defined]
        recent = t >= t[-1] - window_s
        forces = haptics[recent][:, [4 * i for i in range(len(FINGERS))]].mean(axis=0)
        pose = tuple(float(v) for v in record.pose.as_array())  # type: ignore[attr-defined]
        mode = record.mode.name.lower()  # type: ignore[attr-defined]
        peaks = haptics[:, [4 * i for i in range(len(FINGERS))]].max(axis=0)
        return cls(pose, mode, tuple(float(v) for v in controls[-1, 1:4]),  # type: ignore[arg-type]
                   tuple(float(v) for v in forces), tuple(float(v) for v in peaks))  # type: ignore[arg-type]


def line_entry(starts: np.ndarray, dirs: np.ndarray, xy: FloatArray, a: FloatArray, b: FloatArray,
               yaw: FloatArray) -> FloatArray:
    """(F, n) distance along each line (F starts and unit directions, (F, 2)) at which it enters each ellipse
    (centres ``xy`` (2, n), semi-axes a, b (n,), yaw (n,)); 0 when the line starts inside, inf when it misses
    or the ellipse lies behind its start."""
    c, s = np.cos(yaw)[None, :], np.sin(yaw)[None, :]
    dx = starts[:, 0:1].astype(np.float32) - xy[0][None, :]
    dy = starts[:, 1:2].astype(np.float32) - xy[1][None, :]
    ux, uy = dirs[:, 0:1].astype(np.float32), dirs[:, 1:2].astype(np.float32)
    px, py = c * dx + s * dy, -s * dx + c * dy  # the start in each ellipse's frame
    vx, vy = c * ux + s * uy, -s * ux + c * uy
    ia, ib = 1.0 / (a * a)[None, :], 1.0 / (b * b)[None, :]
    qa = vx * vx * ia + vy * vy * ib
    qb = 2.0 * (px * vx * ia + py * vy * ib)
    qc = px * px * ia + py * py * ib - 1.0
    disc = qb * qb - 4.0 * qa * qc
    root = np.sqrt(np.maximum(disc, 0.0))
    t_in, t_out = (-qb - root) / (2.0 * qa), (-qb + root) / (2.0 * qa)
    t = np.where(qc <= 0.0, 0.0, t_in)
    return np.where((disc < 0.0) | (t_out < 0.0), np.float32(np.inf), t).astype(np.float32)


@dataclass(frozen=True)
class GraspOutcomeModel:
    """The likelihood of a closed grasp's outcome given a particle (the module's docstring); the filter's
    :meth:`~gws.planners.particle_filter.ParticleFilter.update_outcome` calls it through
    :class:`~gws.planners.measurement.model.OutcomeModel`, reading the particles' footprints from the filter's
    own shape model (:meth:`~gws.planners.measurement.model.TouchModel.ellipses` /
    :meth:`~gws.planners.measurement.model.TouchModel.radii`)."""

    stall_sigma: float = 0.02
    link_sigma: float = 0.02
    curl_sigma: float = 0.04
    miss_weight: float = 0.3
    stray_weight: float = 0.02
    closed_position: float = 250.0
    contact_force: float = 1.0
    point_radius: float = 0.03
    reset_level: float = 0.05
    reset_share: float = 0.3

    def __post_init__(self) -> None:
        checks = (("stall_sigma", self.stall_sigma > 0, "> 0"), ("link_sigma", self.link_sigma > 0, "> 0"),
                  ("curl_sigma", self.curl_sigma > 0, "> 0"), ("miss_weight", 0 <= self.miss_weight <= 1, "in [0, 1]"),
                  ("stray_weight", 0 < self.stray_weight <= 1, "in (0, 1]"),
                  ("closed_position", 0 < self.closed_position <= 255, "in (0, 255]"),
                  ("contact_force", self.contact_force >= 0, ">= 0"), ("point_radius", self.point_radius > 0, "> 0"),
                  ("reset_level", 0 <= self.reset_level <= 1, "in [0, 1]"),
                  ("reset_share", 0 <= self.reset_share < 1, "in [0, 1)"))
        for name, ok, allowed in checks:
            if not ok:
                raise ValueError(f"{name} = {getattr(self, name)!r}: allowed {allowed}")

    # ------------------------------------------------------------------ the observation
    def fingers(self, outcome: GraspOutcome) -> dict[str, np.ndarray]:
        """Per finger: ``starts`` (3, 2) and ``dirs`` (3, 2) of its line, ``travel`` (3,) the observed pad
        travel, ``stalled``, ``pad`` and ``pushed`` (3,) bool (stopped short of ``closed_position``; its pad
        felt it; closed freely after its pad felt a touch on the way)."""
        starts, dirs = finger_lines(outcome.pose, outcome.mode)
        pos = np.asarray(outcome.positions, np.float64)
        stalled = pos < self.closed_position
        peaks = np.asarray(outcome.forces if outcome.peaks is None else outcome.peaks, np.float64)
        return {"starts": starts, "dirs": dirs, "travel": pad_travel(pos), "stalled": stalled,
                "pad": stalled & (np.asarray(outcome.forces, np.float64) > self.contact_force),
                "pushed": ~stalled & (peaks > self.contact_force),
                "reach": np.full(3, float(pad_travel(self.closed_position)))}

    def _footprints(self, state: ShapeState, shapes: TouchModel, n: int,
                    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        ellipses = shapes.ellipses(state)
        if ellipses is not None:
            return ellipses
        radii = shapes.radii(state)
        r = np.full(n, self.point_radius, np.float32) if radii is None else radii.astype(np.float32)
        return r, r, np.zeros(n, np.float32)

    def predicted_positions(self, pose: tuple[float, float, float, float], mode: str, centre: tuple[float, float],
                            a: float, b: float | None = None, yaw: float = 0.0) -> np.ndarray:
        """(3,) the positions at which fingers A, B, C would stall on an ellipse (``a``, ``b`` (default a),
        ``yaw``) at ``centre`` that stays put (255: a finger that meets nothing): the model's own prediction,
        for synthetic outcomes and checks."""
        starts, dirs = finger_lines(pose, mode)
        xy = np.asarray(centre, np.float32).reshape(2, 1)
        b = a if b is None else b
        g = FINGER_HALF_WIDTH
        entry = line_entry(starts, dirs, xy, np.float32([a + g]), np.float32([b + g]), np.float32([yaw]))[:, 0]
        travel = entry.astype(np.float64) + (FINGER_HALF_WIDTH - PAD_HALF)
        reach = float(pad_travel(self.closed_position))
        met = np.isfinite(travel) & (travel < reach)
        return np.where(met, travel_position(np.where(met, travel, 0.0)), 255.0)

    # ------------------------------------------------------------------ the filter's interface (OutcomeModel)
    def measure(self, xy: FloatArray, state: ShapeState, outcome: GraspOutcome, shapes: TouchModel,
                lo: FloatArray, hi: FloatArray) -> tuple[FloatArray, FloatArray | None]:
        """The weight factors (n,) of ``outcome`` for the particles (2, n) with their shapes; nothing moves."""
        n = xy.shape[1]
        obs = self.fingers(outcome)
        a, b, yaw = self._footprints(state, shapes, n)
        grow = np.float32(FINGER_HALF_WIDTH)
        entry = line_entry(obs["starts"], obs["dirs"], xy, a + grow, b + grow, yaw)  # (3, n)
        entry += np.float32(FINGER_HALF_WIDTH - PAD_HALF)  # where the pad's face, not the grown outline, meets it
        factor = np.ones(n, np.float64)
        free_clear = np.ones(n, bool)
        for f in range(len(FINGERS)):
            if obs["stalled"][f]:
                sigma = self.stall_sigma if obs["pad"][f] else self.link_sigma
                met = np.isfinite(entry[f])
                slack = np.float64(obs["travel"][f]) - np.where(met, entry[f], 0.0).astype(np.float64)
                d = slack / np.where(slack > 0, max(sigma, self.curl_sigma), sigma)
                g = np.where(met, np.exp(-0.5 * np.square(d)), 0.0)
                factor *= self.stray_weight + (1.0 - self.stray_weight) * g
            else:  # a free finger that touched on its way ("pushed") counts as free: the validation's choice
                free_clear &= ~(entry[f] < obs["reach"][f])
        factor *= self.miss_weight + (1.0 - self.miss_weight) * free_clear
        return factor.astype(np.float32), None

    def sensor_reset(self, outcome: GraspOutcome, prior: FloatArray, factor: FloatArray, xy: FloatArray,
                     state: ShapeState, shapes: TouchModel, lo: FloatArray, hi: FloatArray,
                     rng: np.random.Generator) -> Injection | None:
        """Particles drawn where the stalled fingers say the object is, when the belief (weights ``prior``)
        explains the outcome poorly (mean factor below ``reset_level``): 4k candidates, each with the shape of
        a random particle and its centre beyond a random stalled finger's pad along that finger's line (up to
        twice the footprint's extent there) and across it (normal, the extent's std), of which k (a fifth of
        the particles) are drawn in proportion to this model's factor; None when no finger stalled or the
        belief explains the outcome well enough. Draws, in this order: the shapes to copy, the fingers, the
        uniform and normal offsets, the choice."""
        obs = self.fingers(outcome)
        touched = np.flatnonzero(obs["stalled"])
        explained = float(np.dot(prior.astype(np.float64), factor.astype(np.float64)) / max(float(prior.sum()), 1e-30))
        if touched.size == 0 or explained >= self.reset_level or self.reset_share <= 0:
            return None
        n = xy.shape[1]
        k = max(1, n // 5)
        m = 4 * k
        idx = rng.integers(0, n, m)
        fi = touched[rng.integers(0, touched.size, m)]
        picked = tuple(v[idx] for v in state)
        a, b, yaw = self._footprints(picked, shapes, m)
        d = obs["dirs"][fi]
        phi = np.arctan2(d[:, 1], d[:, 0]) - yaw.astype(np.float64)
        extent = np.hypot(a * np.cos(phi), b * np.sin(phi)) + PAD_HALF
        pad = obs["starts"][fi] + obs["travel"][fi][:, None] * d
        along = 2.0 * extent * rng.random(m)
        across = extent * rng.standard_normal(m)
        normal = np.stack([-d[:, 1], d[:, 0]], axis=1)
        centre = pad + along[:, None] * d + across[:, None] * normal
        centre = np.clip(centre, lo.astype(np.float64), hi.astype(np.float64)).astype(np.float32)
        w = self.measure(np.ascontiguousarray(centre.T), picked, outcome, shapes, lo, hi)[0].astype(np.float64)
        chosen = rng.choice(m, size=k, p=w / w.sum())
        centre, picked = centre[chosen], tuple(v[chosen] for v in picked)
        share = self.reset_share * (1.0 - explained / self.reset_level) if self.reset_level > 0 else self.reset_share
        return Injection(share=float(share), xy=centre, state=picked)
