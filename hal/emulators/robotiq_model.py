"""The Robotiq 3F's register semantics for the emulators: how a command sequence acts on the gripper, the
register file a Modbus server reads and writes, and a kinematic gripper that needs no simulator.

:func:`interpret` turns "previous command, new command" into actions following the manual
(docs/hardware.md#robotiq-3-finger-gripper):
rACT = 0 resets; rACT rising starts the activation; rATR rising starts the automatic release; a command
with rGTO = 1 in another rMOD starts a mode change; a go-to starts when rGTO rises or the request changes
(a finger stopped on contact moves again only for a new request, a higher force, or rGTO cleared and set
again); rGTO falling stops the fingers; rGTO = 1 without rACT is refused (fault 0x07).

:class:`GripperRegisters` is the thread-safe register file shared by the Modbus server's thread (which
writes commands and reads status) and whatever moves the gripper. :class:`Kinematic3F` moves it with
plain arithmetic on a clock (activation and mode changes take time, fingers travel at the requested
speed, stop on per-finger obstacles with a contact flag) and can be told to fault.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

from gws.hal.robotiq.codec import (
    FRAME_BYTES,
    AxisCommand,
    AxisStatus,
    Command,
    FaultClass,
    Status,
    fault_info,
    from_registers,
    to_registers,
)
from gws.hal.types import GripperMode, InitStatus, ObjectStatus, motion_status

SCISSOR_POSITIONS = {GripperMode.WIDE: 40, GripperMode.BASIC: 137, GripperMode.PINCH: 220, GripperMode.SCISSOR: 137}
"""gPOS the emulators report per mode. 137 in basic mode is the manual's example [M14 p.84]; the others are
illustrative (the manual gives no table)."""

FAULT_ACTIVATION_DELAYED = 0x05
FAULT_MODE_CHANGE_DELAYED = 0x06
FAULT_NOT_ACTIVATED = 0x07
FAULT_AUTO_RELEASE_RUNNING = 0x0B
FAULT_ACTIVATION = 0x0D
FAULT_AUTO_RELEASE_DONE = 0x0F


@dataclass(frozen=True)
class Actions:
    """What one new command asks of the gripper (see :func:`interpret`)."""

    reset: bool = False
    activate: bool = False
    auto_release: bool = False
    mode: GripperMode | None = None
    go: tuple[AxisCommand, AxisCommand, AxisCommand] | None = None
    stop: bool = False
    refused: int = 0
    """A fault code for a command that cannot act (0x07: rGTO without rACT)."""


def interpret(prev: Command, new: Command, mode: GripperMode) -> Actions:
    """The actions of ``new`` after ``prev`` for a gripper now in ``mode`` (module docstring)."""
    if not new.activate:
        return Actions(reset=True, refused=FAULT_NOT_ACTIVATED if new.go else 0)
    if new.auto_release and not prev.auto_release:
        return Actions(auto_release=True)
    activate = not prev.activate
    change = new.mode if (new.go and new.mode is not mode and not new.individual_scissor) else None
    fingers = (new.finger(0), new.finger(1), new.finger(2))
    before = (prev.finger(0), prev.finger(1), prev.finger(2))
    restart = new.go and (not prev.go or activate or fingers != before)
    return Actions(activate=activate, mode=change, go=fingers if restart else None,
                   stop=prev.go and not new.go and not activate)


class GripperRegisters:
    """The register file: the command bytes written so far, the queue of complete commands, the status.

    The Modbus server calls :meth:`write` and :meth:`read` from its own thread; subclasses fill the status
    with :meth:`publish` and take commands with :meth:`take_commands`. Everything is under one lock."""

    def __init__(self, now: Callable[[], float]) -> None:
        self._lock = threading.Lock()
        self._now = now
        self._command = bytearray(FRAME_BYTES)
        self._queue: deque[Command] = deque()
        self._status = bytes(FRAME_BYTES)
        self._injected: tuple[int, float] | None = None
        self._fault = 0
        """The fault the commands themselves raised (gFLT unless an injected fault shows); see :meth:`gate`."""
        self.writes = 0

    # --- the server's side ----------------------------------------------------------------------------
    def write(self, offset: int, values: list[int]) -> None:
        """Registers ``values`` written at command register ``offset`` (0..7)."""
        data = from_registers(values)
        with self._lock:
            start = 2 * offset
            self._command[start:start + len(data)] = data
            self._queue.append(Command.decode(bytes(self._command)))
            self.writes += 1
        self.on_write()

    def read(self, offset: int, count: int) -> list[int]:
        """``count`` status registers from ``offset``."""
        self.before_read()
        with self._lock:
            return to_registers(self._status)[offset:offset + count]

    def command_registers(self, offset: int, count: int) -> list[int]:
        """Reading back the command registers (FC03 at the command address)."""
        with self._lock:
            return to_registers(bytes(self._command))[offset:offset + count]

    def on_write(self) -> None:
        """Hook: a command was queued (the kinematic model applies it at once)."""

    def before_read(self) -> None:
        """Hook: the status is about to be read (the kinematic model advances to now)."""

    # --- the mover's side ------------------------------------------------------------------------------
    def take_commands(self) -> list[Command]:
        with self._lock:
            out = list(self._queue)
            self._queue.clear()
            return out

    def publish(self, status: Status) -> None:
        with self._lock:
            self._status = status.encode()

    def inject_fault(self, code: int, duration_s: float | None = None) -> None:
        """Reports ``code`` in gFLT. Priority and minor faults clear after ``duration_s`` (default 0.5 s);
        major ones stay until a reset (rACT = 0)."""
        kind = fault_info(code).kind
        if kind is FaultClass.MAJOR:
            until = float("inf")
        else:
            until = self._now() + (0.5 if duration_s is None else duration_s)
        with self._lock:
            self._injected = (code, until)

    def injected_fault(self, now: float) -> int:
        with self._lock:
            if self._injected is None:
                return 0
            code, until = self._injected
            if now >= until:
                self._injected = None
                return 0
            return code

    def clear_injected(self) -> None:
        """A reset clears injected faults."""
        with self._lock:
            self._injected = None

    def gate(self, act: Actions, now: float) -> bool:
        """The manual's fault rules for a new command's actions ``act`` at time ``now``: whether the gripper
        hears it. A reset always is: it sets the fault to ``act.refused`` and clears injected faults. Else a
        major injected fault ignores everything, and after 0x0D, 0x0F or 0x07 only a reset (or, after 0x07,
        an activation, which clears it) is heard."""
        if act.reset:
            self._fault = act.refused
            self.clear_injected()
            return True
        if fault_info(self.injected_fault(now)).kind is FaultClass.MAJOR:
            return False
        if self._fault in (FAULT_ACTIVATION, FAULT_AUTO_RELEASE_DONE, FAULT_NOT_ACTIVATED):
            if self._fault == FAULT_NOT_ACTIVATED and act.activate:
                self._fault = 0
            else:
                return False
        return True


@dataclass
class _Finger:
    position: float = 0.0
    target: int = 0
    detection: ObjectStatus = ObjectStatus.AT_REQUEST


@dataclass
class KinematicSettings:
    activation_s: float = 0.5
    mode_change_s: float = 0.3
    close_s: float = 0.6
    """Time of a full stroke (0 -> 255) at speed 255 ..."""
    slow_close_s: float = 3.0
    """... and at speed 0 (linear in between)."""
    obstacles: list[int | None] = field(default_factory=lambda: [None, None, None])
    """Per finger A, B, C: the position where a closing finger meets an object (None: nothing)."""


class Kinematic3F(GripperRegisters):
    """A 3F without physics: commands act as they are written, the status is computed when read.

    Time comes from ``clock`` (``time.monotonic`` by default). ``fail_next_activation`` makes the next
    activation end in fault 0x0D; :meth:`inject_fault` reports any code."""

    def __init__(self, settings: KinematicSettings | None = None, clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__(clock)
        self._model = threading.Lock()
        """Guards the model state (the register file has its own lock)."""
        self.settings = settings or KinematicSettings()
        self._t = clock()
        self._prev = Command()
        self.activated = False
        self.init = InitStatus.RESET
        self.mode = GripperMode.BASIC
        self.go = False
        self.scissor = float(SCISSOR_POSITIONS[GripperMode.BASIC])
        self.fingers = [_Finger() for _ in range(3)]
        self.speed = 255
        self.force = 0
        self._busy_until = 0.0
        self._delayed: tuple[AxisCommand, AxisCommand, AxisCommand] | None = None
        self._auto_release = False
        self.fail_next_activation = False
        self.publish(self._status_now())

    # --- hooks -------------------------------------------------------------------------------------------
    def on_write(self) -> None:
        with self._model:
            self._advance(self._now())
            for cmd in self.take_commands():
                self._apply(cmd)
                self._prev = cmd
            self.publish(self._status_now())

    def before_read(self) -> None:
        with self._model:
            self._advance(self._now())
            self.publish(self._status_now())

    # --- commands --------------------------------------------------------------------------------------------
    def _apply(self, cmd: Command) -> None:
        act = interpret(self._prev, cmd, self.mode)
        now = self._t
        if not self.gate(act, now):
            return
        if act.reset:
            self.activated, self.init, self.go = False, InitStatus.RESET, False
            self._delayed, self._auto_release = None, False
            for f in self.fingers:
                f.target = int(round(f.position))
            return
        if act.auto_release:
            self._auto_release, self.go, self._delayed = True, False, None
            self._fault = FAULT_AUTO_RELEASE_RUNNING
            self.init = InitStatus.RESET
            self._move_all(0, 255)
            return
        self.go = cmd.go
        if act.activate:
            self.activated, self.init = True, InitStatus.ACTIVATING
            self.mode = cmd.mode
            self._busy_until = now + self.settings.activation_s
            self._move_all(0, 255)  # the activation opens the fingers
            self._delayed = act.go
            if act.go is not None:
                self._fault = FAULT_ACTIVATION_DELAYED
            return
        if act.mode is not None:
            self.mode = act.mode
            self.init = InitStatus.MODE_CHANGE
            self._busy_until = max(self._busy_until, now + self.settings.mode_change_s)
            self._delayed = act.go or self._delayed or (cmd.finger(0), cmd.finger(1), cmd.finger(2))
            return
        if act.stop:
            self._delayed = None
            for f in self.fingers:
                f.target = int(round(f.position))
                f.detection = ObjectStatus.AT_REQUEST
            return
        if act.go is not None:
            if self.init is not InitStatus.READY:
                self._delayed = act.go
                self._fault = (FAULT_ACTIVATION_DELAYED if self.init is InitStatus.ACTIVATING
                               else FAULT_MODE_CHANGE_DELAYED)
            else:
                self._start(act.go)

    def _start(self, axes: tuple[AxisCommand, AxisCommand, AxisCommand]) -> None:
        self.speed = axes[0].speed
        self.force = axes[0].force
        for f, ax in zip(self.fingers, axes, strict=True):
            f.target = ax.position
            f.detection = ObjectStatus.MOVING
        if self._fault in (FAULT_ACTIVATION_DELAYED, FAULT_MODE_CHANGE_DELAYED):
            self._fault = 0

    def _move_all(self, target: int, speed: int) -> None:
        self.speed = speed
        for f in self.fingers:
            f.target = target
            f.detection = ObjectStatus.MOVING

    # --- time ----------------------------------------------------------------------------------------------------
    def _rate(self) -> float:
        s = self.settings
        stroke = s.slow_close_s + (s.close_s - s.slow_close_s) * self.speed / 255.0
        return 255.0 / max(stroke, 1e-6)

    def _advance(self, t: float) -> None:
        while self._t < t:
            end = t
            busy = self.init in (InitStatus.ACTIVATING, InitStatus.MODE_CHANGE)
            if busy and self._busy_until <= t:
                end = max(self._busy_until, self._t)
            self._move(end - self._t)
            self._t = end
            if busy and self._t >= self._busy_until:
                self._finish_busy()

    def _finish_busy(self) -> None:
        if self.init is InitStatus.ACTIVATING and self.fail_next_activation:
            self.fail_next_activation = False
            self._fault = FAULT_ACTIVATION
            self.init = InitStatus.RESET
            return
        self.init = InitStatus.READY
        self.scissor = float(SCISSOR_POSITIONS[self.mode])
        delayed, self._delayed = self._delayed, None
        if delayed is not None and self.go:
            self._start(delayed)
        elif self._fault in (FAULT_ACTIVATION_DELAYED, FAULT_MODE_CHANGE_DELAYED):
            self._fault = 0

    def _move(self, dt: float) -> None:
        if dt <= 0:
            return
        step = self._rate() * dt
        obstacles = self.settings.obstacles
        for i, f in enumerate(self.fingers):
            if f.detection is not ObjectStatus.MOVING:
                continue
            if f.target > f.position:
                nxt = min(f.position + step, float(f.target))
                wall = obstacles[i] if i < len(obstacles) else None
                if wall is not None and f.position <= wall < f.target and nxt >= wall:
                    f.position, f.detection = float(wall), ObjectStatus.CONTACT_CLOSING
                    continue
                f.position = nxt
            else:
                f.position = max(f.position - step, float(f.target))
            if f.position == f.target:
                f.detection = ObjectStatus.AT_REQUEST
        if self._auto_release and all(f.position == 0 for f in self.fingers):
            self._auto_release = False
            self._fault = FAULT_AUTO_RELEASE_DONE

    # --- status -------------------------------------------------------------------------------------------------
    def _status_now(self) -> Status:
        ready = self.init is InitStatus.READY
        go = self.go and ready and not self._auto_release
        # with gGTO = 0 the 3F reports gSTA = 0 and gDTx = 0 (the manual's 0x31 0x00 after activation)
        dets = [f.detection if go else ObjectStatus.MOVING for f in self.fingers]
        motion = motion_status(dets)
        cmd = self._prev
        echo = [cmd.finger(i).position if (i == 0 or cmd.individual_fingers) else 0 for i in range(3)]
        axes = []
        for f, d, e in zip(self.fingers, dets, echo, strict=True):
            current = int(round(0.4 * self.force)) if d.in_contact else (10 if d is ObjectStatus.MOVING else 0)
            axes.append(AxisStatus(e, int(round(f.position)), current, d))
        scissor = AxisStatus(cmd.s.position if cmd.individual_scissor else 0, int(round(self.scissor)), 0,
                             ObjectStatus.AT_REQUEST if go else ObjectStatus.MOVING)
        fault = self.injected_fault(self._t) or self._fault
        return Status(activated=self.activated, mode=self.mode, go=go, init=self.init, motion=motion, fault=fault,
                      a=axes[0], b=axes[1], c=axes[2], s=scissor)
