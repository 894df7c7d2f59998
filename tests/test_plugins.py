"""Plugins: a package's device and policy types, found by their entry points (``gws.devices``,
``gws.policies``) when a configuration loads, chosen by ``type:`` and checked like the shipped ones; a
broken plugin or a taken name is one warning line and nothing else.

The plugins here are installed the way pip leaves them, as ``*.dist-info`` folders with an
``entry_points.txt`` on a ``sys.path`` entry of a subprocess (importlib.metadata finds them there), so the
test installs nothing into the environment."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import pytest

from gws.app.registry import POLICY_TYPES, register_device_type, register_policy_type

PLUGIN = '''
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from gws.config import spec


@dataclass(frozen=True)
class NudgeOptions:
    """policy.regrasp: {type: lab_nudge}: a fixed step down."""

    BACKEND: ClassVar[str] = "gws_lab_plugin:build_nudge"
    type: str = "lab_nudge"
    step: float = spec(0.01, lo=0.0, hi=0.05, doc="m down per re-grasp")


class Nudge:
    name = "lab nudge"

    def __init__(self, step):
        self.step = step

    def adjustment(self, features, record, rng):
        return np.array([0.0, 0.0, -self.step, 0.0])


def build_nudge(options, config):
    return Nudge(options.step)


@dataclass(frozen=True)
class LabGripperOptions:
    """gripper: {type: lab_gripper}: the lab's own gripper (a stand-in here)."""

    BACKEND: ClassVar[str] = "gws_lab_plugin:build_gripper"
    type: str = "lab_gripper"
    host: str = spec("10.0.0.9")


class LabGripper:
    where = "lab link 10.0.0.9"

    def connect(self):
        print("lab gripper: connect")

    def disconnect(self):
        print("lab gripper: disconnect")

    def self_check(self):
        yield "link", True, "the lab gripper answers"


def build_gripper(options, ctx):
    return LabGripper()
'''


def dist_info(root: Path, name: str, version: str, entry_points: str) -> None:
    """What ``pip install`` leaves beside a package: its metadata and its entry points."""
    info = root / f"{name.replace('-', '_')}-{version}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    (info / "entry_points.txt").write_text(textwrap.dedent(entry_points))


@pytest.fixture
def plugins(tmp_path: Path) -> Path:
    """A sys.path entry with three installed plugins: a good one (a gripper and a re-grasp policy), one whose
    module is missing, one that registers a shipped name."""
    (tmp_path / "gws_lab_plugin.py").write_text(PLUGIN)
    dist_info(tmp_path, "gws-lab-plugin", "0.1", """
        [gws.devices]
        gripper.lab_gripper = gws_lab_plugin:LabGripperOptions

        [gws.policies]
        regrasp.lab_nudge = gws_lab_plugin:NudgeOptions
        """)
    dist_info(tmp_path, "gws-broken", "0.2", """
        [gws.policies]
        regrasp.broken = gws_broken_missing:Options
        """)
    dist_info(tmp_path, "gws-dup", "0.3", """
        [gws.policies]
        regrasp.random = gws_lab_plugin:NudgeOptions
        """)
    return tmp_path


def python(plugins: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(plugins), *filter(None, [os.environ.get("PYTHONPATH")])]))
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env, timeout=120)


def test_a_plugins_types_load_with_the_config_and_are_chosen_and_checked_like_the_shipped(plugins: Path) -> None:
    script = """
import sys
import gws.app.config as c
print("imported before load:", "gws_lab_plugin" in sys.modules)
cfg = c.load_config(overrides=["policy.regrasp={type: lab_nudge, step: 0.02}", "gripper.type=lab_gripper"])
print("imported after load:", "gws_lab_plugin" in sys.modules)
print(type(cfg.policy.regrasp).__name__, cfg.policy.regrasp.step, type(cfg.gripper).__name__)
print(c.build_policy(cfg.policy.regrasp, cfg).adjustment(None, None, None).tolist())
print(type(c.load_config(overrides=["policy.regrasp=random"]).policy.regrasp).__name__)
try:
    c.load_config(overrides=["policy.regrasp={type: lab_nudge, step: 0.5}"])
except c.ConfigError as e:
    print("error:", e)
"""
    r = python(plugins, "-c", script)
    assert r.returncode == 0, r.stderr
    out = r.stdout.splitlines()
    assert out[:4] == ["imported before load: False", "imported after load: True",
                       "NudgeOptions 0.02 LabGripperOptions", "[0.0, 0.0, -0.02, 0.0]"]
    assert out[4] == "RandomRegraspOptions"  # the shipped type of the taken name is untouched
    assert out[5] == ("error: --set: policy.regrasp.step = 0.5 is out of range: expected a number in [0.0, 0.05]")
    # the broken plugin and the taken name: one line each, naming the entry point and the package
    warnings = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(warnings) == 2, r.stderr
    broken, dup = sorted(warnings)
    assert broken.startswith("gws: plugin gws.policies entry point regrasp.broken = gws_broken_missing:Options "
                             "(package gws-broken 0.2): cannot be imported (ModuleNotFoundError:")
    assert dup == ("gws: plugin gws.policies entry point regrasp.random = gws_lab_plugin:NudgeOptions (package "
                   "gws-dup 0.3): policy.regrasp type 'random' exists already (shipped); skipped")


def test_gws_check_lists_every_type_with_its_origin_and_checks_a_plugins_device(plugins: Path) -> None:
    r = python(plugins, "-m", "gws.app.check", "--list-types")
    assert r.returncode == 0, r.stderr
    rows = [line.split() for line in r.stdout.splitlines()]
    assert ["arm", "sim_wrist", "shipped"] in rows and ["policy.regrasp", "learned", "shipped"] in rows
    assert ["gripper", "lab_gripper", "package", "gws-lab-plugin", "0.1"] in rows
    assert ["policy.regrasp", "lab_nudge", "package", "gws-lab-plugin", "0.1"] in rows
    assert sum(row[:2] == ["policy.regrasp", "random"] for row in rows) == 1
    assert ["camera", "realsense", "shipped"] in rows and ["camera", "openni2", "shipped"] in rows
    assert ["policy.regrasp", "belief", "shipped"] in rows
    assert ["policy.initial", "touch", "shipped"] in rows
    assert len(rows) == 26 and "regrasp.broken" in r.stderr
    r = python(plugins, "-m", "gws.app.check", "--set", "gripper.type=lab_gripper", "--only", "gripper")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "gripper (lab_gripper, lab link 10.0.0.9)" in r.stdout and "ok  link: the lab gripper answers" in r.stdout
    assert "lab gripper: disconnect" in r.stdout and "all checks passed (1 device)" in r.stdout


@dataclass(frozen=True)
class _Options:
    type: str = "x"


def test_registering_a_taken_name_or_a_class_that_is_no_options_dataclass_is_refused() -> None:
    with pytest.raises(ValueError, match="policy.regrasp type 'random' exists already \\(shipped\\)"):
        register_policy_type("regrasp", "random", _Options)
    with pytest.raises(ValueError, match="not a section with types"):
        register_policy_type("lift", "x", _Options)
    with pytest.raises(ValueError, match="not a section with types"):
        register_device_type("wrist", "x", _Options)
    with pytest.raises(TypeError, match="not an options dataclass with a type field"):
        register_device_type("arm", "x", dict)
    assert "x" not in POLICY_TYPES["regrasp"]
