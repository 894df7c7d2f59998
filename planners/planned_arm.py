"""The Fetch arm as an :class:`~gws.hal.protocols.Arm`: the motion planner in front of a trajectory executor.

:class:`PlannedArm` is the one plan-then-execute arm of the simulated and the real Fetch. Its executor
(:class:`~gws.hal.protocols.TrajectoryExecutor`: :mod:`gws.sim_backend.fetch_arm` in the simulated world,
:mod:`gws.hal.fetch.rosbridge` on the robot) runs joint trajectories; the planned arm owns the kinematics
and the :class:`~gws.planners.motion.MotionPlanner` built from the arm's
:class:`~gws.hal.fetch.options.FetchArmOptions`, and does the rest once for both:

- poses are the palm underside's centre and yaw (:class:`~gws.hal.types.GraspPose`);
- targets outside the box or the safety heights, and speeds that are not positive, raise
  :class:`~gws.hal.errors.MotionError` (:mod:`gws.hal.limits`); so does a motion the planner cannot find;
- ``move_to`` goes over the box walls (up out of the box, across above them, down:
  :meth:`~gws.planners.motion.MotionPlanner.move_to`); ``move_linear`` is a straight line of the palm by IK
  that stops when a contact force rises above its limit (default and ceiling
  ``safety.max_fingertip_force``);
- every command returns at once; ``is_moving()`` is polled.

The device builders (``gws.sim_backend.fetch_arm:build_fetch_arm``, ``gws.hal.fetch.rosbridge:build``) make
the executor and get this class through ``BuildContext.plan_arm``, which whoever assembles the robot sets.
"""

from __future__ import annotations

import numpy as np

from gws.hal.errors import MotionError
from gws.hal.fetch.options import FetchArmOptions
from gws.hal.lifecycle import DeviceState
from gws.hal.limits import check_target, checked_speed, guard_limit
from gws.hal.protocols import TrajectoryExecutor
from gws.hal.types import GraspPose, wrap_angle
from gws.planners.collision import box_scene, planning_robot
from gws.planners.kinematics import FetchKinematics
from gws.planners.motion import MotionPlanner, PlannerSettings, PlanningError
from gws.planners.trajectory import JointTrajectory


class PlannedArm:
    """A Fetch arm: plans here, executes on ``executor`` (see the module docstring). ``seed`` seeds the
    planner (IK restarts, EST)."""

    def __init__(self, executor: TrajectoryExecutor, options: FetchArmOptions, *, seed: int = 0) -> None:
        self.executor, self.options = executor, options
        self.safety, self.workspace = executor.safety, executor.workspace
        o = options
        self.kin = FetchKinematics.of(o)
        table_far, table_width = executor.table_extent
        settings = PlannerSettings(planner=o.planner, time_limit=o.planning_time, attempts=o.planning_attempts,
                                   velocity_scaling=o.velocity_scaling, acceleration_scaling=o.acceleration_scaling,
                                   seed=seed)
        self.planner = MotionPlanner(self.kin, planning_robot(),
                                     box_scene(self.workspace, o.table_edge, table_far, table_width), settings,
                                     padding=o.collision_padding)
        self.trajectories: list[JointTrajectory] = []
        """Every trajectory started (sent, or in a dry run planned), in order (for measurements and plots)."""

    def close(self) -> None:
        """Closes the executor (the rosbridge link) and frees the planner's collision world (the builder
        registers this with the robot's closers)."""
        self.executor.close()
        self.planner.close()

    # --- the device: the executor's lifecycle ---------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.executor.name

    @property
    def state(self) -> DeviceState:
        return self.executor.state

    @property
    def is_connected(self) -> bool:
        return self.executor.is_connected

    @property
    def is_active(self) -> bool:
        return self.executor.is_active

    def connect(self) -> None:
        self.executor.connect()

    def activate(self) -> None:
        self.executor.activate()

    def deactivate(self) -> None:
        self.executor.deactivate()

    def disconnect(self) -> None:
        self.executor.disconnect()

    @property
    def where(self) -> str:
        """Where the executor is reached (the rosbridge URL; empty in simulation), for reports."""
        return str(getattr(self.executor, "where", ""))

    # --- the Arm Protocol ------------------------------------------------------------------------------
    def pose(self) -> GraspPose:
        """The tool (palm underside) pose: as the executor measures it (the simulated palm), else from the
        joints (the real arm's joint states; in a dry run the planned motion)."""
        ex = self.executor
        ex.require_connected()
        measured = ex.measured_pose()
        return measured if measured is not None else self.kin.grasp_pose(ex.current_q())

    def is_moving(self) -> bool:
        return self.executor.is_moving()

    def stop(self) -> None:
        """Ends the current motion; the arm holds where it is."""
        self.executor.stop()

    def move_to(self, pose: GraspPose, speed: float | None = None) -> None:
        """Plans and starts the route over the walls to ``pose`` (see
        :meth:`gws.planners.motion.MotionPlanner.move_to`); MotionError when there is none."""
        ex = self.executor
        ex.require_active()
        self._check_target(pose.x, pose.y, pose.z)
        q0 = ex.start_q()
        goal = GraspPose(pose.x, pose.y, pose.z, wrap_angle(pose.theta))
        try:
            traj = self.planner.move_to(q0, goal, ex.transit_z(), self._speed(speed), float(self.safety.max_yaw_rate))
        except PlanningError as e:
            raise MotionError(f"move_to ({pose.x:.3f}, {pose.y:.3f}, {pose.z:.3f}, yaw {pose.theta:.2f}): {e}",
                              device=self.name) from e
        self._execute(traj, f"move_to {goal}")

    def move_linear(self, x: float, y: float, z: float, speed: float | None = None, *,
                    force_limit: float | None = None) -> None:
        """A straight line of the palm to (x, y, z) keeping the yaw, at ``speed`` (m/s), by IK along the line;
        it stops when a contact force rises by more than ``force_limit`` (N, default and ceiling
        ``safety.max_fingertip_force``)."""
        ex = self.executor
        ex.require_active()
        self._check_target(x, y, z)
        limit = guard_limit(force_limit, self.safety)
        try:
            traj = self.planner.line_to(ex.start_q(), x, y, z, self._speed(speed), float(self.safety.max_yaw_rate))
        except PlanningError as e:
            raise MotionError(f"move_linear to ({x:.3f}, {y:.3f}, {z:.3f}): {e}", device=self.name) from e
        self._execute(traj, f"move_linear to ({x:.3f}, {y:.3f}, {z:.3f})", guarded=True, force_limit=limit)

    # --- extras ------------------------------------------------------------------------------------------
    @property
    def joint_positions(self) -> np.ndarray:
        """The seven arm joints now (the simulated arm: as commanded, it follows them exactly; a dry run: the
        planned ones)."""
        return self.executor.current_q()

    @property
    def last_stop(self) -> str:
        """Why the last motion ended: ``done``, ``force`` (a force limit), ``stopped`` (``stop()``)."""
        return self.executor.last_stop

    def transit_z(self) -> float:
        """The palm-underside height for crossing the box (the executor's: it knows the walls and the object)."""
        return self.executor.transit_z()

    def teleport(self, pose: GraspPose) -> None:
        """Puts the arm (by IK) and the palm at ``pose`` at once, no dynamics: for scene set-up (simulation only)."""
        ex = self.executor
        put = getattr(ex, "teleport_joints", None)
        if put is None:
            raise MotionError(f"teleport: {type(ex).__name__} cannot teleport (simulation only)", device=self.name)
        ex.require_connected()
        self._check_target(pose.x, pose.y, pose.z)
        try:
            q = self.planner.ik(GraspPose(pose.x, pose.y, pose.z, wrap_angle(pose.theta)), ex.current_q())
        except PlanningError as e:
            raise MotionError(f"teleport: {e}", device=self.name) from e
        put(q)

    def self_check(self) -> list[tuple[str, bool, str]]:
        """Start-up checks for ``gws-check``, (what, passed, detail): the executor's own (the real arm: the
        link, the joint states, the action server, the torso height), then, when the joints are known, the
        joint limits and a test plan to above the box. Nothing moves."""
        checks = getattr(self.executor, "device_checks", None)
        out, q = checks() if checks is not None else ([], self.executor.current_q())
        if q is None:
            return out
        inside = self.kin.within_limits(q, tol=0.01)
        out.append(("joint limits", inside, np.array2string(np.round(q, 3))))
        cx, cy = self.workspace.center
        try:
            traj = self.planner.move_to(q, GraspPose(float(cx), float(cy), self.transit_z(), 0.0), self.transit_z(),
                                        self._speed(None), float(self.safety.max_yaw_rate))
            out.append(("plan to above the box", True, f"{traj.duration:.1f} s, {len(traj.times)} points"))
        except PlanningError as e:
            out.append(("plan to above the box", False, str(e)))
        return out

    # --- internals -------------------------------------------------------------------------------------
    def _execute(self, traj: JointTrajectory, what: str, *, guarded: bool = False, force_limit: float = 0.0) -> None:
        self.trajectories.append(traj)
        self.executor.execute(traj, what, guarded=guarded, force_limit=force_limit,
                              jacobian=self._tool_jacobian if guarded else None)

    def _tool_jacobian(self, q: np.ndarray) -> np.ndarray:
        return self.kin.jacobian(q)[0]

    def _speed(self, speed: float | None) -> float:
        return checked_speed(speed, self.options.speed, self.safety, self.name)

    def _check_target(self, x: float, y: float, z: float) -> None:
        check_target(x, y, z, workspace=self.workspace, safety=self.safety, device=self.name)
