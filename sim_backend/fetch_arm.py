"""The simulated Fetch arm: our Fetch model in the world, carrying the simulated 3F, moving along planned
joint trajectories.

:class:`SimFetchExecutor` is the simulated Fetch's :class:`gws.hal.protocols.TrajectoryExecutor`; the
builder (:func:`build_fetch_arm`, ``arm: {type: sim_fetch}``, options :class:`SimFetchArmConfig`)
puts the motion planner in front of it (:class:`gws.planners.planned_arm.PlannedArm`, the same planned arm
as the real Fetch's), which makes it an :class:`gws.hal.protocols.Arm` with the semantics of the kinematic
wrist (:mod:`gws.sim_backend.wrist`): poses are the palm underside's centre and yaw; ``move_to`` goes over the
box walls (up out of the box, across above them, down); ``move_linear`` is a straight line that stops when
a contact force rises above its limit; targets outside the box or the safety heights raise
:class:`~gws.hal.errors.MotionError`, and so does a motion the planner cannot find.

How it moves (and why):

- The Fetch (:mod:`gws.sim_backend.fetch_model`, fixed base at ``base_position``, torso at
  ``torso_height``) is loaded into the live world. Every physics step of a motion sets its seven arm joints
  to the trajectory's sample (position and velocity): the arm is an ideal position-controlled arm, as the
  Fetch's trajectory controllers hold the arm within millimetres and a fingertip force of tens of newtons
  barely bends it.
- The simulated 3F stays the body that :func:`~gws.sim_backend.sim_robot.make_sim_robot` made (so the
  gripper controller and the sensors work unchanged). It is carried exactly as the wrist carries it, by a
  fixed constraint whose target, each step, is the palm pose on the arm's ``wrist_roll_link``
  (``description.fetch.PALM_IN_WRIST``), with ``max_force`` as the mount's strength. So the grasp physics, and
  the labels, are those of the wrist; what the arm adds is its reach, its joint limits and velocity
  limits, the planned routes and the time they take. (A constraint between the arm's link and the 3F would
  couple the 4.2 kg simulated hand, heavier than a real 3F, into the dynamics of an arm held by joint
  motors at the C.2 efforts, and the grasp physics would then differ from the wrist's for nothing the
  experiments measure.)
- The arm's links collide with the object and the walls; not with the 3F (it is mounted on them) nor with
  the table (the world's table slab reaches under the robot's base, which a real table's edge does not:
  the planner keeps the arm off the table from ``table_edge`` on).
- Time: motions advance only as the world steps (the HAL clock's ``sleep``); every call returns at once and
  ``is_moving()`` is polled, as with the wrist. Planning itself takes wall time, no simulated time.

The force guard of ``move_linear`` is the wrist's and the real Fetch's: the arm's effort-based estimate of the
external force on the 3F (:class:`~gws.sim_backend.effort.EffortMonitor`, with the real arm's noise, rate,
latency and ``min_force_limit`` floor) rising past ``max(limit, min_force_limit)`` over its value at the start,
checked for the whole trajectory and its settle; a trajectory that settles short of its end (blocked) holds
where the palm is. The transit height is the workspace's (:func:`~gws.hal.limits.workspace_transit_z`), not the
object's true top. ``guarding`` and ``peak_static_force`` are simulator truth for labels and evaluation (as the
wrist's).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from gws.config import SafetyConfig
from gws.description.fetch import HOME, PALM_IN_WRIST, STOW
from gws.description.hand import FINGER_REACH, PALM_HALF_HEIGHT
from gws.hal.builders import BuildContext
from gws.hal.fetch.options import plan_arm
from gws.hal.lifecycle import Lifecycle
from gws.hal.limits import check_joint_targets, workspace_transit_z
from gws.hal.types import GraspPose
from gws.planners.bullet import pybullet as p
from gws.planners.kinematics import DOWN, FetchKinematics
from gws.planners.trajectory import JointTrajectory
from gws.sim_backend.effort import static_normal_force
from gws.sim_backend.fetch_model import FetchBody, load_fetch
from gws.sim_backend.gripper_model import GripperBody
from gws.sim_backend.options import SimFetchArmConfig
from gws.sim_backend.world import TABLE_SIZE, SimWorld
from gws.sim_backend.wrist import (
    GUARD_BACKOFF,
    HOLD_TOLERANCE,
    SETTLE_TIMEOUT,
    SETTLE_TOLERANCE,
    GuardedDrive,
    effort_monitor,
)


@dataclass
class _Motion:
    trajectory: JointTrajectory
    elapsed: float = 0.0


class SimFetchExecutor(Lifecycle):
    """The simulated Fetch arm carrying the simulated 3F: it runs joint trajectories (see the module
    docstring); :class:`~gws.planners.planned_arm.PlannedArm` plans them."""

    name = "arm"

    def __init__(self, world: SimWorld, body: GripperBody, cfg: SimFetchArmConfig | None = None,
                 safety: SafetyConfig | None = None, name: str | None = None, *,
                 rng: np.random.Generator | None = None) -> None:
        super().__init__(name)
        self.world, self.body = world, body
        self.cfg = cfg or SimFetchArmConfig()
        self.safety = safety or SafetyConfig()
        self.workspace = world.workspace
        c = self.cfg
        self.table_extent = (float(self.workspace.center[0]) + TABLE_SIZE[0] / 2, TABLE_SIZE[1])
        """The world's table for the planner's scene: x of its far edge, its width (m)."""
        self.kin = FetchKinematics.of(c)
        """The arm's kinematics, for where it stands and for the hold after a stop (the planned arm has its own)."""
        self._q = np.array(STOW if c.start == "tuck" else HOME, dtype=np.float64)
        self.fetch: FetchBody = load_fetch(world.client, self.kin.base_xy, self.kin.base_yaw, c.torso_height,
                                           self._q)
        self._filter_collisions()
        self._motion: _Motion | None = None
        self._settle_until: float | None = None
        self._target: tuple[tuple[float, float, float], tuple[float, float, float, float]] | None = None
        self._cid: int | None = None
        self._registered = False
        world.register_state(self._snapshot, self._restore)
        self.effort = effort_monitor(world, body.body_id, self.cfg, rng)
        """The arm's own contact sense, which the guard reads (:mod:`gws.sim_backend.effort`)."""
        self.drive = GuardedDrive(world, body.body_id)
        """A guarded trajectory's drive of the 3F: weight carried apart, the mount capped near the threshold."""
        self._max_force = float(self.cfg.max_force)
        self._stop_dir: list[float] | None = None
        """Unit x, y, z of the running guarded line (the back-off after a stop)."""
        self._guard_until = 0.0
        """When a guarded trajectory that has settled gives up reaching its end exactly (``HOLD_TOLERANCE``)."""
        self.peak_static_force = 0.0
        """Simulator truth, for labels and evaluation only (never read by a decision): the largest total normal
        force (N) of the table and walls on the 3F during guarded moves since :meth:`reset_peak_static_force`."""
        self.last_stop = "none"
        """Why the last motion ended: ``done``, ``force`` (a force limit), ``stopped`` (``stop()``)."""

    def _filter_collisions(self) -> None:
        c, fb = self.world.client, self.fetch.body_id
        fetch_links = range(-1, c.getNumJoints(fb))
        for a in fetch_links:
            c.setCollisionFilterPair(fb, self.world.table_id, a, -1, 0)
            for b in range(-1, c.getNumJoints(self.body.body_id)):
                c.setCollisionFilterPair(fb, self.body.body_id, a, b, 0)

    def close(self) -> None:
        """Nothing to free: the Fetch's body goes with the world."""

    # --- lifecycle hooks -------------------------------------------------------------------------------
    def _on_connect(self) -> None:
        c = self.world.client
        self._set_joints(self._q, np.zeros(7))
        pos, orn = self._palm_target()
        c.resetBasePositionAndOrientation(self.body.body_id, pos, orn)
        c.resetBaseVelocity(self.body.body_id, [0, 0, 0], [0, 0, 0])
        if self._cid is None:
            # the 9th positional argument would be the *parent* frame orientation: name the frames
            self._cid = c.createConstraint(self.body.body_id, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0],
                                           parentFramePosition=[0, 0, 0], childFramePosition=list(pos),
                                           parentFrameOrientation=[0, 0, 0, 1], childFrameOrientation=list(orn))
        self._apply(pos, orn)
        self.world.invalidate_contacts()
        if not self._registered:
            self.world.add_pre_step(self._on_step)
            self._registered = True

    def _on_deactivate(self) -> None:
        self._hold_here("stopped")

    def _on_disconnect(self) -> None:
        self._motion = None
        self._settle_until = None
        self.effort.end()
        if self._registered and not self.world.closed:
            self.world.remove_callback(self._on_step)
            self._registered = False

    # --- the TrajectoryExecutor ---------------------------------------------------------------------------
    def measured_pose(self) -> GraspPose:
        """The palm's actual pose: its underside's centre and the yaw of its x axis."""
        self.require_connected()
        _, _, under, r = self._palm_now()
        return GraspPose(float(under[0]), float(under[1]), float(under[2]), math.atan2(r[1, 0], r[0, 0]))

    def is_moving(self) -> bool:
        """True while a trajectory runs, and during the short settle onto its final target."""
        return self._motion is not None or self._settle_until is not None

    def stop(self) -> None:
        """Ends the current motion; the arm holds where the palm is."""
        self.require_active()
        self._hold_here("stopped")

    @property
    def guarding(self) -> bool:
        """True while a guarded trajectory, its settle included, runs (simulator truth for labels and evaluation)."""
        return self.effort.active

    def reset_peak_static_force(self) -> None:
        """Starts :attr:`peak_static_force` afresh (at 0)."""
        self.peak_static_force = 0.0

    def reseed(self, rng: np.random.Generator) -> None:
        """Draws the effort estimate's noise from ``rng`` from now on (an episode's own stream)."""
        self.effort.reseed(rng)

    def current_q(self) -> np.ndarray:
        """The seven arm joints as commanded now (the arm follows them exactly)."""
        return self._q.copy()

    def start_q(self) -> np.ndarray:
        """Where a new motion starts: a running one is stopped where the arm is first."""
        if self._motion is not None:
            self._hold_here("stopped")
        return self._q.copy()

    def execute(self, trajectory: JointTrajectory, what: str, *, guarded: bool = False, force_limit: float = 0.0,
                jacobian: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        """Starts ``trajectory`` on the next physics step; ``guarded``: it stops when the effort-based estimate of
        the external force on the 3F rises by ``max(force_limit, min_force_limit)`` (its settle included).
        MotionError, and nothing moves, when a joint target is outside the Fetch's limits
        (:func:`~gws.hal.limits.check_joint_targets`)."""
        check_joint_targets(trajectory.positions, device=self.name)
        self._motion = _Motion(trajectory)
        self._settle_until = None
        self._stop_dir = None
        if guarded:
            a = self.kin.grasp_pose(trajectory.positions[0])
            b = self.kin.grasp_pose(trajectory.end)
            d = np.array([b.x - a.x, b.y - a.y, b.z - a.z])
            n = float(np.linalg.norm(d))
            self._stop_dir = None if n < 1e-9 else (d / n).tolist()
            self.effort.start(force_limit)
            self._max_force = self.drive.cap(self.effort.limit, float(self.cfg.max_force))
        else:
            self._guard_end()
        self.last_stop = "none"

    def transit_z(self) -> float:
        """The palm-underside height for crossing the box, as every arm computes it: the configured transit
        height, raised until the open fingertips clear the walls and the tallest object the workspace is
        specified for (:func:`~gws.hal.limits.workspace_transit_z`)."""
        return workspace_transit_z(self.workspace, float(self.cfg.transit_height), FINGER_REACH,
                                   float(self.safety.max_palm_height))

    def teleport_joints(self, q: np.ndarray) -> None:
        """Puts the arm at ``q`` and the palm on its wrist at once, no dynamics: for scene set-up (``q`` inside
        the joint limits, :func:`~gws.hal.limits.check_joint_targets`)."""
        check_joint_targets(q, device=self.name)
        self._motion, self._settle_until = None, None
        self._guard_end()
        self._set_joints(q, np.zeros(7))
        pos, orn = self._palm_target()
        c = self.world.client
        c.resetBasePositionAndOrientation(self.body.body_id, pos, orn)
        c.resetBaseVelocity(self.body.body_id, [0, 0, 0], [0, 0, 0])
        for j in self.body.all_finger_joints:
            c.resetJointState(self.body.body_id, j, c.getJointState(self.body.body_id, j)[0], 0.0)
        self._apply(pos, orn)
        self.world.invalidate_contacts()
        self.last_stop = "done"

    # --- internals -------------------------------------------------------------------------------------
    def _set_joints(self, q: np.ndarray, dq: np.ndarray) -> None:
        c, fb = self.world.client, self.fetch
        c.resetJointStatesMultiDof(fb.body_id, list(fb.arm), [[float(v)] for v in q], [[float(v)] for v in dq])
        c.setJointMotorControlArray(fb.body_id, list(fb.arm), p.POSITION_CONTROL,
                                    targetPositions=[float(v) for v in q])
        self._q = np.asarray(q, dtype=np.float64).copy()

    def _palm_now(self) -> tuple[tuple[float, ...], tuple[float, ...], np.ndarray, np.ndarray]:
        """Where the 3F's palm actually is: its body pose (position, quaternion), the centre of its
        underside and its rotation matrix."""
        pos, orn = self.world.client.getBasePositionAndOrientation(self.body.body_id)
        r = np.array(self.world.client.getMatrixFromQuaternion(orn)).reshape(3, 3)
        return pos, orn, np.asarray(pos) - PALM_HALF_HEIGHT * r[:, 2], r

    def _palm_target(self) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
        """The palm pose on the arm's wrist_roll_link now."""
        c = self.world.client
        ls = c.getLinkState(self.fetch.body_id, self.fetch.wrist_link, computeForwardKinematics=True)
        pos, orn = c.multiplyTransforms(ls[4], ls[5], *PALM_IN_WRIST)
        return tuple(pos), tuple(orn)  # type: ignore[return-value]

    def _apply(self, pos: tuple[float, float, float], orn: tuple[float, float, float, float]) -> None:
        self._target = (pos, orn)
        if self._cid is not None:
            self.world.client.changeConstraint(self._cid, list(pos), list(orn), maxForce=self._max_force)

    def _guard_end(self) -> None:
        """The guarded trajectory is over: the mount's full strength again (applied with the next target)."""
        self.effort.end()
        self._max_force = float(self.cfg.max_force)
        self.world.sub_step_while(self._on_sub_step, False)

    def _on_sub_step(self) -> None:
        """Sub-step callback while guarding: the 3F's weight carried for the physics step."""
        if self.effort.active:
            self.drive.compensate()

    def _hold_here(self, why: str) -> None:
        """Stops: the arm goes (by IK from where it is commanded) to where the palm actually is, and the
        mount holds the palm there, so a stop on contact does not keep pushing."""
        self._motion = None
        self._settle_until = None
        self._guard_end()
        if self.is_connected:
            pos, orn, tool, r = self._palm_now()
            q = self.kin.ik(tool, r @ DOWN, self._q, restarts=0)  # wrist = palm Ry(pi/2)
            if q is not None and np.max(np.abs(q - self._q)) < 0.2:
                self._set_joints(q, np.zeros(7))
            else:
                self._set_joints(self._q, np.zeros(7))
            self._apply(tuple(pos), tuple(orn))  # type: ignore[arg-type]
        self.last_stop = why

    def _back_off(self) -> None:
        """After a guarded stop the mount's target goes ``GUARD_BACKOFF`` back along the palm's last motion (the
        trajectory's direction at the stop), so the 3F does not go on pressing what stopped it."""
        d = self._stop_dir
        if d is None or self._target is None:
            return
        pos, orn = self._target
        self._apply((pos[0] - GUARD_BACKOFF * d[0], pos[1] - GUARD_BACKOFF * d[1], pos[2] - GUARD_BACKOFF * d[2]), orn)

    def _on_step(self) -> None:
        """Pre-step: the guard on the last step's contacts (for the whole guarded trajectory and its settle),
        then the next sample of the trajectory."""
        effort = self.effort
        if effort.active:
            f = static_normal_force(self.world, self.body.body_id)  # truth, for the labels only
            if f > self.peak_static_force:
                self.peak_static_force = f
            if effort.tick():
                self._hold_here("force")
                self._back_off()
                return
            self.drive.compensate()
            self.world.sub_step_while(self._on_sub_step, True)
        m = self._motion
        if m is None:
            if self._settle_until is not None and self._target is not None:
                pos = self.world.client.getBasePositionAndOrientation(self.body.body_id)[0]
                t = self._target[0]
                err = math.sqrt((pos[0] - t[0]) ** 2 + (pos[1] - t[1]) ** 2 + (pos[2] - t[2]) ** 2)
                if err < SETTLE_TOLERANCE:
                    self._settle_until = None  # over; a guarded trajectory stays guarded until it holds
                    self._guard_until = self.world.time + SETTLE_TIMEOUT
                elif self.world.time >= self._settle_until:
                    self._settle_until = None
                    if effort.active:  # a guarded trajectory blocked short of its end: hold where the palm is
                        self._hold_here(self.last_stop)
            elif effort.active and self._target is not None:
                pos = self.world.client.getBasePositionAndOrientation(self.body.body_id)[0]
                t = self._target[0]
                err = math.sqrt((pos[0] - t[0]) ** 2 + (pos[1] - t[1]) ** 2 + (pos[2] - t[2]) ** 2)
                if err < HOLD_TOLERANCE:
                    self._guard_end()
                    self._apply(*self._target)
                elif self.world.time >= self._guard_until:  # short of it: pressed on something, hold here
                    self._hold_here(self.last_stop)
            return
        m.elapsed += self.world.dt
        traj = m.trajectory
        done = m.elapsed >= traj.duration
        q = traj.end if done else traj.sample(m.elapsed)
        self._set_joints(q, np.zeros(7) if done else traj.segment_velocity(m.elapsed))
        self._apply(*self._palm_target())
        if done:
            self._motion = None
            self.last_stop = "done"
            self._settle_until = self.world.time + SETTLE_TIMEOUT

    def _snapshot(self) -> tuple:
        m = self._motion
        motion = None if m is None else (m.trajectory, m.elapsed)
        return motion, self._q.copy(), self._target, self.last_stop, self._settle_until, self.effort.snapshot()

    def _restore(self, snap: tuple) -> None:
        motion, q, target, self.last_stop, self._settle_until, effort = snap
        self._motion = None if motion is None else _Motion(motion[0], motion[1])
        self.effort.restore(effort)
        self._max_force = (self.drive.cap(self.effort.limit, float(self.cfg.max_force)) if self.effort.active
                           else float(self.cfg.max_force))
        self._set_joints(q, np.zeros(7))
        if target is not None:
            self._apply(*target)


def build_fetch_arm(options: SimFetchArmConfig, ctx: BuildContext) -> Any:
    """``arm: {type: sim_fetch}``: the Fetch in the simulated world, carrying the simulated 3F, with the motion
    planner in front (``ctx.plan_arm``)."""
    world = ctx.need_world("arm", options)
    executor = SimFetchExecutor(world, ctx.gripper_body, options, ctx.config.safety, rng=ctx.rng.spawn(1)[0])
    return plan_arm(ctx, executor, options)
