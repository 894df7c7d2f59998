"""The one device lifecycle and the Robot bundle's safe stop."""

from __future__ import annotations

import pytest

from gws.hal.errors import DeviceFault, HalError, NotActivated, NotConnected
from gws.hal.lifecycle import DeviceState, Lifecycle
from gws.hal.types import GraspPose, GripperMode, wrap_angle


class Recorder(Lifecycle):
    def __init__(self, name: str, log: list[str], fail_on: str = "") -> None:
        super().__init__(name)
        self.log, self.fail_on = log, fail_on

    def _hook(self, what: str) -> None:
        self.log.append(f"{self.name}.{what}")
        if what == self.fail_on:
            raise DeviceFault(f"{what} failed", device=self.name, code=0x0D, reset_required=True)

    def _on_connect(self) -> None:
        self._hook("connect")

    def _on_activate(self) -> None:
        self._hook("activate")

    def _on_deactivate(self) -> None:
        self._hook("deactivate")

    def _on_disconnect(self) -> None:
        self._hook("disconnect")


def test_states_and_guards() -> None:
    d = Recorder("gripper", [])
    with pytest.raises(NotConnected, match="gripper: not connected"):
        d.require_connected()
    with pytest.raises(NotConnected):
        d.activate()
    d.connect()
    assert d.state is DeviceState.INACTIVE and d.is_connected and not d.is_active
    with pytest.raises(NotActivated, match="gripper: not activated"):
        d.require_active()
    d.activate()
    d.require_active()
    assert d.state is DeviceState.ACTIVE
    d.disconnect()
    assert d.log == ["gripper.connect", "gripper.activate", "gripper.deactivate", "gripper.disconnect"]
    assert d.state is DeviceState.DISCONNECTED


def test_connect_and_activate_are_idempotent() -> None:
    log: list[str] = []
    d = Recorder("arm", log)
    d.connect(), d.connect(), d.activate(), d.activate()
    assert log == ["arm.connect", "arm.activate"]


def test_disconnect_completes_even_when_deactivate_fails() -> None:
    d = Recorder("arm", [], fail_on="deactivate")
    d.connect()
    d.activate()
    with pytest.raises(DeviceFault) as info:
        d.disconnect()
    assert info.value.code == 0x0D and info.value.reset_required
    assert isinstance(info.value, HalError)
    assert d.state is DeviceState.DISCONNECTED and d.log[-1] == "arm.disconnect"


def test_gripper_mode_parsing() -> None:
    assert GripperMode.parse("normal") is GripperMode.BASIC
    assert GripperMode.parse("Pinch") is GripperMode.PINCH
    assert GripperMode.parse(2) is GripperMode.WIDE
    assert GripperMode.BASIC.label == "normal"
    with pytest.raises(ValueError, match="unknown gripper mode 'fist'"):
        GripperMode.parse("fist")


def test_grasp_pose_offset_wraps_yaw() -> None:
    p = GraspPose(0.7, 0.0, 0.8, 3.0).offset(dx=0.01, dtheta=0.5)
    assert p.x == pytest.approx(0.71)
    assert p.theta == pytest.approx(3.5 - 2 * 3.141592653589793)
    assert -3.15 < wrap_angle(10.0) < 3.15
