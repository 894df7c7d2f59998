"""What an object *is*, for keeping the object sets apart: its meshes' checksums, its collision shape and
its material; overlaps and near-twins between two sets.

The evaluation protocol (docs/protocol.md) gives objects three roles: the training set (``train``), the
validation set (``validation``, where choices are made) and the test set (``test`` = Sets A and B, run
for the tables only); ``random_urdfs`` 900-999 are reserved for an evaluation outside the project. An
object a model was trained on says nothing about unseen objects, so the sets must not share objects, and
a test object that is a near copy of a training object flatters the tables. This module decides both:

- **identity** (:func:`identity`): the SHA-256 of every mesh file the object's URDF names (visual and
  collision), its collision shape when that is one primitive (a ``primitive:`` entry, or a URDF whose only
  collision element is a box, cylinder or sphere, e.g. ``sphere_small.urdf``'s 3 cm sphere) with its
  intrinsic sizes at the set's scale, and its material.
- **shared** (:func:`overlaps`): two objects are the same object when they share a mesh file (by
  checksum, *whatever the scale*: the same shape at another size is still a shape the model has seen, so
  it counts as shared), or when they have the same primitive shape, the same sizes (to 0.1 mm) and the
  same material. ``gws-eval grasping`` refuses an ``--objects`` set that shares an object with the
  training set unless ``--allow-overlap`` is given.
- **near-twin** (:func:`near_twins`): not shared, but the same primitive shape with (a) the same material
  and every size within :data:`TWIN_TOLERANCE` of the other's (relative to the larger), or (b) the same
  sizes (to 0.1 mm) in another material (the same collision geometry: the fingertips feel the same
  shape). The shipped test set has exactly three: soft-ball (a 3.5 cm elastic sphere) ~ rubber-ball
  (3.0 cm, elastic), glass-jar ~ glass-vial (glass cylinders 9 cm tall, r 3 vs 2.5 cm), and glass-bauble
  (``sphere_small.urdf``: a 3 cm collision sphere, glass) ~ ceramic-ball and rubber-ball (3 cm spheres).

Sizes are intrinsic: a sphere's radius, a cylinder's radius and height, a box's three sides sorted (a box
is the same box on any face; ``rpy`` is ignored). Meshes are compared by file, not by geometry: two
different files of one shape (not in pybullet_data as far as the shipped sets go) would need a geometric
comparison this module does not do.
"""

from __future__ import annotations

import hashlib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from gws.sim_backend.object_set import ObjectSet, ObjectSpec, load_object_set, reserved_random_urdf, resolve_urdf

TWIN_TOLERANCE = 0.175
"""Near-twins of one material: every intrinsic size within 17.5 % of the larger. The issue's twins differ
by at most 16.7 % (glass-jar r 3 vs glass-vial r 2.5 cm; soft-ball r 3.5 vs rubber-ball r 3 cm: 14 %); the
closest test/training pairs it does not call twins differ by 20 % (pillow 8x8x5 vs cushion 10x7x6 cm,
stuffed fabric) and 25 % (ceramic-cup h 8 vs ceramic-bowl h 6 cm)."""

SAME_SIZE_M = 1e-4
"""Sizes closer than 0.1 mm are the same size."""


@dataclass(frozen=True)
class Identity:
    """One object's identity: ``meshes`` maps each mesh file's SHA-256 to its path (every visual and
    collision mesh of a URDF); ``shape`` is the collision primitive (``box``, ``cylinder``, ``sphere``) and
    ``sizes`` its intrinsic sizes in metres at the set's scale (None when the collision geometry is not a
    single primitive); ``reserved`` the ``random_urdfs`` 900-999 ID it names, if any."""

    name: str
    set_name: str
    material: str
    meshes: tuple[tuple[str, str], ...] = ()
    shape: str | None = None
    sizes: tuple[float, ...] | None = None
    reserved: int | None = None

    @property
    def checksums(self) -> frozenset[str]:
        return frozenset(h for h, _ in self.meshes)

    def describe_shape(self) -> str:
        if self.shape is None or self.sizes is None:
            return "mesh"
        cm = ", ".join(f"{100 * s:.3g}" for s in self.sizes)
        return f"{self.shape} ({cm} cm) {self.material}"


@dataclass(frozen=True)
class Match:
    """Object ``a`` (of the first set) and ``b`` (of the second) are ``kind``: ``mesh`` or ``primitive``
    (shared), ``near_twin`` (same shape and material, sizes within the tolerance) or ``same_geometry``
    (the same collision primitive in another material); ``detail`` says why in words."""

    a: str
    b: str
    kind: str
    detail: str

    def __str__(self) -> str:
        return f"{self.a} ~ {self.b} ({self.detail})"


SHARED_KINDS = ("mesh", "primitive")
TWIN_KINDS = ("near_twin", "same_geometry")


@lru_cache(maxsize=1024)
def file_checksum(path: str) -> str:
    """SHA-256 (hex) of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _intrinsic(shape: str, dims: dict[str, Any], scale: float) -> tuple[float, ...]:
    if shape == "box":
        return tuple(sorted(float(v) * scale for v in dims["size"]))
    if shape == "cylinder":
        return (float(dims["radius"]) * scale, float(dims["height"]) * scale)
    return (float(dims["radius"]) * scale,)


def _floats(text: str | None, default: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(float(v) for v in text.split()) if text else default


@lru_cache(maxsize=512)
def urdf_geometry(urdf_path: str) -> tuple[tuple[tuple[str, str], ...], tuple[tuple[str, dict[str, Any]], ...]]:
    """A URDF's mesh files (``(sha256, path)`` of every visual and collision mesh, sorted) and its collision
    primitives (``(shape, dims)``, dims at URDF scale: box ``size``, cylinder ``radius``/``height``, sphere
    ``radius``). A collision mesh with a non-uniform or non-unit scale is still identified by its file."""
    root = ET.parse(urdf_path).getroot()
    base = Path(urdf_path).parent
    meshes: dict[str, str] = {}
    primitives: list[tuple[str, dict[str, Any]]] = []
    for kind in ("visual", "collision"):
        for element in root.iter(kind):
            geometry = element.find("geometry")
            if geometry is None:
                continue
            for g in geometry:
                if g.tag == "mesh":
                    name = (g.get("filename") or "").removeprefix("package://")
                    path = (base / name).resolve()
                    if path.is_file():
                        meshes[file_checksum(str(path))] = str(path)
                elif kind == "collision" and g.tag == "box":
                    primitives.append(("box", {"size": list(_floats(g.get("size"), (0.0, 0.0, 0.0)))}))
                elif kind == "collision" and g.tag == "cylinder":
                    primitives.append(("cylinder", {"radius": float(g.get("radius", 0)),
                                                    "height": float(g.get("length", 0))}))
                elif kind == "collision" and g.tag == "sphere":
                    primitives.append(("sphere", {"radius": float(g.get("radius", 0))}))
    collisions = sum(1 for c in root.iter("collision") if c.find("geometry") is not None)
    if collisions != len(primitives):  # some collision element is a mesh: no single primitive
        primitives.append(("mesh", {}))
    return tuple(sorted(meshes.items(), key=lambda kv: kv[1])), tuple(primitives)


def identity(spec: ObjectSpec, set_name: str = "") -> Identity:
    """The :class:`Identity` of one object of a loaded set."""
    if spec.primitive is not None:
        shape = spec.primitive["shape"]
        return Identity(spec.name, set_name, spec.material, (), shape, _intrinsic(shape, spec.primitive, spec.scale))
    path = spec.urdf_path or str(resolve_urdf(spec.urdf or "", Path(spec.source).parent if spec.source else "."))
    meshes, primitives = urdf_geometry(path)
    shape = sizes = None
    if len(primitives) == 1 and primitives[0][0] != "mesh":
        shape = primitives[0][0]
        sizes = _intrinsic(shape, primitives[0][1], spec.scale)
    return Identity(spec.name, set_name, spec.material, meshes, shape, sizes, reserved_random_urdf(path))


def identities(objects: ObjectSet) -> list[Identity]:
    """The identity of every object of a set, in the set's order."""
    return [identity(spec, objects.name) for spec in objects.objects]


def _same_sizes(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return len(a) == len(b) and all(abs(x - y) < SAME_SIZE_M for x, y in zip(a, b, strict=True))


def _within(a: tuple[float, ...], b: tuple[float, ...], tolerance: float) -> bool:
    return len(a) == len(b) and all(abs(x - y) <= tolerance * max(x, y) for x, y in zip(a, b, strict=True))


def compare(a: Identity, b: Identity, tolerance: float = TWIN_TOLERANCE) -> Match | None:
    """How ``a`` and ``b`` relate: a shared mesh, the same primitive (shared), a near-twin, the same
    geometry in another material, or None (distinct)."""
    common = a.checksums & b.checksums
    if common:
        files = sorted(Path(p).name for h, p in a.meshes if h in common)
        return Match(a.name, b.name, "mesh", f"same mesh {', '.join(files)}")
    if a.shape is None or a.shape != b.shape or a.sizes is None or b.sizes is None:
        return None
    if _same_sizes(a.sizes, b.sizes):
        if a.material == b.material:
            return Match(a.name, b.name, "primitive", f"same {a.describe_shape()}")
        return Match(a.name, b.name, "same_geometry", f"same collision {a.shape}: {a.describe_shape()} vs "
                                                     f"{b.material}")
    if a.material == b.material and _within(a.sizes, b.sizes, tolerance):
        return Match(a.name, b.name, "near_twin", f"{a.describe_shape()} vs {b.describe_shape()}")
    return None


def matches(first: ObjectSet, second: ObjectSet, tolerance: float = TWIN_TOLERANCE) -> list[Match]:
    """Every related pair (object of ``first``, object of ``second``), in the sets' order."""
    ids_b = identities(second)
    out = []
    for ia in identities(first):
        for ib in ids_b:
            m = compare(ia, ib, tolerance)
            if m is not None:
                out.append(m)
    return out


def overlaps(first: ObjectSet, second: ObjectSet) -> list[Match]:
    """The pairs that are one object in both sets: a shared mesh file or the same primitive and material."""
    return [m for m in matches(first, second) if m.kind in SHARED_KINDS]


def near_twins(first: ObjectSet, second: ObjectSet, tolerance: float = TWIN_TOLERANCE) -> list[Match]:
    """The pairs that are not shared but near copies (see the module docstring)."""
    return [m for m in matches(first, second, tolerance) if m.kind in TWIN_KINDS]


def twinned(objects: ObjectSet, training: ObjectSet | None = None) -> set[str]:
    """The names of the objects of ``objects`` with a near-twin in ``training`` (default: the shipped training
    set): the ones the tables also leave out."""
    return {m.a for m in near_twins(objects, load_object_set("train") if training is None else training)}


def overlap_message(objects: ObjectSet, training: ObjectSet) -> str | None:
    """One line naming the objects ``objects`` shares with ``training``, or None when it shares none."""
    shared = overlaps(objects, training)
    if not shared:
        return None
    names = {m.a for m in shared}
    return (f"--objects {objects.path}: {len(names)} object(s) shared with the training set {training.path}: "
            + "; ".join(str(m) for m in shared))
