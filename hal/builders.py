"""From a device section of the config to a device: one builder per backend type.

Each device options dataclass (beside its backend) names its builder in the class attribute
``BACKEND = "module:function"``; the function is called as ``build(options, ctx)`` with a
:class:`BuildContext` and returns the device (created, not connected). Builders are imported only when
used, so a backend's optional dependencies (pymodbus, pyserial, websockets, pyrealsense2) load only when
configured.

The robot is built in the order arm, gripper, sensors, camera; each builder sees the devices built
before it in ``ctx.parts``. Anything a builder starts that must be stopped at the end (an emulator
server, a thread) goes into ``ctx.closers``; :class:`~gws.hal.robot.Robot` runs them after the safe stop.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from gws.config import builder_of
from gws.hal.protocols import Clock
from gws.hal.robot import Robot

SECTIONS = ("arm", "gripper", "sensors", "camera")


class WallClock:
    """The real robot's clock: monotonic seconds; ``sleep`` blocks."""

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, dt: float) -> None:
        if dt > 0:
            time.sleep(dt)


@dataclass
class BuildContext:
    config: Any
    """The whole :class:`~gws.app.config.Config` (safety limits, workspace, ...)."""
    clock: Clock
    rng: np.random.Generator
    """Seeded per robot; a builder that needs randomness draws a child seed from it."""
    world: Any = None
    """The :class:`~gws.sim_backend.world.SimWorld` when simulated, else ``None``."""
    gripper_body: Any = None
    """The simulated gripper body (:class:`~gws.sim_backend.gripper_model.GripperBody`) when simulated."""
    parts: dict[str, Any] = field(default_factory=dict)
    closers: list[Callable[[], None]] = field(default_factory=list)
    handles: dict[str, Any] = field(default_factory=dict)
    """What a builder started that tools may reach (the robot's ``extras``): emulators and bridges, for the
    fault drills (:mod:`gws.app.faults`)."""
    plan_arm: Callable[..., Any] | None = None
    """Puts the motion planner in front of a trajectory executor (given by whoever assembles the robot: the
    planners layer sits above the HAL): ``plan_arm(executor, options, seed=...)`` -> the Arm
    (:class:`gws.planners.planned_arm.PlannedArm`)."""

    def need_world(self, section: str, options: Any) -> Any:
        if self.world is None:
            raise ValueError(f"{section}.type={options.type} is a simulated device: it needs --sim")
        return self.world


def is_simulated(type_name: str) -> bool:
    """Simulated backends are named ``sim`` or ``sim_<something>`` (the naming rule of the device types)."""
    return type_name == "sim" or type_name.startswith("sim_")


@dataclass(frozen=True)
class NoCameraConfig:
    """No camera: the real robot runs without one (the method is tactile only)."""

    BACKEND: ClassVar[str] = "gws.hal.builders:build_nothing"
    type: str = "none"


def build_nothing(options: Any, ctx: BuildContext) -> None:
    """The builder of an absent optional device (``camera: {type: none}``: the method is tactile only)."""
    return None


def build_devices(config: Any, ctx: BuildContext) -> dict[str, Any]:
    """Builds arm, gripper, sensors and camera (``camera`` may build ``None``) into ``ctx.parts``."""
    for section in SECTIONS:
        options = getattr(config, section)
        ctx.parts[section] = builder_of(options)(options, ctx)
    return ctx.parts


def assemble_robot(config: Any, ctx: BuildContext, *, after: tuple[Callable[[], None], ...] = ()) -> Robot:
    """The one robot assembly, real or simulated: every device built by its builder into a
    :class:`~gws.hal.robot.Robot` whose closers are the builders' and then ``after`` (e.g. the simulated
    world's close). When a builder fails, what the others started is stopped, then ``after``, and the
    error goes on."""
    try:
        parts = build_devices(config, ctx)
    except BaseException:
        for closer in [*reversed(ctx.closers), *after]:
            closer()
        raise
    return Robot(arm=parts["arm"], gripper=parts["gripper"], sensors=parts["sensors"], clock=ctx.clock,
                 camera=parts["camera"], extras=dict(ctx.handles), closers=[*ctx.closers, *after],
                 on_fault=str(getattr(getattr(config, "safety", None), "on_fault", "open")))
