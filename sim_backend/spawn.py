"""Spawning one object of an object set (:mod:`gws.sim_backend.object_set`) into a pybullet world.

:func:`spawn_object` builds the body in a :class:`~pybullet_utils.bullet_client.BulletClient`, sets
its mass (explicit, or density x volume: :mod:`gws.sim_backend.mass`) and inertia, applies the material and
rests it on the floor; :func:`replace_object` puts it back at rest elsewhere. :func:`check_object_set` spawns
a whole set once, so that what only a spawn shows fails when the set is loaded.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gws.config.quiet import quiet_c_output
from gws.description.hand import MASS_RANGE
from gws.planners.bullet import BulletClient, pybullet
from gws.sim_backend.mass import body_aabb, body_volume, set_mass
from gws.sim_backend.materials import apply_material, material_of
from gws.sim_backend.object_set import (
    ObjectSet,
    ObjectSetError,
    ObjectSpec,
    check_fit,
    primitive_volume,
    resolve_urdf,
    scaled_primitive,
)

_MATERIAL_COLORS: dict[str, tuple[float, float, float, float]] = {
    "metal": (0.62, 0.64, 0.68, 1.0),
    "hard_plastic": (0.15, 0.45, 0.85, 1.0),
    "elastic_plastic": (0.95, 0.55, 0.15, 1.0),
    "stuffed_fabric": (0.75, 0.35, 0.55, 1.0),
    "wood": (0.72, 0.52, 0.30, 1.0),
    "glass": (0.70, 0.90, 0.95, 1.0),
    "ceramic": (0.93, 0.92, 0.86, 1.0),
}
"""RGBA of a primitive that gives no ``color``, by material class."""


@dataclass(frozen=True)
class SpawnedObject:
    """An object standing in a world: ``rest_z`` is the base (centre-of-mass frame) z at rest,
    ``height`` the top above the floor, ``radius`` the footprint's bounding radius about (x, y).

    ``extents`` are the x, y, z sizes of the body at zero spawn yaw; ``volume_method`` says where
    ``volume`` came from (``primitive``, ``mesh`` = closed collision mesh, ``aabb`` = 0.5 x bounding box)."""

    body_id: int
    spec: ObjectSpec
    rest_z: float
    height: float
    radius: float
    mass: float = 0.0
    volume: float = 0.0
    volume_method: str = ""
    extents: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0))


_CHECKED: set[tuple[str, str]] = set()


def check_object_set(objects: ObjectSet) -> ObjectSet:
    """Spawns every object of ``objects`` once in a scratch physics client (no stepping), so that what only
    a spawn can check (a URDF's mass from its meshes' volume, its size against the hand) fails when the set
    is loaded, naming the object, not when its episode comes. Once per object per process; about 20 ms an
    object."""
    todo = [o for o in objects.objects if (o.source, o.name) not in _CHECKED]
    if not todo:
        return objects
    with quiet_c_output():  # pybullet prints "argv[0]=" on connect
        client = BulletClient(connection_mode=pybullet.DIRECT)
    try:
        for spec in todo:
            spawned = spawn_object(client, spec, 0.0, 0.0, 0.0, 0.0)
            client.removeBody(spawned.body_id)
            _CHECKED.add((spec.source, spec.name))
    finally:
        client.disconnect()
    return objects


# --- spawning ------------------------------------------------------------------------------------------
def spawn_object(client: BulletClient, spec: ObjectSpec, x: float, y: float, yaw: float,
                 floor_z: float) -> SpawnedObject:
    """Creates ``spec`` in ``client`` with its lowest point on ``z = floor_z``, its base at (x, y) and
    rotated by ``yaw`` about the vertical (after the spec's ``rpy``).

    Mass is ``spec.mass`` or the material density x the volume: exact for primitives; for meshes the
    enclosed volume of the collision mesh (sum of signed tetrahedra, which for VHACD files is the sum
    of the convex parts), falling back to half the bounding-box volume when the mesh is not closed. The
    inertia is pybullet's (computed from the collision shape) rescaled to that mass. Raises
    :class:`ObjectSetError` (and removes the body) when the spawned object does not fit the hand or the
    box or its mass is out of :data:`MASS_RANGE`."""
    material = material_of(spec)
    q_rest = client.getQuaternionFromEuler(spec.rpy)
    if spec.urdf is not None:
        urdf_path = spec.urdf_path or str(resolve_urdf(spec.urdf, Path(spec.source).parent if spec.source
                                                       else Path.cwd()))
        try:
            body = client.loadURDF(urdf_path, basePosition=[x, y, floor_z + 1.0], baseOrientation=q_rest,
                                   globalScaling=spec.scale)
        except pybullet.error as e:
            raise _spawn_error(spec, "urdf", spec.urdf, "a URDF pybullet can load",
                               f"failed to load ({e})") from e
        if spec.color is not None:
            for link in [-1, *range(client.getNumJoints(body))]:
                client.changeVisualShape(body, link, rgbaColor=list(spec.color))
        volume, method = body_volume(client, body)
    else:
        assert spec.primitive is not None
        body = _create_primitive(client, spec, [x, y, floor_z + 1.0], q_rest)
        volume, method = primitive_volume(scaled_primitive(spec.primitive, spec.scale)), "primitive"

    mass = spec.mass if spec.mass is not None else material.density * volume
    # local footprint and height at zero yaw (radius is yaw-invariant about the base)
    lo, hi = body_aabb(client, body)
    base = np.array(client.getBasePositionAndOrientation(body)[0])
    bottom, top = _vertical_bounds(client, body, float(lo[2]), float(hi[2]))
    extents = (float(hi[0] - lo[0]), float(hi[1] - lo[1]), top - bottom)
    corners = np.array([[lo[0], lo[1]], [lo[0], hi[1]], [hi[0], lo[1]], [hi[0], hi[1]]]) - base[:2]
    radius = float(np.max(np.hypot(corners[:, 0], corners[:, 1])))
    below = float(base[2] - bottom)

    def fit_err(value: Any, expected: str, problem: str) -> ObjectSetError:
        return _spawn_error(spec, "urdf" if spec.urdf else "primitive", value, expected,
                            f"{problem} once spawned (scale {spec.scale:g})")

    try:
        check_fit(extents, fit_err)
        if not MASS_RANGE[0] <= mass <= MASS_RANGE[1]:
            raise _spawn_error(spec, "mass", spec.mass, f"an explicit mass in [{MASS_RANGE[0]}, "
                               f"{MASS_RANGE[1]}] kg", f"defaults to {mass:.3f} kg ({spec.material} density "
                               f"x {method} volume {volume * 1e6:.0f} cm^3), out of the hand's range")
    except ObjectSetError:
        client.removeBody(body)
        raise

    set_mass(client, body, mass)
    apply_material(client, body, material)
    q_yaw = client.getQuaternionFromEuler([0.0, 0.0, yaw])
    _, q = client.multiplyTransforms([0, 0, 0], q_yaw, [0, 0, 0], q_rest)
    rest_z = floor_z + below
    client.resetBasePositionAndOrientation(body, [x, y, rest_z], q)
    client.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0])
    return SpawnedObject(body_id=body, spec=spec, rest_z=rest_z, height=extents[2], radius=radius,
                         mass=float(mass), volume=float(volume), volume_method=method, extents=extents)


def replace_object(client: BulletClient, spawned: SpawnedObject, x: float, y: float, yaw: float) -> SpawnedObject:
    """Puts an object :func:`spawn_object` made back at rest at (x, y, yaw) on the floor it was spawned on: the
    pose ``spawn_object(..., x, y, yaw, floor_z)`` gives a new body, with zero velocities (and any joints at
    their zero, as loaded), but the same body. Spawning again loads the mesh and recomputes the volume, mass
    and material (about 3 ms a placement, 2 % of a grasp's physics); this takes a few tens of microseconds.
    The body's contact parameters and mass stay what the spawn set."""
    spec, body = spawned.spec, spawned.body_id
    q_rest = client.getQuaternionFromEuler(spec.rpy)
    q_yaw = client.getQuaternionFromEuler([0.0, 0.0, yaw])
    _, q = client.multiplyTransforms([0, 0, 0], q_yaw, [0, 0, 0], q_rest)
    client.resetBasePositionAndOrientation(body, [x, y, spawned.rest_z], q)
    client.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0])
    for j in range(client.getNumJoints(body)):
        client.resetJointState(body, j, 0.0, 0.0)
    return spawned


def _spawn_error(spec: ObjectSpec, key: str, value: Any, expected: str, problem: str) -> ObjectSetError:
    return ObjectSetError(spec.source or "<spec>", f"objects[{spec.index}].{key}", value, expected, problem,
                          spec.index, spec.name)


def _create_primitive(client: BulletClient, spec: ObjectSpec, pos: list[float], orn: Any) -> int:
    assert spec.primitive is not None
    prim = scaled_primitive(spec.primitive, spec.scale)
    shape = prim["shape"]
    color = list(spec.color or _MATERIAL_COLORS[spec.material])
    if shape == "box":
        half = [v / 2.0 for v in prim["size"]]
        col = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half)
        vis = client.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=color)
    elif shape == "cylinder":
        col = client.createCollisionShape(pybullet.GEOM_CYLINDER, radius=prim["radius"],
                                          height=prim["height"])
        vis = client.createVisualShape(pybullet.GEOM_CYLINDER, radius=prim["radius"], length=prim["height"],
                                       rgbaColor=color)
    else:
        col = client.createCollisionShape(pybullet.GEOM_SPHERE, radius=prim["radius"])
        vis = client.createVisualShape(pybullet.GEOM_SPHERE, radius=prim["radius"], rgbaColor=color)
    return client.createMultiBody(baseMass=1.0, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                                  basePosition=pos, baseOrientation=orn)


def _plane_shapes(client: BulletClient, fresh: bool = False) -> tuple[int, int]:
    """The up- and down-facing plane shapes used to find a body's lowest/highest point, cached on the
    client object itself (physics client ids are reused after a disconnect, client objects are not)."""
    planes = getattr(client, "_gws_planes", None)
    if fresh or planes is None:
        planes = (client.createCollisionShape(pybullet.GEOM_PLANE, planeNormal=[0, 0, 1]),
                  client.createCollisionShape(pybullet.GEOM_PLANE, planeNormal=[0, 0, -1]))
        client._gws_planes = planes
    return planes


def _vertical_bounds(client: BulletClient, body: int, aabb_lo: float, aabb_hi: float) -> tuple[float, float]:
    """Exact z of the lowest and highest point of the body's collision geometry (margins included, as
    contacts see them), from closest-point queries against an up- and a down-facing plane shape.

    The two planes are created once per client and reused (pybullet never frees collision shapes). The
    planes are queried 100 m to the side: a plane's distance does not depend on that, any finite shape's
    would, so a cached id that no longer names our plane (after ``resetSimulation``) is detected and the
    planes are made again. The AABB (which pads meshes by a few mm) is the last fallback."""
    for fresh in (False, True):
        up, down = _plane_shapes(client, fresh)
        below_z, above_z = aabb_lo - 1.0, aabb_hi + 1.0
        try:
            low = client.getClosestPoints(bodyA=body, bodyB=-1, distance=5.0, collisionShapeB=up,
                                          collisionShapePositionB=[100.0, -100.0, below_z])
            high = client.getClosestPoints(bodyA=body, bodyB=-1, distance=5.0, collisionShapeB=down,
                                           collisionShapePositionB=[100.0, -100.0, above_z])
        except pybullet.error:
            low = high = ()
        if low and high:
            bottom = below_z + min(c[8] for c in low)
            top = above_z - min(c[8] for c in high)
            if -1e-3 <= bottom - aabb_lo <= 0.05 and -1e-3 <= aabb_hi - top <= 0.05:
                return float(bottom), float(top)
    return float(aabb_lo), float(aabb_hi)

