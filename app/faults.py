"""Fault drills: one fault injected into the simulated robot at one stage of the tree, to prove the safe stop.

``gws-run --sim --inject KIND@STAGE[:EPISODE]`` runs the pipeline as usual and, ``delay_s`` of robot time
after STAGE begins in episode EPISODE (default 0), injects fault KIND. The run must then end as every
real fault must: the tree's safe stop (arm stopped, gripper opened or holding as ``safety.on_fault``
says), one line naming the cause, a non-zero exit, and a run record with every episode up to the fault.
tests/test_faults.py drills every kind at every stage (:data:`FAULTS` x :data:`STAGES`).

Where a fault comes from decides how it is injected (:attr:`Fault.path`):

- ``emulated``: the device's own protocol, through the real driver (``config.emulated.yaml``: the Robotiq
  3F served over Modbus TCP, the OptoForce DAQs on ptys). The emulator is told to misbehave (stop serving,
  stop answering, report a gFLT code, garble or drop frame bytes, flag an overload, stop streaming) and
  the driver must notice.
- ``sim``: what the simulator itself can produce (non-finite or absurd forces from a broken backend),
  injected where the samples leave it.
- ``replay``: the Fetch over rosbridge cannot run inside the simulated world (its emulator moves in wall
  time), so its faults are replayed at the arm's boundary as the real driver raises them (the driver's side
  against the emulator is tests/test_rosbridge.py); ``planning`` fails the OMPL planner of the simulated
  Fetch (``arm: {type: sim_fetch}``) as an unsolved search does.
- ``signal``: SIGINT (Ctrl-C) or SIGTERM sent to this process.
"""

from __future__ import annotations

import logging
import math
import os
import signal
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status

from gws.hal.errors import DeviceConnectionError, MotionError
from gws.hal.types import TactileSample

log = logging.getLogger("gws.faults")

STAGES: dict[str, str] = {"scan": "Scan", "localize": "Localize", "grasp": "InitialGrasp", "regrasp": "Adjust",
                          "lift": "LiftAndVerify"}
"""Drill stage -> the tree node whose start arms the fault (``regrasp``: the first re-grasp)."""


@dataclass(frozen=True)
class Fault:
    name: str
    path: str
    """``emulated``, ``sim``, ``replay``, ``planning`` or ``signal`` (module docstring)."""
    cause: str
    """A regular expression the stop line must match: the cause, named."""
    what: str
    exit_code: int = 1


FAULTS: dict[str, Fault] = {f.name: f for f in (
    Fault("gripper_disconnect", "emulated", r"gripper: .*(connection|link|reach)",
          "the Modbus server stops: the link drops"),
    Fault("modbus_timeout", "emulated", r"gripper: .*(time|answer|respon)", "the Modbus server stops answering"),
    Fault("gripper_fault_priority", "emulated", r"gripper: .*0x06|gripper: .*mode change must complete",
          "gFLT 0x06 (priority: action delayed) that never clears"),
    Fault("gripper_fault_minor", "emulated", r"gripper: .*0x0A|gripper: .*scissor axis for less",
          "gFLT 0x0A (minor: mode-change interference) that persists"),
    Fault("gripper_fault_major", "emulated", r"gripper: .*0x0E|gripper: .*scissor axis for more",
          "gFLT 0x0E (major: mode-change fault)"),
    Fault("sensor_unplug", "emulated", r"sensors: .*finger B", "finger B's DAQ is unplugged (its pty closes)"),
    Fault("serial_corrupt", "emulated", r"sensors: .*no data frame",
          "every frame of finger A's DAQ has a bad checksum"),
    Fault("serial_drop", "emulated", r"sensors: .*no data frame", "every frame of finger C's DAQ loses a byte"),
    Fault("sensor_overload", "emulated", r"sensors: .*finger A overloaded", "finger A's DAQ flags an overload"),
    Fault("sensor_stall", "emulated", r"sensors: .*no data frame", "the DAQs stop streaming (they still answer)"),
    Fault("nan_forces", "sim", r"sensors: .*not finite", "finger B's Fz reads NaN"),
    Fault("absurd_forces", "sim", r"sensors: .*implausible|sensors: .*beyond", "finger B's Fz reads 100 kN"),
    Fault("rosbridge_disconnect", "replay", r"arm: .*rosbridge", "the rosbridge link drops"),
    Fault("goal_aborted", "replay", r"arm: .*aborted", "the arm's trajectory goal is aborted"),
    Fault("planning_failure", "planning", r"arm: .*no collision-free path", "the motion planner finds no path"),
    Fault("sigint", "signal", r"interrupted \(Ctrl-C\)", "SIGINT (Ctrl-C)", exit_code=130),
    Fault("sigterm", "signal", r"terminated \(SIGTERM\)", "SIGTERM", exit_code=143),
)}


class DrillError(ValueError):
    """A drill that cannot be set up (an unknown kind or stage, or a config without the device path)."""


def parse_drill(text: str) -> tuple[str, str, int]:
    """``KIND@STAGE[:EPISODE]`` -> (kind, stage, episode); :class:`DrillError` naming what is wrong."""
    kind, at, rest = text.partition("@")
    stage, _, episode = rest.partition(":")
    if not at or kind not in FAULTS or stage not in STAGES:
        raise DrillError(f"--inject {text!r}: expected KIND@STAGE[:EPISODE] with KIND one of "
                         f"{', '.join(FAULTS)} and STAGE one of {', '.join(STAGES)}")
    try:
        index = int(episode) if episode else 0
    except ValueError:
        index = -1
    if index < 0:
        raise DrillError(f"--inject {text!r}: the episode {episode!r} is not a non-negative integer")
    return kind, stage, index


@dataclass
class Aftermath:
    """What the robot was doing when the tree's safe stop ended (simulator truth: for the drill's checks)."""

    palm_moved_m: float
    """How far the palm moved in the 0.2 s after the safe stop (0 when the arm stopped)."""
    requested: int
    """The gripper's requested finger position (0: told to open)."""
    positions: tuple[int, ...]
    """The finger positions :data:`OPEN_S` later."""
    at_stop: tuple[int, ...] = ()
    """The finger positions when the safe stop ended."""


OPEN_S = 1.5
"""Seconds after the safe stop at which the fingers' positions are read (the 3F opens fully in about 1 s)."""


@dataclass
class Drill:
    """One fault at one stage of one episode (:func:`parse_drill`); :meth:`attach` per episode."""

    kind: str
    stage: str
    episode: int = 0
    delay_s: float = 0.3
    fired_at: float | None = None
    armed: bool = False
    aftermath: Aftermath | None = None
    _undo: list[Callable[[], None]] = field(default_factory=list)

    @classmethod
    def parse(cls, text: str, delay_s: float = 0.3) -> Drill:
        kind, stage, episode = parse_drill(text)
        return cls(kind, stage, episode, delay_s)

    @property
    def fault(self) -> Fault:
        return FAULTS[self.kind]

    def check_robot(self, robot: Any) -> None:
        """:class:`DrillError` unless the robot has the device path this fault needs (before anything runs)."""
        path, extras = self.fault.path, robot.extras
        if "world" not in extras:
            raise DrillError("--inject needs --sim: a fault drill runs on the simulated robot")
        gripper = self.kind.startswith(("gripper", "modbus"))
        key, section = (("robotiq_emulation", "gripper: {type: sim_robotiq}") if gripper
                        else ("daq_bridge", "sensors: {type: sim_optoforce}"))
        if path == "emulated" and key not in extras:
            raise DrillError(f"--inject {self.kind}: this fault goes through the real driver; it needs {section} "
                             "(--config config.emulated.yaml)")
        if path == "planning" and not hasattr(robot.arm, "planner"):
            raise DrillError(f"--inject {self.kind}: needs a planned arm (arm: {{type: sim_fetch}})")

    # --- per episode -----------------------------------------------------------------------------------------
    def attach(self, root: py_trees.behaviour.Behaviour, index: int, robot: Any) -> None:
        """Arms the drill in episode ``index``'s tree: the fault fires ``delay_s`` after the stage's node
        starts; the safe stop's end is observed."""
        if index < self.episode or (index > self.episode and self.fired_at is None):
            return
        nodes = {n.name: n for n in root.iterate()}
        stage_node, stop = nodes.get(STAGES[self.stage]), nodes.get("SafeStop")
        world = robot.extras["world"]
        if stage_node is not None and index == self.episode:  # later episodes: the safe stop is watched only
            # (a fault that waits for the next command, e.g. a gripper fault late in the lift, surfaces there)
            original = stage_node.initialise

            def initialise() -> None:
                if not self.armed:
                    self.armed = True
                    if self.stage == "localize" or self.fault.path == "planning":
                        self._fire(robot)  # localize runs within one tick with no device call; plans are made
                        # as a motion starts, so the stage's own first plan must be the one that fails
                    else:
                        self._arm(world, robot, world.time + self.delay_s)
                original()

            stage_node.initialise = initialise  # type: ignore[method-assign]
        if stop is not None:
            stop_update = stop.update

            def update() -> Status:
                status = stop_update()
                if status is not Status.RUNNING and self.aftermath is None:
                    self.aftermath = self._observe(world, robot)
                return status

            stop.update = update  # type: ignore[method-assign]

    def _arm(self, world: Any, robot: Any, at: float) -> None:
        def tick() -> None:
            if world.time >= at:
                world.remove_callback(tick)
                self._fire(robot)

        world.add_post_step(tick)
        self._undo.append(lambda: world.remove_callback(tick))

    def _fire(self, robot: Any) -> None:
        self.fired_at = float(robot.clock.now())
        log.warning("fault drill: %s (%s) at %s, t = %.2f s", self.kind, self.fault.what, self.stage, self.fired_at)
        INJECT[self.kind](self, robot)

    def _observe(self, world: Any, robot: Any) -> Aftermath:
        body = robot.extras["gripper_body"].body_id
        at_stop = tuple(sim_gripper(robot).status().positions)
        before = np.array(world.client.getBasePositionAndOrientation(body)[0])
        robot.clock.sleep(0.2)
        after = np.array(world.client.getBasePositionAndOrientation(body)[0])
        robot.clock.sleep(OPEN_S)  # the safe stop does not wait for the fingers to arrive
        st = sim_gripper(robot).status()
        return Aftermath(float(np.linalg.norm(after - before)), int(st.fingers[0].requested), tuple(st.positions),
                         at_stop)

    def close(self) -> None:
        for undo in reversed(self._undo):
            undo()
        self._undo.clear()


def sim_gripper(robot: Any) -> Any:
    """The SimGripper behind the robot's gripper (itself, or the one the Modbus emulator serves)."""
    emulation = robot.extras.get("robotiq_emulation")
    return emulation.registers.sim if emulation is not None else robot.gripper


# --- the injections ----------------------------------------------------------------------------------------------
def _patch(drill: Drill, obj: Any, name: str, make: Callable[[Callable[..., Any]], Callable[..., Any]]) -> None:
    """Replaces ``obj.name`` (an instance attribute, undone by :meth:`Drill.close`)."""
    original, own = getattr(obj, name), name in vars(obj)
    setattr(obj, name, make(original))
    drill._undo.append(lambda: setattr(obj, name, original) if own else delattr(obj, name))


def _forces(drill: Drill, robot: Any, value: float) -> None:
    """Finger B's Fz (channel 7) and magnitude read ``value`` from now on, where the samples leave the simulator."""

    def bad(samples: list[TactileSample]) -> list[TactileSample]:
        out = []
        for s in samples:
            v = s.values.copy()
            v[7] = value
            v[4] = value if not math.isfinite(value) else abs(value)
            out.append(TactileSample(s.t, v))
        return out

    _patch(drill, robot.sensors, "read", lambda read: lambda: bad(read()))
    _patch(drill, robot.sensors, "latest", lambda latest: lambda: bad([latest()])[0])


def _raise_from_arm(drill: Drill, robot: Any, error: Callable[[], Exception]) -> None:
    """The arm's next command or motion query raises ``error()`` (as the rosbridge driver does)."""

    def failing(original: Callable[..., Any]) -> Callable[..., Any]:
        def call(*args: Any, **kwargs: Any) -> Any:
            raise error()

        return call

    for name in ("move_to", "move_linear", "is_moving"):
        _patch(drill, robot.arm, name, failing)


def _planning(drill: Drill, robot: Any) -> None:
    from gws.planners.motion import PlanningError

    planner = robot.arm.planner
    settings = planner.settings

    def unsolved(original: Callable[..., Any]) -> Callable[..., Any]:
        def call(*args: Any, **kwargs: Any) -> Any:
            raise PlanningError(f"{settings.planner}: no collision-free path within {settings.time_limit:g} s, "
                                f"{settings.attempts} attempts", "timeout")

        return call

    for name in ("move_to", "line_to"):
        _patch(drill, planner, name, unsolved)


def _daqs(robot: Any) -> list[Any]:
    return robot.extras["daq_bridge"].daqs


def _daq(robot: Any, finger: int) -> Any:
    daqs = _daqs(robot)
    return daqs[finger] if len(daqs) == 3 else daqs[0]


INJECT: dict[str, Callable[[Drill, Any], None]] = {
    "gripper_disconnect": lambda d, r: r.extras["robotiq_emulation"].server.stop(),
    "modbus_timeout": lambda d, r: setattr(r.extras["robotiq_emulation"].server, "silent", True),
    "gripper_fault_priority": lambda d, r: r.extras["robotiq_emulation"].registers.inject_fault(0x06, math.inf),
    "gripper_fault_minor": lambda d, r: r.extras["robotiq_emulation"].registers.inject_fault(0x0A, math.inf),
    "gripper_fault_major": lambda d, r: r.extras["robotiq_emulation"].registers.inject_fault(0x0E),
    "sensor_unplug": lambda d, r: _daq(r, 1).unplug(),
    "serial_corrupt": lambda d, r: _daq(r, 0).emulator.corrupt(1),
    "serial_drop": lambda d, r: _daq(r, 2).emulator.drop_bytes(1),
    "sensor_overload": lambda d, r: _daq(r, 0).emulator.overload(1, (True, True, True)),
    "sensor_stall": lambda d, r: setattr(r.extras["daq_bridge"], "paused", True),
    "nan_forces": lambda d, r: _forces(d, r, math.nan),
    "absurd_forces": lambda d, r: _forces(d, r, 1e5),
    "rosbridge_disconnect": lambda d, r: _raise_from_arm(d, r, lambda: DeviceConnectionError(
        "the rosbridge link dropped during the trajectory goal (drill); the goal was cancelled", device=r.arm.name)),
    "goal_aborted": lambda d, r: _raise_from_arm(d, r, lambda: MotionError(
        "the trajectory goal ended aborted, error PATH_TOLERANCE_VIOLATED (drill)", device=r.arm.name)),
    "planning_failure": _planning,
    "sigint": lambda d, r: os.kill(os.getpid(), signal.SIGINT),
    "sigterm": lambda d, r: os.kill(os.getpid(), signal.SIGTERM),
}
assert set(INJECT) == set(FAULTS)
