"""The options of the Robotiq 3F types (``gripper: {type: robotiq_tcp | robotiq_rtu}``), beside their builders
in :mod:`gws.hal.robotiq.device`; :class:`RobotiqDriverOptions` is shared with the emulated ``sim_robotiq``.

Every default of the driver is written once, here: the driver's :class:`~gws.hal.robotiq.device.DriverSettings`
and the link functions of :mod:`gws.hal.robotiq.transport` take theirs from these classes, and the ids the 3F
answers on are the register maps' (:mod:`gws.hal.robotiq.codec`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from gws.config import spec
from gws.hal.robotiq.codec import RTU_MAP, TCP_MAP


@dataclass(frozen=True)
class RobotiqDriverOptions:
    """The driver keys every Robotiq 3F type shares (the real TCP and RTU links and the emulated sim one)."""

    timeout_s: float = spec(0.2, lo=0.01, hi=10.0, doc="per request; a dead link shows after (retries + 1) x this")
    retries: int = spec(1, lo=0, hi=10, doc="re-sends of a request that got no reply")
    activation_timeout_s: float = spec(20.0, lo=0.1, hi=300.0, doc="the activation sequence must end within this")
    mode_change_timeout_s: float = spec(10.0, lo=0.1, hi=300.0)
    motion_timeout_s: float = spec(10.0, lo=0.1, hi=300.0, doc="blocking waits for the fingers to stop")
    ack_timeout_s: float = spec(1.0, lo=0.01, hi=10.0, doc="a command must show in the status (its echo) by then")
    poll_s: float = spec(0.01, lo=0.001, hi=1.0,
                         doc="status polls of blocking waits (the 3F updates at 100 Hz over TCP, 200 Hz over RTU)")
    fault_retries: int = spec(3, lo=0, hi=20, doc="re-sends of the last command on a minor fault")
    fault_timeout_s: float = spec(3.0, lo=0.0, hi=60.0, doc="priority and minor faults are waited out this long")


@dataclass(frozen=True)
class RobotiqTcpConfig(RobotiqDriverOptions):
    """The Robotiq 3F over Modbus TCP (docs/hardware.md#modbus-links): FC16 at register 0, FC04 at register 0."""

    BACKEND: ClassVar[str] = "gws.hal.robotiq.device:build_tcp"
    type: str = "robotiq_tcp"
    host: str = spec("192.168.1.11", doc="the gripper's IP address (factory default 192.168.1.11)")
    port: int = spec(502, lo=1, hi=65535)
    unit: int = spec(TCP_MAP.default_id, lo=0, hi=255, doc="Modbus unit id (the 3F answers on 2)")


@dataclass(frozen=True)
class RobotiqRtuConfig(RobotiqDriverOptions):
    """The Robotiq 3F over Modbus RTU (docs/hardware.md#modbus-links): 8N1, FC16 at 0x03E8, FC03 at 0x07D0."""

    BACKEND: ClassVar[str] = "gws.hal.robotiq.device:build_rtu"
    type: str = "robotiq_rtu"
    port: str = spec("/dev/robotiq", doc="the RS-485 adapter's serial port")
    baudrate: int = spec(115200, lo=1200, hi=1_000_000, doc="the 3F talks at 115200")
    slave: int = spec(RTU_MAP.default_id, lo=1, hi=247, doc="Modbus slave id (the 3F answers on 9)")
