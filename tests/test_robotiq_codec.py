"""The 3F codec against the manual's example frames (docs/hardware.md#example-frames), field by field and byte for
byte, and
property tests of the encode/decode round trips."""

from __future__ import annotations

import pytest
from fuzzing import fuzz_examples
from hypothesis import given, settings
from hypothesis import strategies as st

from gws.hal.robotiq.codec import (
    FAULTS,
    RTU_MAP,
    TCP_MAP,
    AxisCommand,
    AxisStatus,
    Command,
    FaultClass,
    Status,
    fault_info,
    from_registers,
    to_registers,
)
from gws.hal.types import GripperMode, InitStatus, MotionStatus, ObjectStatus

# The data parts of the manual's frames [M18 pp.55-56, M14 pp.67-74, 84]
ACTIVATE_DATA = "01 00 00 00 00 00"  # TCP step 1: FC16, 3 registers = 0100 0000 0000
CLOSE_DATA = "09 00 00 FF FF FF"  # TCP step 3 / RTU close: rACT + rGTO, rPRA = rSPA = rFRA = 0xFF
OPEN_DATA = "09 00 00 00 FF FF"  # step 5: the same with rPRA = 0
GRIP_DONE = "B9EA 00FF BC00 00C1 0000 BD00 0089 0000"  # [M14 p.84]
AT_REQUEST = "F9FF 0000 0700 0006 0000 0600 0089 0000"  # [M14 p.74]


def hexbytes(text: str) -> bytes:
    return bytes.fromhex(text.replace(" ", ""))


def test_the_register_maps_are_the_manuals() -> None:
    def fields(m):  # noqa: ANN001, ANN202
        return (m.command_address, m.status_address, m.status_function, m.default_id)

    assert fields(TCP_MAP) == (0, 0, 4, 2)
    assert fields(RTU_MAP) == (0x03E8, 0x07D0, 3, 9)


def test_activation_close_and_open_commands_are_the_manuals_bytes() -> None:
    activate = Command(activate=True)
    assert activate.registers() == to_registers(hexbytes(ACTIVATE_DATA)) == [0x0100, 0x0000, 0x0000]
    close = Command(activate=True, go=True, a=AxisCommand(255, 255, 255))
    assert from_registers(close.registers()) == hexbytes(CLOSE_DATA)
    opening = Command(activate=True, go=True, a=AxisCommand(0, 255, 255))
    assert from_registers(opening.registers()) == hexbytes(OPEN_DATA)
    assert Command.decode(hexbytes(CLOSE_DATA)) == close


def test_command_bits_follow_the_table() -> None:
    cmd = Command(activate=True, mode=GripperMode.SCISSOR, go=True, auto_release=True, glove=True,
                  individual_fingers=True, individual_scissor=True, a=AxisCommand(1, 2, 3), b=AxisCommand(4, 5, 6),
                  c=AxisCommand(7, 8, 9), s=AxisCommand(10, 11, 12))
    data = cmd.encode()
    assert data[0] == 0b0001_1111  # rACT | rMOD=3 << 1 | rGTO << 3 | rATR << 4
    assert data[1] == 0b0000_1101  # rGLV | rICF << 2 | rICS << 3
    assert data[2] == 0 and data[15] == 0
    assert list(data[3:15]) == list(range(1, 13))
    assert len(cmd.registers()) == 8  # individual control needs every register
    assert Command(mode=GripperMode.PINCH).encode()[0] == 0b10
    assert cmd.finger(1) == AxisCommand(4, 5, 6) and Command(a=AxisCommand(9, 9, 9)).finger(2) == AxisCommand(9, 9, 9)


def test_one_register_status_replies_of_the_activation() -> None:
    activating = Status.decode(hexbytes("1100") + bytes(14))
    assert activating.activated and activating.init is InitStatus.ACTIVATING and not activating.ready
    done = Status.decode(hexbytes("3100") + bytes(14))
    assert done.ready and not done.go and done.mode is GripperMode.BASIC and done.fault == 0


def test_grip_done_status_decodes_field_by_field() -> None:
    s = Status.decode(hexbytes(GRIP_DONE))
    assert s.activated and s.go and s.init is InitStatus.READY and s.mode is GripperMode.BASIC
    assert s.motion is MotionStatus.ALL_STOPPED_EARLY and s.fault == 0
    assert [ax.detection for ax in (s.a, s.b, s.c)] == [ObjectStatus.CONTACT_CLOSING] * 3
    assert s.s.detection is ObjectStatus.AT_REQUEST
    assert (s.a.requested, s.a.position, s.b.position, s.c.position, s.s.position) == (255, 188, 193, 189, 137)
    g = s.to_gripper_status()
    assert g.contacts == (True, True, True) and g.positions == (188, 193, 189) and not g.moving and g.ready
    assert s.encode() == hexbytes(GRIP_DONE)


def test_at_request_status_of_the_open_gripper() -> None:
    s = Status.decode(hexbytes(AT_REQUEST))
    assert s.motion is MotionStatus.AT_REQUEST and s.to_gripper_status().positions == (7, 6, 6)
    assert not any(s.to_gripper_status().contacts)
    assert "gSTA=AT_REQUEST" in s.summary() and "7/6/6/137" in s.summary()


@pytest.mark.parametrize(("code", "kind"), [(0x00, FaultClass.NONE), (0x05, FaultClass.PRIORITY),
                                            (0x06, FaultClass.PRIORITY), (0x07, FaultClass.PRIORITY),
                                            (0x09, FaultClass.MINOR), (0x0A, FaultClass.MINOR),
                                            (0x0B, FaultClass.MINOR), (0x0D, FaultClass.MAJOR),
                                            (0x0E, FaultClass.MAJOR), (0x0F, FaultClass.MAJOR),
                                            (0x08, FaultClass.UNKNOWN), (0xFF, FaultClass.UNKNOWN)])
def test_fault_classes(code: int, kind: FaultClass) -> None:
    info = fault_info(code)
    assert info.kind is kind and info.reset_required == (kind is FaultClass.MAJOR)
    assert f"0x{code:02X}" in info.describe()


def test_every_listed_fault_has_a_meaning() -> None:
    assert sorted(FAULTS) == [0x00, 0x05, 0x06, 0x07, 0x09, 0x0A, 0x0B, 0x0D, 0x0E, 0x0F]
    assert "20 s" in FAULTS[0x0A].meaning and "reset" in FAULTS[0x0F].meaning


def test_register_helpers_refuse_what_does_not_fit() -> None:
    with pytest.raises(ValueError, match="whole 16-bit registers"):
        to_registers(b"\x01")
    with pytest.raises(ValueError, match="outside 0..65535"):
        from_registers([0x10000])
    with pytest.raises(ValueError, match="rSPA = 256"):
        Command(a=AxisCommand(0, 256, 0)).encode()
    with pytest.raises(ValueError, match="6 to 16 bytes"):
        Command.decode(b"\x00\x00")
    with pytest.raises(ValueError, match="16 bytes"):
        Status.decode(bytes(15))


byte = st.integers(0, 255)
axis_cmd = st.builds(AxisCommand, byte, byte, byte)
commands = st.builds(Command, st.booleans(), st.sampled_from(GripperMode), st.booleans(), st.booleans(), st.booleans(),
                     st.booleans(), st.booleans(), axis_cmd, axis_cmd, axis_cmd, axis_cmd)
axis_status = st.builds(AxisStatus, byte, byte, byte, st.sampled_from(ObjectStatus))
statuses = st.builds(Status, st.booleans(), st.sampled_from(GripperMode), st.booleans(), st.sampled_from(InitStatus),
                     st.sampled_from(MotionStatus), byte, axis_status, axis_status, axis_status, axis_status)


@pytest.mark.fuzz
@settings(max_examples=fuzz_examples(300), deadline=None, derandomize=True)
@given(commands)
def test_command_round_trip(cmd: Command) -> None:
    assert Command.decode(cmd.encode()) == cmd
    assert Command.decode(from_registers(to_registers(cmd.encode()))) == cmd


@pytest.mark.fuzz
@settings(max_examples=fuzz_examples(300), deadline=None, derandomize=True)
@given(statuses)
def test_status_round_trip(status: Status) -> None:
    assert Status.decode(status.encode()) == status


@pytest.mark.fuzz
@settings(max_examples=fuzz_examples(300), deadline=None, derandomize=True)
@given(st.binary(min_size=16, max_size=16))
def test_any_16_bytes_are_a_status_and_a_command(data: bytes) -> None:
    status = Status.decode(data)  # never raises: every bit pattern is valid
    assert status.encode()[:15] == data[:15]  # byte 15 is reserved
    assert isinstance(status.to_gripper_status().moving, bool)
    cmd = Command.decode(data)
    assert Command.decode(cmd.encode()) == cmd  # reserved bits are dropped, the rest survives
