"""Motion planning for the Fetch arm with OMPL: the planners, simplification, and the arm's routes.

The collision model is :mod:`gws.planners.collision`, trajectories and their timing
:mod:`gws.planners.trajectory`, our EST :mod:`gws.planners.est`.

- Planners, chosen by name (``rrtconnect`` or ``est``). RRTConnect is OMPL's (the pip wheel 2.0.1, through
  ``SimpleSetup``). **EST is ours** (:mod:`gws.planners.est`: the wheel has none, and a Python planner
  subclass crashes, docs/sim-physics.md#ompl-bindings): by default the bidirectional EST
  (:func:`~gws.planners.est.biest`, ``est_trees=2``), or OMPL's one-tree EST (``est_trees=1``, with OMPL's
  range: the planner before the bidirectional one, bench/bench_planning.py's baseline), run over **the
  same OMPL SpaceInformation** (state space, bounds, the DiscreteMotionValidator at the same resolution,
  our validity checker), so that the RRTConnect/EST comparison measures only the search strategy. Both
  planners' paths go through the same OMPL ``PathSimplifier``.
- :class:`MotionPlanner`: what the arm backends call: top-down grasp poses by IK, Cartesian lines by IK
  along the line, and ``move_to`` routes the way the kinematic wrist goes (straight up out of the box,
  a planned transit above the walls, straight down), each as a :class:`JointTrajectory`.

OMPL pitfalls avoided (docs/sim-physics.md#ompl-bindings): no Python planner subclass; one ``SimpleSetup`` per
query, set up
only after its start and goal (``setup()`` before ``setStartAndGoalStates`` segfaults); start and goal
are checked here first, so a planning call never sees an invalid one; the validity checker never raises
(a pybullet error counts as a collision and is reported).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gws.description.fetch import HOME
from gws.hal.types import GraspPose, wrap_angle
from gws.planners.collision import CollisionModel, RobotDescription, Scene
from gws.planners.est import biest, est
from gws.planners.kinematics import FetchKinematics, top_down
from gws.planners.trajectory import JointTrajectory, time_parameterize

PLANNERS = ("rrtconnect", "est")

LINE_STEP = 0.005
"""m between IK samples along a Cartesian line."""
LINE_MAX_JUMP = 0.15
"""rad: the largest joint change allowed between two line samples (more means a singularity or a flip)."""
EST_RANGE = 2.0
"""rad: the bidirectional EST's longest expansion (bench/bench_planning.py: 1-2 rad solve every query of
the bench, 2 rad fastest out of the tuck; OMPL's default, 3.4 rad, takes twice the checks)."""
KEEPOUT_MARGIN = 0.005
"""m between the transit height of the finger envelope and the top of the keep-out block."""


class PlanningError(Exception):
    """No motion: ``reason`` is one of ``target`` (outside what the arm reaches: no IK), ``collision``
    (the target, or the way to it, is blocked by an obstacle), ``start`` (the arm is in collision where
    it is), ``timeout`` (no path within the time limit, every attempt) or ``line`` (a Cartesian line
    crosses a singularity or an obstacle)."""

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


# --- planners ------------------------------------------------------------------------------------------
_SEEDED = False


def _seed_ompl(seed: int) -> None:
    """OMPL's random numbers can be seeded once per process, before its first sampler exists."""
    global _SEEDED
    import ompl.util as ou

    if not _SEEDED:
        ou.setLogLevel(ou.LogLevel.LOG_ERROR)
        ou.RNG.setSeed(int(seed) % (2**31 - 1) + 1)
        _SEEDED = True


@dataclass(frozen=True)
class PlanResult:
    """A collision-free joint path (K, 7) from start to goal and what it cost to find it."""

    path: np.ndarray
    planner: str
    plan_s: float
    simplify_s: float
    checks: int
    check_s: float
    attempts: int


@dataclass(frozen=True)
class PlannerSettings:
    """How :class:`MotionPlanner` plans and times motions (the arm's config section fills it)."""

    planner: str = "rrtconnect"
    time_limit: float = 1.0
    """s per planning attempt."""
    attempts: int = 3
    """attempts (each with fresh samples) before the planning error."""
    simplify_time: float = 0.05
    resolution: float = 0.02
    """rad: the longest joint-space step between two collision checks of a motion (the fingertips, about
    1 m from the shoulder, move up to 2 cm: less than the 3 cm of a padded wall)."""
    velocity_scaling: float = 0.5
    acceleration_scaling: float = 0.5
    waypoint_step: float = 0.05
    """rad between two points of a planned trajectory."""
    seed: int = 0
    est_trees: int = 2
    """EST: 2, the bidirectional EST (:func:`~gws.planners.est.biest`); 1, OMPL's EST
    (:func:`~gws.planners.est.est`)."""
    est_range: float | None = EST_RANGE
    """rad: EST's longest expansion (None: OMPL's default range, 0.2 x the joint space's maximum extent, 3.4
    rad for the Fetch)."""


class MotionPlanner:
    """Plans the arm's motions in joint space; the backends execute the :class:`JointTrajectory` it returns.

    ``preferred`` is the posture IK starts from after the current one (default
    :data:`~gws.description.fetch.HOME`, elbow up over the box)."""

    def __init__(self, kinematics: FetchKinematics, robot: RobotDescription, scene: Scene,
                 settings: PlannerSettings | None = None, *, padding: float = 0.01,
                 preferred: Sequence[float] | None = None) -> None:
        self.kin = kinematics
        self.settings = settings or PlannerSettings()
        if self.settings.planner not in PLANNERS:
            raise ValueError(f"planner {self.settings.planner!r}: expected one of {', '.join(PLANNERS)}")
        if self.settings.est_trees not in (1, 2):
            raise ValueError(f"est_trees {self.settings.est_trees!r}: expected 1 or 2")
        self.collision = CollisionModel(kinematics, robot, scene, padding=padding)
        self.scene = scene
        self.finger_depth = robot.finger_depth
        self.preferred = np.asarray(HOME if preferred is None else preferred, dtype=np.float64)
        self.rng = np.random.default_rng(self.settings.seed)
        _seed_ompl(self.settings.seed)
        s = self.settings
        self.max_velocity = kinematics.max_velocity * s.velocity_scaling
        self.max_acceleration = kinematics.max_acceleration * s.acceleration_scaling
        self.last: PlanResult | None = None

    def close(self) -> None:
        self.collision.close()

    # --- joint-space planning --------------------------------------------------------------------------
    def plan(self, start: np.ndarray, goal: np.ndarray, mode: str = "transit",
             planner: str | None = None, time_limit: float | None = None) -> PlanResult:
        """A collision-free path from ``start`` to ``goal`` (joint vectors) under check ``mode``, with
        ``attempts`` tries of ``time_limit`` each. Raises :class:`PlanningError` (``start``, ``collision``
        for a goal in collision, ``timeout``)."""
        s = self.settings
        name = planner or s.planner
        limit = s.time_limit if time_limit is None else time_limit
        cm = self.collision
        start, goal = np.asarray(start, dtype=np.float64), np.asarray(goal, dtype=np.float64)
        if not cm.valid(start, mode):
            raise PlanningError(f"the arm is in collision where it is (with {', '.join(cm.colliding(start, mode))})",
                                "start")
        if not cm.valid(goal, mode):
            raise PlanningError(f"the goal posture is in collision (with {', '.join(cm.colliding(goal, mode))})",
                                "collision")
        for attempt in range(1, s.attempts + 1):
            cm.stats.reset()
            result = self._solve(name, start, goal, mode, limit)
            if result is not None:
                path, plan_s, simplify_s = result
                self.last = PlanResult(path, name, plan_s, simplify_s, cm.stats.checks, cm.stats.seconds, attempt)
                return self.last
        raise PlanningError(f"{name}: no collision-free path within {limit:g} s, {s.attempts} attempts", "timeout")

    def _space(self, mode: str):  # noqa: ANN202 - OMPL objects
        import ompl.base as ob

        space = ob.RealVectorStateSpace(7)
        bounds = ob.RealVectorBounds(7)
        for j in range(7):
            bounds.setLow(j, float(self.kin.lower[j]))
            bounds.setHigh(j, float(self.kin.upper[j]))
        space.setBounds(bounds)
        cm = self.collision

        def valid(state) -> bool:  # noqa: ANN001
            return cm.valid([state[j] for j in range(7)], mode)

        return space, valid

    def _state(self, space, q: np.ndarray):  # noqa: ANN001, ANN202
        st = space.allocState()
        for j in range(7):
            st[j] = float(q[j])
        return st

    def _solve(self, name: str, start: np.ndarray, goal: np.ndarray, mode: str,
               limit: float) -> tuple[np.ndarray, float, float] | None:
        import ompl.geometric as og

        s = self.settings
        space, valid = self._space(mode)
        ss = og.SimpleSetup(space)
        ss.setStateValidityChecker(valid)
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(s.resolution / space.getMaximumExtent())
        s0, s1 = self._state(space, start), self._state(space, goal)
        ss.setStartAndGoalStates(s0, s1)
        rrt = og.RRTConnect(si)
        ss.setPlanner(rrt)
        ss.setup()  # after the start and goal: never before (segfault)
        t0 = time.perf_counter()
        if name == "rrtconnect":
            solved = bool(ss.solve(limit)) and ss.haveExactSolutionPath()
            plan_s = time.perf_counter() - t0
            if not solved:
                return None
            path = ss.getSolutionPath()
        else:
            a, b = space.allocState(), space.allocState()

            def check_motion(x: np.ndarray, y: np.ndarray) -> bool:
                for j in range(7):
                    a[j], b[j] = float(x[j]), float(y[j])
                return bool(si.checkMotion(a, b))

            if s.est_trees == 1:
                range_ = rrt.getRange() if s.est_range is None else s.est_range
                states = est(check_motion, start, goal, self.kin.lower, self.kin.upper, range_, t0 + limit, self.rng)
            else:
                range_ = s.est_range or rrt.getRange()
                states = biest(check_motion, start, goal, self.kin.lower, self.kin.upper, range_, t0 + limit,
                               self.rng)
            plan_s = time.perf_counter() - t0
            if states is None:
                return None
            path = og.PathGeometric(si, [self._state(space, x) for x in states])
        t1 = time.perf_counter()
        og.PathSimplifier(si).simplify(path, s.simplify_time)
        simplify_s = time.perf_counter() - t1
        out = np.array([[path.getState(i)[j] for j in range(7)] for i in range(path.getStateCount())])
        out[0], out[-1] = start, goal
        return out, plan_s, simplify_s

    # --- poses -----------------------------------------------------------------------------------------------
    def ik(self, pose: GraspPose, seed: np.ndarray, mode: str | None = None, restarts: int = 8) -> np.ndarray:
        """Joints of the top-down ``pose`` (tool = palm underside), collision-free in ``mode`` when given.

        IK runs from the planar elbow-up guess (``FetchKinematics.planar_seed``), the preferred posture and
        ``seed``, and only when none of these gives a valid posture from ``restarts`` random ones; of the
        solutions the one with the lowest :meth:`posture_cost` wins (the arm then works in one well-placed
        family of postures, clear of its joint limits, rather than wherever the seed was). Raises
        :class:`PlanningError` (``target`` or ``collision``)."""
        kin = self.kin
        target_p, target_r = np.array([pose.x, pose.y, pose.z]), top_down(pose.theta)
        guided = [kin.planar_seed(pose), self.preferred, np.asarray(seed, dtype=np.float64)]
        best, best_cost, found = None, math.inf, None
        for k in range(len(guided) + restarts):
            if k == len(guided) and best is not None:
                break  # the guided starts found a valid posture: random ones are for when they do not
            start = guided[k] if k < len(guided) else self.rng.uniform(kin.lower, kin.upper)
            q = kin.ik(target_p, target_r, start, restarts=0)
            if q is None:
                continue
            found = q
            for cand in self._turns(q):
                cost = self.posture_cost(cand, seed)
                if cost < best_cost and (mode is None or self.collision.valid(cand, mode)):
                    best, best_cost = cand, cost
        if best is not None:
            return best
        where = f"({pose.x:.3f}, {pose.y:.3f}, {pose.z:.3f}, yaw {pose.theta:.2f})"
        if found is None:
            raise PlanningError(f"no joint solution reaches {where}: outside the arm's workspace", "target")
        hit = ", ".join(self.collision.colliding(found, mode or "transit"))
        raise PlanningError(f"every joint solution for {where} is in collision (with {hit})", "collision")

    def posture_cost(self, q: np.ndarray, current: np.ndarray) -> float:
        """How poor a posture is to go to from ``current``: the time each joint needs at its velocity limit
        (squared, summed), a steep penalty within 0.3 rad of a joint limit (lines from there soon run into
        it), and a little of the distance from the preferred posture (one well-placed family of postures)."""
        kin = self.kin
        margin = np.minimum(q - kin.lower, kin.upper - q)
        near_limit = np.clip(0.3 - margin, 0.0, None)
        travel = (q - current) / kin.max_velocity
        return float(np.sum(travel ** 2) + 100.0 * np.sum(near_limit ** 2) + 0.2 * np.sum((q - self.preferred) ** 2))

    def _turns(self, q: np.ndarray) -> list[np.ndarray]:
        """``q`` and the same posture with the wrist rolled a full turn either way, where that is in bounds."""
        out = [q]
        for turn in (-2 * math.pi, 2 * math.pi):
            alt = q.copy()
            alt[6] += turn
            if self.kin.lower[6] <= alt[6] <= self.kin.upper[6]:
                out.append(alt)
        return out

    def line(self, q0: np.ndarray, start: GraspPose, end: GraspPose, mode: str = "line",
             step: float = LINE_STEP) -> np.ndarray:
        """Joint path (K, 7) that moves the tool in a straight line from ``start`` to ``end`` (positions
        and yaw interpolated together), by IK at every ``step`` metres from ``q0``. Raises
        :class:`PlanningError` (``line``) where a sample has no nearby solution or is in collision."""
        kin = self.kin
        a, b = start.as_array(), end.as_array()
        dyaw = wrap_angle(float(b[3] - a[3]))
        span = max(float(np.linalg.norm(b[:3] - a[:3])), 0.1 * abs(dyaw))
        q = np.asarray(q0, dtype=np.float64)
        out = [q]
        if span < 1e-6:
            return np.vstack([q, q])
        n = max(1, int(math.ceil(span / step)))
        for k in range(1, n + 1):
            s = k / n
            pos = a[:3] + s * (b[:3] - a[:3])
            nxt = kin.ik(pos, top_down(a[3] + s * dyaw), q, restarts=0, max_iter=60)
            if nxt is None or np.max(np.abs(nxt - q)) > LINE_MAX_JUMP:
                raise PlanningError(f"the line to ({end.x:.3f}, {end.y:.3f}, {end.z:.3f}) leaves the arm's "
                                    f"reach or passes a singularity at ({pos[0]:.3f}, {pos[1]:.3f}, {pos[2]:.3f})",
                                    "line")
            if not self.collision.valid(nxt, mode):
                hit = ", ".join(self.collision.colliding(nxt, mode))
                raise PlanningError(f"the line to ({end.x:.3f}, {end.y:.3f}, {end.z:.3f}) runs into the {hit} at "
                                    f"({pos[0]:.3f}, {pos[1]:.3f}, {pos[2]:.3f})", "line")
            out.append(nxt)
            q = nxt
        return np.asarray(out)

    def line_trajectory(self, path: np.ndarray, start: GraspPose, end: GraspPose, speed: float,
                        yaw_rate: float) -> JointTrajectory:
        """Times a :meth:`line` path: the tool at most ``speed`` m/s and ``yaw_rate`` rad/s, the joints within
        the scaled limits. A line of no length gives a trajectory that stays put (one tick long)."""
        d = np.diff(path, axis=0)
        joint_len = np.linalg.norm(d, axis=1)
        if np.any(joint_len <= 1e-12):
            return JointTrajectory(np.array([0.0, 1e-3]), np.vstack([path[0], path[0]]), np.zeros((2, 7)))
        a, b = start.as_array(), end.as_array()
        n = len(d)
        seg_time = max(float(np.linalg.norm(b[:3] - a[:3])) / n / speed,
                       abs(wrap_angle(float(b[3] - a[3]))) / n / yaw_rate, 1e-6)
        return time_parameterize(path, self.max_velocity, self.max_acceleration,
                                 segment_speed=joint_len / seg_time)

    def trajectory(self, path: np.ndarray) -> JointTrajectory:
        """Times a planned joint path within the scaled joint limits."""
        return time_parameterize(path, self.max_velocity, self.max_acceleration,
                                 max_step=self.settings.waypoint_step)

    def valid_path(self, path: np.ndarray, mode: str) -> bool:
        """Whether every point of ``path`` and of its segments, at the collision-check resolution, is
        valid in ``mode``."""
        step = self.settings.resolution
        for a, b in zip(path[:-1], path[1:], strict=True):
            n = max(1, int(math.ceil(float(np.max(np.abs(b - a))) / step)))
            if not all(self.collision.valid(a + (b - a) * (k / n), mode) for k in range(n + 1)):
                return False
        return True

    def line_to(self, q0: np.ndarray, x: float, y: float, z: float, speed: float,
                yaw_rate: float) -> JointTrajectory:
        """A timed straight line of the tool from where ``q0`` puts it to (x, y, z), keeping the yaw: what an
        arm's ``move_linear`` executes. Raises :class:`PlanningError`."""
        start = self.kin.grasp_pose(q0)
        end = GraspPose(x, y, z, start.theta)
        return self.line_trajectory(self.line(q0, start, end), start, end, speed, yaw_rate)

    def move_to(self, q0: np.ndarray, goal: GraspPose, transit_z: float, speed: float,
                yaw_rate: float) -> JointTrajectory:
        """The route the wrist takes, for the arm: straight up to ``transit_z`` when the hand is over the box
        below it; a planned transit above the walls to above the goal (the keep-out block fills the box up
        to just under the fingertips at ``transit_z``, so the transit never dips into it); straight down to
        the goal. From the tuck, the transit is the whole way out. Raises :class:`PlanningError`."""
        cm = self.collision
        q, route = np.asarray(q0, dtype=np.float64), []
        here = self.kin.grasp_pose(q)
        if self._over_box(here) and here.z < transit_z - 1e-3:
            up = GraspPose(here.x, here.y, transit_z, here.theta)
            path = self.line(q, here, up, "line")
            route.append(self.line_trajectory(path, here, up, speed, yaw_rate))
            q = path[-1]
        top_z = max(transit_z, goal.z)
        above = GraspPose(goal.x, goal.y, top_z, goal.theta)
        cm.set_keepout(transit_z - self.finger_depth - KEEPOUT_MARGIN)
        try:
            q_above = self.ik(above, q, "transit")
            down = self.line(q_above, above, goal, "descent") if goal.z < top_z - 1e-4 else None
            result = self.plan(q, q_above, "transit")
        finally:
            cm.set_keepout(None)
        route.append(self.trajectory(result.path))
        if down is not None:
            route.append(self.line_trajectory(down, above, goal, speed, yaw_rate))
        traj = route[0]
        for part in route[1:]:
            traj = traj.then(part)
        return traj

    def _over_box(self, pose: GraspPose, margin: float = 0.1) -> bool:
        (cx, cy), (sx, sy) = self.scene.box_center, self.scene.box_size
        return abs(pose.x - cx) <= sx / 2 + margin and abs(pose.y - cy) <= sy / 2 + margin
