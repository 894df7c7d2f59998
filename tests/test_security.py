"""Security basics over the whole package: no unsafe deserialisation, no code from data, listeners on
loopback unless configured otherwise."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest

import gws

ROOT = Path(gws.__file__).resolve().parent
SOURCES = sorted(p for p in ROOT.rglob("*.py")
                 if not any(part in {".venv", "tests", "build", "bench"} or part.startswith(".")
                            for part in p.relative_to(ROOT).parts))

BANNED_MODULES = {"pickle", "cPickle", "marshal", "shelve", "dill", "joblib"}
BANNED_CALLS = {("torch", "load"), ("yaml", "load"), ("yaml", "unsafe_load"), ("yaml", "full_load"),
                ("yaml", "load_all"), ("numpy", "load"), ("np", "load")}
BANNED_NAMES = {"eval", "exec"}


def _offences(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [f"import {a.name}" for a in node.names if a.name.split(".")[0] in BANNED_MODULES]
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] in BANNED_MODULES:
            found.append(f"from {node.module} import ...")
        elif isinstance(node, ast.Call):
            f = node.func
            if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and (f.value.id, f.attr) in BANNED_CALLS:
                found.append(f"{f.value.id}.{f.attr}()")
            elif isinstance(f, ast.Name) and f.id in BANNED_NAMES:
                found.append(f"{f.id}()")
    return [f"{path.relative_to(ROOT)}:{o}" for o in found]


def test_the_scan_sees_the_package() -> None:
    names = {p.relative_to(ROOT).as_posix() for p in SOURCES}
    assert {"app/run.py", "models/checkpoint.py", "config/schema.py", "hal/emulators/robotiq_server.py"} <= names
    assert not any(n.startswith("tests/") for n in names)


def test_no_unsafe_deserialisation_and_no_code_from_data() -> None:
    offences = [o for p in SOURCES for o in _offences(p)]
    assert offences == []


def test_the_scan_would_catch_an_offence(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("import pickle\nimport yaml, torch\nyaml.load(open('x'))\ntorch.load('w.pt')\neval('1')\n")
    global ROOT
    saved, ROOT = ROOT, tmp_path
    try:
        assert _offences(bad) == ["bad.py:import pickle", "bad.py:yaml.load()", "bad.py:torch.load()", "bad.py:eval()"]
    finally:
        ROOT = saved


@pytest.mark.parametrize("module", ["gws.hal.emulators.robotiq_server", "gws.hal.emulators.rosbridge_server"])
def test_the_emulators_listen_on_loopback_by_default(module: str) -> None:
    import importlib

    mod = importlib.import_module(module)
    classes = [c for _, c in inspect.getmembers(mod, inspect.isclass)
               if c.__module__ == mod.__name__ and "host" in inspect.signature(c.__init__).parameters]
    assert classes
    for cls in classes:
        assert inspect.signature(cls.__init__).parameters["host"].default == "127.0.0.1", cls.__name__
    assert 'default="127.0.0.1"' in inspect.getsource(mod)  # the command line's default too
