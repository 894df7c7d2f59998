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
- ``move_linear(x, y, z, speed)`` is always dynamic: a straight line at ``speed`` that stops early when a
  fingertip pad's force, the table/walls' push on the gripper or the object's push on a link without a
  sensor (the arm's own effort monitoring) rises by more than ``safety.max_fingertip_force`` over its
  value at the start (so a lift does not stop on the grip force itself), or by more than
  ``force_limit`` when the caller gives one: a guarded move, as the touch probe moves, that stops on a
  light push of the phalanges or the palm too. A path through a wall is refused up front.

Poses are :class:`~gws.hal.types.GraspPose`: the palm underside's centre and the yaw, fingers down. Every
target is checked against the box (the palm centre stays inside the inner extent) and the height limits
of :class:`~gws.config.SafetyConfig`; violations raise :class:`~gws.hal.errors.MotionError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import pybullet as p

from gws.config import SafetyConfig, spec
from gws.description.hand import FINGER_REACH, PALM_HALF_HEIGHT
from gws.hal.errors import MotionError
from gws.hal.lifecycle import Lifecycle
from gws.hal.limits import check_target, checked_speed, guard_limit, transit_palm_z
from gws.hal.types import GraspPose, wrap_angle
from gws.sim_backend.gripper_model import GripperBody
from gws.sim_backend.tactile import step_pad_forces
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


@dataclass
class _Segment:
    start: np.ndarray  # x, y, z (palm link origin), yaw
    end: np.ndarray
    duration: float
    stop_on_force: bool
    force_limit: float
    elapsed: float = 0.0
    baseline: list[float] | None = None
    """The guard forces at the segment's first tick, which its rises are measured from."""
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


def world_transit_z(world: SimWorld, transit_height: float, max_palm_height: float) -> float:
    """The palm-underside height for crossing the box in ``world``, the wrist's and the simulated Fetch's:
    :func:`~gws.hal.limits.transit_palm_z` with the object's top taken as the higher of the table plus its
    height and its origin's z plus its height (lifted or toppled: be generous)."""
    top = None
    if world.object is not None:
        top = world.table_z + world.object.height
        pose = world.object_pose()
        if pose is not None:
            top = max(top, float(pose[0][2]) + world.object.height)
    return transit_palm_z(world.table_z, transit_height, world.wall_top_z, FINGER_REACH, max_palm_height, top)


class SimWristArm(Lifecycle):
    """The simulated arm: a constraint-driven palm with safe routes, force-stopped lines and limits."""

    name = "arm"

    def __init__(self, world: SimWorld, body: GripperBody, cfg: SimWristArmConfig | None = None,
                 safety: SafetyConfig | None = None, name: str | None = None) -> None:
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
        self._pad_index = {link: i for i, link in enumerate(body.pad_links)}
        self._step_dt = 1.0 / world.physics_hz
        """Seconds the target moves per physics step (the segments advance at the physics rate)."""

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
        self._segments = [self._segment(a, b, speed, False, 0.0) for a, b in zip(waypoints, waypoints[1:],
                                                                                  strict=False)]
        self._settle_until = None
        self.last_stop = "none"

    def move_linear(self, x: float, y: float, z: float, speed: float | None = None, *,
                    force_limit: float | None = None) -> None:
        """A straight line to (x, y, z) keeping the yaw, at ``speed`` (m/s), stopping early on force.

        ``force_limit`` (N, default ``safety.max_fingertip_force``, never above it) is the rise over its value
        at the start, of any pad's force or of the push of the table/walls or of the object on the links
        without a sensor, that stops the motion (see ``_forces``)."""
        self.require_active()
        self._check_target(x, y, z)
        limit = guard_limit(force_limit, self.safety)
        start = np.array(self._target) if self._segments else self._actual()
        end = np.array([x, y, z + PALM_HALF_HEIGHT, start[3]])
        if not self._route_clear([start, end], [self.world.walls_id], -1e-3, relative=True, restore=True):
            raise MotionError(f"the line to ({x:.3f}, {y:.3f}, {z:.3f}) passes through the box walls",
                              device=self.name)
        self._segments = [self._segment(start, end, self._speed(speed), True, limit)]
        self._settle_until = None
        self.last_stop = "none"

    # --- extras for the simulation -----------------------------------------------------------------------
    def transit_z(self) -> float:
        """The palm-underside height used to cross the box: the configured transit height, raised until the
        open fingertips clear the walls and the object (see :func:`world_transit_z`)."""
        return world_transit_z(self.world, float(self.cfg.transit_height), float(self.safety.max_palm_height))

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

    def _segment(self, a: np.ndarray, b: np.ndarray, speed: float, stop: bool, limit: float) -> _Segment:
        dist = float(np.linalg.norm(b[:3] - a[:3]))
        dyaw = abs(wrap_angle(float(b[3] - a[3])))
        duration = max(dist / speed, dyaw / float(self.safety.max_yaw_rate), self.world.dt)
        end = b.copy()
        end[3] = a[3] + wrap_angle(float(b[3] - a[3]))
        return _Segment(a.copy(), end, duration, stop, limit)

    def _actual(self) -> np.ndarray:
        pos, orn = self._get_base(self._bid)
        yaw = self.world.client.getEulerFromQuaternion(orn)[2]
        return np.array([pos[0], pos[1], pos[2], yaw])

    def _apply_target(self) -> None:
        t = self._target
        if self._cid is not None:
            self._change(self._cid, [t[0], t[1], t[2]], _quat(float(t[3])), maxForce=self._max_force)

    def _hold_here(self, why: str) -> None:
        self._segments.clear()
        self._settle_until = None
        if self.is_connected:
            self._target = _floats(self._actual())
            self._apply_target()
        self.last_stop = why

    def _teleport(self, goal: np.ndarray) -> None:
        c = self.world.client
        c.resetBasePositionAndOrientation(self._bid, [goal[0], goal[1], goal[2]], _quat(float(goal[3])))
        c.resetBaseVelocity(self._bid, [0, 0, 0], [0, 0, 0])
        for j in self.body.all_finger_joints:
            c.resetJointState(self._bid, j, c.getJointState(self._bid, j)[0], 0.0)
        self._segments.clear()
        self._settle_until = None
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
        """Pre-tick: force checks on the last tick's contacts, then the next constraint target. While a
        segment runs, :meth:`_on_sub_step` moves the target before the tick's later physics sub-steps too,
        so the palm follows its line at the physics rate, as with one sub-step: a target that jumped once a
        tick made the scan's probe push the objects it slides along about twice as far (a median of 1.6 cm
        against 0.8 cm on ten scans of the box)."""
        if not self._segments:
            self.world.sub_step_while(self._on_sub_step, False)
            if self._settle_until is not None:
                pos = self._get_base(self._bid)[0]
                t = self._target
                err = math.sqrt((pos[0] - t[0]) ** 2 + (pos[1] - t[1]) ** 2 + (pos[2] - t[2]) ** 2)
                if err < SETTLE_TOLERANCE or self.world.time >= self._settle_until:
                    self._settle_until = None
            return
        seg = self._segments[0]
        if seg.stop_on_force:
            forces = _guard_force_list(self.world, self._bid, self._pad_index)
            if seg.baseline is None:
                seg.baseline = forces
            else:  # (forces - baseline).max() > limit, in floats; a NaN rise never stops, as in numpy
                rise = [f - b for f, b in zip(forces, seg.baseline, strict=True)]
                if max(rise) > seg.force_limit and not any(r != r for r in rise):
                    self._hold_here("force")
                    self.world.sub_step_while(self._on_sub_step, False)
                    return
        self._advance(seg)
        self.world.sub_step_while(self._on_sub_step, bool(self._segments))

    def _on_sub_step(self) -> None:
        """Sub-step callback while a segment runs: the target one physics step further along it."""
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
        return ([(_Segment(s.start.copy(), s.end.copy(), s.duration, s.stop_on_force, s.force_limit,
                           s.elapsed, None if s.baseline is None else s.baseline.copy()))
                 for s in self._segments], self._target, self.last_stop, self._settle_until)

    def _restore(self, snap: tuple) -> None:
        segs, target, last, self._settle_until = snap
        self._segments = [_Segment(s.start.copy(), s.end.copy(), s.duration, s.stop_on_force,
                                   s.force_limit, s.elapsed,
                                   None if s.baseline is None else s.baseline.copy()) for s in segs]
        self._target = target
        self.last_stop = last
        self._apply_target()


def guard_forces(world: SimWorld, body_id: int, pad_index: dict[int, int]) -> np.ndarray:
    """What a guarded move watches (5,): the pad force magnitudes A, B, C, the total normal force of the
    table/walls on the gripper, and that of the object on the links without a sensor. The last two stand for
    an arm's own effort monitoring, so a hand jammed on the object or a wall stops instead of crushing it.
    Shared by the kinematic wrist and the simulated Fetch."""
    return np.array(_guard_force_list(world, body_id, pad_index))


def _guard_force_list(world: SimWorld, body_id: int, pad_index: dict[int, int]) -> list[float]:
    """:func:`guard_forces` as a list of floats (the wrist's per-step check needs no array)."""
    contacts = world.contacts(body_id)
    fw = step_pad_forces(world, body_id, pad_index)  # the sensors have mostly summed this step already
    out = [0.0] * 5 if fw is None else [math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]) for f in fw] + [0.0, 0.0]
    if not contacts:
        return out
    statics = world.static_bodies
    obj = world.object
    oid = obj.body_id if obj is not None else None
    on_statics: list[float] = []
    on_links: list[float] = []  # the object's normal forces on the links without a sensor
    for c in contacts:  # one pass; the sums as sum() adds them, in the rows' order
        other = c[2]
        if other in statics:
            on_statics.append(c[9])
        elif other == oid and c[3] not in pad_index:
            on_links.append(c[9])
    out[3] = float(sum(on_statics))
    if obj is not None:
        out[4] = float(sum(on_links))
    return out


# --- options and builder (``arm: {type: sim_wrist}``) ----------------------------------------------------
@dataclass(frozen=True)
class SimWristArmConfig:
    """A kinematic wrist (the gripper's palm driven by a constraint); it never enters the table or walls."""

    BACKEND: ClassVar[str] = "gws.sim_backend.wrist:build_wrist"
    type: str = "sim_wrist"
    speed: float = spec(0.25, lo=0.001, hi=2.0, doc="default Cartesian speed, m/s")
    transit_height: float = spec(0.12, lo=0.02, hi=0.5, doc="m above the table for moves over the walls")
    max_force: float = spec(400.0, lo=1.0, hi=5000.0, doc="N the wrist constraint may exert")


def build_wrist(options: SimWristArmConfig, ctx: Any) -> SimWristArm:
    return SimWristArm(ctx.need_world("arm", options), ctx.gripper_body, options, ctx.config.safety)
