"""The one module of the Robotiq driver that touches pymodbus (pinned to 3.16, docs/hardware.md#pymodbus).

:class:`ModbusTransport` writes the command registers (FC16) and reads the 8 status registers (FC04 over
TCP, FC03 over RTU) of one gripper, with an explicit ``device_id`` on every request. pymodbus reports
problems through two channels, a raised :class:`~pymodbus.exceptions.ModbusException` and a reply whose
``isError()`` is true; both, and the ``OSError`` of a socket or serial port, become
:class:`~gws.hal.errors.DeviceConnectionError` here, chained with ``from``, with a message that names the
link (host and port, or serial port, and the id).

A request is tried ``retries + 1`` times, each waiting ``timeout`` seconds, so a dead link is reported
within ``(retries + 1) * timeout`` seconds.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Sequence
from typing import Any

from pymodbus import FramerType, ModbusException
from pymodbus.client import ModbusSerialClient, ModbusTcpClient

from gws.hal.errors import DeviceConnectionError
from gws.hal.robotiq.codec import FRAME_REGISTERS, RTU_MAP, TCP_MAP, RegisterMap, from_registers
from gws.hal.robotiq.options import RobotiqRtuConfig, RobotiqTcpConfig

_PYMODBUS_LOG = logging.getLogger("pymodbus.logging")
_PYMODBUS_LOG.addHandler(logging.NullHandler())
"""pymodbus logs every failed request itself; without a handler of its own Python would print those records
on stderr (the "last resort" handler) next to the error this module raises. They still reach any handler
the application configures."""


class _LastError(logging.Handler):
    """Keeps the last warning/error pymodbus logged from this thread (its only report of why a connect failed)."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.thread = threading.get_ident()
        self.message = ""

    def emit(self, record: logging.LogRecord) -> None:
        if record.thread == self.thread:
            self.message = record.getMessage().strip().splitlines()[0]


class ModbusTransport:
    """Command and status registers of one gripper over one pymodbus sync client.

    ``make_client`` builds the client (so that a closed transport can be connected again); ``where`` is
    the human-readable link, e.g. ``Modbus TCP 192.168.1.11:502 unit 2``; ``device`` names the device in
    errors."""

    def __init__(self, make_client: Callable[[], Any], registers: RegisterMap, device_id: int, where: str,
                 device: str = "gripper") -> None:
        self._make_client = make_client
        self._client: Any = None
        self._wanted = False
        """True between connect() and close(): a request after a dropped link first reconnects."""
        self.registers = registers
        self.device_id = device_id
        self.where = where
        self.device = device
        self._read: Any = None
        """The client's status read (FC04 or FC03 by the register map), bound once per connection."""

    @property
    def connected(self) -> bool:
        return self._client is not None

    def _error(self, message: str) -> DeviceConnectionError:
        return DeviceConnectionError(f"{self.where}: {message}", device=self.device)

    def connect(self) -> None:
        """Opens the socket or serial port; raises :class:`DeviceConnectionError` with pymodbus' reason."""
        self._wanted = True
        if self._client is not None:
            return
        client = self._make_client()
        catcher = _LastError()
        _PYMODBUS_LOG.addHandler(catcher)
        try:
            ok = client.connect()
        except (ModbusException, OSError) as e:
            raise self._error(f"cannot connect ({e})") from e
        finally:
            _PYMODBUS_LOG.removeHandler(catcher)
        if not ok:
            client.close()
            reason = catcher.message.rpartition(" failed: ")[2] or "no reply"
            raise self._error(f"cannot connect: {reason}")
        self._client = client
        self._read = client.read_input_registers if self.registers.status_function == 4 else \
            client.read_holding_registers

    def close(self) -> None:
        self._wanted = False
        self._drop()

    def _drop(self) -> None:
        if self._client is not None:
            client, self._client, self._read = self._client, None, None
            try:
                client.close()
            except (ModbusException, OSError):
                pass  # closing a link that already dropped

    def _require(self) -> Any:
        if self._client is None:
            if not self._wanted:
                raise self._error("the link is closed")
            self.connect()  # the link dropped on an earlier request: one new attempt, which raises if it fails
        return self._client

    def _failure(self, reply: Any) -> str:
        """Why ``reply`` is not a success; "" when it is."""
        if reply is None:
            return "no reply"
        if reply.isError():
            code = getattr(reply, "exception_code", None)
            return (f"the device answered with Modbus exception {code} "
                    f"(check the id {self.device_id} and the register map)")
        return ""

    # The request descriptions below are for error messages only: built when a request fails, not per request.
    def _write_what(self, count: int) -> str:
        return f"writing {count} command registers at 0x{self.registers.command_address:04X}"

    def _read_what(self) -> str:
        return (f"reading the status registers at 0x{self.registers.status_address:04X} "
                f"(FC{self.registers.status_function:02d})")

    def write_command(self, registers: Sequence[int]) -> None:
        """FC16 of ``registers`` at the command address."""
        client = self._require()
        try:
            reply = client.write_registers(self.registers.command_address, list(registers),
                                           device_id=self.device_id)
        except (ModbusException, OSError) as e:
            self._drop()
            raise self._error(f"{self._write_what(len(registers))}: {e}") from e
        bad = self._failure(reply)
        if bad:
            raise self._error(f"{self._write_what(len(registers))}: {bad}")

    def read_status(self) -> bytes:
        """The 16 status bytes (8 registers from the status address)."""
        self._require()  # (re)connects, which binds self._read
        try:
            reply = self._read(self.registers.status_address, count=FRAME_REGISTERS, device_id=self.device_id)
        except (ModbusException, OSError) as e:
            self._drop()
            raise self._error(f"{self._read_what()}: {e}") from e
        bad = self._failure(reply)
        if bad:
            raise self._error(f"{self._read_what()}: {bad}")
        regs = reply.registers
        if len(regs) != FRAME_REGISTERS:
            raise self._error(f"{self._read_what()}: got {len(regs)} registers, expected {FRAME_REGISTERS}")
        return from_registers(regs)


_TCP, _RTU = RobotiqTcpConfig(), RobotiqRtuConfig()
"""The sources of the link functions' defaults (the config's options: each default written once)."""


def tcp_transport(host: str, port: int = _TCP.port, unit: int = _TCP.unit, *, timeout: float = _TCP.timeout_s,
                  retries: int = _TCP.retries, device: str = "gripper") -> ModbusTransport:
    """Modbus TCP (socket framing) to ``host:port``, unit ``unit`` (the 3F answers on 2)."""

    def make() -> ModbusTcpClient:
        return ModbusTcpClient(host, port=port, framer=FramerType.SOCKET, timeout=timeout, retries=retries)

    return ModbusTransport(make, TCP_MAP, unit, f"Modbus TCP {host}:{port} unit {unit}", device)


def rtu_transport(port: str, baudrate: int = _RTU.baudrate, slave: int = _RTU.slave, *,
                  timeout: float = _RTU.timeout_s, retries: int = _RTU.retries, device: str = "gripper",
                  ) -> ModbusTransport:
    """Modbus RTU over the serial port ``port`` at ``baudrate``, 8N1 (the 3F: 115200 bd, slave 9)."""

    def make() -> ModbusSerialClient:
        return ModbusSerialClient(port, framer=FramerType.RTU, baudrate=baudrate, bytesize=8, parity="N",
                                  stopbits=1, timeout=timeout, retries=retries)

    return ModbusTransport(make, RTU_MAP, slave, f"Modbus RTU {port} @{baudrate} slave {slave}", device)
