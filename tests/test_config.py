"""The config schema: defaults load, overlays apply, every kind of error names file, key, value, allowed."""

from __future__ import annotations

from pathlib import Path

import pytest

from gws.app.config import DEFAULT_CONFIG, ConfigError, load_config


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "mine.yaml"
    p.write_text(text)
    return p


def test_defaults_load_with_the_fixed_physics() -> None:
    cfg = load_config()
    assert cfg.physics.timestep_hz == 240 and cfg.physics.solver_iterations == 50
    assert cfg.workspace.size == [0.40, 0.30]
    assert cfg.sensors.type == "sim" and cfg.sensors.noise_std == pytest.approx(0.2)
    assert cfg.source == str(DEFAULT_CONFIG)


def test_overlay_changes_only_what_the_file_names(tmp_path: Path) -> None:
    cfg = load_config(write(tmp_path, "sensors:\n  noise_std: 0.5\ngrasp:\n  hold_s: 1\n"))
    assert cfg.sensors.noise_std == 0.5
    assert cfg.grasp.hold_s == 1.0 and isinstance(cfg.grasp.hold_s, float)
    assert cfg.sensors.rate_hz == 100.0  # untouched default
    assert cfg.physics.timestep_hz == 240


@pytest.mark.parametrize(
    ("text", "key", "fragment"),
    [
        ("sensors:\n  noise_sd: 0.1\n", "sensors.noise_sd", "unknown key"),
        ("sensorz:\n  noise_std: 0.1\n", "sensorz", "unknown section"),
        ("sensors:\n  noise_std: loud\n", "sensors.noise_std", "wrong type"),
        ("sensors:\n  noise_std: -1\n", "sensors.noise_std", "out of range"),
        ("physics:\n  timestep_hz: 240.5\n", "physics.timestep_hz", "wrong type"),
        ("physics:\n  solver_iterations: true\n", "physics.solver_iterations", "wrong type"),
        ("workspace:\n  size: [0.4]\n", "workspace.size", "wrong shape"),
        ("workspace:\n  size: [0.4, 9.0]\n", "workspace.size[1]", "out of range"),
        ("sim:\n  gui: 1\n", "sim.gui", "wrong type"),
        ("gripper:\n  type: robotiq_ethercat\n", "gripper.type", "not a known device type"),
        ("safety: 3\n", "safety", "not a mapping"),
        ("collect:\n  set1: {grasps: [-1, 3]}\n", "collect.set1.grasps[0]", "out of range"),
        ("collect:\n  set2: {regrasps: [2, -3]}\n", "collect.set2.regrasps[1]", "out of range"),
    ],
)
def test_each_error_names_file_key_value_and_what_is_allowed(tmp_path: Path, text: str, key: str,
                                                             fragment: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    err = info.value
    assert err.file == str(path)
    assert err.key == key
    msg = str(err)
    assert msg.startswith(str(path)) and key in msg and fragment in msg and "expected" in msg
    assert "\n" not in msg


def test_out_of_range_message_states_the_range(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"sensors.noise_std = -1 .*expected a number in \[0.0, 10.0\]"):
        load_config(write(tmp_path, "sensors:\n  noise_std: -1\n"))


def test_unknown_key_lists_the_allowed_keys(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="rate_hz"):
        load_config(write(tmp_path, "sensors:\n  rate: 50\n"))


def test_missing_and_broken_files_are_reported_by_name(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "nope.yaml")
    bad = write(tmp_path, "sensors: [1, 2\n")
    with pytest.raises(ConfigError, match=r"not valid YAML at line"):
        load_config(bad)
    with pytest.raises(ConfigError, match="not a mapping"):
        load_config(write(tmp_path, "- 1\n- 2\n"))


def test_empty_file_means_all_defaults(tmp_path: Path) -> None:
    assert load_config(write(tmp_path, "")).grasp == load_config().grasp


def test_changing_a_device_type_replaces_its_section(tmp_path: Path) -> None:
    from dataclasses import dataclass

    from gws.app.config import DEVICE_TYPES, register_device_type, spec

    @dataclass(frozen=True)
    class FakeGripperConfig:
        type: str = "fake"
        host: str = spec("127.0.0.1")

    register_device_type("gripper", "fake", FakeGripperConfig)
    try:
        # the default's sim-only keys (activation_s ...) must not leak into the new type's section
        cfg = load_config(write(tmp_path, "gripper:\n  type: fake\n  host: 10.0.0.2\n"))
        assert cfg.gripper == FakeGripperConfig(host="10.0.0.2")
    finally:
        del DEVICE_TYPES["gripper"]["fake"]


# --- several --config files, laid over the defaults in order -------------------------------------------------
def test_config_files_are_laid_over_the_defaults_in_order(tmp_path: Path) -> None:
    robot = tmp_path / "robot.yaml"
    robot.write_text("sensors:\n  noise_std: 0.5\ngrasp:\n  hold_s: 1.0\n")
    experiment = tmp_path / "experiment.yaml"
    experiment.write_text("sensors:\n  noise_std: 0.3\n")
    cfg = load_config([robot, experiment])
    assert cfg.sensors.noise_std == 0.3  # the last file wins
    assert cfg.grasp.hold_s == 1.0  # what only the first names stays
    assert cfg.source == f"{robot} + {experiment}"
    assert load_config([experiment, robot]).sensors.noise_std == 0.5


def test_an_error_names_the_file_its_value_came_from(tmp_path: Path) -> None:
    first, second = tmp_path / "a.yaml", tmp_path / "b.yaml"
    first.write_text("sensors:\n  noise_std: -2\n")
    second.write_text("grasp:\n  hold_s: 1.0\n")
    with pytest.raises(ConfigError) as info:
        load_config([first, second])
    assert info.value.file == str(first) and info.value.key == "sensors.noise_std"


def test_the_shipped_robot_and_emulator_files_stack() -> None:
    root = DEFAULT_CONFIG.parent
    cfg = load_config([root / "config.robot.yaml", root / "config.emulated.yaml"])
    assert cfg.arm.type == "fetch_rosbridge"  # from the robot file
    assert cfg.gripper.type == "sim_robotiq" and cfg.sensors.type == "sim_optoforce"  # the overlay's


def test_every_command_takes_config_more_than_once(tmp_path: Path) -> None:
    import argparse

    from gws.app.config import add_config_argument

    ap = argparse.ArgumentParser()
    add_config_argument(ap)
    assert ap.parse_args(["--config", "a.yaml", "--config", "b.yaml"]).config == [Path("a.yaml"), Path("b.yaml")]
    assert ap.parse_args([]).config is None


# --- the decision makers, typed like devices -------------------------------------------------------------------
def test_policy_sections_name_their_types_and_build_the_learned_defaults_and_the_baselines() -> None:
    from pathlib import Path as P

    import gws
    from gws.app.config import build_policy
    from gws.models.decisions import LearnedRegrasp, LearnedStability
    from gws.models.encoder import FeatureEncoder
    from gws.planners.grasp_sampler import RandomGraspPolicy
    from gws.planners.policies import LiftTest, NoEncoder, RandomRegrasp

    cfg = load_config()
    assert (cfg.policy.initial.type, cfg.policy.encoder.type) == ("random", "autoencoder")
    assert (cfg.policy.stability.type, cfg.policy.regrasp.type) == ("learned", "learned")
    assert isinstance(build_policy(cfg.policy.encoder, cfg), FeatureEncoder)
    assert isinstance(build_policy(cfg.policy.stability, cfg), LearnedStability)
    assert isinstance(build_policy(cfg.policy.regrasp, cfg), LearnedRegrasp)
    cfg = load_config([P(gws.__file__).parent / "config.baselines.yaml"])  # the baselines: one file away
    assert (cfg.policy.encoder.type, cfg.policy.stability.type, cfg.policy.regrasp.type) == (
        "none", "lift_test", "random")
    assert isinstance(build_policy(cfg.policy.initial, cfg), RandomGraspPolicy)
    assert isinstance(build_policy(cfg.policy.encoder, cfg), NoEncoder)
    assert isinstance(build_policy(cfg.policy.stability, cfg), LiftTest)
    assert isinstance(build_policy(cfg.policy.regrasp, cfg), RandomRegrasp)


def test_a_policy_type_may_be_written_as_its_name(tmp_path: Path) -> None:
    cfg = load_config(write(tmp_path, "policy:\n  stability: lift_test\n  p_threshold: 0.7\n"))
    assert cfg.policy.stability.type == "lift_test" and cfg.policy.p_threshold == 0.7
    assert cfg.policy.regrasp.type == "learned"  # untouched


@pytest.mark.parametrize(("text", "key", "fragment"), [
    ("policy:\n  stability: oracle\n", "policy.stability.type", "is not a known policy type"),
    ("policy:\n  regrasp: {type: random, bins: 5}\n", "policy.regrasp.bins", "unknown key"),
    ("policy:\n  encoder: 3\n", "policy.encoder", "wrong type"),
    ("policy:\n  p_threshold: 2\n", "policy.p_threshold", "out of range"),
])
def test_bad_policy_sections_are_one_clear_error(tmp_path: Path, text: str, key: str, fragment: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.file == str(path) and info.value.key == key
    assert fragment in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize(("module", "argv", "option"), [
    ("gws.app.run", ["--sim", "--seed", "-3"], "--seed"),
    ("gws.app.sim_cli", ["localize", "--start", "-1"], "--start"),
    ("gws.app.collect", ["--out", "x", "--seed", "-2"], "--seed"),
    ("gws.app.train", ["features", "--data", "d", "--out", "o", "--seed", "no"], "--seed"),
    ("gws.app.eval", ["grasping", "--seed", "-1"], "--seed"),
])
def test_negative_or_bad_seeds_and_indices_name_the_option(module: str, argv: list[str], option: str,
                                                           capsys) -> None:  # noqa: ANN001
    import importlib

    main = importlib.import_module(module).main
    with pytest.raises(SystemExit) as e:
        main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 2 and f"argument {option}:" in err and "expected an integer >= 0" in err


@pytest.mark.parametrize(("text", "key", "other"), [
    ("localization:\n  radius_min: 0.08\n", "localization.radius_min", "localization.radius_max"),
    ("safety:\n  min_palm_height: 0.5\n", "safety.min_palm_height", "safety.max_palm_height"),
])
def test_cross_field_rules_are_checked_when_the_config_loads(tmp_path: Path, text: str, key: str,
                                                             other: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    msg = str(info.value)
    assert info.value.file == str(path) and info.value.key == key
    assert other in msg and "config.yaml" in msg and "\n" not in msg  # both values and where they came from
