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

The force guard of ``move_linear`` is the wrist's: a rise over its value at the start, of a pad's force, of
the table/walls' push on the 3F, or of the object's push on the links without a sensor.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import pybullet as p

from gws.config import SafetyConfig, spec
from gws.description.fetch import HOME, PALM_IN_WRIST, STOW
from gws.description.hand import PALM_HALF_HEIGHT
from gws.hal.builders import BuildContext
from gws.hal.fetch.options import FetchArmOptions, plan_arm
from gws.hal.lifecycle import Lifecycle
from gws.hal.limits import check_joint_targets
from gws.hal.types import GraspPose
from gws.planners.kinematics import DOWN, FetchKinematics
from gws.planners.trajectory import JointTrajectory
from gws.sim_backend.fetch_model import FetchBody, load_fetch
from gws.sim_backend.gripper_model import GripperBody
from gws.sim_backend.world import TABLE_SIZE, SimWorld
from gws.sim_backend.wrist import SETTLE_TIMEOUT, SETTLE_TOLERANCE, guard_forces, world_transit_z


@dataclass(frozen=True)
class SimFetchArmConfig(FetchArmOptions):
    """The simulated Fetch arm: our Fetch model beside the table carrying the 3F, moving by IK and OMPL-planned
    joint trajectories within its joint velocity limits (slower than sim_wrist, which teleports transits)."""

    BACKEND: ClassVar[str] = "gws.sim_backend.fetch_arm:build_fetch_arm"
    type: str = "sim_fetch"
    start: str = spec("tuck", choices=("tuck", "home"), doc="arm posture at start: tucked, or over the box")
    max_force: float = spec(400.0, lo=1.0, hi=5000.0, doc="N the mount constraint may exert on the 3F body")


@dataclass
class _Motion:
    trajectory: JointTrajectory
    stop_on_force: bool
    force_limit: float
    elapsed: float = 0.0
    baseline: np.ndarray | None = None


class SimFetchExecutor(Lifecycle):
    """The simulated Fetch arm carrying the simulated 3F: it runs joint trajectories (see the module
    docstring); :class:`~gws.planners.planned_arm.PlannedArm` plans them."""

    name = "arm"

    def __init__(self, world: SimWorld, body: GripperBody, cfg: SimFetchArmConfig | None = None,
                 safety: SafetyConfig | None = None, name: str | None = None) -> None:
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
        self._pad_index = {link: i for i, link in enumerate(body.pad_links)}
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
        """Starts ``trajectory`` on the next physics step; ``guarded``: it stops when a contact force (the
        pads', the table/walls' push on the 3F, the object's push on the links) rises by ``force_limit``.
        MotionError, and nothing moves, when a joint target is outside the Fetch's limits
        (:func:`~gws.hal.limits.check_joint_targets`)."""
        check_joint_targets(trajectory.positions, device=self.name)
        self._motion = _Motion(trajectory, guarded, force_limit)
        self._settle_until = None
        self.last_stop = "none"

    def transit_z(self) -> float:
        """The palm-underside height for crossing the box, as the wrist computes it: the configured transit
        height, raised until the open fingertips clear the walls and the object
        (:func:`~gws.sim_backend.wrist.world_transit_z`)."""
        return world_transit_z(self.world, float(self.cfg.transit_height), float(self.safety.max_palm_height))

    def teleport_joints(self, q: np.ndarray) -> None:
        """Puts the arm at ``q`` and the palm on its wrist at once, no dynamics: for scene set-up (``q`` inside
        the joint limits, :func:`~gws.hal.limits.check_joint_targets`)."""
        check_joint_targets(q, device=self.name)
        self._motion, self._settle_until = None, None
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
            self.world.client.changeConstraint(self._cid, list(pos), list(orn), maxForce=float(self.cfg.max_force))

    def _hold_here(self, why: str) -> None:
        """Stops: the arm goes (by IK from where it is commanded) to where the palm actually is, and the
        mount holds the palm there, so a stop on contact does not keep pushing."""
        self._motion = None
        self._settle_until = None
        if self.is_connected:
            pos, orn, tool, r = self._palm_now()
            q = self.kin.ik(tool, r @ DOWN, self._q, restarts=0)  # wrist = palm Ry(pi/2)
            if q is not None and np.max(np.abs(q - self._q)) < 0.2:
                self._set_joints(q, np.zeros(7))
            else:
                self._set_joints(self._q, np.zeros(7))
            self._apply(tuple(pos), tuple(orn))  # type: ignore[arg-type]
        self.last_stop = why

    def _on_step(self) -> None:
        """Pre-step: the force check on the last step's contacts, then the next sample of the trajectory."""
        m = self._motion
        if m is None:
            if self._settle_until is not None and self._target is not None:
                pos = self.world.client.getBasePositionAndOrientation(self.body.body_id)[0]
                t = self._target[0]
                err = math.sqrt((pos[0] - t[0]) ** 2 + (pos[1] - t[1]) ** 2 + (pos[2] - t[2]) ** 2)
                if err < SETTLE_TOLERANCE or self.world.time >= self._settle_until:
                    self._settle_until = None
            return
        if m.stop_on_force:
            forces = guard_forces(self.world, self.body.body_id, self._pad_index)
            if m.baseline is None:
                m.baseline = forces
            elif (forces - m.baseline).max() > m.force_limit:
                self._hold_here("force")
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
        motion = None if m is None else (m.trajectory, m.stop_on_force, m.force_limit, m.elapsed,
                                         None if m.baseline is None else m.baseline.copy())
        return motion, self._q.copy(), self._target, self.last_stop, self._settle_until

    def _restore(self, snap: tuple) -> None:
        motion, q, target, self.last_stop, self._settle_until = snap
        self._motion = None if motion is None else _Motion(motion[0], motion[1], motion[2], motion[3],
                                                           None if motion[4] is None else motion[4].copy())
        self._set_joints(q, np.zeros(7))
        if target is not None:
            self._apply(*target)


def build_fetch_arm(options: SimFetchArmConfig, ctx: BuildContext) -> Any:
    """``arm: {type: sim_fetch}``: the Fetch in the simulated world, carrying the simulated 3F, with the motion
    planner in front (``ctx.plan_arm``)."""
    world = ctx.need_world("arm", options)
    return plan_arm(ctx, SimFetchExecutor(world, ctx.gripper_body, options, ctx.config.safety), options)
