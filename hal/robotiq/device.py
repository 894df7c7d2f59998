"""The Robotiq 3-Finger gripper as a HAL :class:`~gws.hal.protocols.Gripper`: state machine, waits, faults.

:class:`Robotiq3F` talks to the gripper through a :class:`~gws.hal.robotiq.transport.ModbusTransport` and
keeps time with the HAL clock (the wall clock on the robot, simulated time when the gripper is an emulator
fed by the simulator), so every deadline below also holds in simulation.

- ``activate()`` runs the activation sequence and blocks until it completes or ``activation_timeout_s``
  passes: a reset (rACT = 0) first if the gripper is already active or faulted, which clears any fault,
  then rACT = 1 in the requested mode, then polling until gIMC = 3 (activation complete).
- ``set_mode``, ``go_to`` and ``stop`` write one command and return (non-blocking, like every HAL command).
  Until the status reflects the command (mode echoed in gMOD, rGTO in gGTO, the position request echoed
  in gPRA: "the position request echo tells that the command was well received and that the GRIPPER
  STATUS is valid" [M14 p.74]), ``status()`` reports the gripper as moving, so a caller that polls
  ``status().moving`` right after a command never sees the previous motion's end. An echo that does not come
  within ``ack_timeout_s`` (plus ``mode_change_timeout_s`` for a mode change) raises
  :class:`~gws.hal.errors.DeviceTimeout`.
- A repeated identical ``go_to`` clears rGTO and sets it again (waiting for gGTO = 0 in between), the
  manual's way to restart an axis that stopped on contact.
- Faults (gFLT, docs/hardware.md#fault-codes), handled by ``status()`` and the waits: priority faults (0x05-0x07, an
  action delayed) are waited out for ``fault_timeout_s``; minor faults (0x09-0x0B) re-send the last command
  ``fault_retries`` times spread over ``fault_timeout_s``; a fault that outlives this, a major fault
  (0x0D-0x0F) or an undocumented code raises :class:`~gws.hal.errors.DeviceFault` (``reset_required`` for
  the major ones; ``reset()``, or ``deactivate()`` then ``activate()``, clears them).
- ``deactivate()`` lets a running motion (the safe stop's opening) finish within ``motion_timeout_s``,
  then resets the gripper (rACT = 0): activating again re-runs the activation.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from gws.hal.errors import DeviceFault, DeviceTimeout, HalError
from gws.hal.lifecycle import Lifecycle
from gws.hal.limits import grip_command, grip_force_cap
from gws.hal.protocols import Clock
from gws.hal.robotiq.codec import AxisCommand, Command, FaultClass, Status
from gws.hal.robotiq.options import RobotiqDriverOptions
from gws.hal.robotiq.transport import ModbusTransport, rtu_transport, tcp_transport
from gws.hal.types import FingerStatus, GripperMode, GripperStatus, InitStatus, MotionStatus, ObjectStatus

_DEFAULTS = RobotiqDriverOptions()
"""The source of :class:`DriverSettings`' defaults."""


@dataclass(frozen=True)
class DriverSettings:
    """Timing and limits of :class:`Robotiq3F` (the ``gripper:`` keys of the robotiq types), typed; the defaults
    are :class:`~gws.hal.robotiq.options.RobotiqDriverOptions`' (written once, there)."""

    activation_timeout_s: float = _DEFAULTS.activation_timeout_s
    mode_change_timeout_s: float = _DEFAULTS.mode_change_timeout_s
    motion_timeout_s: float = _DEFAULTS.motion_timeout_s
    """Default deadline of :meth:`Robotiq3F.wait_motion`, and of the opening ``deactivate()`` waits for."""
    ack_timeout_s: float = _DEFAULTS.ack_timeout_s
    poll_s: float = _DEFAULTS.poll_s
    """Period of the blocking waits' status polls (the 3F updates its registers at 100-200 Hz)."""
    fault_retries: int = _DEFAULTS.fault_retries
    fault_timeout_s: float = _DEFAULTS.fault_timeout_s
    max_force: int = 255
    """Cap on the force request (``safety.max_grip_force``)."""

    @classmethod
    def from_options(cls, options: Any, max_force: int = 255) -> DriverSettings:
        """From a config section that has these keys (``max_force`` comes from the safety section)."""
        names = [f.name for f in dataclasses.fields(cls) if f.name != "max_force"]
        return cls(**{n: getattr(options, n) for n in names}, max_force=int(max_force))


@dataclass
class _Pending:
    """A command written but not yet reflected in the status."""

    what: str
    mode: GripperMode
    go: bool
    position: int
    sent_at: float
    deadline: float


@dataclass
class _FaultWatch:
    code: int
    since: float
    retries: int = 0
    last_retry: float = 0.0


class Robotiq3F(Lifecycle):
    """A real Robotiq 3F conforming to :class:`gws.hal.protocols.Gripper` (see the module docstring)."""

    name = "gripper"

    def __init__(self, transport: ModbusTransport, clock: Clock, settings: DriverSettings | None = None,
                 name: str | None = None) -> None:
        super().__init__(name)
        self.transport = transport
        transport.device = self.name
        self.clock = clock
        self.settings = settings or DriverSettings()
        self._cmd = Command()
        self._pending: _Pending | None = None
        self._fault: _FaultWatch | None = None
        self._last: Status | None = None

    @property
    def where(self) -> str:
        return self.transport.where

    # --- lifecycle hooks ---------------------------------------------------------------------------------
    def _on_connect(self) -> None:
        self.transport.connect()
        try:
            status = self._read()
        except HalError:
            self.transport.close()
            raise
        self._cmd = Command(mode=status.mode)
        self._pending = None
        self._fault = None

    def _on_activate(self) -> None:
        s = self.settings
        status = self.read_raw()
        if status.activated or status.fault:
            self._write(Command(mode=self._cmd.mode))  # the reset clears faults, major ones included
            self._poll_raw(lambda st: not st.activated, s.activation_timeout_s, "the reset before activation")
        activation = Command(activate=True, mode=self._cmd.mode)
        self._write(activation)
        self._fault = None
        t0 = self.clock.now()
        deadline = t0 + s.activation_timeout_s
        while True:
            status = self.read_raw()
            if status.ready:
                break
            now = self.clock.now()
            info = status.fault_info
            if info.kind in (FaultClass.MAJOR, FaultClass.UNKNOWN):
                raise self._fault_error(status, "during activation")
            if info.kind is FaultClass.MINOR:
                self._retry_minor(status, now, activation)
            if now >= deadline:
                raise DeviceTimeout(f"{self.where}: activation did not complete within {s.activation_timeout_s:.1f} s "
                                    f"(last status: {status.summary()})", device=self.name)
            self.clock.sleep(s.poll_s)
        self._pending = None
        self._fault = None

    def _on_deactivate(self) -> None:
        first: HalError | None = None
        try:
            if self._pending is not None or (self._last is not None and self._last.go):
                self.wait_motion(self.settings.motion_timeout_s)
        except HalError as e:
            first = e
        try:
            self._write(Command(mode=self._cmd.mode))
        except HalError as e:
            first = first or e
        self._cmd = Command(mode=self._cmd.mode)
        self._pending = None
        if first is not None:
            raise first

    def _on_disconnect(self) -> None:
        self.transport.close()

    # --- the Gripper Protocol ------------------------------------------------------------------------------
    def set_mode(self, mode: GripperMode | str | int) -> None:
        """Starts a mode change (rMOD with rGTO = 1); returns at once. A no-op for the mode in effect."""
        self.require_active()
        mode = GripperMode.parse(mode)
        if mode is self._cmd.mode and self._pending is None and self._reported_mode() is mode:
            return
        self._send(dataclasses.replace(self._cmd, mode=mode, go=True), f"the mode change to {mode.label}")

    def go_to(self, position: int, speed: int = 255, force: int = 150) -> None:
        """Moves every finger towards ``position`` (0 open .. 255 closed); values are clipped to 0..255 and
        the force capped at ``max_force`` (:func:`~gws.hal.limits.grip_command`). Returns at once."""
        self.require_active()
        axis = AxisCommand(*grip_command(position, speed, force, self.settings.max_force))
        cmd = dataclasses.replace(self._cmd, go=True, a=axis)
        if self._cmd.go and self._cmd.a == axis and self._pending is None:
            # the same request again: clear rGTO and set it again, or an axis stopped on contact stays put
            self._write(dataclasses.replace(cmd, go=False))
            self._poll_raw(lambda st: not st.go, self.settings.ack_timeout_s, "clearing rGTO to repeat a go-to")
        self._send(cmd, f"go_to({axis.position}, speed={axis.speed}, force={axis.force})")

    def stop(self) -> None:
        """Clears rGTO: the fingers stop where they are."""
        self.require_active()
        self._send(dataclasses.replace(self._cmd, go=False), "stop")

    def status(self) -> GripperStatus:
        """The gripper's status; while a command is not yet reflected in it, a moving status (see the
        module docstring). Raises :class:`DeviceFault` for a major or persisting fault."""
        self.require_connected()
        raw = self.read_raw()
        now = self.clock.now()
        self._handle_fault(raw, now)
        p = self._pending
        if p is None:
            return raw.to_gripper_status()
        if self._acknowledged(raw, p):
            self._pending = None
            return raw.to_gripper_status()
        if now > p.deadline:
            self._pending = None
            raise DeviceTimeout(f"{self.where}: {p.what} was not reflected in the status within "
                                f"{p.deadline - p.sent_at:.2f} s (last status: {raw.summary()})", device=self.name)
        return self._in_progress(raw, p)

    # --- beyond the Protocol -----------------------------------------------------------------------------
    def read_raw(self) -> Status:
        """One status read, decoded field by field; no fault handling, no command tracking."""
        self.require_connected()
        return self._read()

    def _read(self) -> Status:
        self._last = Status.decode(self.transport.read_status())
        return self._last

    def contacts(self) -> tuple[bool, bool, bool]:
        """Per finger A, B, C: stopped by an object (gDTx = 1 opening or 2 closing)."""
        return self.status().contacts

    def wait_ready(self, timeout: float | None = None) -> GripperStatus:
        """Blocks (on the HAL clock) until activation and any mode change are complete."""
        t = self.settings.mode_change_timeout_s if timeout is None else timeout
        return self._poll(lambda st: st.ready, t, "the mode change")

    def wait_motion(self, timeout: float | None = None) -> GripperStatus:
        """Blocks (on the HAL clock) until the fingers stop; returns that status."""
        t = self.settings.motion_timeout_s if timeout is None else timeout
        return self._poll(lambda st: not st.moving, t, "the motion")

    def reset(self) -> None:
        """Clears a fault: rACT = 0, then (if the gripper was active) the whole activation sequence again."""
        self.require_connected()
        self._pending = None
        self._fault = None
        if self.is_active:
            self._on_activate()  # it starts with the reset
        else:
            self._write(Command(mode=self._cmd.mode))
            self._poll_raw(lambda st: not st.activated, self.settings.activation_timeout_s, "the reset")

    # --- internals --------------------------------------------------------------------------------------------
    def _write(self, cmd: Command) -> None:
        self.transport.write_command(cmd.registers())
        self._cmd = cmd

    def _send(self, cmd: Command, what: str) -> None:
        """Writes ``cmd`` and expects its echo; a command in another mode than the reported one waits for the
        mode change too."""
        s = self.settings
        self._write(cmd)
        now = self.clock.now()
        wait = s.ack_timeout_s + (s.mode_change_timeout_s if cmd.mode is not self._reported_mode() else 0.0)
        self._pending = _Pending(what, cmd.mode, cmd.go, cmd.a.position, now, now + wait)

    def _reported_mode(self) -> GripperMode | None:
        return None if self._last is None else self._last.mode

    @staticmethod
    def _acknowledged(raw: Status, p: _Pending) -> bool:
        if not p.go:
            return not raw.go
        return raw.ready and raw.mode is p.mode and raw.go and raw.a.requested == p.position

    @staticmethod
    def _in_progress(raw: Status, p: _Pending) -> GripperStatus:
        init = raw.init
        if init is InitStatus.READY and raw.mode is not p.mode:
            init = InitStatus.MODE_CHANGE
        fingers = tuple(FingerStatus(ax.requested, ax.position, ax.current, ObjectStatus.MOVING)
                        for ax in (raw.a, raw.b, raw.c))
        return GripperStatus(raw.activated, raw.mode, True, init, MotionStatus.MOVING,
                             (fingers[0], fingers[1], fingers[2]), raw.fault)

    def _fault_error(self, raw: Status, context: str) -> DeviceFault:
        info = raw.fault_info
        hint = ": reset required (reset(), or deactivate() and activate())" if info.reset_required else ""
        return DeviceFault(f"{self.where}: {info.describe()} {context}{hint}", device=self.name, code=raw.fault,
                           reset_required=info.reset_required)

    def _retry_minor(self, raw: Status, now: float, cmd: Command) -> None:
        """Re-sends ``cmd`` at even intervals over ``fault_timeout_s``; raises once the retries are spent."""
        s = self.settings
        w = self._fault
        if w is None or w.code != raw.fault:
            w = self._fault = _FaultWatch(raw.fault, now, 0, now)
        interval = s.fault_timeout_s / (s.fault_retries + 1)
        if now - w.last_retry < interval:
            return
        if w.retries >= s.fault_retries:
            raise self._fault_error(raw, f"persisted through {w.retries} retries ({now - w.since:.1f} s)")
        w.retries += 1
        w.last_retry = now
        self.transport.write_command(cmd.registers())

    def _handle_fault(self, raw: Status, now: float) -> None:
        info = raw.fault_info
        if info.kind is FaultClass.NONE:
            self._fault = None
            return
        if info.kind in (FaultClass.MAJOR, FaultClass.UNKNOWN):
            raise self._fault_error(raw, "")
        if info.kind is FaultClass.MINOR:
            if self.is_active:
                self._retry_minor(raw, now, self._cmd)
            return
        w = self._fault
        if w is None or w.code != raw.fault:
            w = self._fault = _FaultWatch(raw.fault, now)
        if now - w.since > self.settings.fault_timeout_s:
            raise self._fault_error(raw, f"persisted for {now - w.since:.1f} s")

    def _poll_raw(self, done: Callable[[Status], bool], timeout: float, what: str) -> Status:
        deadline = self.clock.now() + timeout
        while True:
            raw = self.read_raw()
            if done(raw):
                return raw
            if self.clock.now() >= deadline:
                raise DeviceTimeout(f"{self.where}: {what} did not complete within {timeout:.2f} s "
                                    f"(last status: {raw.summary()})", device=self.name)
            self.clock.sleep(self.settings.poll_s)

    def _poll(self, done: Callable[[GripperStatus], bool], timeout: float, what: str) -> GripperStatus:
        deadline = self.clock.now() + timeout
        while True:
            st = self.status()
            if done(st):
                return st
            if self.clock.now() >= deadline:
                last = self._last.summary() if self._last is not None else "none"
                raise DeviceTimeout(f"{self.where}: {what} did not end within {timeout:.2f} s (last status: {last})",
                                    device=self.name)
            self.clock.sleep(self.settings.poll_s)


# --- builders (hal.builders): the config's gripper types -------------------------------------------------------
def build_tcp(options: Any, ctx: Any) -> Robotiq3F:
    """``gripper: {type: robotiq_tcp, host, port, unit, ...}``."""
    transport = tcp_transport(options.host, options.port, options.unit, timeout=options.timeout_s,
                              retries=options.retries)
    return Robotiq3F(transport, ctx.clock, DriverSettings.from_options(options, grip_force_cap(ctx.config.safety)))


def build_rtu(options: Any, ctx: Any) -> Robotiq3F:
    """``gripper: {type: robotiq_rtu, port, baudrate, slave, ...}``."""
    transport = rtu_transport(options.port, options.baudrate, options.slave, timeout=options.timeout_s,
                              retries=options.retries)
    return Robotiq3F(transport, ctx.clock, DriverSettings.from_options(options, grip_force_cap(ctx.config.safety)))
