"""Touch localization: ScanWorkspace line-scans the box with one finger as a probe; Localize reads the
belief out. The particle filter and the scan planner come from :mod:`gws.planners`, each line's motion
from the probe-line skill (:mod:`gws.skills.probe`)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status

from gws.behaviors.base import HardwareBehaviour, blackboard
from gws.planners.particle_filter import ParticleFilter
from gws.planners.scan import ScanLine, ScanPlanner, ScanSettings
from gws.planners.touch_observations import ScanResult
from gws.skills.decisions import deciding
from gws.skills.probe import POSTURE_STAGES, LineOutcome, ProbeGeometry, ProbeLine


def clip_line(line: ScanLine, lo: tuple[float, float], hi: tuple[float, float], probe: ProbeGeometry,
              clearance: float = 0.005) -> ScanLine | None:
    """The part of ``line`` the probe can sweep with the whole hand inside the box ``lo``..``hi``
    (shrunk by ``clearance``): the hand's footprint trails the probe by ``probe.rear`` and spans
    ``probe.half_width`` to each side. None when no part of it is reachable."""
    (sx, sy), (ex, ey) = line.start, line.end
    length = math.hypot(ex - sx, ey - sy)
    if length <= 0:
        return None
    ux, uy = (ex - sx) / length, (ey - sy) / length
    t_lo, t_hi = 0.0, length
    corners = [(-probe.rear, -probe.half_width), (-probe.rear, probe.half_width),
               (0.0, -probe.half_width), (0.0, probe.half_width)]
    for back, side in corners:
        # corner(t) = start + t u + back u + side n, with n = (-uy, ux); keep it inside on both axes
        for axis, (p0, u, n) in enumerate(((sx, ux, -uy), (sy, uy, ux))):
            c0 = p0 + back * u + side * n
            lo_a, hi_a = lo[axis] + clearance, hi[axis] - clearance
            if abs(u) < 1e-12:
                if not lo_a <= c0 <= hi_a:
                    return None
                continue
            a, b = (lo_a - c0) / u, (hi_a - c0) / u
            t_lo, t_hi = max(t_lo, min(a, b)), min(t_hi, max(a, b))
    if t_hi - t_lo < 1e-3:
        return None
    return ScanLine((sx + t_lo * ux, sy + t_lo * uy), (sx + t_hi * ux, sy + t_hi * uy), line.z)


class ScanWorkspace(HardwareBehaviour):
    """Scan: line scans of the scan plane until contact (fingertip force above the threshold) or the end
    of the line, each folded into the particle filter. The next line comes from the planner (the paper's
    fixed pattern, or the most informative line for the current belief).

    Each line is one run of the probe-line skill (:class:`gws.skills.probe.ProbeLine`): move_to above its
    start at ``hover_height`` (probe tip above the floor), tare the sensors, a slow guarded descent, the
    sweep until a touch or the line's end, a short back-off along the line, then straight up. A descent
    that meets something (a touch, or the arm stopped short by its force limit) rises, and this behaviour
    sweeps the line the other way instead. A touch felt by the probe finger is a contact
    at the probe tip, one felt by another finger a contact where that finger's sensor is
    (``ProbeGeometry.touch_points``; without them, the line ends as free up to that point); a sweep the
    arm stopped short without a touch (a phalanx or the palm met the object) is free up to there.
    Guarded moves pass ``force_limit=scan.stop_force`` to the arm's ``move_linear``.

    HAL: gripper.set_mode/go_to (probe posture), arm.move_to / move_linear / stop / pose,
    sensors.tare / read.
    Blackboard: writes belief (the ParticleFilter), probes (list of dicts: start, end, contact, palm path),
    beliefs (a BeliefSnapshot after each scan), estimate, spread."""

    def __init__(self, scan_cfg: ScanSettings, make_filter: Callable[[np.random.Generator], ParticleFilter],
                 box_center: tuple[float, float], box_size: tuple[float, float], floor_z: float,
                 probe: ProbeGeometry, name: str = "Scan") -> None:
        super().__init__(name)
        self.cfg, self.make_filter, self.probe = scan_cfg, make_filter, probe
        self.box_center, self.box_size, self.floor_z = box_center, box_size, floor_z
        self.probe_index = "ABC".index(scan_cfg.probe_finger)
        use_push = bool(probe.push_axes) and self.cfg.push_alarm > 0
        self.push_axes = np.asarray(probe.push_axes, float) if use_push else None
        self.keys(write=("belief", "probes", "beliefs", "estimate", "spread"))
        self.rng: np.random.Generator | None = None

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        self.rng = kwargs.get("rng")
        if self.rng is None:
            raise KeyError(f"{self.name}: setup() needs rng=")

    def initialise(self) -> None:
        assert self.rng is not None
        self.pf = self.make_filter(self.rng)
        # lines run at least the hand's half width from the side walls; clip_line shortens them lengthwise
        lateral = 1 if self.cfg.fixed_axis == "x" else 0
        size = list(self.box_size)
        size[lateral] = max(size[lateral] - 2 * self.probe.half_width, 1e-3)
        self.planner = ScanPlanner(self.cfg, self.box_center, (size[0], size[1]), floor_z=self.floor_z,
                                   rng=self.rng)
        half = np.asarray(self.box_size) / 2
        self.box_lo = (self.box_center[0] - half[0], self.box_center[1] - half[1])
        self.box_hi = (self.box_center[0] + half[0], self.box_center[1] + half[1])
        # the extra lines: candidates across the whole box, each as the hand can sweep it (a wall-side
        # object is scanned from the side it can be reached from), chosen by the belief's own shapes
        self.extra = ScanPlanner(dataclasses.replace(self.cfg, pattern="info_gain", allow_repeats=True),
                                 self.box_center, self.box_size, floor_z=self.floor_z, rng=self.rng,
                                 reach=lambda line: clip_line(line, self.box_lo, self.box_hi, self.probe))
        self.extra_scans = 0
        self.bb.belief = self.pf
        self.bb.probes, self.bb.beliefs = [], []
        self.skipped = 0
        self.pending: ScanLine | None = None
        self.reversed = False
        self.stage = "posture"
        self.line: ScanLine | None = None
        self.sweep: ProbeLine | None = None
        self.booked = False
        self.feedback_message = ""

    @property
    def phase(self) -> str:
        """The stage (posture, next, ...) or, while a line is swept, the probe-line skill's phase."""
        if self.stage == "line" and self.sweep is not None:
            return self.sweep.phase.value
        return self.stage

    # one stage per tick at most; each only issues commands or polls
    def step(self) -> Status:
        assert self.robot is not None
        gripper = self.robot.gripper
        if self.stage in POSTURE_STAGES:
            self.stage = self.probe.posture_step(gripper, self.stage)
            if self.stage == "ready":
                self.stage = "next"
        elif self.stage == "next":
            if self.pending is not None:  # the reverse of a line whose start was blocked
                self.line, self.pending, self.reversed = self.pending, None, True
            else:
                pf = self.pf
                with deciding("Scan planner"):
                    planned = self.planner.next_line(pf.particles, pf.weights, pf.predicted_touches)
                if planned is None and self._more_needed():
                    with deciding("Scan planner"):
                        planned = self.extra.best_line(pf.particles, pf.weights, pf.predicted_touches)
                    self.extra_scans += 1
                if planned is None:
                    return self._finish()
                self.planned = planned
                self.line = clip_line(planned, self.box_lo, self.box_hi, self.probe)
                self.reversed = False
                if self.line is None:
                    self.skipped += 1
                    return Status.RUNNING
            self.sweep = ProbeLine(self.robot, self.line, self.probe, self.cfg, self.floor_z,
                                   probe_index=self.probe_index, push_axes=self.push_axes)
            self.booked = False
            self.stage = "line"
        elif self.stage == "line":
            assert self.sweep is not None
            done = self.sweep.update()
            outcome = self.sweep.outcome
            if outcome is not None and not self.booked:
                self.booked = True
                if outcome.blocked:  # something under the hand: weigh that, sweep this line the other way
                    assert self.line is not None
                    with deciding("Particle filter"):
                        self.pf.update(ScanResult(self.line.start, self.line.end, blocked=True))
                    if not self.reversed:
                        p = self.planned
                        self.pending = clip_line(ScanLine(p.end, p.start, p.z), self.box_lo, self.box_hi, self.probe)
                    self.skipped += self.pending is None
                else:
                    self._book(outcome)
            if done:
                self.stage = "next"
        return Status.RUNNING

    def _more_needed(self) -> bool:
        """Past the planned lines: another one while the belief is still wide and lines are left."""
        m = self.cfg
        lines = self.planner.n_planned + self.extra_scans
        return m.target_spread > 0 and self.pf.spread > m.target_spread and lines < m.max_scans

    def _book(self, outcome: LineOutcome) -> None:
        """Folds a swept line into the belief and the blackboard."""
        assert self.line is not None
        contact, stop, finger = outcome.contact, outcome.stop, outcome.finger
        end = self.line.end if stop is None or contact is not None else stop
        result = ScanResult(self.line.start, end, contact, 0 if finger is None else finger)
        with deciding("Particle filter"):
            self.pf.update(result)
        snap = self.pf.snapshot()
        self.bb.probes = [*self.bb.probes, {"start": self.line.start, "end": end, "z": self.line.z,
                                            "contact": contact, "path": outcome.path,
                                            "finger": "" if finger is None else "ABC"[finger]}]
        self.bb.beliefs = [*self.bb.beliefs, snap]
        self.bb.estimate, self.bb.spread = snap.estimate, snap.spread
        n = len(self.bb.probes)
        what = "contact" if contact else ("stopped short" if stop is not None else "free")
        self.feedback_message = f"scan {n}/{self.cfg.n_scans}: {what}, spread {100 * snap.spread:.1f} cm"

    def _finish(self) -> Status:
        snap = self.pf.snapshot()
        self.bb.estimate, self.bb.spread = snap.estimate, snap.spread
        hits = sum(p["contact"] is not None for p in self.bb.probes)
        skipped = f", {self.skipped} out of reach" if self.skipped else ""
        self.feedback_message = (f"{len(self.bb.probes)} scans, {hits} contacts{skipped}, "
                                 f"spread {100 * snap.spread:.1f} cm")
        return Status.SUCCESS


class Localize(py_trees.behaviour.Behaviour):
    """Localize: the estimate is the mean of the resampled particles, with its spread.

    With the ellipse model the footprint too: the semi-axes a >= b and the yaw of a
    (``ParticleFilter.shape_estimate``); else None.

    Blackboard: reads belief; writes estimate, spread, footprint."""

    def __init__(self, name: str = "Localize") -> None:
        super().__init__(name)
        self.bb = blackboard(self, read=("belief",), write=("estimate", "spread", "footprint"))

    def update(self) -> Status:
        pf: ParticleFilter = self.bb.belief
        self.bb.estimate, self.bb.spread = pf.estimate, pf.spread
        self.bb.footprint = pf.shape_estimate()
        x, y = self.bb.estimate
        self.feedback_message = f"({x:.3f}, {y:.3f}) ± {100 * self.bb.spread:.1f} cm"
        return Status.SUCCESS


class Localized(py_trees.behaviour.Behaviour):
    """An episode resumed after its localization (:func:`gws.app.episodes.run_episode` with ``resume``):
    the estimate, its spread and the footprint are on the blackboard already, written by the Scan and
    Localize of the episode it goes on from; succeeds at once (fails when there is no estimate).

    Blackboard: reads estimate, spread."""

    def __init__(self, name: str = "Localized") -> None:
        super().__init__(name)
        self.bb = blackboard(self, read=("estimate", "spread"))

    def update(self) -> Status:
        if not self.bb.exists("estimate") or self.bb.estimate is None:
            self.feedback_message = "no estimate on the blackboard"
            return Status.FAILURE
        x, y = self.bb.estimate
        self.feedback_message = f"({x:.3f}, {y:.3f}) (localized before)"
        return Status.SUCCESS


class OracleLocation(py_trees.behaviour.Behaviour):
    """Evaluation only: the estimate is where the object truly is (the paper's "oracle object location"
    condition), from ``oracle``, a zero-argument function of the simulator handed to this leaf alone (by
    :func:`gws.app.tree.create_root` with ``location="oracle"``; no other node sees it). It stands in for
    Scan and Localize so that grasping can be measured apart from localization; no robot has it.

    Blackboard: writes estimate, spread (0)."""

    def __init__(self, oracle: Callable[[], tuple[float, float] | None] | None = None,
                 name: str = "Oracle location") -> None:
        super().__init__(name)
        self.bb = blackboard(self, write=("estimate", "spread"))
        self.oracle = oracle

    def setup(self, **kwargs: Any) -> None:
        if self.oracle is None:
            raise KeyError(f"{self.name}: needs oracle= (the simulator's object position) from "
                           "create_root(..., location='oracle', oracle=...)")

    def update(self) -> Status:
        xy = self.oracle()
        if xy is None:
            self.feedback_message = "no object in the scene"
            return Status.FAILURE
        self.bb.estimate, self.bb.spread = (float(xy[0]), float(xy[1])), 0.0
        self.feedback_message = f"({xy[0]:.3f}, {xy[1]:.3f}) (oracle)"
        return Status.SUCCESS
