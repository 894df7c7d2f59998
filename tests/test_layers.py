"""The one-way layers: every module of gws imports only from its own package or from a lower layer.

Lowest first: configuration machinery, the robot description, the HAL, the skills, the planners, then the
simulator / behaviours / models side by side (none of them imports another), the data layer, the apps.
The walk reads every import statement (inside functions and ``TYPE_CHECKING`` blocks too) with ``ast``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import gws
from gws.app.config import DEVICE_TYPES, POLICY_TYPES

ROOT = Path(gws.__file__).resolve().parent
LAYERS: tuple[tuple[str, ...], ...] = (
    ("config",),
    ("description",),
    ("hal",),
    ("skills",),
    ("planners",),
    ("sim_backend", "behaviors", "models"),
    ("data",),
    ("app",),
)
LEVEL = {pkg: i for i, level in enumerate(LAYERS) for pkg in level}
NO_SIMULATOR = ("config", "description", "hal", "skills")
"""Layers that must run on a robot with no simulator installed: no pybullet, no gws.sim_backend."""
SIMULATORS = ("pybullet", "pybullet_utils", "pybullet_data")


def modules() -> list[Path]:
    return sorted(p for pkg in LEVEL for p in (ROOT / pkg).rglob("*.py"))


def imports_of(path: Path, source: str | None = None) -> list[tuple[int, str]]:
    """(line, dotted module) of every import in the file (or in ``source`` as if it were that file),
    relative imports resolved."""
    tree = ast.parse(path.read_text() if source is None else source, filename=str(path))
    here = ["gws", *path.relative_to(ROOT).with_suffix("").parts]
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:-node.level]
                name = ".".join([*base, node.module] if node.module else base)
            else:
                name = node.module or ""
            out.append((node.lineno, name))
    return out


def violations(path: Path, imports: list[tuple[int, str]]) -> list[str]:
    pkg = path.relative_to(ROOT).parts[0]
    level = LEVEL[pkg]
    found = []
    for line, name in imports:
        parts = name.split(".")
        where = f"{path.relative_to(ROOT)}:{line}"
        if parts[0] in SIMULATORS and pkg in NO_SIMULATOR:
            found.append(f"{where}: {pkg}/ imports the simulator ({name})")
        if parts[0] != "gws" or len(parts) < 2 or parts[1] not in LEVEL:
            continue
        other = parts[1]
        if other == pkg:
            continue
        if LEVEL[other] > level:
            found.append(f"{where}: {pkg}/ (layer {level}) imports {name} from a higher layer ({LEVEL[other]})")
        elif LEVEL[other] == level:
            found.append(f"{where}: {pkg}/ imports its neighbour {name} (same layer {level})")
    return found


def test_every_import_goes_down_the_layers() -> None:
    files = modules()
    assert len(files) > 80, "the walk found too few modules: is ROOT the package?"
    problems = [v for f in files for v in violations(f, imports_of(f))]
    assert not problems, "imports against the layers:\n" + "\n".join(problems)


@pytest.mark.parametrize(("pkg", "imported", "bad"), [
    ("hal", "gws.sim_backend.world", True),     # upwards
    ("hal", "pybullet", True),                  # a simulator in the HAL
    ("planners", "gws.hal.types", False),       # downwards
    ("behaviors", "gws.models", True),          # sideways, same layer
    ("app", "gws.data.plan", False),
    ("description", "gws.config", False),
    ("config", "gws.description.hand", True),
])
def test_the_walk_flags_what_it_should(pkg: str, imported: str, bad: bool) -> None:
    path = ROOT / pkg / "some_module.py"
    assert bool(violations(path, [(1, imported)])) is bad


def test_relative_imports_are_resolved() -> None:
    # in hal/robotiq/x.py, ..types is gws.hal.types (allowed) and ...app is gws.app (upwards)
    path = ROOT / "hal" / "robotiq" / "x.py"
    found = imports_of(path, "from ..types import GraspPose\nfrom ...app import config\n")
    assert [n for _, n in found] == ["gws.hal.types", "gws.app"]
    assert len(violations(path, found)) == 1


def test_options_live_beside_their_builders() -> None:
    """Every device and policy type's options dataclass is defined in the package of the builder it names."""
    tables = {**{f"{k} (device)": v for k, v in DEVICE_TYPES.items()},
              **{f"policy.{k}": v for k, v in POLICY_TYPES.items()}}
    checked = 0
    for section, kinds in tables.items():
        for type_name, cls in kinds.items():
            backend = cls.BACKEND.split(":")[0]
            assert backend.rsplit(".", 1)[0] == cls.__module__.rsplit(".", 1)[0], (
                f"{section} type {type_name}: {cls.__qualname__} lives in {cls.__module__}, its builder in {backend}")
            assert not cls.__module__.startswith("gws.app"), f"{cls.__qualname__} is defined in the app layer"
            checked += 1
    assert checked >= 14
