"""The Robotiq 3-Finger gripper's register map as data: the 16-byte command and status, pure bytes <-> fields.

Nothing here does I/O. The layouts are those of docs/hardware.md#robotiq-3-finger-gripper (the manual's robot
output and input
registers, [M14] p.41-51): register ``n`` holds bytes ``2n`` (high) and ``2n + 1`` (low).

Command (robot -> gripper), 16 bytes:

====  =======================================================================================
byte  content
====  =======================================================================================
0     ACTION REQUEST ``rACT | rMOD << 1 | rGTO << 3 | rATR << 4``
1     GRIPPER OPTIONS ``rGLV | rICF << 2 | rICS << 3``
2     reserved
3-5   rPRA, rSPA, rFRA: position / speed / force of all fingers (of finger A with rICF)
6-8   rPRB, rSPB, rFRB (rICF only)
9-11  rPRC, rSPC, rFRC (rICF only)
12-14 rPRS, rSPS, rFRS: the scissor axis (rICS only)
15    reserved
====  =======================================================================================

Status (gripper -> robot), 16 bytes: byte 0 ``gACT | gMOD << 1 | gGTO << 3 | gIMC << 4 | gSTA << 6``,
byte 1 ``gDTA | gDTB << 2 | gDTC << 4 | gDTS << 6``, byte 2 gFLT, then (echo, position, current) for A, B, C
and S in bytes 3-14, byte 15 reserved.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

from gws.hal.types import (
    FingerStatus,
    GripperMode,
    GripperStatus,
    InitStatus,
    MotionStatus,
    ObjectStatus,
)

FRAME_BYTES = 16
"""Both the command and the status are 16 bytes = 8 registers."""
FRAME_REGISTERS = FRAME_BYTES // 2
SHORT_COMMAND_REGISTERS = 3
"""Without individual control only bytes 0-5 matter; the manual's examples write these 3 registers."""


# --- the register map of each link -------------------------------------------------------------------------
@dataclass(frozen=True)
class RegisterMap:
    """Where the command and status live on one Modbus link, and which function reads the status."""

    command_address: int
    status_address: int
    status_function: int
    """3 = Read Holding Registers, 4 = Read Input Registers."""
    default_id: int
    """The unit (TCP) or slave (RTU) id the 3F answers on."""


TCP_MAP = RegisterMap(command_address=0x0000, status_address=0x0000, status_function=4, default_id=2)
"""Modbus TCP [M14 p.75, M18 pp.55-56]: FC16 writes at 0x0000, FC04 reads at 0x0000, unit 2."""
RTU_MAP = RegisterMap(command_address=0x03E8, status_address=0x07D0, status_function=3, default_id=9)
"""Modbus RTU [M14 p.59]: FC16 writes at 0x03E8, FC03 reads at 0x07D0, slave 9."""


def to_registers(data: bytes) -> list[int]:
    """Bytes to big-endian 16-bit registers (``REGISTER0 = BYTE1 + 256 * BYTE0``); the length must be even."""
    if len(data) % 2:
        raise ValueError(f"{len(data)} bytes do not fill whole 16-bit registers")
    return [(data[i] << 8) | data[i + 1] for i in range(0, len(data), 2)]


def from_registers(registers: Sequence[int]) -> bytes:
    """Registers (0..65535 each) back to bytes, high byte first."""
    out = bytearray()
    for r in registers:
        if not 0 <= r <= 0xFFFF:
            raise ValueError(f"register value {r} is outside 0..65535")
        out += bytes((r >> 8, r & 0xFF))
    return bytes(out)


# --- faults --------------------------------------------------------------------------------------------------
class FaultClass(Enum):
    """How a gFLT code is handled (docs/hardware.md#fault-codes)."""

    NONE = "none"
    PRIORITY = "priority"
    """An action is delayed until something completes: wait it out."""
    MINOR = "minor"
    """Solid red LED: the gripper recovers by itself or after a retry."""
    MAJOR = "major"
    """Blinking red LED: a reset (rACT = 0) and a new activation are required."""
    UNKNOWN = "unknown"
    """A code the manual does not list."""


@dataclass(frozen=True)
class FaultInfo:
    code: int
    kind: FaultClass
    meaning: str

    @property
    def reset_required(self) -> bool:
        return self.kind is FaultClass.MAJOR

    def describe(self) -> str:
        return f"fault 0x{self.code:02X} ({self.kind.value}: {self.meaning})"


FAULTS: dict[int, FaultInfo] = {f.code: f for f in (
    FaultInfo(0x00, FaultClass.NONE, "no fault"),
    FaultInfo(0x05, FaultClass.PRIORITY, "action delayed: the activation (or reactivation) must complete first"),
    FaultInfo(0x06, FaultClass.PRIORITY, "action delayed: the mode change must complete first"),
    FaultInfo(0x07, FaultClass.PRIORITY, "the activation bit must be set before any action"),
    FaultInfo(0x09, FaultClass.MINOR, "the communication chip is not ready (may be booting)"),
    FaultInfo(0x0A, FaultClass.MINOR, "mode-change fault: interference on the scissor axis for less than 20 s"),
    FaultInfo(0x0B, FaultClass.MINOR, "automatic release in progress"),
    FaultInfo(0x0D, FaultClass.MAJOR, "activation fault: check for interference or another error"),
    FaultInfo(0x0E, FaultClass.MAJOR, "mode-change fault: interference on the scissor axis for more than 20 s"),
    FaultInfo(0x0F, FaultClass.MAJOR, "automatic release completed: reset and activation are required"),
)}


def fault_info(code: int) -> FaultInfo:
    """The class and meaning of a gFLT byte; codes the manual does not list are ``UNKNOWN``."""
    known = FAULTS.get(code)
    return known if known is not None else FaultInfo(code, FaultClass.UNKNOWN, "undocumented fault code")


# --- command -----------------------------------------------------------------------------------------------
def _byte(name: str, value: int) -> int:
    if not 0 <= value <= 255:
        raise ValueError(f"{name} = {value} is outside 0..255")
    return value


@dataclass(frozen=True)
class AxisCommand:
    """Position (0 open .. 255 closed), speed and force (0..255) requested for one axis."""

    position: int = 0
    speed: int = 0
    force: int = 0


@dataclass(frozen=True)
class Command:
    """The robot output registers. ``a`` applies to every finger unless ``individual_fingers`` is set."""

    activate: bool = False
    """rACT: 0 resets the gripper, 1 activates it."""
    mode: GripperMode = GripperMode.BASIC
    """rMOD."""
    go: bool = False
    """rGTO: 1 moves to the requested position, 0 stops."""
    auto_release: bool = False
    """rATR: emergency automatic release (opens the fingers; a reset is then required)."""
    glove: bool = False
    """rGLV."""
    individual_fingers: bool = False
    """rICF: fingers B and C take their own requests (``b``, ``c``)."""
    individual_scissor: bool = False
    """rICS: the scissor axis follows ``s`` and rMOD is ignored."""
    a: AxisCommand = AxisCommand()
    b: AxisCommand = AxisCommand()
    c: AxisCommand = AxisCommand()
    s: AxisCommand = AxisCommand()

    def encode(self) -> bytes:
        """The 16 command bytes. Raises ``ValueError`` for a value outside 0..255."""
        out = bytearray(FRAME_BYTES)
        out[0] = (int(self.activate) | (int(GripperMode(self.mode)) << 1) | (int(self.go) << 3)
                  | (int(self.auto_release) << 4))
        out[1] = int(self.glove) | (int(self.individual_fingers) << 2) | (int(self.individual_scissor) << 3)
        for i, (name, axis) in enumerate((("A", self.a), ("B", self.b), ("C", self.c), ("S", self.s))):
            out[3 + 3 * i] = _byte(f"rPR{name}", axis.position)
            out[4 + 3 * i] = _byte(f"rSP{name}", axis.speed)
            out[5 + 3 * i] = _byte(f"rFR{name}", axis.force)
        return bytes(out)

    def registers(self) -> list[int]:
        """The registers to write: the first 3 (bytes 0-5) unless individual control needs all 8."""
        regs = to_registers(self.encode())
        if self.individual_fingers or self.individual_scissor:
            return regs
        return regs[:SHORT_COMMAND_REGISTERS]

    @classmethod
    def decode(cls, data: bytes) -> Command:
        """Parses command bytes (6 to 16 of them; missing bytes read as 0). Reserved bits are ignored."""
        if not 6 <= len(data) <= FRAME_BYTES:
            raise ValueError(f"a command is 6 to {FRAME_BYTES} bytes, got {len(data)}")
        d = bytes(data) + bytes(FRAME_BYTES - len(data))
        axes = [AxisCommand(d[3 + 3 * i], d[4 + 3 * i], d[5 + 3 * i]) for i in range(4)]
        return cls(activate=bool(d[0] & 0x01), mode=GripperMode((d[0] >> 1) & 0x03), go=bool(d[0] & 0x08),
                   auto_release=bool(d[0] & 0x10), glove=bool(d[1] & 0x01),
                   individual_fingers=bool(d[1] & 0x04), individual_scissor=bool(d[1] & 0x08),
                   a=axes[0], b=axes[1], c=axes[2], s=axes[3])

    def finger(self, i: int) -> AxisCommand:
        """The request that finger ``i`` (0 = A, 1 = B, 2 = C) follows."""
        if not self.individual_fingers:
            return self.a
        return (self.a, self.b, self.c)[i]


# --- status ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class AxisStatus:
    """gPRx (echo of the requested position), gPOx (position), gCUx (current, ~10 mA per count) and gDTx."""

    requested: int = 0
    position: int = 0
    current: int = 0
    detection: ObjectStatus = ObjectStatus.MOVING


@dataclass(frozen=True)
class Status:
    """The robot input registers, field by field."""

    activated: bool = False
    """gACT."""
    mode: GripperMode = GripperMode.BASIC
    """gMOD."""
    go: bool = False
    """gGTO: 0 while stopped or during activation / mode change / automatic release."""
    init: InitStatus = InitStatus.RESET
    """gIMC."""
    motion: MotionStatus = MotionStatus.MOVING
    """gSTA (meaningful only when gGTO = 1)."""
    fault: int = 0
    """gFLT."""
    a: AxisStatus = AxisStatus()
    b: AxisStatus = AxisStatus()
    c: AxisStatus = AxisStatus()
    s: AxisStatus = AxisStatus()

    def encode(self) -> bytes:
        out = bytearray(FRAME_BYTES)
        out[0] = (int(self.activated) | (int(self.mode) << 1) | (int(self.go) << 3) | (int(self.init) << 4)
                  | (int(self.motion) << 6))
        axes = (self.a, self.b, self.c, self.s)
        out[1] = sum(int(ax.detection) << (2 * i) for i, ax in enumerate(axes))
        out[2] = _byte("gFLT", self.fault)
        for i, (name, ax) in enumerate(zip("ABCS", axes, strict=True)):
            out[3 + 3 * i] = _byte(f"gPR{name}", ax.requested)
            out[4 + 3 * i] = _byte(f"gPO{name}", ax.position)
            out[5 + 3 * i] = _byte(f"gCU{name}", ax.current)
        return bytes(out)

    @classmethod
    def decode(cls, data: bytes) -> Status:
        """Parses the 16 status bytes. Every bit pattern is a valid status (the 2-bit fields use all 4 values)."""
        if len(data) != FRAME_BYTES:
            raise ValueError(f"a status is {FRAME_BYTES} bytes, got {len(data)}")
        b0, b1 = data[0], data[1]
        axes = [AxisStatus(data[3 + 3 * i], data[4 + 3 * i], data[5 + 3 * i], ObjectStatus((b1 >> (2 * i)) & 0x03))
                for i in range(4)]
        return cls(activated=bool(b0 & 0x01), mode=GripperMode((b0 >> 1) & 0x03), go=bool(b0 & 0x08),
                   init=InitStatus((b0 >> 4) & 0x03), motion=MotionStatus((b0 >> 6) & 0x03), fault=data[2],
                   a=axes[0], b=axes[1], c=axes[2], s=axes[3])

    @property
    def fault_info(self) -> FaultInfo:
        return fault_info(self.fault)

    @property
    def ready(self) -> bool:
        """Activated, activation and mode change complete."""
        return self.activated and self.init is InitStatus.READY

    def to_gripper_status(self) -> GripperStatus:
        """The HAL's view: fingers A, B, C (the scissor axis is not part of it)."""
        fingers = tuple(FingerStatus(ax.requested, ax.position, ax.current, ax.detection)
                        for ax in (self.a, self.b, self.c))
        return GripperStatus(self.activated, self.mode, self.go, self.init, self.motion,
                             (fingers[0], fingers[1], fingers[2]), self.fault)

    def summary(self) -> str:
        """One line for error messages and ``gws-check``."""
        return (f"gACT={int(self.activated)} gMOD={self.mode.label} gGTO={int(self.go)} "
                f"gIMC={self.init.name} gSTA={self.motion.name} gFLT=0x{self.fault:02X} "
                f"positions A/B/C/S={self.a.position}/{self.b.position}/{self.c.position}/{self.s.position}")
