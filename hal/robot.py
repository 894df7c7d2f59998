"""The robot as the tree sees it: one bundle of the four devices and the clock, with a safe stop."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from gws.hal.errors import HalError
from gws.hal.protocols import Arm, Camera, Clock, Gripper, TactileSensors

log = logging.getLogger(__name__)


@dataclass
class Robot:
    arm: Arm
    gripper: Gripper
    sensors: TactileSensors
    clock: Clock
    camera: Camera | None = None
    extras: dict = field(default_factory=dict)
    """Backend-specific handles (the simulator's world, for example) for tools that need them."""
    closers: list = field(default_factory=list)
    """Run by :meth:`close` in reverse order: emulators, threads and worlds the builders started."""
    on_fault: str = "open"
    """What a safe stop does with the gripper (``safety.on_fault``): ``open`` it, or ``hold`` what it grips."""

    @property
    def devices(self) -> list:
        return [d for d in (self.arm, self.gripper, self.sensors, self.camera) if d is not None]

    def connect(self) -> None:
        for d in self.devices:
            d.connect()

    def activate(self) -> None:
        for d in self.devices:
            d.activate()

    def safe_stop(self) -> list[str]:
        """Stops the arm, opens the gripper (unless :attr:`on_fault` is ``hold``), deactivates and
        disconnects everything.

        Never raises: each step is tried, and the problems met are returned (and logged) so the caller
        can report them after the robot is as safe as it can be made."""
        problems: list[str] = []

        def attempt(what: str, fn) -> None:  # noqa: ANN001
            try:
                fn()
            except (HalError, OSError, RuntimeError) as e:
                problems.append(f"{what}: {e}")
                log.error("safe stop: %s failed: %s", what, e)

        if self.arm.is_active:
            attempt("stop arm", self.arm.stop)
        if self.gripper.is_active and self.on_fault != "hold":
            attempt("open gripper", lambda: self.gripper.go_to(0, speed=255, force=50))
        for d in reversed(self.devices):
            attempt(f"disconnect {d.name}", d.disconnect)
        return problems

    def close(self) -> list[str]:
        """Runs the closers once (after :meth:`safe_stop`); never raises, returns the problems met."""
        problems: list[str] = []
        while self.closers:
            closer = self.closers.pop()
            try:
                closer()
            except Exception as e:  # noqa: BLE001 - closing must go on through every part
                problems.append(f"close: {e}")
                log.error("close: %s", e)
        return problems

    def __enter__(self) -> Robot:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.safe_stop()
