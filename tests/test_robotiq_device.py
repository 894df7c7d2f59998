"""The Robotiq 3F driver on real links: the manual's frames on a loopback TCP socket and on a pty, then the
driver against the emulator (pymodbus server) over TCP and RTU: activation, grasp, faults, a link that
drops mid-motion."""

from __future__ import annotations

import dataclasses
import inspect
import os
import select
import socket
import threading
import time
import tty

import pytest

from gws.hal.builders import WallClock
from gws.hal.emulators.robotiq_model import Kinematic3F, KinematicSettings
from gws.hal.emulators.robotiq_server import RobotiqServer
from gws.hal.errors import DeviceConnectionError, DeviceFault, DeviceTimeout, NotActivated
from gws.hal.robotiq.codec import RTU_MAP, TCP_MAP, AxisCommand, Command, Status
from gws.hal.robotiq.device import DriverSettings, Robotiq3F
from gws.hal.robotiq.options import RobotiqDriverOptions, RobotiqRtuConfig, RobotiqTcpConfig
from gws.hal.robotiq.transport import rtu_transport, tcp_transport
from gws.hal.types import GripperMode, InitStatus, MotionStatus

ZERO_STATUS = "04 10" + " 00" * 16


def hexbytes(text: str) -> bytes:
    return bytes.fromhex(text.replace(" ", ""))


# --- the manual's frames on the wire -------------------------------------------------------------------------
class ScriptedTcpGripper:
    """A raw socket server that checks each Modbus TCP request (all but the transaction id) against a script
    and answers with the scripted PDU."""

    def __init__(self, script: list[tuple[str, str]]) -> None:
        self.script = list(script)
        self.seen: list[bytes] = []
        self.error = ""
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        conn, _ = self.sock.accept()
        with conn:
            conn.settimeout(2.0)
            for expected, reply in self.script:
                head = conn.recv(7, socket.MSG_WAITALL)
                body = conn.recv(int.from_bytes(head[4:6], "big") - 1, socket.MSG_WAITALL)
                request = head + body
                self.seen.append(request)
                if request[2:] != hexbytes(expected):
                    self.error = f"request {request.hex(' ')} != expected (tid) {expected}"
                    return
                pdu = hexbytes(reply)
                conn.sendall(request[:2] + b"\x00\x00" + (len(pdu) + 1).to_bytes(2, "big") + request[6:7] + pdu)

    def close(self) -> None:
        self.sock.close()
        self.thread.join(2.0)


def test_activation_and_grip_frames_are_the_manuals_on_modbus_tcp() -> None:
    read8 = "00 00 00 06 02 04 00 00 00 08"
    script = [
        (read8, ZERO_STATUS),  # connect: one status read
        (read8, ZERO_STATUS),  # activate: not active, no fault, so no reset first
        ("00 00 00 0D 02 10 00 00 00 03 06 01 00 00 00 00 00", "10 00 00 00 03"),  # [M18 p.55] step 1
        (read8, "04 10 11 00" + " 00" * 14),  # activating (gIMC = 1)
        (read8, "04 10 31 00" + " 00" * 14),  # activation complete (0x31)
        ("00 00 00 0D 02 10 00 00 00 03 06 09 00 00 FF FF FF", "10 00 00 00 03"),  # step 3: close
        (read8, "04 10 B9 EA 00 FF BC 00 00 C1 00 00 BD 00 00 89 00 00"),  # grip done [M14 p.84]
        ("00 00 00 0D 02 10 00 00 00 03 06 09 00 00 00 FF FF", "10 00 00 00 03"),  # step 5: open
    ]
    fake = ScriptedTcpGripper(script)
    g = Robotiq3F(tcp_transport("127.0.0.1", fake.port, 2, timeout=1.0), WallClock(), DriverSettings(poll_s=0.001))
    try:
        g.connect()
        g.activate()
        g.go_to(255, speed=255, force=255)
        st = g.status()
        assert st.contacts == (True, True, True) and st.positions == (188, 193, 189)
        assert st.motion is MotionStatus.ALL_STOPPED_EARLY and not st.moving
        g.go_to(0, speed=255, force=255)
    finally:
        g.transport.close()
        fake.close()
    assert fake.error == "" and len(fake.seen) == len(script)


class PtySniffer:
    """The gripper's end of a pty: answers each RTU request with the next scripted reply, records requests."""

    def __init__(self, replies: list[str]) -> None:
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self._slave = slave
        self.path = os.ttyname(slave)
        self.replies = [hexbytes(r) for r in replies]
        self.requests: list[bytes] = []
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        for reply in self.replies:
            data = b""
            while True:  # an RTU request ends with a silence
                ready, _, _ = select.select([self.master], [], [], 0.05 if data else 2.0)
                if not ready:
                    break
                data += os.read(self.master, 256)
            if not data:
                return
            self.requests.append(data)
            os.write(self.master, reply)

    def close(self) -> None:
        self.thread.join(3.0)
        os.close(self.master)
        os.close(self._slave)


def test_close_frame_and_status_replies_are_the_manuals_on_modbus_rtu() -> None:
    sniffer = PtySniffer(["09 10 03 E8 00 03 01 30",  # [M14 p.68]
                          "09 03 10 B9 EA 00 FF BC 00 00 C1 00 00 BD 00 00 89 00 00 4E 17",  # [M14 p.71]
                          "09 03 10 F9 FF 00 00 07 00 00 06 00 00 06 00 00 89 00 00 34 8D"])  # [M14 p.74]
    tr = rtu_transport(sniffer.path, 115200, 9, timeout=1.0)
    try:
        tr.connect()
        tr.write_command(Command(activate=True, go=True, a=AxisCommand(255, 255, 255)).registers())
        grip = Status.decode(tr.read_status())
        done = Status.decode(tr.read_status())
    finally:
        tr.close()
        sniffer.close()
    assert sniffer.requests[0] == hexbytes("09 10 03 E8 00 03 06 09 00 00 FF FF FF 42 29")  # CRC and all
    assert sniffer.requests[1][:6] == hexbytes("09 03 07 D0 00 08")  # FC03 of 8 registers at 0x07D0
    assert grip.to_gripper_status().contacts == (True, True, True) and grip.a.position == 188
    assert done.motion is MotionStatus.AT_REQUEST and done.to_gripper_status().positions == (7, 6, 6)


# --- the driver against the emulator --------------------------------------------------------------------------
FAST = KinematicSettings(activation_s=0.05, mode_change_s=0.05, close_s=0.1, slow_close_s=0.4)
SETTINGS = DriverSettings(activation_timeout_s=2.0, mode_change_timeout_s=1.0, motion_timeout_s=2.0,
                          ack_timeout_s=0.3, poll_s=0.005, fault_retries=3, fault_timeout_s=0.3)


@pytest.fixture(params=["tcp", "rtu"])
def emulated(request):
    model = Kinematic3F(KinematicSettings(**vars(FAST)))
    server = RobotiqServer(model, link=request.param).start()
    if request.param == "tcp":
        tr = tcp_transport(server.host, server.port, timeout=0.2, retries=1)
    else:
        tr = rtu_transport(server.serial_port, timeout=0.2, retries=1)
    g = Robotiq3F(tr, WallClock(), SETTINGS)
    yield g, model, server
    tr.close()
    server.stop()


@pytest.fixture
def tcp_emulated():
    model = Kinematic3F(KinematicSettings(**vars(FAST)))
    server = RobotiqServer(model).start()
    g = Robotiq3F(tcp_transport(server.host, server.port, timeout=0.2, retries=1), WallClock(), SETTINGS)
    yield g, model, server
    g.transport.close()
    server.stop()


def poll(g: Robotiq3F, seconds: float) -> None:
    """Reads the status every 10 ms for ``seconds`` (what a ticking tree does)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        g.status()
        time.sleep(0.01)


def test_activation_mode_change_and_grasp_with_contacts(emulated) -> None:
    g, model, server = emulated
    model.settings.obstacles = [120, None, 200]
    g.connect()
    with pytest.raises(NotActivated):
        g.go_to(255)
    assert not g.status().activated
    g.activate()
    st = g.status()
    assert st.ready and st.init is InitStatus.READY and st.fault == 0
    g.set_mode(GripperMode.PINCH)
    assert not g.status().ready  # the command is not reflected yet, or the mode change runs
    assert g.wait_ready().mode is GripperMode.PINCH
    g.go_to(255, speed=255, force=100)
    assert g.status().moving  # right after the command: never the previous motion's end
    st = g.wait_motion()
    assert st.positions == (120, 255, 200) and st.contacts == (True, False, True)
    assert st.motion is MotionStatus.SOME_STOPPED_EARLY and g.contacts() == (True, False, True)
    g.go_to(0)
    assert g.wait_motion().positions == (0, 0, 0)
    g.disconnect()
    assert not model.activated  # deactivate resets the gripper


def test_a_go_to_sent_during_a_mode_change_is_delayed_not_lost(tcp_emulated) -> None:
    g, model, _ = tcp_emulated
    model.settings.mode_change_s = 0.15
    g.connect()
    g.activate()
    g.set_mode(GripperMode.WIDE)
    g.go_to(200)
    time.sleep(0.05)
    assert g.read_raw().fault == 0x06  # priority fault: action delayed by the mode change
    st = g.wait_motion()
    assert st.mode is GripperMode.WIDE and st.positions == (200, 200, 200) and st.fault == 0


def test_a_repeated_go_to_restarts_a_finger_stopped_on_contact(tcp_emulated) -> None:
    g, model, _ = tcp_emulated
    model.settings.obstacles = [100, 100, 100]
    g.connect()
    g.activate()
    g.go_to(255)
    st = g.wait_motion()
    assert st.positions == (100, 100, 100) and st.contacts == (True, True, True)
    model.settings.obstacles = [None, None, None]  # the object is gone: a stopped finger stays stopped ...
    time.sleep(0.05)
    st = g.status()
    assert st.positions == (100, 100, 100) and st.contacts == (True, True, True)
    writes = model.writes
    g.go_to(255)  # ... until the identical request again: rGTO is cleared and set again
    assert model.writes == writes + 2
    st = g.wait_motion()
    assert st.positions == (255, 255, 255) and st.contacts == (False, False, False)
    assert st.motion is MotionStatus.AT_REQUEST


def test_force_is_capped_by_the_safety_limit(tcp_emulated) -> None:
    g, model, _ = tcp_emulated
    g.settings = DriverSettings(**{**vars(SETTINGS), "max_force": 120})
    g.connect()
    g.activate()
    g.go_to(255, speed=300, force=255)
    assert Command.decode(bytes(model.command_registers(0, 8)[0].to_bytes(2, "big")) + bytes(
        b for r in model.command_registers(1, 2) for b in r.to_bytes(2, "big"))).a == AxisCommand(255, 255, 120)


def test_activation_timeout_names_the_link_and_the_status(tcp_emulated) -> None:
    g, model, server = tcp_emulated
    model.settings.activation_s = 5.0
    g.settings = DriverSettings(**{**vars(SETTINGS), "activation_timeout_s": 0.1})
    g.connect()
    with pytest.raises(DeviceTimeout, match=r"127\.0\.0\.1:\d+ unit 2: activation did not complete within 0\.1 s.*"
                                            r"gIMC=ACTIVATING"):
        g.activate()
    assert not g.is_active


def test_activation_fault_needs_a_reset_and_a_new_activation_clears_it(tcp_emulated) -> None:
    g, model, _ = tcp_emulated
    model.fail_next_activation = True
    g.connect()
    with pytest.raises(DeviceFault) as info:
        g.activate()
    assert info.value.code == 0x0D and info.value.reset_required and "reset required" in str(info.value)
    g.activate()  # resets first (clearing the major fault), then activates
    assert g.status().ready and g.status().fault == 0


def test_major_fault_raises_until_reset(tcp_emulated) -> None:
    g, model, _ = tcp_emulated
    g.connect()
    g.activate()
    model.inject_fault(0x0E)
    with pytest.raises(DeviceFault, match="0x0E") as info:
        g.status()
    assert info.value.reset_required
    with pytest.raises(DeviceFault):
        g.wait_motion()
    g.reset()
    assert g.status().ready and g.status().fault == 0


def test_priority_faults_are_waited_out_and_persisting_ones_raise(tcp_emulated) -> None:
    g, model, _ = tcp_emulated
    g.connect()
    g.activate()
    model.inject_fault(0x05, duration_s=0.15)
    g.go_to(255)
    assert g.wait_motion().positions == (255, 255, 255)  # no raise while the fault is reported
    time.sleep(0.15)
    assert g.status().fault == 0
    model.inject_fault(0x07, duration_s=10.0)
    with pytest.raises(DeviceFault, match=r"0x07 \(priority.*persisted") as info:
        poll(g, 2.0)
    assert not info.value.reset_required


def test_minor_faults_are_retried_and_then_raise(tcp_emulated) -> None:
    g, model, _ = tcp_emulated
    g.connect()
    g.activate()
    g.go_to(100)
    g.wait_motion()
    writes = model.writes
    model.inject_fault(0x09, duration_s=0.2)
    poll(g, 0.3)
    assert model.writes > writes  # the last command was re-sent
    assert g.status().fault == 0
    model.inject_fault(0x09, duration_s=10.0)
    with pytest.raises(DeviceFault, match=r"0x09 \(minor.*3 retries"):
        poll(g, 2.0)


def test_a_command_the_gripper_never_echoes_times_out(tcp_emulated) -> None:
    g, model, _ = tcp_emulated
    g.connect()
    g.activate()
    model.on_write = lambda: model.take_commands() and None  # hears nothing any more
    g.go_to(255)
    with pytest.raises(DeviceTimeout, match=r"go_to\(255.*not reflected in the status within 0\.30 s"):
        g.wait_motion(2.0)


def test_link_drop_mid_motion_is_a_clear_error_within_the_deadline(emulated) -> None:
    g, model, server = emulated
    model.settings.close_s = model.settings.slow_close_s = 5.0
    g.connect()
    g.activate()
    g.go_to(255)
    assert g.status().moving
    server.stop()
    t0 = time.monotonic()
    with pytest.raises(DeviceConnectionError) as info:
        g.wait_motion(5.0)
    elapsed = time.monotonic() - t0
    assert elapsed < 2 * 0.2 + 0.3  # (retries + 1) x timeout, plus a reconnect attempt
    assert g.where in str(info.value)


def test_a_wrong_unit_id_and_a_refused_connection_are_named(tcp_emulated) -> None:
    g, model, server = tcp_emulated
    wrong = Robotiq3F(tcp_transport(server.host, server.port, unit=5, timeout=0.2, retries=0), WallClock(), SETTINGS)
    with pytest.raises(DeviceConnectionError, match=r"unit 5: reading the status.*Modbus exception"):
        wrong.connect()
    port = server.port
    server.stop()
    refused = Robotiq3F(tcp_transport("127.0.0.1", port, timeout=0.2), WallClock(), SETTINGS)
    with pytest.raises(DeviceConnectionError, match=rf"127\.0\.0\.1:{port} unit 2: cannot connect: .*refused"):
        refused.connect()


def test_the_driver_and_link_defaults_are_the_options() -> None:
    """Each default exists once (hal/robotiq/options.py): the driver's settings and the link functions take the
    options', and the ids the 3F answers on are the register maps'."""
    options = RobotiqDriverOptions()
    for f in dataclasses.fields(DriverSettings):
        if f.name != "max_force":  # the safety section's cap, not a gripper key
            assert f.default == getattr(options, f.name), f.name
    assert DriverSettings.from_options(options) == DriverSettings()
    for link, config in ((tcp_transport, RobotiqTcpConfig()), (rtu_transport, RobotiqRtuConfig())):
        for name, p in inspect.signature(link).parameters.items():
            if p.default is not inspect.Parameter.empty and name != "device":
                key = "timeout_s" if name == "timeout" else name
                assert p.default == getattr(config, key), (link.__name__, name)
    assert RobotiqTcpConfig().unit == TCP_MAP.default_id and RobotiqRtuConfig().slave == RTU_MAP.default_id
