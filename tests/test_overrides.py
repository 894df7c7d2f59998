"""``--set KEY=VALUE`` (``load_config(overrides=...)``): single keys laid over every ``--config`` file, last,
typed and checked like a file's values, their errors naming ``--set``; and every command that reads the
configuration takes it."""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path

import pytest

from gws.app.config import ConfigError, RandomRegraspOptions, SimFetchArmConfig, add_config_options, load_config


def write(tmp_path: Path, text: str, name: str = "mine.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_an_override_takes_effect_with_its_value_read_as_yaml() -> None:
    cfg = load_config(overrides=["scan.n_scans=5", "workspace.center=[0.7, 0.1]", "sim.gui=true",
                                 "policy.regrasp=random", "run.record_dir=elsewhere"])
    assert cfg.scan.n_scans == 5 and isinstance(cfg.scan.n_scans, int)
    assert cfg.workspace.center == [0.7, 0.1] and cfg.sim.gui is True and cfg.run.record_dir == "elsewhere"
    assert cfg.policy.regrasp == RandomRegraspOptions()  # the short form, as in a file
    assert cfg.source == ("--set scan.n_scans=5 + --set workspace.center=[0.7, 0.1] + --set sim.gui=true + "
                          "--set policy.regrasp=random + --set run.record_dir=elsewhere")
    assert load_config(overrides=[]) == load_config()


def test_overrides_win_over_every_config_file(tmp_path: Path) -> None:
    first = write(tmp_path, "scan:\n  n_scans: 7\n  max_scans: 9\n", "first.yaml")
    second = write(tmp_path, "scan:\n  n_scans: 8\n", "second.yaml")
    cfg = load_config([first, second], overrides=["scan.n_scans=5"])
    assert cfg.scan.n_scans == 5 and cfg.scan.max_scans == 9  # what no override names stays the files'
    assert cfg.source == f"{first} + {second} + --set scan.n_scans=5"
    assert load_config([first, second], overrides=["scan.n_scans=5", "scan.n_scans=6"]).scan.n_scans == 6


def test_an_override_that_changes_a_type_replaces_the_section_as_a_file_does(tmp_path: Path) -> None:
    cfg = load_config(overrides=["arm.type=sim_fetch"])
    assert cfg.arm == SimFetchArmConfig()  # the sim_wrist keys of the defaults do not leak into it
    cfg = load_config(overrides=["arm.type=sim_fetch", "arm.speed=0.1"])
    assert cfg.arm.speed == 0.1
    assert load_config(overrides=["arm={type: sim_fetch, speed: 0.1}"]).arm == cfg.arm


def test_overrides_as_a_mapping_take_values_as_they_are() -> None:
    cfg = load_config(overrides={"scan.n_scans": 5, "policy": {"max_trials": 2}})
    assert cfg.scan.n_scans == 5 and cfg.policy.max_trials == 2
    with pytest.raises(ConfigError) as info:
        load_config(overrides={"scan.n_scans": "5"})  # a string, not read as YAML
    assert info.value.file == "overrides" and info.value.key == "scan.n_scans"


@pytest.mark.parametrize(("override", "key", "fragment"), [
    ("scan.n_scanz=5", "scan.n_scanz", "is an unknown key: expected one of the keys"),
    ("nosuch.key=1", "nosuch", "is an unknown section"),
    ("scan.n_scans=many", "scan.n_scans", "has the wrong type: expected an integer"),
    ("scan.n_scans=100000", "scan.n_scans", "is out of range: expected an integer in"),
    ("scan.n_scans=2.5", "scan.n_scans", "has the wrong type: expected an integer"),
    ("policy.regrasp=oracle", "policy.regrasp.type", "is not a known policy type: expected one of"),
    ("arm.type=nope", "arm.type", "is not a known device type: expected one of"),
    ("scan.n_scans=[1,", "scan.n_scans", "is not valid YAML: expected a YAML value"),
    ("scan.n_scans", "", "is not KEY=VALUE: expected KEY=VALUE"),
    ("scan..n_scans=5", "", "does not name a key: expected KEY=VALUE"),
])
def test_a_bad_override_is_one_line_naming_set_the_key_and_what_is_expected(override: str, key: str,
                                                                            fragment: str) -> None:
    with pytest.raises(ConfigError) as info:
        load_config(overrides=[override])
    msg = str(info.value)
    assert info.value.file == "--set" and info.value.key == key
    assert msg.startswith("--set: ") and fragment in msg and "\n" not in msg


def test_the_option_is_repeatable_and_kept_in_order() -> None:
    ap = argparse.ArgumentParser()
    add_config_options(ap)
    args = ap.parse_args(["--set", "a.b=1", "--config", "x.yaml", "--set", "c.d=[1, 2]"])
    assert args.set == ["a.b=1", "c.d=[1, 2]"] and args.config == [Path("x.yaml")]
    assert ap.parse_args([]).set is None


@pytest.mark.parametrize(("module", "argv"), [
    ("gws.app.run", ["--sim"]),
    ("gws.app.check", []),
    ("gws.app.collect", ["--out", "{tmp}/data"]),
    ("gws.app.sim_cli", ["grasps"]),
    ("gws.app.sim_cli", ["localize"]),
    ("gws.app.train", ["features", "--data", "{tmp}/d", "--out", "{tmp}/o"]),
    ("gws.app.train", ["stability", "--data", "{tmp}/d", "--features", "default", "--out", "{tmp}/o"]),
    ("gws.app.train", ["regrasp", "--data", "{tmp}/d", "--features", "default", "--out", "{tmp}/o"]),
])
def test_every_command_that_reads_the_config_takes_set_and_names_it_in_its_error(
        module: str, argv: list[str], tmp_path: Path, capsys) -> None:  # noqa: ANN001
    main = importlib.import_module(module).main
    args = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    code = main([*args, "--set", "scan.n_scans=5", "--set", "scan.n_scanz=5"])
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert code == 2 and len(err) == 1, err
    assert ": --set: scan.n_scanz = 5 is an unknown key: expected one of the keys" in err[0]
    assert not (tmp_path / "data").exists() and not (tmp_path / "o").exists()  # nothing started


def test_gws_run_applies_set_after_its_config_files(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    from gws.app.run import main

    two = write(tmp_path, "policy:\n  max_trials: 2\n")
    assert main(["--sim", "--render-tree", "--set", "policy.max_trials=3", "--config", str(two)]) == 0
    out = capsys.readouterr().out
    assert "Up to 3 trials" in out and "Up to 2 trials" not in out
