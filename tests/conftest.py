"""What several test files share: a tiny collection protocol, a simulated robot with a box before it, and the
bench scripts as modules."""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pytest

from gws.app.config import Config, load_config
from gws.hal.robot import Robot
from gws.sim_backend.object_set import ObjectSpec
from gws.sim_backend.sim_robot import make_sim_robot


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--faults", choices=("fast", "full"), default="fast",
                     help="tests/test_faults.py: every fault kind once (fast) or at every stage (full)")


def pytest_terminal_summary(terminalreporter, exitstatus: int, config: pytest.Config) -> None:  # noqa: ANN001
    """The fault-injection table (tests/test_faults.py), when any case ran."""
    import sys

    rows = getattr(sys.modules.get("tests.test_faults") or sys.modules.get("test_faults"), "RESULTS", None)
    if not rows:
        return
    tr = terminalreporter
    tr.section(f"fault injection: {len(rows)} cases, {sum(r['safe'] for r in rows)} ended in a safe stop")
    width = max(len(r["case"]) for r in rows)
    for r in rows:
        tr.write_line(f"{r['case']:<{width}}  exit {r['exit']:>3}  {'safe' if r['safe'] else 'FAILED'}  "
                      f"{r['line'][:110]}")


TINY_PROTOCOL = """
collect:
  set1: {only: [lego-brick, jenga-block], grasps: [2, 3], regrasps: [1, 1]}
  set2: {only: [plush-roll], grasps: [2, 2], regrasps: [2, 3]}
  shard_episodes: 1
grasp: {close_s: 0.8, lift_s: 0.5, hold_s: 0.2, lift_height: 0.1}
camera: {type: sim, width: 64, height: 48}
"""
"""A collection of about 15 interactions (seconds): two Set 1 objects, one Set 2 object, short grasps."""

SHORT_RUN = """scan:
  n_scans: 3
  max_scans: 4
localization:
  n_particles: 1000
policy:
  max_trials: 2
"""
"""gws-run on short settings (3 planned scans, 1,000 particles, at most 2 grasps): end-to-end runs in seconds."""


@pytest.fixture(scope="session")
def short_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """:data:`SHORT_RUN` as a config overlay file."""
    path = tmp_path_factory.mktemp("short_run") / "short.yaml"
    path.write_text(SHORT_RUN)
    return path


BOX_SET = """name: one-box
objects:
  - name: box
    primitive: {shape: box, size: [0.05, 0.06, 0.08]}
    material: wood
    mass: 0.2
    set: B
"""
"""A one-object set (the 5 x 6 x 8 cm wooden box, Set B) for end-to-end runs of the tree."""


@pytest.fixture(scope="session")
def box_set(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """:data:`BOX_SET` as an object-set file."""
    path = tmp_path_factory.mktemp("box_set") / "objects.yaml"
    path.write_text(BOX_SET)
    return path

BOX = ObjectSpec(name="box-5x6x8", urdf=None, primitive={"shape": "box", "size": [0.05, 0.06, 0.08]},
                 scale=1.0, material="wood", mass=0.2)


@pytest.fixture(scope="session")
def tiny_protocol(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny collection protocol as a config overlay file."""
    path = tmp_path_factory.mktemp("protocol") / "tiny.yaml"
    path.write_text(TINY_PROTOCOL)
    return path


@pytest.fixture(scope="session")
def tiny_cfg(tiny_protocol: Path) -> tuple[Path, Config]:
    """The tiny protocol's file and its loaded config."""
    return tiny_protocol, load_config(tiny_protocol)


@pytest.fixture(scope="session")
def tiny_reference(tiny_cfg: tuple[Path, Config], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny protocol collected uninterrupted on two local workers, seed 7 (read it, do not change it)."""
    from gws.app.collection import collect

    out = tmp_path_factory.mktemp("tiny_reference")
    collect(tiny_cfg[1], out, seed=7, workers=2)
    return out


@pytest.fixture(scope="session")
def box_robot() -> Callable[[int], tuple[Robot, Config]]:
    """Makes a simulated robot on the defaults, activated and settled, with the 5 x 6 x 8 cm box standing at
    the box centre (yaw 0.2); the caller stops and closes it."""

    def make(seed: int) -> tuple[Robot, Config]:
        cfg = load_config()
        r = make_sim_robot(cfg, seed=seed)
        r.connect()
        r.activate()
        r.clock.sleep(0.3)
        w = r.extras["world"]
        cx, cy = w.workspace.center
        w.place_object(BOX, cx, cy, 0.2)
        r.clock.sleep(0.3)
        return r, cfg

    return make


BENCH = Path(__file__).resolve().parents[1] / "bench"


@pytest.fixture(scope="session")
def bench_script() -> Callable[[str], ModuleType]:
    """Loads ``bench/NAME.py`` as a module (the benchmarks are scripts, not a package), once per name."""

    def load(name: str) -> ModuleType:
        if name in sys.modules:
            return sys.modules[name]
        if str(BENCH) not in sys.path:  # as when run as a script: they import the shared bench/_timing.py
            sys.path.insert(0, str(BENCH))
        spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # dataclasses look their module up while the class is made
        spec.loader.exec_module(module)
        return module

    return load
