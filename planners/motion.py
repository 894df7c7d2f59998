"""Motion planning for the Fetch arm with OMPL: collision model, planners, simplification, timing.

- :class:`CollisionModel`: the robot (our Fetch URDF with the open-3F envelope), the table, the box walls,
  a keep-out block over the box and optionally the object's estimated footprint, in **its own pybullet
  DIRECT client** (STYLE.md: speculative queries never touch the live world). A check puts the seven arm
  joints, runs ``performCollisionDetection`` and reads the contact points with negative distance:
  obstacles per *check mode* (which links against which bodies) and self-collision between links two or
  more moving joints apart that do not already touch in the zero posture (MoveIt's "adjacent" and
  "default" exclusions).
- Planners, chosen by name (``rrtconnect`` or ``est``). RRTConnect is OMPL's (the pip wheel 2.0.1, through
  ``SimpleSetup``). **EST is ours**: the wheel's ``ompl.geometric`` has no EST, and a Python subclass of
  ``ompl.base.Planner`` is called by ``solve()`` but crashes the process when it is garbage-collected
  (FEASIBILITY.md section 5; reproduced here: a segfault on the first ``gc.collect()``), which a long-running
  robot process and a test suite cannot live with. :func:`est` is the EST of OMPL (Sucan's implementation:
  expand a node picked with probability inversely proportional to its neighbourhood density, to a sample
  within ``range`` of it, goal bias 0.05, neighbourhood radius range / 3) written in numpy, over **the same
  OMPL SpaceInformation** (state space, bounds, the DiscreteMotionValidator at the same resolution, our
  validity checker), so that the RRTConnect/EST comparison measures only the search strategy. Both
  planners' paths go through the same OMPL ``PathSimplifier``.
- :func:`time_parameterize`: a piecewise-linear joint path to a trajectory within per-joint velocity
  and acceleration limits (a forward/backward pass on the path speed, corner speeds bounded by the
  direction change, then verified by finite differences and stretched if needed).
- :class:`MotionPlanner`: what the arm backends call: top-down grasp poses by IK, Cartesian lines by IK
  along the line, and ``move_to`` routes the way the kinematic wrist goes (straight up out of the box,
  a planned transit above the walls, straight down), each as a :class:`JointTrajectory`.

OMPL pitfalls avoided (FEASIBILITY.md): no Python planner subclass; one ``SimpleSetup`` per query, set up
only after its start and goal (``setup()`` before ``setStartAndGoalStates`` segfaults); start and goal
are checked here first, so a planning call never sees an invalid one; the validity checker never raises
(a pybullet error counts as a collision and is reported).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as p
from pybullet_utils.bullet_client import BulletClient

from gws.hal.types import GraspPose, wrap_angle
from gws.planners.kinematics import ARM_JOINTS, HOME, FetchKinematics, top_down

PLANNERS = ("rrtconnect", "est")

EST_GOAL_BIAS = 0.05
"""OMPL EST's default goal bias."""

LINE_STEP = 0.005
"""m between IK samples along a Cartesian line."""
LINE_MAX_JUMP = 0.15
"""rad: the largest joint change allowed between two line samples (more means a singularity or a flip)."""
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


# --- the scene and the robot description ------------------------------------------------------------------
@dataclass(frozen=True)
class Scene:
    """The static obstacles, world frame, metres: a table slab (top at ``table_top``) and the four walls
    of the packaging box standing on it (inner extent ``box_size`` around ``box_center``)."""

    table_top: float
    table_center: tuple[float, float]
    table_size: tuple[float, float, float]
    box_center: tuple[float, float]
    box_size: tuple[float, float]
    wall_height: float
    wall_thickness: float


def box_scene(workspace: Any, table_edge: float, table_far: float, table_width: float,
              table_thickness: float = 0.05) -> Scene:
    """The scene of a workspace section (anything with ``center``, ``size``, ``wall_height``,
    ``wall_thickness`` and ``table_height``): the table from x = ``table_edge`` to ``table_far``,
    ``table_width`` wide, centred on the box in y; the box on it."""
    ws = workspace
    cx, cy = float(ws.center[0]), float(ws.center[1])
    return Scene(table_top=float(ws.table_height), table_center=((table_edge + table_far) / 2, cy),
                 table_size=(max(table_far - table_edge, 0.1), float(table_width), float(table_thickness)),
                 box_center=(cx, cy), box_size=(float(ws.size[0]), float(ws.size[1])),
                 wall_height=float(ws.wall_height), wall_thickness=float(ws.wall_thickness))


@dataclass(frozen=True)
class RobotDescription:
    """What the collision model needs to know of the robot: its URDF (with a fixed base), the links that
    do not move with the arm (checked only for self-collision), the finger-envelope links, and how far
    the envelope reaches below the tool frame (m)."""

    urdf: Path
    fixed_links: tuple[str, ...]
    finger_links: tuple[str, ...]
    finger_depth: float


@dataclass
class CheckStats:
    """Counts and wall time of the validity checks since the last :meth:`reset`."""

    checks: int = 0
    seconds: float = 0.0
    errors: list[str] = field(default_factory=list)

    def reset(self) -> None:
        self.checks, self.seconds = 0, 0.0
        self.errors.clear()

    @property
    def mean_us(self) -> float:
        return 1e6 * self.seconds / self.checks if self.checks else 0.0


class CollisionModel:
    """Robot and obstacles in a private pybullet DIRECT client; :meth:`valid` is the OMPL validity check.

    Check modes: ``transit`` (every moving link, the finger envelope included, against the padded table
    and walls, the keep-out block and the footprint), ``descent`` (every moving link against the walls and
    the footprint, the arm and palm against the table: the open fingers may end near the floor),
    ``line`` (the arm and palm, not the fingers, against the table and the walls: a guarded line stops on
    the fingers' contact force instead). Every mode also checks self-collision."""

    def __init__(self, kinematics: FetchKinematics, robot: RobotDescription, scene: Scene, *,
                 padding: float = 0.01) -> None:
        self.kin, self.robot, self.scene, self.padding = kinematics, robot, scene, float(padding)
        self.client = BulletClient(connection_mode=p.DIRECT)
        c = self.client
        orn = (0.0, 0.0, math.sin(kinematics.base_yaw / 2), math.cos(kinematics.base_yaw / 2))
        self.body = c.loadURDF(str(robot.urdf), [*kinematics.base_xy, 0.0], orn, useFixedBase=True,
                               flags=p.URDF_USE_SELF_COLLISION)
        n = c.getNumJoints(self.body)
        joint_index = {c.getJointInfo(self.body, j)[1].decode(): j for j in range(n)}
        link_index = {c.getJointInfo(self.body, j)[12].decode(): j for j in range(n)}
        link_index["base_link"] = -1
        self.joints = [joint_index[name] for name in ARM_JOINTS]
        torso = joint_index["torso_lift_joint"]
        c.resetJointState(self.body, torso, kinematics.torso_height)
        fixed = {link_index[name] for name in robot.fixed_links}
        fingers = {link_index[name] for name in robot.finger_links}
        moving = set(range(n)) - fixed
        self.moving_links = frozenset(moving)
        self.arm_links = frozenset(moving - fingers)
        self._self_pairs = self._checked_pairs(c, n)
        self.table_id, self.table_exact = self._table(self.padding), self._table(0.0)
        self.walls_id, self.walls_exact = self._walls(self.padding), self._walls(0.0)
        sx, sy = scene.box_size
        self.keepout_id = self._block((sx / 2, sy / 2, 0.5), (0.0, 0.0, -10.0))
        self.footprint_id: int | None = None
        self.modes: dict[str, list[tuple[int, frozenset[int]]]] = {}
        self._active: str | None = None
        self._build_modes()
        self.stats = CheckStats()
        self._reset = c.resetJointStatesMultiDof
        self._detect = c.performCollisionDetection
        self._contacts = c.getContactPoints

    # --- scene construction ----------------------------------------------------------------------------
    def _block(self, half: tuple[float, float, float], centre: tuple[float, float, float]) -> int:
        c = self.client
        shape = c.createCollisionShape(p.GEOM_BOX, halfExtents=list(half))
        return c.createMultiBody(0.0, shape, -1, list(centre))

    def _table(self, pad: float) -> int:
        s = self.scene
        sx, sy, st = s.table_size
        return self._block((sx / 2 + pad, sy / 2 + pad, st / 2 + pad),
                           (s.table_center[0], s.table_center[1], s.table_top - st / 2))

    def _walls(self, pad: float) -> int:
        s = self.scene
        (cx, cy), (sx, sy) = s.box_center, s.box_size
        t, h = s.wall_thickness + 2 * pad, s.wall_height + pad
        if s.wall_height <= 0:
            return self._block((1e-3, 1e-3, 1e-3), (cx, cy, -10.0))
        halves = [[sx / 2 + t, t / 2, h / 2]] * 2 + [[t / 2, sy / 2, h / 2]] * 2
        off = s.wall_thickness / 2
        centres = [[0.0, sy / 2 + off, h / 2], [0.0, -sy / 2 - off, h / 2], [sx / 2 + off, 0.0, h / 2],
                   [-sx / 2 - off, 0.0, h / 2]]
        c = self.client
        shape = c.createCollisionShapeArray([p.GEOM_BOX] * 4, halfExtents=halves, collisionFramePositions=centres)
        return c.createMultiBody(0.0, shape, -1, [cx, cy, s.table_top])

    def _checked_pairs(self, c: BulletClient, n: int) -> frozenset[tuple[int, int]]:
        """Link pairs checked for self-collision: two or more moving joints apart (links joined by fixed
        joints move as one) and not touching in the zero posture."""
        info = {j: c.getJointInfo(self.body, j) for j in range(n)}
        parent = {j: info[j][16] for j in range(n)}
        movable = {j: info[j][2] != p.JOINT_FIXED for j in range(n)}

        def ancestors(link: int) -> list[int]:
            out = [link]
            while link != -1:
                link = parent[link]
                out.append(link)
            return out

        def joints_between(a: int, b: int) -> int:
            pa, pb = ancestors(a), ancestors(b)
            common = next(x for x in pa if x in pb)
            return sum(movable[x] for x in pa[:pa.index(common)] + pb[:pb.index(common)])

        for j in self.joints:
            c.resetJointState(self.body, j, 0.0)
        c.performCollisionDetection()
        touching = {tuple(sorted((pt[3], pt[4]))) for pt in c.getContactPoints(self.body, self.body) if pt[8] < 0}
        links = range(-1, n)
        return frozenset((a, b) for a in links for b in links
                         if a < b and joints_between(a, b) >= 2 and (a, b) not in touching)

    def _build_modes(self) -> None:
        moving, arm = self.moving_links, self.arm_links
        transit = [(self.table_id, moving), (self.walls_id, moving), (self.keepout_id, moving)]
        descent = [(self.table_exact, arm), (self.walls_exact, moving)]
        if self.footprint_id is not None:
            transit.append((self.footprint_id, moving))
            descent.append((self.footprint_id, moving))
        self.modes = {"transit": transit, "descent": descent,
                      "line": [(self.table_exact, arm), (self.walls_exact, arm)]}
        self._active = None

    def _activate(self, mode: str) -> None:
        """Turns the obstacles of ``mode`` on for collision detection and the others off (a zero
        collision mask), so the broadphase skips them."""
        wanted = {o for o, _ in self.modes[mode]}
        for o in self._obstacles():
            self.client.setCollisionFilterGroupMask(o, -1, 1, 1 if o in wanted else 0)
        self._active = mode

    def _obstacles(self) -> list[int]:
        out = [self.table_id, self.table_exact, self.walls_id, self.walls_exact, self.keepout_id]
        return out if self.footprint_id is None else [*out, self.footprint_id]

    # --- per-query obstacles -------------------------------------------------------------------------------
    def set_keepout(self, top: float | None) -> None:
        """The keep-out block fills the box's inner extent from under the floor up to ``top`` (m; None
        removes it): a transit stays above it, so it never dips into the box where the object may be."""
        (cx, cy), c = self.scene.box_center, self.client
        z = -10.0 if top is None else float(top) - 0.5
        c.resetBasePositionAndOrientation(self.keepout_id, [cx, cy, z], [0, 0, 0, 1])

    def set_footprint(self, xy: tuple[float, float] | None, radius: float = 0.0, height: float = 0.0) -> None:
        """An upright cylinder (the object's estimated footprint) on the table, or none (``xy=None``)."""
        c = self.client
        if self.footprint_id is not None:
            c.removeBody(self.footprint_id)
            self.footprint_id = None
        if xy is not None and radius > 0 and height > 0:
            shape = c.createCollisionShape(p.GEOM_CYLINDER, radius=float(radius), height=float(height))
            self.footprint_id = c.createMultiBody(0.0, shape, -1, [xy[0], xy[1], self.scene.table_top + height / 2])
        self._build_modes()

    # --- checks --------------------------------------------------------------------------------------------
    def valid(self, q: Sequence[float] | np.ndarray, mode: str = "transit") -> bool:
        """True when the arm at ``q`` (7 joints) touches no obstacle of ``mode`` and does not collide with
        itself. Never raises: an error from pybullet counts as a collision and is kept in ``stats.errors``."""
        t0 = time.perf_counter()
        try:
            if mode != self._active:
                self._activate(mode)
            ok = self._valid(q, self.modes[mode])
        except Exception as e:  # noqa: BLE001 - an OMPL callback must not raise
            self.stats.errors.append(f"{type(e).__name__}: {e}")
            ok = False
        self.stats.checks += 1
        self.stats.seconds += time.perf_counter() - t0
        return ok

    def _put(self, q: Sequence[float] | np.ndarray) -> None:
        """The arm at ``q``: one multi-joint reset (seven single resets cost five times as much)."""
        self._reset(self.body, self.joints, [[float(v)] for v in q])

    def _valid(self, q: Sequence[float] | np.ndarray, mode: list[tuple[int, frozenset[int]]]) -> bool:
        self._put(q)
        self._detect()
        for _ in self._hits(mode):
            return False
        return True

    def _hits(self, mode: list[tuple[int, frozenset[int]]]) -> Iterator[int]:
        """What the arm, as it was last put and detected, touches: each obstacle of ``mode`` that one of its
        links of that obstacle's set penetrates (once), then the robot's own body id if a checked link pair
        penetrates. Lazy: :meth:`_valid` stops at the first."""
        body, contacts = self.body, self._contacts
        for obstacle, links in mode:
            for pt in contacts(body, obstacle):
                if pt[8] < 0.0 and pt[3] in links:
                    yield obstacle
                    break
        pairs = self._self_pairs
        for pt in contacts(body, body):
            if pt[8] < 0.0:
                a, b = pt[3], pt[4]
                if (a, b) in pairs or (b, a) in pairs:
                    yield body
                    return

    def colliding(self, q: Sequence[float] | np.ndarray, mode: str = "transit") -> list[str]:
        """Names of what the arm at ``q`` touches in ``mode`` (for error messages)."""
        names = {self.table_id: "table", self.table_exact: "table", self.walls_id: "box walls",
                 self.walls_exact: "box walls", self.keepout_id: "space over the box (below the transit height)",
                 self.footprint_id: "object footprint", self.body: "the robot itself"}
        if mode != self._active:
            self._activate(mode)
        self._put(q)
        self._detect()
        return [names[o] for o in self._hits(self.modes[mode])]

    def close(self) -> None:
        try:
            self.client.disconnect()
        except p.error:
            pass


# --- trajectories ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class JointTrajectory:
    """Joint positions (N, 7) at ``times`` (N,) from 0, and the velocities there (N, 7); at rest at both
    ends. Between points the positions are interpolated linearly in time."""

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    @property
    def end(self) -> np.ndarray:
        return self.positions[-1]

    def sample(self, t: float) -> np.ndarray:
        """Positions at time ``t`` (clamped to the trajectory)."""
        times = self.times
        if t <= 0.0:
            return self.positions[0].copy()
        if t >= times[-1]:
            return self.positions[-1].copy()
        i = int(np.searchsorted(times, t, side="right")) - 1
        a = (t - times[i]) / (times[i + 1] - times[i])
        return self.positions[i] + a * (self.positions[i + 1] - self.positions[i])

    def segment_velocity(self, t: float) -> np.ndarray:
        """The mean velocity of the interval that contains ``t`` (zero outside the trajectory)."""
        times = self.times
        if t <= 0.0 or t >= times[-1]:
            return np.zeros(self.positions.shape[1])
        i = int(np.searchsorted(times, t, side="right")) - 1
        return (self.positions[i + 1] - self.positions[i]) / (times[i + 1] - times[i])

    def limit_ratios(self, max_velocity: np.ndarray, max_acceleration: np.ndarray) -> tuple[float, float]:
        """(largest |velocity| / limit, largest |acceleration| / limit) over joints, by finite differences:
        interval mean velocities, and their changes (from and to rest at the ends) over the mean of the
        two intervals' durations."""
        dt = np.diff(self.times)
        w = np.diff(self.positions, axis=0) / dt[:, None]
        zero = np.zeros((1, w.shape[1]))
        wz = np.vstack([zero, w, zero])
        dtz = np.concatenate([[0.0], dt, [0.0]])
        acc = np.diff(wz, axis=0) / ((dtz[:-1] + dtz[1:]) / 2)[:, None]
        return float(np.max(np.abs(w) / max_velocity)), float(np.max(np.abs(acc) / max_acceleration))

    def then(self, other: JointTrajectory) -> JointTrajectory:
        """This trajectory followed by ``other`` (which must start where this one ends)."""
        return JointTrajectory(np.concatenate([self.times, other.times[1:] + self.duration]),
                               np.vstack([self.positions, other.positions[1:]]),
                               np.vstack([self.velocities, other.velocities[1:]]))


def densify(path: np.ndarray, max_step: float) -> np.ndarray:
    """The path with points inserted so that no joint moves more than ``max_step`` between two points
    (at least two intervals in all); repeated points are dropped."""
    path = np.asarray(path, dtype=np.float64)
    keep = [path[0]]
    for q in path[1:]:
        if np.max(np.abs(q - keep[-1])) > 1e-9:
            keep.append(q)
    if len(keep) == 1:
        return np.vstack([keep[0], keep[0]])
    out = [keep[0]]
    for a, b in zip(keep, keep[1:], strict=False):
        n = max(1, int(math.ceil(np.max(np.abs(b - a)) / max_step)))
        if len(keep) == 2:
            n = max(n, 2)
        out += [a + (b - a) * (k / n) for k in range(1, n + 1)]
    return np.asarray(out)


def time_parameterize(path: np.ndarray, max_velocity: np.ndarray, max_acceleration: np.ndarray, *,
                      max_step: float = 0.05, segment_speed: np.ndarray | None = None) -> JointTrajectory:
    """A rest-to-rest trajectory along the piecewise-linear joint ``path`` within the limits.

    The path is densified (``max_step`` rad); the path speed (joint-space arc length per second) gets at
    each point the most that the velocity limits of both neighbouring intervals, ``segment_speed`` (per
    interval of the *densified* path when given, e.g. from a Cartesian speed) and the direction change
    there (``v^2 |du| / ds <= a/2``) allow; a forward and a backward pass then bound its change along the
    path by half the acceleration limits. Finally the finite-difference velocities and accelerations of
    :meth:`JointTrajectory.limit_ratios` are checked and, if any still exceeds its limit, every interval
    is stretched by the same factor (velocity scales by 1/c, acceleration by 1/c^2)."""
    if segment_speed is None:
        q = densify(path, max_step)
    else:
        q = np.asarray(path, dtype=np.float64)
        if len(q) == 2:  # one interval cannot start and end at rest: split it
            q = np.vstack([q[0], (q[0] + q[1]) / 2, q[1]])
            segment_speed = np.repeat(np.asarray(segment_speed, dtype=np.float64), 2)
    vmax, amax = np.asarray(max_velocity, dtype=np.float64), np.asarray(max_acceleration, dtype=np.float64)
    d = np.diff(q, axis=0)
    length = np.linalg.norm(d, axis=1)
    if np.any(length <= 0):
        raise ValueError("time_parameterize: repeated points in the path")
    u = d / length[:, None]
    au = np.abs(u)
    with np.errstate(divide="ignore"):
        seg_v = np.min(np.where(au > 1e-12, vmax / au, np.inf), axis=1)
        seg_a = 0.5 * np.min(np.where(au > 1e-12, amax / au, np.inf), axis=1)
    if segment_speed is not None:
        seg_v = np.minimum(seg_v, segment_speed)
    n = len(q)
    cap = np.empty(n)
    cap[0] = cap[-1] = 0.0
    cap[1:-1] = np.minimum(seg_v[:-1], seg_v[1:])
    if n > 2:
        du = np.abs(u[1:] - u[:-1])
        ds = (length[:-1] + length[1:]) / 2
        with np.errstate(divide="ignore"):
            corner = np.min(np.where(du > 1e-12, np.sqrt(0.5 * amax * ds[:, None] / du), np.inf), axis=1)
        cap[1:-1] = np.minimum(cap[1:-1], corner)
    v = cap.copy()
    for i in range(1, n):  # forward: accelerate at most seg_a
        v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2 * seg_a[i - 1] * length[i - 1]))
    for i in range(n - 2, -1, -1):  # backward: decelerate at most seg_a
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2 * seg_a[i] * length[i]))
    dt = 2 * length / (v[:-1] + v[1:])
    times = np.concatenate([[0.0], np.cumsum(dt)])
    traj = _with_velocities(times, q)
    rv, ra = traj.limit_ratios(vmax, amax)
    stretch = max(1.0, rv, math.sqrt(ra)) * (1.0 + 1e-9)
    if stretch > 1.0 + 1e-9:
        traj = _with_velocities(times * stretch, q)
    return traj


def _with_velocities(times: np.ndarray, q: np.ndarray) -> JointTrajectory:
    w = np.diff(q, axis=0) / np.diff(times)[:, None]
    vel = np.zeros_like(q)
    vel[1:-1] = (w[:-1] + w[1:]) / 2
    return JointTrajectory(times, q, vel)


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


def est(check_motion: Callable[[np.ndarray, np.ndarray], bool], start: np.ndarray, goal: np.ndarray,
        lower: np.ndarray, upper: np.ndarray, range_: float, deadline: float, rng: np.random.Generator,
        goal_bias: float = EST_GOAL_BIAS) -> list[np.ndarray] | None:
    """Expansive Space Trees (OMPL's EST) from ``start`` until the goal joins the tree or the
    ``time.perf_counter()`` ``deadline`` passes; the path as a list of states, or None.

    Each iteration picks a tree node with probability proportional to 1 / (1 + its neighbours within
    ``range_ / 3``), samples the goal (probability ``goal_bias``) or a state uniformly within ``range_`` of
    the node in every coordinate (clipped to the bounds), pulls it back to distance ``range_``, and adds
    it when ``check_motion(node, state)`` holds. The goal counts as reached only when it is added."""
    dim = len(start)
    cap = 1024
    nodes = np.empty((cap, dim))
    parent = np.empty(cap, dtype=np.int64)
    count = np.zeros(cap)
    nodes[0], parent[0], n = start, -1, 1
    radius = range_ / 3.0
    while time.perf_counter() < deadline:
        weights = 1.0 / (1.0 + count[:n])
        cdf = np.cumsum(weights)
        i = min(int(np.searchsorted(cdf, rng.random() * cdf[-1], side="right")), n - 1)
        base = nodes[i]
        to_goal = rng.random() < goal_bias
        x = goal.copy() if to_goal else np.clip(base + rng.uniform(-range_, range_, dim), lower, upper)
        dist = float(np.linalg.norm(x - base))
        if dist > range_:
            x = base + (x - base) * (range_ / dist)
        if dist < 1e-12 or not check_motion(base, x):
            continue
        if n == cap:
            cap *= 2
            nodes = np.resize(nodes, (cap, dim))
            parent = np.resize(parent, cap)
            count = np.resize(count, cap)
        near = np.linalg.norm(nodes[:n] - x, axis=1) <= radius
        count[:n] += near
        nodes[n], parent[n], count[n] = x, i, float(near.sum())
        n += 1
        if np.linalg.norm(x - goal) < 1e-9:
            path, k = [], n - 1
            while k != -1:
                path.append(nodes[k].copy())
                k = int(parent[k])
            return path[::-1]
    return None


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


class MotionPlanner:
    """Plans the arm's motions in joint space; the backends execute the :class:`JointTrajectory` it returns.

    ``preferred`` is the posture IK starts from after the current one (default
    :data:`~gws.planners.kinematics.HOME`, elbow up over the box)."""

    def __init__(self, kinematics: FetchKinematics, robot: RobotDescription, scene: Scene,
                 settings: PlannerSettings | None = None, *, padding: float = 0.01,
                 preferred: Sequence[float] | None = None) -> None:
        self.kin = kinematics
        self.settings = settings or PlannerSettings()
        if self.settings.planner not in PLANNERS:
            raise ValueError(f"planner {self.settings.planner!r}: expected one of {', '.join(PLANNERS)}")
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

        space, valid = self._space(mode)
        ss = og.SimpleSetup(space)
        ss.setStateValidityChecker(valid)
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(self.settings.resolution / space.getMaximumExtent())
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

            states = est(check_motion, start, goal, self.kin.lower, self.kin.upper, rrt.getRange(),
                         t0 + limit, self.rng)
            plan_s = time.perf_counter() - t0
            if states is None:
                return None
            path = og.PathGeometric(si, [self._state(space, x) for x in states])
        t1 = time.perf_counter()
        og.PathSimplifier(si).simplify(path, self.settings.simplify_time)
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
