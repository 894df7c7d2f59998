"""The one module of the OptoForce driver that touches pyserial: a DAQ's USB CDC serial port.

:class:`SerialLink` opens the port exclusively (no second reader can steal bytes), never blocks on a read
(:meth:`read_available` returns what is there; :meth:`wait_readable` waits with a timeout), and turns
pyserial's and the OS's errors into :class:`~gws.hal.errors.DeviceConnectionError` naming the port, with a
hint for the usual causes (no such device, no permission).
"""

from __future__ import annotations

import errno
import select

import serial

from gws.hal.errors import DeviceConnectionError

DAQ_BAUDRATE = 1_000_000
"""What the DAQ's datasheet gives; a CDC port probably ignores it (docs/hardware.md#port-and-baud-rate)."""

_HINTS = {
    errno.ENOENT: "no such device: is the DAQ plugged in (see the udev rule in the README, 'Hardware set-up')?",
    errno.EACCES: ("permission denied: install the udev rule of the README ('Hardware set-up') or add the user "
                   "to 'dialout'"),
    errno.EBUSY: "the port is busy: another program has it open",
}


class SerialLink:
    """One serial port; ``device`` names the HAL device in errors."""

    def __init__(self, port: str, baudrate: int = DAQ_BAUDRATE, *, write_timeout: float = 0.5,
                 device: str = "sensors") -> None:
        self.port = port
        self.baudrate = baudrate
        self.write_timeout = write_timeout
        self.device = device
        self._serial: serial.Serial | None = None

    def _error(self, what: str, e: BaseException) -> DeviceConnectionError:
        code = getattr(e, "errno", None)
        hint = _HINTS.get(code) if code is not None else None
        return DeviceConnectionError(f"{self.port}: {what}: {hint or e}", device=self.device)

    @property
    def is_open(self) -> bool:
        return self._serial is not None

    def open(self) -> None:
        if self._serial is not None:
            return
        try:
            self._serial = serial.Serial(self.port, self.baudrate, timeout=0, write_timeout=self.write_timeout,
                                         exclusive=True)
        except (serial.SerialException, OSError, ValueError) as e:
            raise self._error("cannot open", e) from e

    def close(self) -> None:
        port, self._serial = self._serial, None
        if port is not None:
            try:
                port.close()
            except (serial.SerialException, OSError):
                pass  # the device is already gone

    def _port(self) -> serial.Serial:
        if self._serial is None:
            raise DeviceConnectionError(f"{self.port}: the port is closed", device=self.device)
        return self._serial

    def reset_input(self) -> None:
        """Discards what the DAQ sent before now."""
        try:
            self._port().reset_input_buffer()
        except (serial.SerialException, OSError) as e:
            raise self._error("cannot flush the input", e) from e

    def wait_readable(self, timeout: float) -> bool:
        """True when bytes (or a hang-up, which the next read reports) are waiting; False after ``timeout``."""
        port = self._port()
        try:
            ready, _, _ = select.select([port.fileno()], [], [], max(timeout, 0.0))
        except (OSError, ValueError) as e:
            raise self._error("the port failed", e) from e
        return bool(ready)

    def read_available(self, limit: int = 1 << 16) -> bytes:
        """Whatever has arrived, without waiting (b"" when nothing has)."""
        port = self._port()
        try:
            waiting = port.in_waiting
            return port.read(min(max(waiting, 1), limit))  # timeout=0: returns at once
        except (serial.SerialException, OSError) as e:
            raise self._error("disconnected", e) from e

    def write(self, data: bytes) -> None:
        port = self._port()
        try:
            port.write(data)
            port.flush()
        except (serial.SerialException, OSError) as e:
            raise self._error("cannot write", e) from e
