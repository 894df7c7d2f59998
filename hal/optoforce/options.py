"""The options of the OptoForce sensors (``sensors: {type: optoforce}``), beside their builder in
:mod:`gws.hal.optoforce.device`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from gws.config import spec


@dataclass(frozen=True)
class OptoForceConfig:
    """OptoForce 3-axis sensors through OptoForce DAQs (USB CDC serial, docs/hardware.md#optoforce-sensors-and-daq)."""

    BACKEND: ClassVar[str] = "gws.hal.optoforce.device:build"
    type: str = "optoforce"
    ports: list[str] = spec(["/dev/optoforce_a", "/dev/optoforce_b", "/dev/optoforce_c"],
                            doc="3 single-channel DAQs (fingers A, B, C) or 1 four-channel DAQ")
    channels: list[int] = spec([1, 2, 3], length=3, lo=1, hi=4, doc="4-channel DAQ: the channels of fingers A, B, C")
    baudrate: int = spec(1_000_000, lo=9600, hi=12_000_000, doc="the datasheet's value (a USB CDC port ignores it)")
    sensitivity: list[list[float]] = spec([[0.0, 0.0, 0.0]] * 3, length=3, lo=-1e6, hi=1e6,
                                          doc="counts/N per finger A, B, C and axis Fx, Fy, Fz, from each sensor's "
                                              "sensitivity report (required; a negative value flips that axis)")
    speed: int = spec(10, lo=1, hi=100, doc="1, 3, 10, 33 or 100 = 1000, 333, 100, 30, 10 samples/s")
    filter: int = spec(4, lo=0, hi=6, doc="DAQ low-pass: 0 none, 1 500 Hz, 2 150, 3 50, 4 15, 5 5, 6 1.5 Hz")
    zero_on_connect: bool = spec(True, doc="zero the DAQs when connecting (tare() itself works on the host)")
    read_timeout_s: float = spec(0.05, lo=0.001, hi=5.0, doc="longest wait of the reader thread for bytes")
    dead_timeout_s: float = spec(0.5, lo=0.01, hi=60.0, doc="no frame from a DAQ for this long: a dead sensor")
    config_timeout_s: float = spec(1.0, lo=0.01, hi=60.0, doc="for the configuration reply and the first frame")
    overload_timeout_s: float = spec(1.0, lo=0.01, hi=60.0, doc="an overload that lasts this long is a fault")
