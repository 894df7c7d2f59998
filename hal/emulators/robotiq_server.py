"""A Robotiq 3F emulator as a pymodbus 3.16 server: Modbus TCP on a socket, or Modbus RTU on a pty.

:class:`RobotiqServer` serves a :class:`~gws.hal.emulators.robotiq_model.GripperRegisters` with the 3F's
register map (docs/hardware.md#modbus-links): over TCP the command at holding register 0 (FC16) and the status at input
register 0 (FC04), unit 2; over RTU the command at 0x03E8 and the status at 0x07D0 (FC03), slave 9,
115200 bd 8N1, on a pty pair so that the driver opens a real serial device. The server runs its asyncio
loop in a thread of its own and never touches anything but the register file (whose lock makes it safe).

Standalone, with the kinematic gripper (no simulator)::

    python -m gws.hal.emulators.robotiq_server --port 5020            # Modbus TCP on 127.0.0.1:5020
    python -m gws.hal.emulators.robotiq_server --rtu --link /tmp/gws-3f   # Modbus RTU on a pty
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import sys
import threading
from typing import Any

from pymodbus.constants import ExcCodes
from pymodbus.server import ModbusSerialServer, ModbusTcpServer
from pymodbus.simulator import SimData, SimDevice
from pymodbus.simulator.simutils import DataType

from gws.hal.emulators import serve_until_stopped
from gws.hal.emulators.pty import NullModem
from gws.hal.emulators.robotiq_model import GripperRegisters, Kinematic3F, KinematicSettings
from gws.hal.robotiq.codec import FRAME_REGISTERS, RTU_MAP, TCP_MAP, RegisterMap

logging.getLogger("pymodbus.logging").addHandler(logging.NullHandler())

RTU_BAUDRATE = 115200
START_TIMEOUT_S = 5.0


class RobotiqServer:
    """Serves ``registers`` over Modbus ``link`` = ``"tcp"`` (on ``host:port``; port 0 picks a free one) or
    ``"rtu"`` (on a pty; :attr:`serial_port` is what the driver opens, ``link_path`` an optional stable
    symlink to it). Use as a context manager, or :meth:`start` / :meth:`stop`."""

    def __init__(self, registers: GripperRegisters, *, link: str = "tcp", host: str = "127.0.0.1", port: int = 0,
                 device_id: int | None = None, link_path: str | None = None) -> None:
        if link not in ("tcp", "rtu"):
            raise ValueError(f"link = {link!r}: expected 'tcp' or 'rtu'")
        self.registers = registers
        self.link = link
        self.map: RegisterMap = TCP_MAP if link == "tcp" else RTU_MAP
        self.device_id = self.map.default_id if device_id is None else device_id
        self.host = host
        self.port = port
        self.link_path = link_path
        self.serial_port = ""
        self._modem: NullModem | None = None
        self._server: Any = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self.silent = False
        """True: requests get no answer (a hung device or link: the driver's requests time out); any thread."""

    # --- the datastore hook ------------------------------------------------------------------------------
    async def _action(self, function_code: int, start: int, address: int, count: int, registers: list[int],
                      values: list[int] | list[bool] | None) -> ExcCodes | None:
        """pymodbus' SimDevice action: writes go to the command, reads come from the status (filled in place)."""
        while self.silent:  # held until silent is cleared (stop() clears it); the client times out meanwhile
            await asyncio.sleep(0.02)
        m = self.map
        cmd_lo, st_lo = m.command_address, m.status_address
        in_cmd = cmd_lo <= address and address + count <= cmd_lo + FRAME_REGISTERS
        in_status = st_lo <= address and address + count <= st_lo + FRAME_REGISTERS
        if values is not None:
            if function_code in (6, 16, 23) and in_cmd:
                self.registers.write(address - cmd_lo, [int(v) for v in values])
                return None
            return ExcCodes.ILLEGAL_ADDRESS
        if function_code == m.status_function and in_status:
            data = self.registers.read(address - st_lo, count)
        elif function_code == 3 and in_cmd:
            data = self.registers.command_registers(address - cmd_lo, count)
        else:
            return ExcCodes.ILLEGAL_ADDRESS
        registers[address - start:address - start + count] = data
        return None

    def _device(self) -> SimDevice:
        def block(address: int) -> SimData:
            return SimData(address, count=FRAME_REGISTERS, values=0, datatype=DataType.REGISTERS)

        bits = [SimData(0, count=16, values=False, datatype=DataType.BITS)]
        m = self.map
        if m.command_address == m.status_address:  # TCP: holding (command) and input (status) at the same address
            holding, inputs = [block(m.command_address)], [block(m.status_address)]
        else:
            holding, inputs = [block(m.command_address), block(m.status_address)], [block(0)]
        return SimDevice(self.device_id, simdata=(bits, list(bits), holding, inputs), action=self._action)

    # --- lifetime ----------------------------------------------------------------------------------------------
    @property
    def address(self) -> str:
        """Where a driver connects, in words."""
        if self.link == "tcp":
            return f"Modbus TCP {self.host}:{self.port} unit {self.device_id}"
        return f"Modbus RTU {self.serial_port} @{RTU_BAUDRATE} slave {self.device_id}"

    def start(self) -> RobotiqServer:
        if self._thread is not None:
            return self
        if self.link == "rtu":
            self._modem = NullModem(self.link_path)
            self.serial_port = self._modem.b.name
        self._thread = threading.Thread(target=self._run, name=f"robotiq-emulator-{self.link}", daemon=True)
        self._thread.start()
        if not self._ready.wait(START_TIMEOUT_S):
            self.stop()
            raise RuntimeError(f"the Robotiq emulator did not start within {START_TIMEOUT_S:.0f} s")
        if self._error is not None:
            err = self._error
            self.stop()
            raise RuntimeError(f"the Robotiq emulator cannot serve {self.address}: {err}") from err
        return self

    def _run(self) -> None:
        try:
            asyncio.run(self._serve())
        except BaseException as e:  # noqa: BLE001 - reported to start() in the main thread
            self._error = e
            self._ready.set()

    async def _serve(self) -> None:
        self._loop = asyncio.get_running_loop()
        if self.link == "tcp":
            server: Any = ModbusTcpServer(self._device(), address=(self.host, self.port))
        else:
            assert self._modem is not None
            server = ModbusSerialServer(self._device(), port=self._modem.a.path, baudrate=RTU_BAUDRATE, bytesize=8,
                                        parity="N", stopbits=1)
        await server.serve_forever(background=True)
        if self.link == "tcp":
            self.port = int(server.transport.sockets[0].getsockname()[1])
        self._server = server
        self._ready.set()
        await server.serving

    def stop(self) -> None:
        """Stops serving; connected drivers see the link drop."""
        self.silent = False
        loop, server = self._loop, self._server
        if loop is not None and server is not None and loop.is_running():
            with contextlib.suppress(RuntimeError, TimeoutError, asyncio.TimeoutError):
                asyncio.run_coroutine_threadsafe(server.shutdown(), loop).result(START_TIMEOUT_S)
        if self._thread is not None:
            self._thread.join(START_TIMEOUT_S)
        self._thread = self._server = self._loop = None
        self._ready.clear()
        if self._modem is not None:
            self._modem.close()
            self._modem = None

    def __enter__(self) -> RobotiqServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def parse_obstacle(text: str) -> tuple[int, int]:
    """``A=120`` -> (0, 120)."""
    finger, _, pos = text.partition("=")
    fingers = "ABC"
    if finger.upper() not in fingers or not pos.isdigit() or not 0 <= int(pos) <= 255:
        raise argparse.ArgumentTypeError(f"{text!r}: expected FINGER=POSITION, e.g. A=120 (finger A, B or C)")
    return fingers.index(finger.upper()), int(pos)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gws.hal.emulators.robotiq_server",
                                 description="A Robotiq 3-Finger gripper emulator (kinematic) over Modbus TCP or RTU.")
    ap.add_argument("--rtu", action="store_true", help="Modbus RTU on a pty instead of Modbus TCP")
    ap.add_argument("--host", default="127.0.0.1", help="TCP: address to listen on (default 127.0.0.1)")
    ap.add_argument("--port", type=int, default=5020, help="TCP: port (default 5020; 0 = a free one)")
    ap.add_argument("--link", help="RTU: also make this symlink to the pty (a stable port name)")
    ap.add_argument("--activation-s", type=float, default=0.5, help="activation time (default 0.5 s)")
    ap.add_argument("--close-s", type=float, default=0.6, help="full stroke at full speed (default 0.6 s)")
    ap.add_argument("--obstacle", type=parse_obstacle, action="append", default=[],
                    help="FINGER=POSITION: that finger stops there with contact when closing (repeatable)")
    args = ap.parse_args(argv)
    obstacles: list[int | None] = [None, None, None]
    for i, pos in args.obstacle:
        obstacles[i] = pos
    model = Kinematic3F(KinematicSettings(activation_s=args.activation_s, close_s=args.close_s, obstacles=obstacles))
    server = RobotiqServer(model, link="rtu" if args.rtu else "tcp", host=args.host, port=args.port,
                           link_path=args.link)
    try:
        server.start()
    except RuntimeError as e:
        print(f"robotiq emulator: {e}", file=sys.stderr)
        return 1
    print(f"robotiq 3F emulator: {server.address} (Ctrl-C stops)", flush=True)
    return serve_until_stopped(server.stop)


if __name__ == "__main__":
    sys.exit(main())
