"""A kinematic wrist: the gripper's palm carried by a fixed constraint, as a stand-in for the arm.

:class:`SimWristArm` conforms to :class:`gws.hal.protocols.Arm`. The palm is held by
``createConstraint(JOINT_FIXED)`` whose target pose is moved every physics step with ``changeConstraint``
and a ``maxForce`` (docs/sim-physics.md#moving-the-palm), so the gripper pushes on what it meets with at most that
force.

- ``move_to(pose)`` goes straight up to the transit height (high enough for the fingertips to clear the
  box walls and the object), across (turning to the new yaw), and down. When a sweep test
  (``getClosestPoints`` sphere tracing against the table, the walls and the object) shows the whole
  route clear, the gripper is teleported to the goal instead: free-space transit is not what the
  simulation is for. Otherwise the route runs dynamically at ``speed``.
- ``move_linear(x, y, z, speed)`` is always dynamic and guarded: a straight line at ``speed`` that stops early
  when the arm's own estimate of the external force on the hand (:class:`~gws.sim_backend.effort.EffortMonitor`:
  the effort-based estimate the real Fetch has, with its noise, rate, latency and 15 N floor) rises by more than
  ``max(force_limit, min_force_limit)`` over its value at the start (so a lift does not stop on the grip force
  itself); ``force_limit`` defaults to, and is capped at, ``safety.max_fingertip_force``. The guard is on for
  the whole move, the settle onto its final target included; a move that settles short of its target (blocked)
  holds where the palm is, so the constraint stops pushing. The fingertip sensors are not part of the guard:
  skills read them through the HAL and stop the arm themselves. A path through a wall is refused up front.
- The transit height comes from what the robot knows: the walls and the workspace's ``max_object_height``
  (:func:`~gws.hal.limits.workspace_transit_z`), never the object's true top. The sweep test that decides a
  teleport is physics realisation, not a decision: it may look at the world.
- Simulator truth for labels and evaluation only (no decision reads it): ``guarding`` (a guarded move, its
  settle included, is running) and ``peak_static_force`` (the largest total normal force of the table and
  walls on the gripper during guarded moves since :meth:`SimWristArm.reset_peak_static_force`).

Poses are :class:`~gws.hal.types.GraspPose`: the palm underside's centre and the yaw, fingers down. Every
target is checked against the box (the palm centre stays inside the inner extent) and the height limits
of :class:`~gws.config.SafetyConfig`; violations raise :class:`~gws.hal.errors.MotionError`.

A little over 500 lines, kept whole: the move types, the teleport test and the guard share one per-step
callback and its segment state; the effort model (``effort.py``) and the drive (:class:`GuardedDrive`) are
already apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gws.config import SafetyConfig
from gws.description.hand import FINGER_REACH, PALM_HALF_HEIGHT
from gws.hal.errors import MotionError
from gws.hal.lifecycle import Lifecycle
from gws.hal.limits import check_target, checked_speed, guard_limit, workspace_transit_z
from gws.hal.types import GraspPose, wrap_angle
from gws.planners.bullet import pybullet as p
from gws.sim_backend.effort import EffortMonitor, static_normal_force
from gws.sim_backend.gripper_model import GripperBody
from gws.sim_backend.options import SimWristArmConfig
from gws.sim_backend.world import SimWorld

SWEEP_MARGIN = 0.005
"""m of clearance the sweep test demands for a teleport."""
SWEEP_RANGE = 0.10
"""m: getClosestPoints look-ahead; beyond it the path counts as clear for that distance."""
GRIPPER_RADIUS = 0.16
"""m: bound on how far a gripper point lies from the palm axis (turns move points by r * dyaw)."""
SETTLE_TOLERANCE = 3e-3
"""m: a motion counts as finished once the palm is this close to its final target, like a trajectory
controller's goal tolerance (the constraint lags a moving target by a few physics steps, millimetres at
0.2 m/s; it closes the gap within a few steps once the target stops) ..."""
SETTLE_TIMEOUT = 0.15
"""... or this many seconds after the target stopped moving (the palm may be blocked)."""
HOLD_TOLERANCE = 5e-4
"""m: a guarded move that settled within ``SETTLE_TOLERANCE`` stays guarded until the palm is this close to its target,
or ``SETTLE_TIMEOUT`` more; then, short of it (pressed on something, the fingers bent), it holds where the palm is:
a target left 3 mm inside the floor was pressed with the full 400 N drive once the guard ended (measured 441 N)."""
GUARD_BACKOFF = 0.003
"""m the palm's target goes back along the move after a guarded stop: held where the palm is, the constraint would go
on pressing what stopped it (measured 22-28 N on the floor after a 60 N stop); 3 mm frees the fingers' contact."""
GUARD_DRIVE_MARGIN = 10.0
"""N the drive of a guarded move may push past the guard's threshold (3.5 sigma of the effort estimate's change
at the default noise, so a blocked move trips the guard at once), the hand's weight carried apart (see
:class:`GuardedDrive`)."""


def hand_weight(world: SimWorld, body_id: int) -> float:
    """N: the weight of the whole gripper body (base and every link) under the world's gravity."""
    c = world.client
    mass = sum(c.getDynamicsInfo(body_id, link)[0] for link in range(-1, c.getNumJoints(body_id)))
    return float(mass) * abs(float(world.physics.gravity))


class GuardedDrive:
    """How a guarded move drives the hand (both simulated arms): the hand's weight is carried apart (an upward
    force on its base at every physics step, as a real arm's gravity compensation), and the constraint that carries
    the palm may push with at most ``threshold + GUARD_DRIVE_MARGIN`` instead of its full ``max_force``.

    Why: the palm's constraint is rigid and the table and walls are rigid, so a hand that meets them under a
    400 N drive presses with 400 N within one physics step, long before any guard that sees 100 Hz samples
    40 ms late could act (measured: 490-610 N on the floor at 0.05-0.167 m/s even with no latency at all). A real
    arm's links, gears, position loop and the 3F's fingers are compliant: its force rises over the guard's
    latency, and the guard stops it near its threshold. The capped drive stands in for that compliance: a
    guarded move cannot press a static body much past its threshold, and the guard (on the noisy estimate) still
    decides when it stops."""

    def __init__(self, world: SimWorld, body_id: int) -> None:
        self.world, self.body_id = world, body_id
        self.weight = hand_weight(world, body_id)
        self._apply = world.client.applyExternalForce
        self._get_base = world.client.getBasePositionAndOrientation
        self._up = [0.0, 0.0, self.weight]

    def cap(self, threshold: float, max_force: float) -> float:
        """The constraint's maxForce during a guarded move of ``threshold``."""
        return min(float(max_force), float(threshold) + GUARD_DRIVE_MARGIN)

    def compensate(self) -> None:
        """Carries the hand's weight for the next physics step (pybullet clears applied forces after each)."""
        self._apply(self.body_id, -1, self._up, self._get_base(self.body_id)[0], p.WORLD_FRAME)


@dataclass
class _Segment:
    start: np.ndarray  # x, y, z (palm link origin), yaw
    end: np.ndarray
    duration: float
    elapsed: float = 0.0
    # per-step constants of the interpolation, as plain floats (the same numbers numpy would compute)
    _from: list[float] = field(init=False, repr=False, compare=False)
    _delta: list[float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._from = self.start.tolist()
        self._delta = (self.end - self.start).tolist()


def _floats(v: np.ndarray) -> tuple[float, float, float, float]:
    """A (4,) target array as the wrist keeps its target: four floats (the same numbers)."""
    x, y, z, w = v.tolist()
    return (x, y, z, w)


def _quat(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def effort_monitor(world: SimWorld, body_id: int, cfg: Any, rng: np.random.Generator | None) -> EffortMonitor:
    """The effort estimate of a simulated arm from its config's ``effort_*`` keys and ``min_force_limit``."""
    return EffortMonitor(world, body_id, noise_std=float(cfg.effort_noise_std), rate_hz=float(cfg.effort_rate_hz),
                         latency_s=float(cfg.effort_latency_s), min_force_limit=float(cfg.min_force_limit), rng=rng)


class SimWristArm(Lifecycle):
    """The simulated arm: a constraint-driven palm with safe routes, force-stopped lines and limits."""

    name = "arm"

    def __init__(self, world: SimWorld, body: GripperBody, cfg: SimWristArmConfig | None = None,
                 safety: SafetyConfig | None = None, name: str | None = None, *,
                 rng: np.random.Generator | None = None) -> None:
        super().__init__(name)
        self.world = world
        self.body = body
        self.cfg = cfg or SimWristArmConfig()
        self.safety = safety or SafetyConfig()
        self._bid = body.body_id
        self._cid: int | None = None
        self._segments: list[_Segment] = []
        self._target: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        """The constraint's target: x, y, z of the palm link and the yaw (floats: a segment moves it at every
        physics step)."""
        self._registered = False
        self._settle_until: float | None = None
        self.last_stop: str = "none"
        """Why the last motion ended: ``done``, ``force`` (a force limit), ``stopped`` (``stop()``)."""
        self.teleports = 0
        """How many ``move_to`` calls were served by a teleport (for measurements)."""
        c = world.client
        self._change = c.changeConstraint
        self._max_force = float(self.cfg.max_force)
        self._get_base = c.getBasePositionAndOrientation
        self._step_dt = 1.0 / world.physics_hz
        """Seconds the target moves per physics step (the segments advance at the physics rate)."""
        self.effort = effort_monitor(world, self._bid, self.cfg, rng)
        """The arm's own contact sense, which the guard reads (:mod:`gws.sim_backend.effort`)."""
        self.drive = GuardedDrive(world, self._bid)
        self._line_dir: list[float] | None = None
        """Unit x, y, z of the running guarded line (the back-off after a stop)."""
        self._guard_until = 0.0
        """When a guarded move that has settled gives up reaching its target exactly (``HOLD_TOLERANCE``)."""
        self.peak_static_force = 0.0
        """Simulator truth, for labels and evaluation only (never read by a decision): the largest total normal
        force (N) of the table and walls on the gripper during guarded moves since
        :meth:`reset_peak_static_force`."""

    # --- lifecycle hooks -------------------------------------------------------------------------------
    def _on_connect(self) -> None:
        c = self.world.client
        pos, orn = self._get_base(self._bid)
        yaw = c.getEulerFromQuaternion(orn)[2]
        self._target = (pos[0], pos[1], pos[2], yaw)
        if self._cid is None:
            self._cid = c.createConstraint(self._bid, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0],
                                           list(pos), _quat(yaw))
        self._apply_target()
        if not self._registered:
            self.world.add_pre_step(self._on_step)
            self.world.register_state(self._snapshot, self._restore)
            self._registered = True

    def _on_deactivate(self) -> None:
        self._hold_here("stopped")

    def _on_disconnect(self) -> None:
        self._segments.clear()
        if self._registered and not self.world.closed:
            self.world.remove_callback(self._on_step)
            self.world.remove_callback(self._on_sub_step)
            self._registered = False

    # --- the Arm Protocol ------------------------------------------------------------------------------
    def pose(self) -> GraspPose:
        """The palm's actual pose (palm underside centre, yaw)."""
        self.require_connected()
        pos, orn = self._get_base(self._bid)
        yaw = self.world.client.getEulerFromQuaternion(orn)[2]
        return GraspPose(float(pos[0]), float(pos[1]), float(pos[2]) - PALM_HALF_HEIGHT, float(yaw))

    def is_moving(self) -> bool:
        """True while a motion runs, including the short settle onto its final target."""
        return bool(self._segments) or self._settle_until is not None

    @property
    def guarding(self) -> bool:
        """True while a guarded move (``move_linear``), its settle included, runs (simulator truth for labels and
        evaluation; a decision knows what it commanded)."""
        return self.effort.active

    def reset_peak_static_force(self) -> None:
        """Starts :attr:`peak_static_force` afresh (at 0)."""
        self.peak_static_force = 0.0

    def reseed(self, rng: np.random.Generator) -> None:
        """Draws the effort estimate's noise from ``rng`` from now on (an episode's own stream)."""
        self.effort.reseed(rng)

    def stop(self) -> None:
        """Ends the current motion; the palm holds where it is."""
        self.require_active()
        self._hold_here("stopped")

    def move_to(self, pose: GraspPose, speed: float | None = None) -> None:
        """Goes to ``pose`` over the walls: up to the transit height, across, down (or teleports when the
        sweep test shows the route clear). Raises MotionError when the route, with the fingers as they are,
        would pass through a box wall (e.g. a pose next to a wall whose fingers overlap it)."""
        self.require_active()
        self._check_target(pose.x, pose.y, pose.z)
        speed = self._speed(speed)
        goal = np.array([pose.x, pose.y, pose.z + PALM_HALF_HEIGHT, wrap_angle(pose.theta)])
        cur = self._actual()
        z_t = max(self.transit_z() + PALM_HALF_HEIGHT, cur[2], goal[2])
        waypoints = [cur.copy()]
        if abs(cur[2] - z_t) > 1e-6:
            waypoints.append(np.array([cur[0], cur[1], z_t, cur[3]]))
        waypoints.append(np.array([goal[0], goal[1], z_t, goal[3]]))
        if abs(goal[2] - z_t) > 1e-6:
            waypoints.append(goal.copy())
        if not self._route_clear(waypoints, [self.world.walls_id], -1e-3, relative=True):
            raise MotionError(f"no route to ({pose.x:.3f}, {pose.y:.3f}, {pose.z:.3f}, yaw {pose.theta:.2f}) "
                              "keeps the gripper out of the box walls", device=self.name)
        obstacles = list(self.world.static_bodies)
        if self.world.object is not None:
            obstacles.append(self.world.object.body_id)
        if self._route_clear(waypoints, obstacles, SWEEP_MARGIN):
            self._teleport(goal)
            self.teleports += 1
            return
        self._segments = [self._segment(a, b, speed) for a, b in zip(waypoints, waypoints[1:], strict=False)]
        self._settle_until = None
        self._guard_end()
        self.last_stop = "none"

    def move_linear(self, x: float, y: float, z: float, speed: float | None = None, *,
                    force_limit: float | None = None) -> None:
        """A straight line to (x, y, z) keeping the yaw, at ``speed`` (m/s), stopping early on force.

        ``force_limit`` (N, default ``safety.max_fingertip_force``, never above it, never below the config's
        ``min_force_limit``) is the rise over its value at the start of the arm's estimate of the external
        force on the hand (:mod:`gws.sim_backend.effort`) that stops the motion, its settle included."""
        self.require_active()
        self._check_target(x, y, z)
        limit = guard_limit(force_limit, self.safety)
        start = np.array(self._target) if self._segments else self._actual()
        end = np.array([x, y, z + PALM_HALF_HEIGHT, start[3]])
        if not self._route_clear([start, end], [self.world.walls_id], -1e-3, relative=True, restore=True):
            raise MotionError(f"the line to ({x:.3f}, {y:.3f}, {z:.3f}) passes through the box walls",
                              device=self.name)
        self._segments = [self._segment(start, end, self._speed(speed))]
        length = float(np.linalg.norm(end[:3] - start[:3]))
        self._line_dir = None if length < 1e-9 else ((end[:3] - start[:3]) / length).tolist()
        self._settle_until = None
        self.effort.start(limit)
        self._max_force = self.drive.cap(self.effort.limit, float(self.cfg.max_force))
        self.last_stop = "none"

    # --- extras for the simulation -----------------------------------------------------------------------
    def transit_z(self) -> float:
        """The palm-underside height used to cross the box: the configured transit height, raised until the
        open fingertips clear the walls and the tallest object the workspace is specified for
        (:func:`~gws.hal.limits.workspace_transit_z`: what the robot knows, not where the object is)."""
        return workspace_transit_z(self.world.workspace, float(self.cfg.transit_height), FINGER_REACH,
                                   float(self.safety.max_palm_height))

    def teleport(self, pose: GraspPose) -> None:
        """Puts the palm at ``pose`` at once (no dynamics, no checks but the limits): for scene set-up."""
        self.require_connected()
        self._check_target(pose.x, pose.y, pose.z)
        self._teleport(np.array([pose.x, pose.y, pose.z + PALM_HALF_HEIGHT, wrap_angle(pose.theta)]))

    # --- internals -------------------------------------------------------------------------------------
    def _speed(self, speed: float | None) -> float:
        return checked_speed(speed, self.cfg.speed, self.safety, self.name)

    def _check_target(self, x: float, y: float, z: float) -> None:
        check_target(x, y, z, workspace=self.world.workspace, safety=self.safety, device=self.name)

    def _segment(self, a: np.ndarray, b: np.ndarray, speed: float) -> _Segment:
        dist = float(np.linalg.norm(b[:3] - a[:3]))
        dyaw = abs(wrap_angle(float(b[3] - a[3])))
        duration = max(dist / speed, dyaw / float(self.safety.max_yaw_rate), self.world.dt)
        end = b.copy()
        end[3] = a[3] + wrap_angle(float(b[3] - a[3]))
        return _Segment(a.copy(), end, duration)

    def _actual(self) -> np.ndarray:
        pos, orn = self._get_base(self._bid)
        yaw = self.world.client.getEulerFromQuaternion(orn)[2]
        return np.array([pos[0], pos[1], pos[2], yaw])

    def _apply_target(self) -> None:
        t = self._target
        if self._cid is not None:
            self._change(self._cid, [t[0], t[1], t[2]], _quat(float(t[3])), maxForce=self._max_force)

    def _guard_end(self) -> None:
        """The guarded move is over: the full drive again (applied with the next target)."""
        self.effort.end()
        self._max_force = float(self.cfg.max_force)

    def _hold_here(self, why: str) -> None:
        self._segments.clear()
        self._settle_until = None
        self._guard_end()
        if self.is_connected:
            self._target = _floats(self._actual())
            self._apply_target()
        self.last_stop = why

    def _back_off(self) -> None:
        """After a guarded stop: the target ``GUARD_BACKOFF`` back along the stopped line (see there)."""
        d = self._line_dir
        if d is None:
            return
        t = self._target
        b = GUARD_BACKOFF
        self._target = (t[0] - b * d[0], t[1] - b * d[1], t[2] - b * d[2], t[3])
        self._apply_target()

    def _teleport(self, goal: np.ndarray) -> None:
        c = self.world.client
        c.resetBasePositionAndOrientation(self._bid, [goal[0], goal[1], goal[2]], _quat(float(goal[3])))
        c.resetBaseVelocity(self._bid, [0, 0, 0], [0, 0, 0])
        for j in self.body.all_finger_joints:
            c.resetJointState(self._bid, j, c.getJointState(self._bid, j)[0], 0.0)
        self._segments.clear()
        self._settle_until = None
        self._guard_end()
        self._target = _floats(goal)
        self._apply_target()
        self.world.invalidate_contacts()
        self.last_stop = "done"

    def _route_clear(self, waypoints: list[np.ndarray], obstacles: list[int], margin: float, *,
                     relative: bool = False, restore: bool = True) -> bool:
        """Sphere-traces the gripper (current finger posture) along the waypoints; True when it stays
        ``margin`` away from every obstacle. With ``relative`` the bound is ``min(margin, d_start)`` so a
        gripper already touching may move as long as it does not go deeper. The base pose is put back."""
        c = self.world.client
        pos0, orn0 = self._get_base(self._bid)
        closest = c.getClosestPoints
        bid = self._bid

        def clearance(x: np.ndarray) -> float:
            c.resetBasePositionAndOrientation(bid, [x[0], x[1], x[2]], _quat(float(x[3])))
            d = SWEEP_RANGE
            for o in obstacles:
                for pt in closest(bid, o, SWEEP_RANGE):
                    if pt[8] < d:
                        d = pt[8]
            return d

        ok = True
        try:
            bound = margin
            first = True
            for a, b in zip(waypoints, waypoints[1:], strict=False):
                delta = b - a
                delta[3] = wrap_angle(float(delta[3]))
                length = float(np.linalg.norm(delta[:3]) + GRIPPER_RADIUS * abs(delta[3]))
                s = 0.0
                while True:
                    x = a + min(s, 1.0) * delta if length > 0 else a
                    d = clearance(x)
                    if first:
                        if relative:
                            bound = min(margin, d + margin)
                        first = False
                    if d < bound:
                        ok = False
                        break
                    if s >= 1.0 or length == 0:
                        break
                    s += max(d - bound, 0.002) / length
                if not ok:
                    break
        finally:
            if restore:
                c.resetBasePositionAndOrientation(bid, pos0, orn0)
        return ok

    def _on_step(self) -> None:
        """Pre-tick: the guard on the last tick's contacts (while a guarded move runs, its settle included),
        then the next constraint target. While a segment runs, :meth:`_on_sub_step` moves the target before
        the tick's later physics sub-steps too, so the palm follows its line at the physics rate, as with one
        sub-step: a target that jumped once a tick made the scan's probe push the objects it slides along about
        twice as far (a median of 1.6 cm against 0.8 cm on ten scans of the box)."""
        effort = self.effort
        if effort.active:
            f = static_normal_force(self.world, self._bid)  # truth, for the labels only
            if f > self.peak_static_force:
                self.peak_static_force = f
            if effort.tick():
                self._hold_here("force")
                self._back_off()
                self.world.sub_step_while(self._on_sub_step, False)
                return
        if not self._segments:
            if self._settle_until is not None:
                pos = self._get_base(self._bid)[0]
                t = self._target
                err = math.sqrt((pos[0] - t[0]) ** 2 + (pos[1] - t[1]) ** 2 + (pos[2] - t[2]) ** 2)
                if err < SETTLE_TOLERANCE:
                    self._settle_until = None  # the move is over; a guarded one stays guarded until it holds
                    self._guard_until = self.world.time + SETTLE_TIMEOUT
                elif self.world.time >= self._settle_until:
                    self._settle_until = None
                    if effort.active:  # a guarded move blocked short of its target: hold where the palm is
                        self._target = _floats(self._actual())
                        self._guard_end()
                        self._apply_target()
            elif effort.active:
                pos = self._get_base(self._bid)[0]
                t = self._target
                err = math.sqrt((pos[0] - t[0]) ** 2 + (pos[1] - t[1]) ** 2 + (pos[2] - t[2]) ** 2)
                if err < HOLD_TOLERANCE or self.world.time >= self._guard_until:
                    if err >= HOLD_TOLERANCE:  # still short of the target: pressed on something, hold here
                        self._target = _floats(self._actual())
                    self._guard_end()
                    self._apply_target()
            if effort.active:
                self.drive.compensate()
            self.world.sub_step_while(self._on_sub_step, effort.active)
            return
        seg = self._segments[0]
        if effort.active:
            self.drive.compensate()
        self._advance(seg)
        self.world.sub_step_while(self._on_sub_step, bool(self._segments) or effort.active)

    def _on_sub_step(self) -> None:
        """Sub-step callback while a segment or a guarded move runs: the hand's weight carried (a guarded
        move), the target one physics step further along the segment."""
        if self.effort.active:
            self.drive.compensate()
        if self._segments:
            self._advance(self._segments[0])

    def _advance(self, seg: _Segment) -> None:
        """Moves the constraint's target one physics step along ``seg``; ends the segment at its end."""
        seg.elapsed += self._step_dt
        a = min(seg.elapsed / seg.duration, 1.0)
        (x0, y0, z0, w0), (dx, dy, dz, dw) = seg._from, seg._delta
        x, y, z, w = x0 + a * dx, y0 + a * dy, z0 + a * dz, w0 + a * dw  # start + a * (end - start)
        self._target = (x, y, z, w)
        if self._cid is not None:
            self._change(self._cid, [x, y, z], _quat(w), maxForce=self._max_force)
        if a >= 1.0:
            self._segments.pop(0)
            if not self._segments:
                self.last_stop = "done"
                self._settle_until = self.world.time + SETTLE_TIMEOUT

    def _snapshot(self) -> tuple:
        return ([_Segment(s.start.copy(), s.end.copy(), s.duration, s.elapsed) for s in self._segments],
                self._target, self.last_stop, self._settle_until, self.effort.snapshot(), self._line_dir,
                self._guard_until)

    def _restore(self, snap: tuple) -> None:
        segs, target, last, self._settle_until, effort, self._line_dir, self._guard_until = snap
        self._segments = [_Segment(s.start.copy(), s.end.copy(), s.duration, s.elapsed) for s in segs]
        self._target = target
        self.last_stop = last
        self.effort.restore(effort)
        self._max_force = (self.drive.cap(self.effort.limit, float(self.cfg.max_force)) if self.effort.active
                           else float(self.cfg.max_force))
        self._apply_target()


# --- options and builder (``arm: {type: sim_wrist}``) ----------------------------------------------------
def build_wrist(options: SimWristArmConfig, ctx: Any) -> SimWristArm:
    """``arm: {type: sim_wrist}``; the effort noise from a generator spawned from the session's (``ctx.rng``; the
    other devices' streams are unchanged)."""
    return SimWristArm(ctx.need_world("arm", options), ctx.gripper_body, options, ctx.config.safety,
                       rng=ctx.rng.spawn(1)[0])
