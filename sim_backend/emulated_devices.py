"""The simulator behind the emulators, so that the robot runs in simulation *through the real drivers*.

``gripper: {type: sim_robotiq}`` builds a :class:`~gws.sim_backend.gripper.SimGripper`, serves it as a
Robotiq 3F over Modbus (TCP on 127.0.0.1 at a free port, or RTU on a pty) and returns the real
:class:`~gws.hal.robotiq.device.Robotiq3F` connected to it. ``sensors: {type: sim_optoforce}`` builds
:class:`~gws.sim_backend.tactile.SimTactileSensors` sampling at the DAQ's internal 1 kHz, feeds them to
OptoForce DAQ emulators on ptys (three single-channel DAQs or one 4-channel DAQ) and returns the real
:class:`~gws.hal.optoforce.device.OptoForceSensors` reading those ptys.

Threads: pybullet is not thread-safe and the world advances only when the main thread steps it. So the
Modbus server's thread touches only the register file (:class:`~gws.hal.emulators.robotiq_model.
GripperRegisters`, behind its lock); the commands it queued are applied to the SimGripper, and its status
is published, by the world's pre- and post-step callbacks on the main thread. The DAQ frames are written
to the ptys by a post-step callback too, so they exist exactly when the simulated time they carry has
passed; the driver's waits run on the HAL clock (simulated time), whose sleep steps the world.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gws.hal.emulators.optoforce_pty import DaqEmulator, PtyDaq
from gws.hal.emulators.robotiq_model import (
    FAULT_ACTIVATION_DELAYED,
    FAULT_AUTO_RELEASE_DONE,
    FAULT_AUTO_RELEASE_RUNNING,
    FAULT_MODE_CHANGE_DELAYED,
    SCISSOR_POSITIONS,
    GripperRegisters,
    interpret,
)
from gws.hal.emulators.robotiq_server import RobotiqServer
from gws.hal.limits import grip_force_cap
from gws.hal.optoforce.device import OptoForceSensors, make_sensors
from gws.hal.optoforce.options import SensorSettings, check_settings
from gws.hal.robotiq.codec import AxisStatus, Command, Status
from gws.hal.robotiq.device import DriverSettings, Robotiq3F
from gws.hal.robotiq.transport import rtu_transport, tcp_transport
from gws.hal.types import InitStatus, MotionStatus, ObjectStatus
from gws.sim_backend.gripper import SimGripper, build_gripper
from gws.sim_backend.options import SimGripperConfig, SimSensorsConfig
from gws.sim_backend.tactile import SimTactileSensors, build_sensors
from gws.sim_backend.world import SimWorld

OPEN_POSITION = 5
"""An automatic release is complete when every finger is at or below this position."""


class SimGripperRegisters(GripperRegisters):
    """The register file of a SimGripper: commands applied in the pre-step, status published in the post-step.

    The SimGripper has one go-to for all fingers: the individual-control options (rICF, rICS) are ignored
    and the request of finger A applies to all."""

    def __init__(self, world: SimWorld, gripper: SimGripper) -> None:
        super().__init__(lambda: world.time)
        self.world = world
        self.sim = gripper
        self._prev = Command()
        self._releasing = False
        world.add_pre_step(self._apply)  # before the SimGripper's own controller, which connect() registers
        gripper.connect()
        world.add_post_step(self._publish)
        self._publish()

    def close(self) -> None:
        self.world.remove_callback(self._apply)
        self.world.remove_callback(self._publish)
        if not self.world.closed:
            self.sim.disconnect()

    # --- main thread: pre-step ------------------------------------------------------------------------------
    def _apply(self) -> None:
        for cmd in self.take_commands():
            self._act(cmd)
            self._prev = cmd

    def _act(self, cmd: Command) -> None:
        sim = self.sim
        act = interpret(self._prev, cmd, sim.mode)
        if not self.gate(act, self.world.time):
            return
        if act.reset:
            if sim.is_active:
                sim.deactivate()
            self._releasing = False
            return
        if act.auto_release:
            if sim.is_active:
                sim.go_to(0, 255, 255)
            self._releasing = True
            self._fault = FAULT_AUTO_RELEASE_RUNNING
            return
        if act.activate:
            sim.activate()
            if cmd.mode is not sim.mode:
                sim.set_mode(cmd.mode)
        if not sim.is_active:
            return
        if act.mode is not None:
            sim.set_mode(act.mode)
        if act.stop:
            sim.stop()
        if act.go is not None:
            a = act.go[0]
            init = sim.status().init
            if init is not InitStatus.READY:
                self._fault = FAULT_ACTIVATION_DELAYED if init is InitStatus.ACTIVATING else FAULT_MODE_CHANGE_DELAYED
            sim.go_to(a.position, a.speed, a.force)  # the SimGripper itself delays it until it is ready

    # --- main thread: post-step ----------------------------------------------------------------------------
    def _publish(self) -> None:
        sim = self.sim
        if not sim.is_connected:
            return
        st = sim.status()
        ready = st.init is InitStatus.READY
        if ready and self._fault in (FAULT_ACTIVATION_DELAYED, FAULT_MODE_CHANGE_DELAYED):
            self._fault = 0
        if self._releasing and max(st.positions) <= OPEN_POSITION and not st.moving:
            self._releasing = False
            self._fault = FAULT_AUTO_RELEASE_DONE
        busy = self._releasing or self._fault == FAULT_AUTO_RELEASE_DONE
        go = self._prev.go and ready and sim.is_active and not busy
        axes = []  # with gGTO = 0 the 3F reports gSTA = 0 and gDTx = 0 (the manual's 0x31 0x00)
        for i, f in enumerate(st.fingers):
            axes.append(AxisStatus(f.requested if i == 0 else 0, f.position, f.current,
                                   f.object if go else ObjectStatus.MOVING))
        scissor = AxisStatus(0, SCISSOR_POSITIONS[st.mode], 0, ObjectStatus.AT_REQUEST if go else ObjectStatus.MOVING)
        fault = self.injected_fault(self.world.time) or self._fault
        self.publish(Status(activated=sim.is_active, mode=st.mode, go=go,
                            init=InitStatus.RESET if busy else st.init,
                            motion=st.motion if go else MotionStatus.MOVING, fault=fault,
                            a=axes[0], b=axes[1], c=axes[2], s=scissor))


class SimDaqBridge:
    """Feeds DAQ emulators from a :class:`SimTactileSensors` sampling at 1 kHz, in a post-step callback.

    ``channels[i]`` is the 1-based channel of finger i on a 4-channel DAQ (ignored for three 1-channel DAQs)."""

    def __init__(self, world: SimWorld, sensors: SimTactileSensors, daqs: list[PtyDaq],
                 channels: tuple[int, int, int] = (1, 2, 3)) -> None:
        if len(daqs) not in (1, 3):
            raise ValueError(f"{len(daqs)} DAQs: expected 3 single-channel or 1 four-channel")
        self.world = world
        self.sensors = sensors
        self.daqs = daqs
        self.channels = [c - 1 for c in channels]
        self.paused = False
        """True: the DAQs send nothing (a stalled stream, for fault drills); they still answer the host."""
        sensors.connect()
        world.add_post_step(self._step)  # after the sensors' own post-step (registered by connect)

    def _step(self) -> None:
        for d in self.daqs:
            d.pump()
        samples = self.sensors.read()
        if not samples or self.paused:
            return
        xyz = np.stack([s.values for s in samples]).reshape(len(samples), 3, 4)[:, :, 1:].astype(np.float64)
        if len(self.daqs) == 3:
            for i, d in enumerate(self.daqs):
                d.emit(d.emulator.sample_many(xyz[:, i:i + 1, :]))
        else:
            d = self.daqs[0]
            forces = np.zeros((len(samples), 4, 3))
            forces[:, self.channels, :] = xyz
            d.emit(d.emulator.sample_many(forces))

    def close(self) -> None:
        self.world.remove_callback(self._step)
        for d in self.daqs:
            d.close()
        if not self.world.closed:
            self.sensors.disconnect()


@dataclass
class RobotiqEmulation:
    """What ``sim_robotiq`` started; its :meth:`close` is the robot's closer. It is also the robot's
    ``extras["robotiq_emulation"]``, a handle for fault injection (``registers.inject_fault(0x0E)``,
    ``server.stop()``, ``server.silent``)."""

    registers: SimGripperRegisters
    server: RobotiqServer

    def close(self) -> None:
        self.server.stop()
        self.registers.close()


# --- builders (hal.builders): the sim_ types that go through the real drivers ---------------------------------
def build_sim_robotiq(options: Any, ctx: Any) -> Robotiq3F:
    """``gripper: {type: sim_robotiq, link: tcp|rtu, ...}``: SimGripper -> Modbus emulator -> Robotiq3F."""
    world = ctx.need_world("gripper", options)
    sim = build_gripper(SimGripperConfig(activation_s=options.activation_s, mode_change_s=options.mode_change_s), ctx)
    registers = SimGripperRegisters(world, sim)
    server = RobotiqServer(registers, link=options.link)
    try:
        server.start()
    except RuntimeError:
        registers.close()
        raise
    emulation = RobotiqEmulation(registers, server)
    ctx.closers.append(emulation.close)
    ctx.handles["robotiq_emulation"] = emulation
    if options.link == "tcp":
        transport = tcp_transport(server.host, server.port, server.device_id, timeout=options.timeout_s,
                                  retries=options.retries)
    else:
        transport = rtu_transport(server.serial_port, slave=server.device_id, timeout=options.timeout_s,
                                  retries=options.retries)
    settings = DriverSettings.from_options(options, grip_force_cap(ctx.config.safety))
    return Robotiq3F(transport, ctx.clock, settings)


def build_sim_optoforce(options: Any, ctx: Any) -> OptoForceSensors:
    """``sensors: {type: sim_optoforce, layout: single|quad, ...}``: SimTactileSensors at 1 kHz -> DAQ
    emulators on ptys -> OptoForceSensors."""
    world = ctx.need_world("sensors", options)
    settings = SensorSettings.from_options(options)
    check_settings(["pty"] * (3 if options.layout == "single" else 1), settings, getattr(ctx.config, "source", ""))
    model = SimSensorsConfig(rate_hz=1000.0, noise_std=options.noise_std, bias_std=options.bias_std,
                             quantization=0.0, lowpass_hz=0.0)
    sim = build_sensors(model, ctx)
    sens = np.asarray(settings.sensitivity, dtype=np.float64)
    if options.layout == "single":
        daqs = [PtyDaq(DaqEmulator(1, sens[i:i + 1], serial=f"SIM0000{i + 1}")) for i in range(3)]
    else:
        per_channel = np.full((4, 3), 400.0)
        for finger, ch in enumerate(settings.channels):
            per_channel[ch - 1] = sens[finger]
        daqs = [PtyDaq(DaqEmulator(4, per_channel, serial="SIM00004"))]
    bridge = SimDaqBridge(world, sim, daqs, settings.channels)
    ctx.closers.append(bridge.close)
    ctx.handles["daq_bridge"] = bridge
    return make_sensors([d.port for d in daqs], settings, ctx.clock)


# --- options (``gripper: {type: sim_robotiq}``, ``sensors: {type: sim_optoforce}``) --------------------------
