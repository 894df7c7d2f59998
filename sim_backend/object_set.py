"""Object sets: YAML files naming the objects to grasp, their schema, loading and validation.

An object-set file::

    name: set-b
    objects:
      - name: duck
        urdf: pybullet_data:duck_vhacd.urdf   # pybullet_data-relative, or a path relative to this file
        scale: 1.0
        material: hard_plastic
      - name: tall-box
        primitive: {shape: box, size: [0.05, 0.05, 0.12]}  # box: size; cylinder: radius, height;
                                                           # sphere: radius
        material: wood
        mass: 0.3          # optional, kg; default: the material's density x the volume

``material`` is a class name, or a mapping of a class and per-object values replacing the class's (each
checked against its physical range, :data:`gws.sim_backend.materials.RANGES`, before anything spawns)::

      - name: soft-block
        primitive: {shape: box, size: [0.06, 0.06, 0.08]}
        material: {class: elastic_plastic, contact_stiffness: 2.0e3, creep: 0.4, creep_s: 1.5}

Optional per object: ``set`` (``A`` or ``B`` for the test sets), ``rpy`` (roll, pitch, yaw in radians
of the resting pose before the spawn yaw, e.g. to stand an object up), ``color`` (RGBA 0-1, primitives
and a URDF's visual override) and ``note`` (free text).

:func:`load_object_set` validates a whole file and raises :class:`ObjectSetError` (a
:class:`~gws.config.ConfigError`) naming the file, the object, the key, the value and what is
expected. The shipped sets live in ``sim_backend/object_sets/``: ``train.yaml`` (52 objects), ``test.yaml``
(20 = ``set_a.yaml`` + ``set_b.yaml``). ``random_urdfs`` 900-999 are held out for external evaluation of
*this project*: no shipped set (training, tuning, testing) holds one, which a test checks; a user's set
file may name any valid URDF, those included.

Everything a file says is checked here, the sizes of primitives against the hand's limits
(:mod:`gws.description.hand`) included; what only a spawned body shows (a URDF's size and mass) is checked
by :func:`gws.sim_backend.spawn.check_object_set`. Nothing here calls the simulator (the module imports
no pybullet, though its package does), but it stays in ``sim_backend/``: it reads the material classes
(:mod:`gws.sim_backend.materials`), resolves ``pybullet_data:`` paths with ``pybullet_data`` (a simulator
package to the layers' test) and names the shipped sets' folder beside it.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pybullet_data

from gws.config import ConfigError, read_yaml
from gws.description.hand import HAND_OPENING, MASS_RANGE, MAX_FOOTPRINT_DIAMETER, MAX_HEIGHT, MIN_SIZE
from gws.sim_backend.materials import (
    MATERIAL_NAMES,
    MATERIALS,
    Material,
    MaterialError,
    material_from_mapping,
)

SHIPPED_DIR = Path(__file__).resolve().parent / "object_sets"
"""Folder of the shipped object sets; a bare set name resolves here."""

PYBULLET_DATA_PREFIX = "pybullet_data:"
"""A ``urdf`` value starting with this is relative to ``pybullet_data.getDataPath()``."""

RESERVED_RANDOM_URDFS = range(900, 1000)
"""``random_urdfs/900``-``999`` are held out for the project's external evaluation: no shipped object set
(so nothing gws trains, tunes or tests on) names one (tests/test_objects.py); users' sets may."""
_RESERVED_RE = re.compile(r"random_urdfs[/\\]+(9\d\d)(?!\d)")

PRIMITIVE_KEYS: dict[str, tuple[str, ...]] = {
    "box": ("size",),
    "cylinder": ("radius", "height"),
    "sphere": ("radius",),
}
"""Shapes a ``primitive`` may have and the dimension keys each one needs (metres)."""

OBJECT_KEYS = ("name", "urdf", "primitive", "scale", "material", "mass", "set", "rpy", "color", "note")
SET_KEYS = ("name", "objects", "description")


class ObjectSetError(ConfigError):
    """An object-set file is missing, invalid, or names an object that cannot be used.

    ``index`` and ``object_name`` identify the object (``None`` for problems of the whole file)."""

    def __init__(self, file: str | Path, key: str, value: Any, expected: str, problem: str = "",
                 index: int | None = None, object_name: str | None = None) -> None:
        if object_name is not None:
            problem = f"{problem} (object {object_name!r})" if problem else f"(object {object_name!r})"
        super().__init__(file, key, value, expected, problem)
        self.index = index
        self.object_name = object_name


@dataclass(frozen=True)
class ObjectSpec:
    """One object of a set: exactly one of ``urdf`` (as written in the file) or ``primitive``.

    ``urdf_path`` is the resolved absolute path; ``mass`` None means density x volume; ``set`` tags a
    test object ``A`` (harder) or ``B`` (easier); ``rpy`` is the resting orientation before the yaw;
    ``source`` is the file it came from. ``material`` is the class name (the label); ``material_params``
    the per-object parameters when the file overrides the class's (None: the class's own,
    :func:`~gws.sim_backend.materials.material_of`)."""

    name: str
    urdf: str | None
    primitive: dict[str, Any] | None
    scale: float
    material: str
    mass: float | None = None
    set: str | None = None
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    color: tuple[float, float, float, float] | None = None
    note: str = ""
    urdf_path: str | None = None
    source: str = ""
    index: int = -1
    material_params: Material | None = None

    @property
    def material_label(self) -> int:
        """Class index 0..6 of the material, in :data:`~gws.sim_backend.materials.MATERIAL_NAMES` order."""
        return MATERIAL_NAMES.index(self.material)


@dataclass(frozen=True)
class ObjectSet:
    """A named list of objects, loaded from ``path``."""

    name: str
    objects: tuple[ObjectSpec, ...]
    path: str
    description: str = ""

    def __len__(self) -> int:
        return len(self.objects)

    def __iter__(self) -> Iterator[ObjectSpec]:
        return iter(self.objects)

    def by_name(self, name: str) -> ObjectSpec:
        """The object called ``name``; ``KeyError`` lists the names when it is missing."""
        for spec in self.objects:
            if spec.name == name:
                return spec
        raise KeyError(f"{self.path}: no object {name!r}; objects: {', '.join(self.names)}")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.objects)


# --- loading -------------------------------------------------------------------------------------------
def shipped_sets() -> list[str]:
    """Names of the object sets shipped in :data:`SHIPPED_DIR` (``train``, ``test``, ...)."""
    return sorted(p.stem for p in SHIPPED_DIR.glob("*.yaml"))


def resolve_set_path(name_or_path: str | Path) -> Path:
    """A bare name (``test`` or ``test.yaml``) is a shipped set; anything else is a path."""
    text = str(name_or_path)
    if "/" not in text and "\\" not in text:
        stem = text[:-5] if text.endswith(".yaml") else text[:-4] if text.endswith(".yml") else text
        shipped = SHIPPED_DIR / f"{stem}.yaml"
        if shipped.is_file() or not Path(text).exists():
            if not shipped.is_file():
                raise ObjectSetError(text, "", text, f"a path or one of the shipped sets "
                                     f"{', '.join(shipped_sets())}", "is not an object set")
            return shipped
    return Path(text).expanduser()


def load_object_set(name_or_path: str | Path) -> ObjectSet:
    """Reads and validates an object-set file (see the module docstring for the schema).

    A file read before in this process, unchanged since (the same size and modification time), gives the
    same :class:`ObjectSet` again without parsing it (the evaluation builds a fresh robot, and reads its
    object set, for every episode; the YAML parse was half of that).

    Raises :class:`ObjectSetError` on the first problem, naming the file, the object index and name,
    the key, the value and what is expected."""
    path = resolve_set_path(name_or_path)
    try:
        stat = path.stat()
    except OSError:
        return _load_object_set(path)  # the reader names the problem
    return _load_unchanged(path, stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=16)
def _load_unchanged(path: Path, mtime_ns: int, size: int) -> ObjectSet:
    """:func:`_load_object_set` once per file version (an error is raised again on every call: not cached)."""
    return _load_object_set(path)


def _load_object_set(path: Path) -> ObjectSet:
    try:
        raw = read_yaml(path)
    except ConfigError as e:
        raise ObjectSetError(e.file, e.key, e.value, e.expected, _problem_of(e)) from e
    file = str(path)
    for key in raw:
        if key not in SET_KEYS:
            raise ObjectSetError(file, str(key), raw[key], f"one of the keys {', '.join(SET_KEYS)}",
                                 "is an unknown key")
    name = raw.get("name", path.stem)
    if not isinstance(name, str) or not name.strip():
        raise ObjectSetError(file, "name", name, "a non-empty string", "is not a set name")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise ObjectSetError(file, "description", description, "a string", "has the wrong type")
    items = raw.get("objects")
    if not isinstance(items, list) or not items:
        raise ObjectSetError(file, "objects", items, "a non-empty list of objects",
                             "is missing" if items is None else "is not a non-empty list")
    specs: list[ObjectSpec] = []
    seen: dict[str, int] = {}
    for i, item in enumerate(items):
        spec = _parse_object(item, i, path)
        if spec.name in seen:
            raise ObjectSetError(file, f"objects[{i}].name", spec.name,
                                 f"a name not used before (objects[{seen[spec.name]}] has it)",
                                 "is a duplicate object name", i, spec.name)
        seen[spec.name] = i
        specs.append(spec)
    return ObjectSet(name=name, objects=tuple(specs), path=file, description=description)


def _problem_of(e: ConfigError) -> str:
    """The "problem" part of a ConfigError message (between the value and ": expected")."""
    message = str(e)
    head = message.rsplit(": expected", 1)[0]
    where = f"{e.key} = {e.value!r}" if e.key else repr(e.value)
    marker = f"{e.file}: {where}"
    return head[len(marker):].strip() if head.startswith(marker) else ""


def _parse_object(item: Any, i: int, path: Path) -> ObjectSpec:
    file = str(path)
    where = f"objects[{i}]"
    if not isinstance(item, dict):
        raise ObjectSetError(file, where, item, "a mapping with name, urdf or primitive, material",
                             "is not a mapping", i)
    name = item.get("name")
    if not isinstance(name, str) or not name.strip():
        raise ObjectSetError(file, f"{where}.name", name, "a non-empty string",
                             "is missing" if name is None else "is not a valid name", i)

    def err(key: str, value: Any, expected: str, problem: str) -> ObjectSetError:
        return ObjectSetError(file, f"{where}.{key}", value, expected, problem, i, name)

    for key in item:
        if key not in OBJECT_KEYS:
            raise err(str(key), item[key], f"one of the keys {', '.join(OBJECT_KEYS)}", "is an unknown key")

    raw_material = item.get("material")
    try:
        params = material_from_mapping(raw_material)
    except MaterialError as e:
        key = f"material.{e.key}" if e.key else "material"
        raise err(key, e.value, e.expected, e.problem) from None
    material = params.name
    material_params = None if params is MATERIALS[material] else params

    scale = item.get("scale", 1.0)
    if isinstance(scale, bool) or not isinstance(scale, int | float) or not (0 < scale <= 20):
        raise err("scale", scale, "a number in (0, 20]", "is not a valid scale")

    mass = item.get("mass")
    if mass is not None:
        if isinstance(mass, bool) or not isinstance(mass, int | float) or not math.isfinite(mass):
            raise err("mass", mass, f"a number in kg in [{MASS_RANGE[0]}, {MASS_RANGE[1]}]",
                      "has the wrong type")
        if not MASS_RANGE[0] <= mass <= MASS_RANGE[1]:
            raise err("mass", mass, f"a number in kg in [{MASS_RANGE[0]}, {MASS_RANGE[1]}]",
                      "is out of the hand's range")
        mass = float(mass)

    set_tag = item.get("set")
    if set_tag is not None and set_tag not in ("A", "B"):
        raise err("set", set_tag, "A (harder) or B (easier)", "is not a test-set tag")

    rpy = item.get("rpy", [0.0, 0.0, 0.0])
    if (not isinstance(rpy, list) or len(rpy) != 3
            or not all(isinstance(a, int | float) and not isinstance(a, bool) for a in rpy)):
        raise err("rpy", rpy, "a list of 3 numbers (roll, pitch, yaw in radians)", "has the wrong shape")

    color = item.get("color")
    if color is not None and (not isinstance(color, list) or len(color) != 4 or not all(
            isinstance(c, int | float) and not isinstance(c, bool) and 0 <= c <= 1 for c in color)):
        raise err("color", color, "a list of 4 numbers in [0, 1] (RGBA)", "is not a colour")

    note = item.get("note", "")
    if not isinstance(note, str):
        raise err("note", note, "a string", "has the wrong type")

    urdf, primitive = item.get("urdf"), item.get("primitive")
    if (urdf is None) == (primitive is None):
        both = urdf is not None
        raise err("urdf" if both else "urdf/primitive",
                  {"urdf": urdf, "primitive": primitive} if both else None,
                  "exactly one of urdf or primitive", "gives both" if both else "gives neither")
    urdf_path: str | None = None
    if urdf is not None:
        if not isinstance(urdf, str) or not urdf.strip():
            raise err("urdf", urdf, "a path string (pybullet_data:NAME.urdf or relative to the set file)",
                      "has the wrong type")
        resolved = resolve_urdf(urdf, path.parent)
        if not resolved.is_file():
            raise err("urdf", urdf, "an existing URDF file", f"does not exist ({resolved})")
        urdf_path = str(resolved)
    else:
        primitive = _check_primitive(primitive, err)
        scaled = scaled_primitive(primitive, float(scale))
        check_fit(primitive_extents(scaled), lambda v, exp, prob: err("primitive", primitive, exp, prob))
        if mass is None:
            derived = params.density * primitive_volume(scaled)
            if not MASS_RANGE[0] <= derived <= MASS_RANGE[1]:
                raise err("mass", None, f"an explicit mass in [{MASS_RANGE[0]}, {MASS_RANGE[1]}] kg",
                          f"defaults to {derived:.3f} kg ({material} density "
                          f"{params.density:g} kg/m^3 x volume), out of the hand's range")

    return ObjectSpec(
        name=name, urdf=urdf, primitive=primitive, scale=float(scale), material=material, mass=mass,
        set=set_tag, rpy=(float(rpy[0]), float(rpy[1]), float(rpy[2])),
        color=tuple(float(c) for c in color) if color is not None else None,  # type: ignore[arg-type]
        note=note, urdf_path=urdf_path, source=str(path), index=i, material_params=material_params,
    )


def _check_primitive(primitive: Any, err: Any) -> dict[str, Any]:
    if not isinstance(primitive, dict):
        raise err("primitive", primitive, "a mapping {shape: box|cylinder|sphere, ...}", "is not a mapping")
    shape = primitive.get("shape")
    if shape not in PRIMITIVE_KEYS:
        raise err("primitive.shape", shape, f"one of {', '.join(PRIMITIVE_KEYS)}",
                  "is missing" if shape is None else "is an unknown shape")
    needed = PRIMITIVE_KEYS[shape]
    for key in primitive:
        if key != "shape" and key not in needed:
            raise err(f"primitive.{key}", primitive[key], f"for a {shape} only the keys {', '.join(needed)}",
                      "is an unknown key")
    out: dict[str, Any] = {"shape": shape}
    for key in needed:
        value = primitive.get(key)
        if value is None:
            raise err(f"primitive.{key}", None, f"the keys {', '.join(needed)} (metres) for a {shape}",
                      "is missing")
        if key == "size":
            if (not isinstance(value, list) or len(value) != 3
                    or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)):
                raise err("primitive.size", value, "a list of 3 numbers (x, y, z full sizes in metres)",
                          "has the wrong shape")
            if any(v <= 0 for v in value):
                raise err("primitive.size", value, "3 sizes > 0 m", "has a size <= 0")
            out[key] = [float(v) for v in value]
        else:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise err(f"primitive.{key}", value, "a number in metres > 0", "has the wrong type")
            if value <= 0:
                raise err(f"primitive.{key}", value, "a number in metres > 0", "is not positive")
            out[key] = float(value)
    return out


def check_fit(extents: tuple[float, float, float], err: Any) -> None:
    """Raises ``err(value, expected, problem)`` unless a body of x, y, z sizes ``extents`` suits the hand
    and the box."""
    sx, sy, sz = extents
    narrow, wide = sorted((sx, sy))
    diameter = math.hypot(sx, sy)
    if narrow > HAND_OPENING:
        raise err(extents, f"a footprint narrower than the hand opening {HAND_OPENING} m",
                  f"is {narrow:.3f} m wide at its narrowest")
    if diameter > MAX_FOOTPRINT_DIAMETER:
        raise err(extents, f"a footprint diagonal <= {MAX_FOOTPRINT_DIAMETER} m (box 0.40 x 0.30 m)",
                  f"has a {diameter:.3f} m footprint diagonal")
    if sz > MAX_HEIGHT:
        raise err(extents, f"a height <= {MAX_HEIGHT} m", f"is {sz:.3f} m tall")
    if max(narrow, sz) < MIN_SIZE or wide < MIN_SIZE:
        raise err(extents, f"sizes >= {MIN_SIZE} m", "is too small to grasp")


def resolve_urdf(urdf: str, base_dir: str | Path) -> Path:
    """``pybullet_data:X`` -> the pybullet_data file X; an absolute path as is; anything else relative to
    ``base_dir``."""
    if urdf.startswith(PYBULLET_DATA_PREFIX):
        return Path(pybullet_data.getDataPath()) / urdf[len(PYBULLET_DATA_PREFIX):]
    p = Path(urdf).expanduser()
    return p if p.is_absolute() else (Path(base_dir) / p).resolve()


def reserved_random_urdf(path: str) -> int | None:
    """The reserved ``random_urdfs`` ID (900-999) that ``path`` names, or None."""
    m = _RESERVED_RE.search(path)
    return int(m.group(1)) if m else None


def primitive_extents(primitive: dict[str, Any]) -> tuple[float, float, float]:
    """x, y, z full sizes of a validated primitive."""
    shape = primitive["shape"]
    if shape == "box":
        sx, sy, sz = primitive["size"]
        return (sx, sy, sz)
    if shape == "cylinder":
        d = 2.0 * primitive["radius"]
        return (d, d, primitive["height"])
    d = 2.0 * primitive["radius"]
    return (d, d, d)


def primitive_volume(primitive: dict[str, Any]) -> float:
    """Exact volume (m^3) of a validated primitive."""
    shape = primitive["shape"]
    if shape == "box":
        return float(np.prod(primitive["size"]))
    if shape == "cylinder":
        return math.pi * primitive["radius"] ** 2 * primitive["height"]
    return 4.0 / 3.0 * math.pi * primitive["radius"] ** 3


def scaled_primitive(primitive: dict[str, Any], scale: float) -> dict[str, Any]:
    """A copy of a validated primitive with its dimensions times ``scale``."""
    out = dict(primitive)
    if "size" in out:
        out["size"] = [v * scale for v in out["size"]]
    for key in ("radius", "height"):
        if key in out:
            out[key] = out[key] * scale
    return out

