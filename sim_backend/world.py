"""The simulated world: one pybullet client, the table, the packaging box and one object slot.

:class:`SimWorld` owns its own :class:`~pybullet_utils.bullet_client.BulletClient` (DIRECT unless the GUI
is asked for; never pybullet's module-global client) with the physics fixed by
:class:`~gws.config.PhysicsConfig` (docs/sim-physics.md#physics-settings: 240 Hz, 50 solver iterations).
Devices hook into :meth:`SimWorld.step` with pre-step callbacks (the gripper controller, the wrist) and post-step
callbacks (the sensor sampler). They run once per *control tick* of ``physics.substeps`` physics steps
(docs/sim-physics.md#control-ticks): pybullet steps at ``timestep_hz`` (240 Hz), the devices and the clock at
``timestep_hz / substeps`` (240 Hz by default, one sub-step; 120 Hz at two, where the Python work per physics step
shrinks while the physics stays the same). The world keeps the simulated time as an integer tick count so long runs
never drift.

``save()``/``restore()`` wrap pybullet's in-memory ``saveState``/``restoreState`` and also snapshot the
Python-side state of every device registered with :meth:`SimWorld.register_state`, so a dataset can
replay grasps from one settled scene.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from gws.config import PhysicsConfig, WorkspaceConfig
from gws.config.quiet import quiet_c_output
from gws.hal.errors import DeviceConnectionError, HalError
from gws.hal.limits import box_bounds
from gws.planners.bullet import BulletClient
from gws.planners.bullet import pybullet as p

StepCallback = Callable[[], None]

TABLE_SIZE = (1.4, 1.2, 0.05)
"""x, y, thickness of the table slab (m); its top is at ``WorkspaceConfig.table_height``."""

PLACE_CLEARANCE = 0.005
"""m kept between an object's footprint circle and the box walls by ``place_object_randomly``."""

TABLE_FRICTION = 0.6
"""Lateral friction of the table/box floor (cardboard on a wooden top); pybullet multiplies it with the
object's own coefficient."""


class _Client(BulletClient):
    """A :class:`BulletClient` that binds each pybullet function to its client id once.

    ``BulletClient.__getattr__`` builds a new ``functools.partial`` (after an ``inspect`` check) on every
    attribute access, about 1-2 us; the hot loop makes a few such calls per physics step. This subclass
    keeps the partial as an instance attribute, so later look-ups never reach ``__getattr__``. The calls
    are the same; an attribute set on the instance (a benchmark's timer) still replaces the function.
    ``disconnect`` is not kept: ``BulletClient`` marks the client closed when it is looked up."""

    def __getattr__(self, name: str) -> Any:
        attribute = super().__getattr__(name)
        if name != "disconnect" and isinstance(attribute, functools.partial):
            self.__dict__[name] = attribute
        return attribute


class SpawnedLike(Protocol):
    """What the object slot needs from ``gws.sim_backend.spawn.SpawnedObject``."""

    body_id: int
    rest_z: float
    height: float
    radius: float


@dataclass
class PlacedObject:
    """A body in the world's object slot. ``rest_z`` is the base z at rest, ``height`` the top above the
    floor, ``radius`` the footprint's bounding radius (all metres). ``spawned`` is the spawner's record."""

    body_id: int
    rest_z: float
    height: float
    radius: float
    spawned: Any = None


@dataclass
class _StateHook:
    get: Callable[[], Any]
    set: Callable[[Any], None]


@dataclass(frozen=True)
class WorldState:
    """A handle returned by :meth:`SimWorld.save`: the pybullet state id, the step count and the devices'
    Python-side snapshots."""

    state_id: int
    step_count: int
    hooks: tuple[Any, ...] = field(repr=False)
    object_slot: PlacedObject | None = None


class SimWorld:
    """One simulated scene: a pybullet client, the table, the packaging box, an object slot and the
    simulated clock.

    ``step(n)`` runs ``n`` control ticks; each runs every pre-step callback, ``substeps`` calls of
    ``stepSimulation`` (the sub-step callbacks before each but the first) and every post-step callback, in
    registration order. ``hz`` and ``dt`` are the tick's
    rate and length, ``physics_hz`` the physics rate; ``step_count`` counts ticks and ``time`` is
    ``step_count / hz`` exactly.

    The sub-steps are separate ``stepSimulation`` calls at the physics timestep, not pybullet's
    ``numSubSteps``: with ``numSubSteps=k`` the contact points report 1/k of the normal force (the impulse of
    one sub-step divided by the whole call's timestep; docs/sim-physics.md#pybullet-pitfalls), and one
    call of k sub-steps was measured no faster than k calls."""

    def __init__(self, physics: PhysicsConfig | None = None, workspace: WorkspaceConfig | None = None, *,
                 gui: bool = False) -> None:
        self.physics = physics or PhysicsConfig()
        self.workspace = workspace or WorkspaceConfig()
        self.gui = gui
        try:
            with quiet_c_output():  # pybullet prints "argv[0]=" on connect
                self.client = _Client(connection_mode=p.GUI if gui else p.DIRECT)
        except Exception as e:  # pybullet raises a bare error when the GUI cannot open
            raise DeviceConnectionError(f"cannot start pybullet ({e})", device="sim_world") from e
        self.physics_hz = int(self.physics.timestep_hz)
        self.substeps = int(self.physics.substeps)
        if self.substeps < 1 or self.physics_hz % self.substeps:
            raise HalError(f"physics.substeps = {self.substeps} must be a divisor of physics.timestep_hz = "
                           f"{self.physics_hz}", device="sim_world")
        self.hz = self.physics_hz // self.substeps
        """Control ticks per simulated second (the devices' and the clock's rate)."""
        self.dt = 1.0 / self.hz
        """Seconds per control tick."""
        self.step_count = 0
        self._pre: list[StepCallback] = []
        self._sub: list[StepCallback] = []
        self._post: list[StepCallback] = []
        self._physics_step = 0
        """Physics steps run (the queries' cache key: a sub-step callback reads the state of its sub-step)."""
        self._hooks: list[_StateHook] = []
        self._object: PlacedObject | None = None
        self._radii: dict[str, float] = {}
        self._contact_cache: dict[int, tuple[int, tuple]] = {}
        self._joint_cache: dict[int, tuple[int, tuple[int, ...], tuple]] = {}
        self._summaries: dict[tuple[int, str], tuple[tuple, Any]] = {}
        self.gripper_body: int | None = None
        """Body id of the gripper, set by whoever loads it (``object_lifted`` needs it)."""
        self._closed = False
        self._pid = os.getpid()
        c = self.client
        c.resetSimulation()
        c.setTimeStep(1.0 / self.physics_hz)
        c.setPhysicsEngineParameter(numSolverIterations=int(self.physics.solver_iterations),
                                    deterministicOverlappingPairs=1)
        c.setGravity(0.0, 0.0, float(self.physics.gravity))
        if gui:
            c.configureDebugVisualizer(p.COV_ENABLE_GUI, 0)
            c.resetDebugVisualizerCamera(0.9, 60.0, -45.0, [*self.workspace.center, self.table_z])
        self.table_id, self.walls_id = self._build_scene()
        self.static_bodies: tuple[int, ...] = (self.table_id, self.walls_id)

    # --- scene -----------------------------------------------------------------------------------------
    @property
    def table_z(self) -> float:
        """z of the table top, which is also the box floor."""
        return float(self.workspace.table_height)

    @property
    def box_bounds(self) -> tuple[float, float, float, float]:
        """Inner extent of the packaging box: (x_min, x_max, y_min, y_max)."""
        return box_bounds(self.workspace)

    @property
    def wall_top_z(self) -> float:
        return self.table_z + float(self.workspace.wall_height)

    def _build_scene(self) -> tuple[int, int]:
        c, ws = self.client, self.workspace
        cx, cy = ws.center
        tx, ty, tt = TABLE_SIZE
        table_col = c.createCollisionShape(p.GEOM_BOX, halfExtents=[tx / 2, ty / 2, tt / 2])
        table_vis = c.createVisualShape(p.GEOM_BOX, halfExtents=[tx / 2, ty / 2, tt / 2],
                                        rgbaColor=[0.55, 0.42, 0.30, 1.0])
        table = c.createMultiBody(0.0, table_col, table_vis, [cx, cy, self.table_z - tt / 2])
        c.changeDynamics(table, -1, lateralFriction=TABLE_FRICTION, restitution=0.1)

        sx, sy = ws.size
        t, h = float(ws.wall_thickness), float(ws.wall_height)
        walls: list[tuple[list[float], list[float]]] = []  # (half extents, centre offset)
        if h > 0:
            walls.append(([sx / 2 + t, t / 2, h / 2], [0.0, sy / 2 + t / 2, h / 2]))
            walls.append(([sx / 2 + t, t / 2, h / 2], [0.0, -sy / 2 - t / 2, h / 2]))
            walls.append(([t / 2, sy / 2, h / 2], [sx / 2 + t / 2, 0.0, h / 2]))
            walls.append(([t / 2, sy / 2, h / 2], [-sx / 2 - t / 2, 0.0, h / 2]))
        else:  # no walls: a zero-size placeholder keeps ``walls_id`` valid
            walls.append(([1e-3, 1e-3, 1e-3], [0.0, 0.0, -0.01]))
        col = c.createCollisionShapeArray([p.GEOM_BOX] * len(walls), halfExtents=[w[0] for w in walls],
                                          collisionFramePositions=[w[1] for w in walls])
        vis = c.createVisualShapeArray([p.GEOM_BOX] * len(walls), halfExtents=[w[0] for w in walls],
                                       visualFramePositions=[w[1] for w in walls],
                                       rgbaColors=[[0.75, 0.62, 0.42, 1.0]] * len(walls))
        box = c.createMultiBody(0.0, col, vis, [cx, cy, self.table_z])
        c.changeDynamics(box, -1, lateralFriction=TABLE_FRICTION, restitution=0.1)
        return table, box

    # --- time ------------------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated seconds since the world was made (``step_count / timestep_hz``)."""
        return self.step_count / self.hz

    def add_pre_step(self, fn: StepCallback) -> None:
        """Runs ``fn()`` before every control tick's physics steps (controllers send their motor commands
        here; the commands hold for the tick's ``substeps`` physics steps)."""
        self._pre.append(fn)

    def sub_step_while(self, fn: StepCallback, on: bool) -> None:
        """Runs ``fn()`` before each physics sub-step of a tick but the first (which the pre-step callbacks
        precede) while ``on``: for the few things that need the physics rate (the gripper's closing, the
        wrist's motion along a line). A device calls it every tick with whether it needs it; ``fn`` is
        registered once, and removed when ``on`` is false. Nothing runs there with one sub-step, and a
        registered callback costs a call per sub-step."""
        if self.substeps == 1:
            return
        if on:
            if fn not in self._sub:
                self._sub.append(fn)
        elif fn in self._sub:
            self._sub = [f for f in self._sub if f != fn]

    def add_post_step(self, fn: StepCallback) -> None:
        """Runs ``fn()`` after every control tick's physics steps, with ``time`` already advanced (sensors
        sample here)."""
        self._post.append(fn)

    def remove_callback(self, fn: StepCallback) -> None:
        """Unregisters ``fn`` from both lists (no error if it was not registered)."""
        # ``!=``, not ``is not``: a bound method is a new object at each look-up (``dev._on_step is
        # dev._on_step`` is False), but two of the same method of the same object compare equal
        self._pre = [f for f in self._pre if f != fn]
        self._sub = [f for f in self._sub if f != fn]
        self._post = [f for f in self._post if f != fn]

    def step(self, n: int = 1) -> None:
        """Advances the world by ``n`` control ticks (``n * substeps`` physics steps)."""
        self._require_open()
        step_sim = self.client.stepSimulation
        later = range(self.substeps - 1)
        for _ in range(int(n)):
            for f in self._pre:
                f()
            step_sim()
            for _ in later:
                self._physics_step += 1
                for f in self._sub:
                    f()
                step_sim()
            self._physics_step += 1
            self.step_count += 1
            for f in self._post:
                f()

    def steps_for(self, seconds: float) -> int:
        """The number of control ticks closest to ``seconds``."""
        return max(0, int(round(seconds * self.hz)))

    # --- contacts --------------------------------------------------------------------------------------
    def contacts(self, body: int) -> tuple:
        """``getContactPoints(bodyA=body)`` of the current physics step (a tick's last, but in a sub-step
        callback), computed at most once per step and body (the gripper controller, the sensors and the
        wrist share one query)."""
        hit = self._contact_cache.get(body)
        if hit is not None and hit[0] == self._physics_step:
            return hit[1]
        pts = self.client.getContactPoints(bodyA=body)
        self._contact_cache[body] = (self._physics_step, pts)
        return pts

    def contact_summary(self, body: int, name: str, derive: Callable[[tuple], Any]) -> Any:
        """``derive(contacts(body))``, computed once per step's contacts and ``name``: for what several devices
        derive from the same rows (the pad forces, which the sensors and the wrist's force guard both sum). The
        value is shared, not to be changed; it is forgotten with the contacts it came from."""
        pts = self.contacts(body)
        hit = self._summaries.get((body, name))
        if hit is not None and hit[0] is pts:  # the same step's tuple (held here, so its identity is not reused)
            return hit[1]
        value = derive(pts)
        self._summaries[(body, name)] = (pts, value)
        return value

    def joint_states(self, body: int, joints: tuple[int, ...]) -> tuple:
        """``getJointStates(body, joints)`` of the current step, computed at most once per step (the
        gripper's controller and its status share one query). Whoever resets joint states within a step
        calls :meth:`invalidate_contacts`."""
        hit = self._joint_cache.get(body)
        if hit is not None and hit[0] == self._physics_step and hit[1] == joints:
            return hit[2]
        states = self.client.getJointStates(body, joints)
        self._joint_cache[body] = (self._physics_step, joints, states)
        return states

    def invalidate_contacts(self) -> None:
        """Forgets the cached queries, contacts and joint states (after a teleport, a joint reset or a
        restore within the same step)."""
        self._contact_cache.clear()
        self._joint_cache.clear()
        self._summaries.clear()

    # --- state -----------------------------------------------------------------------------------------
    def register_state(self, get: Callable[[], Any], set_: Callable[[Any], None]) -> None:
        """Adds a device's Python-side state to :meth:`save`/:meth:`restore` (controller stage, filter
        state, ...): ``get()`` returns a snapshot, ``set_(snapshot)`` puts it back."""
        self._hooks.append(_StateHook(get, set_))

    def save(self) -> WorldState:
        """Saves the physics state (``saveState``, in memory), the clock and every registered device."""
        self._require_open()
        sid = self.client.saveState()
        return WorldState(sid, self.step_count, tuple(h.get() for h in self._hooks), self._object)

    def restore(self, state: WorldState) -> None:
        """Puts back a state from :meth:`save`: bodies, joint states, clock and device snapshots.

        The object slot must hold the same body as when saving (pybullet restores bodies, it does not
        create or delete them)."""
        self._require_open()
        self.client.restoreState(stateId=state.state_id)
        self.step_count = state.step_count
        self._object = state.object_slot
        self.invalidate_contacts()
        for hook, snap in zip(self._hooks, state.hooks, strict=False):
            hook.set(snap)

    def discard(self, state: WorldState) -> None:
        """Frees a saved state."""
        if not self._closed:
            self.client.removeState(state.state_id)

    # --- the object slot -------------------------------------------------------------------------------
    @property
    def object(self) -> PlacedObject | None:
        return self._object

    def place_object(self, spec: Any, x: float, y: float, yaw: float = 0.0) -> PlacedObject:
        """Spawns ``spec`` (an ``ObjectSpec``) at rest on the box floor at (x, y, yaw) with
        ``gws.sim_backend.spawn.spawn_object``, replacing any object already there.

        When the slot already holds a body spawned from an equal spec, that body is put at the new pose
        instead (``spawn.replace_object``: the same pose, at rest, without rebuilding it), as the random
        grasps of ``gws-sim grasps`` place one object again and again."""
        self._require_open()
        from gws.sim_backend.spawn import replace_object, spawn_object  # a colleague's module, when needed

        held = self._object.spawned if self._object is not None else None
        if held is not None and getattr(held, "spec", None) == spec:
            spawned = replace_object(self.client, held, float(x), float(y), float(yaw))
        else:
            self.remove_object()
            spawned = spawn_object(self.client, spec, float(x), float(y), float(yaw), self.table_z)
            tallest = float(self.workspace.max_object_height)
            if float(spawned.height) > tallest + 1e-9:
                self.client.removeBody(spawned.body_id)
                raise HalError(f"object {getattr(spec, 'name', spec)!r} is {float(spawned.height):.3f} m tall; "
                               f"workspace.max_object_height = {tallest:g} m is the tallest the arms cross above: "
                               "raise it in the config or use a smaller object", device="sim_world")
        return self.adopt_object(spawned)

    def adopt_object(self, spawned: SpawnedLike) -> PlacedObject:
        """Puts an already created body (anything with ``body_id``, ``rest_z``, ``height``, ``radius``)
        into the object slot, replacing any object already there."""
        if self._object is not None and self._object.body_id != spawned.body_id:
            self.remove_object()
        self._object = PlacedObject(int(spawned.body_id), float(spawned.rest_z), float(spawned.height),
                                    float(spawned.radius), spawned)
        self.invalidate_contacts()
        return self._object

    def remove_object(self) -> None:
        """Deletes the object in the slot, if any. Saved states that include it become invalid."""
        if self._object is not None:
            if not self._closed:
                self.client.removeBody(self._object.body_id)
            self._object = None
            self.invalidate_contacts()

    def object_pose(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(position (3,), quaternion xyzw (4,)) of the object's base, or None when the slot is empty."""
        if self._object is None:
            return None
        pos, orn = self.client.getBasePositionAndOrientation(self._object.body_id)
        return np.asarray(pos, dtype=np.float64), np.asarray(orn, dtype=np.float64)

    def object_lifted(self, min_height: float) -> bool:
        """True when the object rose ``min_height`` or more above its rest height, touches the gripper and
        touches neither the table nor the box walls. False when the slot is empty."""
        if self._object is None:
            return False
        c = self.client
        c.performCollisionDetection()
        self.invalidate_contacts()
        body = self._object.body_id
        z = c.getBasePositionAndOrientation(body)[0][2]
        if z - self._object.rest_z < min_height:
            return False
        if self.gripper_body is None or not c.getContactPoints(bodyA=body, bodyB=self.gripper_body):
            return False
        return not any(c.getContactPoints(bodyA=body, bodyB=s) for s in self.static_bodies)

    def place_object_randomly(self, spec: Any, rng: np.random.Generator,
                              clearance: float = PLACE_CLEARANCE) -> PlacedObject:
        """Places ``spec`` at a uniform random position and yaw with its whole footprint circle at least
        ``clearance`` inside the walls (its radius is learned by a first placement at the box centre and
        remembered per object name)."""
        radius = self._radii.get(spec.name)
        if radius is None:
            cx, cy = self.workspace.center
            radius = self._radii[spec.name] = self.place_object(spec, cx, cy, 0.0).radius
        x, y, yaw = self.random_object_pose(rng, margin=radius + clearance)
        return self.place_object(spec, x, y, yaw)

    def random_object_pose(self, rng: np.random.Generator, margin: float = 0.0) -> tuple[float, float, float]:
        """A uniform (x, y, yaw) inside the box, at least ``margin`` metres from every wall."""
        x0, x1, y0, y1 = self.box_bounds
        if x1 - x0 <= 2 * margin or y1 - y0 <= 2 * margin:
            raise HalError(f"margin {margin:.3f} m leaves no room in the box", device="sim_world")
        x = float(rng.uniform(x0 + margin, x1 - margin))
        y = float(rng.uniform(y0 + margin, y1 - margin))
        yaw = float(rng.uniform(-math.pi, math.pi))
        return x, y, yaw

    # --- lifetime --------------------------------------------------------------------------------------
    @property
    def closed(self) -> bool:
        return self._closed

    def _require_open(self) -> None:
        if self._closed:
            raise DeviceConnectionError("the world is closed", device="sim_world")

    def close(self) -> None:
        """Disconnects the pybullet client; the world cannot be used afterwards."""
        if not self._closed:
            self._closed = True
            try:
                self.client.disconnect()
            except p.error:
                pass

    def __enter__(self) -> SimWorld:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __del__(self) -> None:  # best effort: a forgotten world should not leak its physics server
        if getattr(self, "_pid", None) != os.getpid():
            return  # a forked child does not own the parent's client
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass
