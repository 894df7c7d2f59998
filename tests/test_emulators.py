"""The emulators themselves: the 3F's register semantics (kinematic model and the Modbus server), the DAQ
emulator's protocol and quirks, the null modem, and the simulator behind both, through the real drivers."""

from __future__ import annotations

import os

import numpy as np
import pytest
from pymodbus.client import ModbusTcpClient

from gws.app.config import load_config
from gws.hal.emulators.__main__ import overlay
from gws.hal.emulators.optoforce_pty import DaqEmulator, PtyDaq
from gws.hal.emulators.pty import NullModem
from gws.hal.emulators.robotiq_model import Actions, Kinematic3F, KinematicSettings, interpret
from gws.hal.emulators.robotiq_server import RobotiqServer, parse_obstacle
from gws.hal.errors import DeviceFault
from gws.hal.optoforce.frames import (
    ZERO_CLEAR,
    ZERO_SET,
    ConfigReply,
    DaqConfig,
    Layout,
    SerialNumber,
    StreamParser,
    decode_status,
    serial_number_request,
)
from gws.hal.robotiq.codec import AxisCommand, Command, Status
from gws.hal.types import GripperMode, InitStatus, MotionStatus, ObjectStatus
from gws.hal.wait import wait_until
from gws.sim_backend.emulated_devices import RobotiqEmulation


class FakeTime:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def send(model: Kinematic3F, cmd: Command) -> Status:
    model.write(0, cmd.registers())
    return status(model)


def status(model: Kinematic3F) -> Status:
    from gws.hal.robotiq.codec import from_registers

    return Status.decode(from_registers(model.read(0, 8)))


ACT = Command(activate=True)
CLOSE = Command(activate=True, go=True, a=AxisCommand(255, 255, 200))


def test_interpret_follows_the_manual() -> None:
    assert interpret(ACT, Command(), GripperMode.BASIC) == Actions(reset=True)
    assert interpret(Command(), Command(go=True), GripperMode.BASIC).refused == 0x07
    assert interpret(Command(), ACT, GripperMode.BASIC) == Actions(activate=True)
    assert interpret(ACT, CLOSE, GripperMode.BASIC).go == (CLOSE.a,) * 3
    assert interpret(CLOSE, CLOSE, GripperMode.BASIC).go is None  # nothing new: a stopped axis stays stopped
    stronger = Command(activate=True, go=True, a=AxisCommand(255, 255, 250))
    assert interpret(CLOSE, stronger, GripperMode.BASIC).go is not None  # a higher force restarts it
    pinch = Command(activate=True, go=True, mode=GripperMode.PINCH, a=CLOSE.a)
    assert interpret(CLOSE, pinch, GripperMode.BASIC).mode is GripperMode.PINCH
    assert interpret(CLOSE, ACT, GripperMode.BASIC).stop
    assert interpret(ACT, Command(activate=True, auto_release=True), GripperMode.BASIC).auto_release


def test_kinematic_gripper_activation_motion_and_contacts() -> None:
    clock = FakeTime()
    model = Kinematic3F(KinematicSettings(activation_s=1.0, close_s=0.5, slow_close_s=2.5,
                                          obstacles=[100, None, None]), clock=clock)
    st = send(model, ACT)
    assert Status.decode(st.encode()).encode()[0] == 0x11  # activating, as in the manual
    clock.t += 1.0
    assert status(model).encode()[0] == 0x31  # activation complete
    st = send(model, CLOSE)
    assert st.go and st.motion is MotionStatus.MOVING and st.a.requested == 255
    clock.t += 0.25  # half a stroke at full speed
    assert 120 <= status(model).b.position <= 135
    clock.t += 0.5
    st = status(model)
    assert (st.a.position, st.b.position, st.c.position) == (100, 255, 255)
    assert st.a.detection is ObjectStatus.CONTACT_CLOSING and st.b.detection is ObjectStatus.AT_REQUEST
    assert st.motion is MotionStatus.SOME_STOPPED_EARLY and st.a.current > 0
    slow = Command(activate=True, go=True, a=AxisCommand(0, 0, 200))
    send(model, slow)
    clock.t += 0.5
    assert status(model).b.position > 150  # speed 0: a stroke takes 2.5 s


def test_kinematic_gripper_faults_on_command() -> None:
    clock = FakeTime()
    model = Kinematic3F(KinematicSettings(activation_s=1.0, mode_change_s=0.5), clock=clock)
    assert send(model, Command(go=True, a=AxisCommand(255, 255, 255))).fault == 0x07  # rGTO without rACT
    send(model, ACT)
    assert send(model, CLOSE).fault == 0x05  # delayed by the activation
    clock.t += 1.0
    st = status(model)
    assert st.fault == 0 and st.motion is MotionStatus.MOVING  # ... and then carried out
    pinch = Command(activate=True, go=True, mode=GripperMode.PINCH, a=AxisCommand(0, 255, 200))
    st = send(model, pinch)
    assert st.init is InitStatus.MODE_CHANGE and not st.go  # gGTO reads 0 during a mode change
    assert send(model, Command(activate=True, go=True, mode=GripperMode.PINCH, a=AxisCommand(50, 255, 200))).fault \
        == 0x06
    clock.t += 0.5
    assert status(model).mode is GripperMode.PINCH and status(model).s.position == 220
    st = send(model, Command(activate=True, auto_release=True))
    assert st.fault == 0x0B and st.init is InitStatus.RESET
    clock.t += 2.0
    assert status(model).fault == 0x0F
    assert send(model, CLOSE).fault == 0x0F  # a major fault ignores everything but a reset
    assert send(model, Command()).fault == 0
    model.inject_fault(0x0A, duration_s=0.2)
    assert status(model).fault == 0x0A
    clock.t += 0.3
    assert status(model).fault == 0


def test_the_server_refuses_writes_outside_the_command_registers() -> None:
    with RobotiqServer(Kinematic3F()) as server:
        client = ModbusTcpClient(server.host, port=server.port, timeout=0.5, retries=0)
        assert client.connect()
        assert client.write_registers(8, [1], device_id=2).isError()  # past the command
        assert not client.write_registers(0, [0x0100], device_id=2).isError()
        assert client.read_holding_registers(0, count=1, device_id=2).registers == [0x0100]  # command read back
        assert client.read_input_registers(0, count=1, device_id=2).registers[0] >> 8 == 0x11  # byte 0: activating
        client.close()


def test_parse_obstacle_and_the_config_overlay() -> None:
    assert parse_obstacle("b=120") == (1, 120)
    with pytest.raises(Exception, match="FINGER=POSITION"):
        parse_obstacle("D=3")
    server = RobotiqServer(Kinematic3F(), port=5020)
    daqs = [PtyDaq(DaqEmulator(1)) for _ in range(3)]
    try:
        cfg = overlay(server, daqs)  # type: ignore[arg-type]
        assert cfg["gripper"] == {"type": "robotiq_tcp", "host": "127.0.0.1", "port": 5020, "unit": 2}
        assert cfg["sensors"]["ports"] == [d.port for d in daqs]
    finally:
        for d in daqs:
            d.close()


def test_daq_emulator_protocol_and_the_double_zero_quirk() -> None:
    emu = DaqEmulator(1, np.array([[100.0, 100.0, 100.0]]), serial="XY000042")
    assert emu.config == DaqConfig(1, 4, ZERO_CLEAR)  # the power-up configuration
    for _ in range(200):
        emu.sample(np.array([[1.0, 2.0, 3.0]]))
    reply = emu.receive(DaqConfig(10, 0, ZERO_SET).encode()[:5])  # split across two writes
    reply += emu.receive(DaqConfig(10, 0, ZERO_SET).encode()[5:])
    assert reply == ConfigReply(0).encode()
    parser = StreamParser(Layout.ONE_CHANNEL)

    def frames(f: list[float], n: int = 10) -> np.ndarray:
        return parser.feed(b"".join(emu.sample(np.array([f])) for _ in range(n)))[0].values

    assert np.abs(frames([1.0, 2.0, 3.0])).max() <= 2  # zeroed at the (15 Hz-filtered) load
    assert frames([2.0, 2.0, 2.0])[-1].tolist() == [100, 0, -100]  # another load (filter 0: at once) ...
    assert emu.receive(DaqConfig(10, 0, ZERO_SET).encode()) == ConfigReply(0).encode()  # ... and "zero" again
    assert frames([3.0, 3.0, 3.0])[-1].tolist() == [200, 100, 0]  # still the first zero (a re-tare: 100 each)
    emu.receive(DaqConfig(10, 0, ZERO_CLEAR).encode())
    emu.receive(DaqConfig(10, 0, ZERO_SET).encode())
    assert frames([3.0, 3.0, 3.0])[-1].tolist() == [0, 0, 0]  # clear then set does
    got = frames([3.0, 3.0, 3.0], 25)
    assert len(got) == 2  # speed 10: one frame every 10 samples
    assert emu.receive(DaqConfig(7, 0, 0).encode()) == ConfigReply(2).encode()
    assert emu.receive(DaqConfig(10, 0, 0).encode()[:-1] + b"\x00") == ConfigReply(1).encode()
    assert emu.receive(b"\x01\x02" + serial_number_request()) == SerialNumber("XY000042").encode()
    emu.receive(DaqConfig(1, 0, ZERO_CLEAR).encode())
    big = parser.feed(emu.sample(np.array([[400.0, 0.0, 0.0]])))[0]
    assert big.values[0, 0] == 32767 and decode_status(int(big.status[0])).overload[0]  # saturated


def test_null_modem_relays_both_ways() -> None:
    modem = NullModem()
    try:
        a = os.open(modem.a.path, os.O_RDWR | os.O_NOCTTY)
        b = os.open(modem.b.path, os.O_RDWR | os.O_NOCTTY)
        os.write(a, b"ping")
        os.write(b, b"pong")
        import select

        got = {}
        for fd in (a, b):
            select.select([fd], [], [], 1.0)
            got[fd] = os.read(fd, 16)
        assert got == {b: b"ping", a: b"pong"}
        os.close(a)
        os.close(b)
    finally:
        modem.close()


# --- the simulator behind the emulators, through the real drivers ---------------------------------------------
def emulated_robot(link: str, layout: str):  # noqa: ANN201 - a Robot
    from gws.sim_backend.sim_robot import make_sim_robot

    cfg = load_config().with_overrides(gripper=load_config("config.emulated.yaml").gripper,
                                       sensors=load_config("config.emulated.yaml").sensors)
    return make_sim_robot(cfg.with_overrides(gripper={"link": link}, sensors={"layout": layout}), seed=3)


@pytest.fixture
def tcp_single():
    robot = emulated_robot("tcp", "single")
    yield robot
    robot.safe_stop()
    robot.close()


@pytest.fixture
def rtu_quad():
    robot = emulated_robot("rtu", "quad")
    yield robot
    robot.safe_stop()
    robot.close()


def test_a_grasp_in_simulation_through_the_drivers(tcp_single) -> None:
    from gws.hal.types import GraspPose
    from gws.planners.grasp_sampler import RandomGraspPolicy
    from gws.sim_backend.object_set import load_object_set
    from gws.skills.interaction import run_grasp

    r = tcp_single
    world, cfg = r.extras["world"], load_config()
    r.connect()
    r.activate()
    placed = world.place_object(load_object_set("test.yaml").objects[0], *world.workspace.center)
    r.clock.sleep(0.3)
    z = RandomGraspPolicy(cfg.workspace.table_height).nominal_z(placed.height)
    record = run_grasp(r, GraspPose(*world.workspace.center, z, 0.0), GripperMode.BASIC, cfg.grasp,
                       lambda: world.object_lifted(cfg.grasp.success_height))
    assert record.success
    # the phases' 4.3 s at 100 Hz plus what the phase changes wait for (the descent's settle, the updates on the
    # tick grid): 2 samples more at the default one physics step per tick, as with the simulated sensors
    g = cfg.grasp
    assert record.haptics.shape == (round(100 * (g.approach_s + g.close_s + g.lift_s + g.hold_s)) + 2, 12)
    assert (record.haptics[:, 0::4].max(axis=0) > 3.0).all()  # every pad felt the squeeze, in newtons
    assert record.controls[:, 1:].max() > 30  # finger positions from the 3F status: the fingers closed
    np.testing.assert_allclose(np.diff(record.t), 0.01, atol=1e-9)


def test_faults_injected_into_the_simulated_gripper_reach_the_driver(rtu_quad) -> None:
    r = rtu_quad
    r.connect()
    r.activate()
    wait_until(r.clock, lambda: r.gripper.status().ready, 2.0, what="ready")
    emulation = next(c.__self__ for c in r.closers if isinstance(getattr(c, "__self__", None), RobotiqEmulation))
    regs = emulation.registers
    regs.inject_fault(0x0E)
    r.clock.sleep(0.02)
    with pytest.raises(DeviceFault, match="0x0E") as info:
        r.gripper.status()
    assert info.value.reset_required
    r.gripper.reset()
    assert r.gripper.status().ready
