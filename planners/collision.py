"""The planner's collision model of the Fetch arm: the scene, the robot description, the validity check.

:class:`CollisionModel`: the robot (our Fetch URDF with the open-3F envelope), the table, the box walls,
a keep-out block over the box and optionally the object's estimated footprint, in **its own pybullet
DIRECT client** (STYLE.md: speculative queries never touch the live world). A check puts the seven arm
joints, runs ``performCollisionDetection`` and reads the contact points with negative distance:
obstacles per *check mode* (which links against which bodies) and self-collision between links two or
more moving joints apart that do not already touch in the zero posture (MoveIt's "adjacent" and
"default" exclusions). The validity checker never raises (a pybullet error counts as a collision and is
reported).

The pairs a check ignores are also switched off in pybullet (``setCollisionFilterPair``: the link pairs
not checked for self-collision, the links that do not move against every obstacle), so the narrow phase
never computes them: the same answers (tests/test_motion.py compares with ``pruned=False`` on random
postures and the motions between them) for about a tenth less per check (bench/bench_planning.py).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gws.config.quiet import quiet_c_output
from gws.description.fetch import ARM_JOINTS, ENVELOPE_LINKS, FINGER_ENV_DEPTH, fetch_urdf_path
from gws.planners.bullet import BulletClient
from gws.planners.bullet import pybullet as p
from gws.planners.kinematics import FetchKinematics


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


def planning_robot() -> RobotDescription:
    """The planner's view of our Fetch: the URDF with the open-3F envelope; base and torso do not move."""
    return RobotDescription(fetch_urdf_path(gripper_envelope=True),
                            ("base_link", "torso_lift_link"), ENVELOPE_LINKS[1:], FINGER_ENV_DEPTH)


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
                 padding: float = 0.01, pruned: bool = True) -> None:
        self.kin, self.robot, self.scene, self.padding = kinematics, robot, scene, float(padding)
        self.pruned = pruned
        with quiet_c_output():  # pybullet prints "argv[0]=" on connect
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
        self.fixed_links = frozenset(range(-1, n)) - self.moving_links
        if pruned:
            for a in range(-1, n):
                for b in range(a + 1, n):
                    if (a, b) not in self._self_pairs:
                        c.setCollisionFilterPair(self.body, self.body, a, b, 0)
            for o in self._obstacles():
                self._ignore_fixed_links(o)
        self.modes: dict[str, list[tuple[int, frozenset[int]]]] = {}
        self._active: str | None = None
        self._build_modes()
        self.stats = CheckStats()
        self._reset = c.resetJointStatesMultiDof
        self._detect = c.performCollisionDetection
        self._contacts = c.getContactPoints

    # --- scene construction ----------------------------------------------------------------------------
    def _ignore_fixed_links(self, obstacle: int) -> None:
        """No collision detection between ``obstacle`` and the robot's links that do not move (a check
        ignores those contacts: see :meth:`_hits`)."""
        for link in self.fixed_links:
            self.client.setCollisionFilterPair(self.body, obstacle, link, -1, 0)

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
            if self.pruned:
                self._ignore_fixed_links(self.footprint_id)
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
