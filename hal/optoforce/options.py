"""The configuration of the OptoForce sensors: the options of ``sensors: {type: optoforce}`` (beside their builder
in :mod:`gws.hal.optoforce.device`) and :class:`SensorSettings`, the driver's typed view of the keys it uses.

Every default is written once, in :class:`OptoForceConfig`; :class:`SensorSettings` takes its defaults from
there. Two of them are our choices rather than the hardware's (docs/hardware.md#configuration-frame):

- ``speed`` 10 (100 samples/s). The DAQ starts at 1 (1000/s), but it forgets its configuration at power-off
  and the driver sends speed and filter at every ``connect()``, so its own default never applies; 100/s is
  what the other drivers use and what the behaviour tree is tuned for. ``filter`` 4 (15 Hz) is the DAQ's.
- ``sensitivity`` has no usable default: the options' zeros mean "not given", which :func:`check_settings`
  refuses, naming the sensitivity report. The published counts/N differ from 3 to 400 by sensor and axis
  (docs/hardware.md#counts-to-newtons), so any number would be wrong newtons without a word. The driver's
  settings once defaulted to 400 counts/N (the OMD-10-SE-10N, which the DAQ emulator reports by default); a
  config never got it (the options' zeros always came first), and the emulated types state it themselves
  (``sim_optoforce``'s option, the emulator's default), so :class:`SensorSettings` now requires it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from gws.config import spec
from gws.hal.optoforce.frames import SPEEDS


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


_DEFAULTS = OptoForceConfig()
"""The source of :class:`SensorSettings`' defaults."""


@dataclass(frozen=True, kw_only=True)
class SensorSettings:
    """The ``sensors:`` keys that the driver uses (of the ``optoforce`` and ``sim_optoforce`` types), typed;
    the defaults are :class:`OptoForceConfig`'s, and ``sensitivity`` must be given (module docstring)."""

    speed: int = _DEFAULTS.speed
    filter: int = _DEFAULTS.filter
    sensitivity: tuple[tuple[float, float, float], ...]
    channels: tuple[int, int, int] = tuple(_DEFAULTS.channels)  # type: ignore[assignment]
    zero_on_connect: bool = _DEFAULTS.zero_on_connect
    read_timeout_s: float = _DEFAULTS.read_timeout_s
    dead_timeout_s: float = _DEFAULTS.dead_timeout_s
    config_timeout_s: float = _DEFAULTS.config_timeout_s
    overload_timeout_s: float = _DEFAULTS.overload_timeout_s

    @classmethod
    def from_options(cls, options: Any) -> SensorSettings:
        """From a ``sensors:`` section that has these keys (:class:`OptoForceConfig`, or ``sim_optoforce``'s)."""
        sens = tuple(tuple(float(v) for v in row) for row in options.sensitivity)
        return cls(speed=int(options.speed), filter=int(options.filter), sensitivity=sens,  # type: ignore[arg-type]
                   channels=tuple(int(c) for c in options.channels),  # type: ignore[arg-type]
                   zero_on_connect=bool(options.zero_on_connect), read_timeout_s=float(options.read_timeout_s),
                   dead_timeout_s=float(options.dead_timeout_s), config_timeout_s=float(options.config_timeout_s),
                   overload_timeout_s=float(options.overload_timeout_s))

    def problems(self) -> list[tuple[str, Any, str]]:
        """(key, value, expected) for each setting the schema's ranges cannot express."""
        out: list[tuple[str, Any, str]] = []
        if self.speed not in SPEEDS:
            out.append(("speed", self.speed, f"one of {', '.join(map(str, SPEEDS))} (1000/333/100/30/10 Hz)"))
        for i, row in enumerate(self.sensitivity):
            for j, v in enumerate(row):
                if abs(v) < 1e-6:
                    out.append((f"sensitivity[{i}][{j}]", v,
                                "the sensor's counts per newton from its sensitivity report (not 0)"))
        if len(set(self.channels)) != 3:
            out.append(("channels", list(self.channels), "three different channels 1-4"))
        return out


def check_settings(ports: list[str], settings: SensorSettings, source: str) -> None:
    """Raises ``ValueError`` (worded as the config's errors) for what the schema cannot check: the number of
    ports, the speed codes, a zero sensitivity."""
    where = f"{source}: " if source else ""
    if len(ports) not in (1, 3):
        raise ValueError(f"{where}sensors.ports = {ports!r} has the wrong length: expected 3 ports "
                         f"(single-channel DAQs for fingers A, B, C) or 1 port (a 4-channel DAQ)")
    for key, value, expected in settings.problems():
        raise ValueError(f"{where}sensors.{key} = {value!r} is not allowed: expected {expected}")
