"""The stand-in robot of docs/finetune/: the pads' contact as options of the simulated 3F, and its overlay."""

from __future__ import annotations

from pathlib import Path

import pytest

from gws.app.config import DEFAULT_CONFIG, ConfigError, load_config
from gws.sim_backend.gripper_model import PAD_DAMPING, PAD_STIFFNESS
from gws.sim_backend.options import SimGripperConfig
from gws.sim_backend.sim_robot import make_sim_robot

STANDIN = Path(DEFAULT_CONFIG).parent / "docs" / "finetune" / "config.standin.yaml"


def _pads(config) -> list[tuple[float, float]]:
    """(contact stiffness, contact damping) of the three pads of a robot built from ``config``."""
    robot = make_sim_robot(config)
    try:
        world, body = robot.extras["world"], robot.extras["gripper_body"]
        return [(world.client.getDynamicsInfo(body.body_id, pad)[9], world.client.getDynamicsInfo(body.body_id, pad)[8])
                for pad in body.pad_links]
    finally:
        robot.close()


def test_the_default_pads_are_the_optoforce_dome():
    assert SimGripperConfig().pad_stiffness == PAD_STIFFNESS == 2.5e4
    assert SimGripperConfig().pad_damping == PAD_DAMPING == 10.0
    assert _pads(load_config()) == [pytest.approx((2.5e4, 10.0))] * 3


def test_pad_options_reach_the_pads_dynamics():
    pads = _pads(load_config(overrides=["gripper.pad_stiffness=8000.0", "gripper.pad_damping=6.0"]))
    assert pads == [pytest.approx((8000.0, 6.0))] * 3


@pytest.mark.parametrize(("key", "value"), [("pad_stiffness", 100.0), ("pad_stiffness", 5e6), ("pad_damping", -1.0)])
def test_an_out_of_range_pad_option_is_one_line_naming_the_key(key, value):
    with pytest.raises(ConfigError) as info:
        load_config(overrides=[f"gripper.{key}={value}"])
    message = str(info.value)
    assert f"gripper.{key}" in message and "expected a number in" in message and "\n" not in message


def test_the_standin_overlay_changes_the_sensor_and_the_pads_only():
    base, standin = load_config(), load_config([DEFAULT_CONFIG, STANDIN])
    assert (standin.gripper.pad_stiffness, standin.gripper.pad_damping) == (1e5, 20.0)
    assert (standin.sensors.noise_std, standin.sensors.bias_std, standin.sensors.quantization) == (1.5, 1.0, 0.1)
    assert standin.sensors.noise_std == pytest.approx(7.5 * base.sensors.noise_std)
    assert (standin.sensors.rate_hz, standin.sensors.lowpass_hz) == (base.sensors.rate_hz, base.sensors.lowpass_hz)
    for section in ("physics", "grasp", "collect", "features", "decisions", "arm", "camera", "policy"):
        assert getattr(standin, section) == getattr(base, section), section
