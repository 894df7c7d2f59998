"""Every script in examples/ runs (each in a subprocess, one short episode or a tiny dataset) and prints
what it should: this is how CI runs them.

The re-grasp plugin is found as ``pip install -e examples/regrasp_plugin`` would leave it: its folder on
the path and a ``.dist-info`` with the entry points of its pyproject.toml beside (importlib.metadata reads
those), so nothing is installed into the environment."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PLUGIN = EXAMPLES / "regrasp_plugin"


def run(script: Path, *args: str, path: tuple[Path, ...] = ()) -> str:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([*map(str, path), *filter(None, [env.get("PYTHONPATH")])])
    r = subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout


def installed(pyproject: Path, site: Path) -> Path:
    """``site`` holding the ``.dist-info`` (metadata and entry points) that installing ``pyproject`` writes."""
    project = tomllib.loads(pyproject.read_text())["project"]
    info = site / f"{project['name'].replace('-', '_')}-{project['version']}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {project['name']}\nVersion: {project['version']}\n")
    (info / "entry_points.txt").write_text("".join(
        f"[{group}]\n" + "".join(f"{name} = {value}\n" for name, value in eps.items()) + "\n"
        for group, eps in project["entry-points"].items()))
    return site


def test_every_example_has_a_test() -> None:
    scripts = {p.relative_to(EXAMPLES).as_posix() for p in EXAMPLES.rglob("*.py")}
    assert scripts == {"run_episodes.py", "custom_arm.py", "read_dataset.py", "regrasp_plugin/run_in_sim.py",
                       "regrasp_plugin/gws_nudge_regrasp.py"}


@pytest.mark.slow
def test_run_episodes_from_python() -> None:
    out = run(EXAMPLES / "run_episodes.py")
    assert re.search(r"episode 0 trial 0: \w+ grasp, p = [0-9.]+, \w+", out), out
    assert re.search(r"episode 0: [\w-]+: (success|failure) after [12] grasp\(s\)", out), out
    assert "ticks," in out and "success rate" in out


@pytest.mark.slow
def test_a_custom_arm_backend_is_sent_the_poses() -> None:
    out = run(EXAMPLES / "custom_arm.py")
    assert "arm <- move_to(" in out and "arm <- move_linear(" in out
    m = re.search(r"the arm was sent (\d+) commands \((\d+) move_to, (\d+) move_linear\)", out)
    assert m and int(m[1]) == int(m[2]) + int(m[3]) and int(m[2]) >= 2 and int(m[3]) >= 3, out


@pytest.mark.slow
def test_a_regrasp_policy_plugs_in_by_its_entry_point(tmp_path: Path) -> None:
    site = installed(PLUGIN / "pyproject.toml", tmp_path / "site")
    out = run(PLUGIN / "run_in_sim.py", path=(site, PLUGIN))
    assert "policy.regrasp: NudgeOptions(type='nudge', turn=0.3, drop=0.01)" in out
    assert "trial 0: initial grasp" in out
    nudges = re.findall(r"trial [12]: nudged by \(\+0\.000, \+0\.000, (-0\.\d+), (\+0\.\d+)\)", out)
    assert len(nudges) == 2, out  # p_threshold 1: every grasp re-grasped until T_max = 3
    assert "after 3 grasps" in out


def test_without_the_plugin_installed_the_script_says_how_to_install_it() -> None:
    r = subprocess.run([sys.executable, str(PLUGIN / "run_in_sim.py")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert "policy.regrasp.type = 'nudge' is not a known policy type" in r.stderr
    assert "pip install -e examples/regrasp_plugin" in r.stderr


@pytest.mark.slow
def test_reading_a_dataset_for_ones_own_model() -> None:
    out = run(EXAMPLES / "read_dataset.py")
    assert re.search(r"collected \d+ interactions", out)
    assert re.search(r"\d+ interactions of 3 objects at 100 Hz: haptics \(\d+, \d+, 12\)", out), out
    assert "held-out episodes:" in out and "accuracy" in out
