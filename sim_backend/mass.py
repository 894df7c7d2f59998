"""How much a spawned object weighs: the volume of a loaded body's collision shapes (:func:`body_volume`, with
the bounding box it falls back on, :func:`body_aabb`) and its links' masses and inertias rescaled to a total
(:func:`set_mass`). :func:`gws.sim_backend.spawn.spawn_object` gives the total: explicit, or the material's
density x that volume.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import numpy as np

from gws.planners.bullet import BulletClient, pybullet


def body_aabb(client: BulletClient, body: int) -> tuple[np.ndarray, np.ndarray]:
    """World AABB over the base and all links."""
    lo, hi = (np.array(v) for v in client.getAABB(body, -1))
    for link in range(client.getNumJoints(body)):
        l2, h2 = (np.array(v) for v in client.getAABB(body, link))
        lo, hi = np.minimum(lo, l2), np.maximum(hi, h2)
    return lo, hi


def body_volume(client: BulletClient, body: int) -> tuple[float, str]:
    """Volume (m^3) of a loaded body's collision shapes and how it was found: ``primitive``, ``mesh`` or
    ``aabb``."""
    total, methods = 0.0, set()
    for link in [-1, *range(client.getNumJoints(body))]:
        for shape in client.getCollisionShapeData(body, link):
            geom, dims, filename = shape[2], shape[3], shape[4]
            if geom == pybullet.GEOM_BOX:
                total += float(np.prod(dims))
                methods.add("primitive")
            elif geom == pybullet.GEOM_SPHERE:
                total += 4.0 / 3.0 * math.pi * dims[0] ** 3
                methods.add("primitive")
            elif geom in (pybullet.GEOM_CYLINDER, pybullet.GEOM_CAPSULE):
                h, r = dims[0], dims[1]
                extra = 4.0 / 3.0 * math.pi * r ** 3 if geom == pybullet.GEOM_CAPSULE else 0.0
                total += math.pi * r * r * h + extra
                methods.add("primitive")
            elif geom == pybullet.GEOM_MESH and filename:
                vol = _mesh_volume(filename.decode() if isinstance(filename, bytes) else str(filename),
                                   (float(dims[0]), float(dims[1]), float(dims[2])))
                if vol is not None:
                    total += vol
                    methods.add("mesh")
                else:
                    methods.add("aabb")
            else:
                methods.add("aabb")
    lo, hi = body_aabb(client, body)
    box = float(np.prod(hi - lo))
    if "aabb" in methods or total <= 0.0 or total > 1.05 * box:
        return 0.5 * box, "aabb"
    return total, "mesh" if "mesh" in methods else "primitive"


def _mesh_volume(filename: str, scale: tuple[float, float, float]) -> float | None:
    """Enclosed volume of an .obj mesh at ``scale``, or None if it is not a closed, outward mesh."""
    unit = _obj_unit_volume(filename)
    if unit is None:
        return None
    return unit * scale[0] * scale[1] * scale[2]


@lru_cache(maxsize=256)
def _obj_unit_volume(filename: str) -> float | None:
    """Volume of the .obj at scale 1 by the divergence theorem (per ``o`` group, absolute, summed)."""
    try:
        lines = Path(filename).read_text(errors="replace").splitlines()
    except OSError:
        return None
    verts: list[tuple[float, float, float]] = []
    groups: list[float] = [0.0]
    for line in lines:
        if line.startswith("v "):
            parts = line.split()
            verts.append((float(parts[1]), float(parts[2]), float(parts[3])))
        elif line.startswith("o ") or line.startswith("g "):
            if groups[-1] != 0.0:
                groups.append(0.0)
        elif line.startswith("f "):
            idx = []
            for tok in line.split()[1:]:
                k = int(tok.split("/")[0])
                idx.append(k - 1 if k > 0 else len(verts) + k)
            if len(idx) < 3:
                continue
            a = np.array(verts[idx[0]])
            for j in range(1, len(idx) - 1):
                b, c = np.array(verts[idx[j]]), np.array(verts[idx[j + 1]])
                groups[-1] += float(np.dot(a, np.cross(b, c))) / 6.0
    vol = sum(abs(g) for g in groups)
    return vol if vol > 0 else None


def set_mass(client: BulletClient, body: int, mass: float) -> None:
    """Scales every link's mass and inertia so the body weighs ``mass`` in total."""
    links = [-1, *range(client.getNumJoints(body))]
    infos = {link: client.getDynamicsInfo(body, link) for link in links}
    total = sum(info[0] for info in infos.values())
    if total <= 0:
        raise ValueError("body has no mass to rescale")
    factor = mass / total
    for link, info in infos.items():
        m0, inertia = info[0], info[2]
        if m0 <= 0:
            continue
        client.changeDynamics(body, link, mass=m0 * factor,
                              localInertiaDiagonal=[float(v) * factor for v in inertia])

