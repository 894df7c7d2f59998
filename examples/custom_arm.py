"""A lab's own arm backend over the ``Arm`` Protocol, with the rest of the robot simulated.

    python examples/custom_arm.py

The backend here is a stub: it logs every pose it is sent and hands the command on to the simulated wrist,
so the gripper, the fingertip sensors and the physics stay the simulator's and the episode still grasps.
A real driver would do its own motion in ``move_to`` / ``move_linear`` / ``stop`` and answer ``is_moving``
and ``pose`` from the arm (gws.hal.protocols.Arm: non-blocking commands, polled progress). Its options
dataclass joins the schema with ``gws.register_device_type`` (a package does it with an entry point
instead: examples/regrasp_plugin), and ``arm: {type: sim_logging_wrist}`` chooses it like a shipped type.
Its name starts with ``sim_`` because it needs the simulated world: gws-run without --sim refuses it.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any, ClassVar

import gws
from gws.config import spec
from gws.hal.types import GraspPose


@dataclass(frozen=True)
class LoggingArmOptions:
    """``arm: {type: sim_logging_wrist}``: the simulated wrist behind a stub that logs what it is sent."""

    BACKEND: ClassVar[str] = f"{__name__}:build_logging_arm"
    type: str = "sim_logging_wrist"
    show: int = spec(5, lo=0, hi=1000, doc="how many of the first commands to print")


class LoggingArm:
    """An ``Arm``: each command is logged, then passed to the arm behind it (``inner``)."""

    def __init__(self, inner: Any, show: int) -> None:
        self.inner, self.show = inner, show
        self.sent: list[tuple[str, tuple[float, ...]]] = []
        self.name = "logging arm"

    def _log(self, command: str, target: tuple[float, ...]) -> None:
        self.sent.append((command, target))
        if len(self.sent) <= self.show:
            print(f"  arm <- {command}({', '.join(f'{v:.3f}' for v in target)})")

    # the Arm Protocol: the commands, logged
    def move_to(self, pose: GraspPose, speed: float | None = None) -> None:
        self._log("move_to", (pose.x, pose.y, pose.z, pose.theta))
        self.inner.move_to(pose, speed)

    def move_linear(self, x: float, y: float, z: float, speed: float | None = None, *,
                    force_limit: float | None = None) -> None:
        self._log("move_linear", (x, y, z))
        self.inner.move_linear(x, y, z, speed, force_limit=force_limit)

    # the rest of the Protocol, the simulated wrist's: progress, pose, and the device life cycle
    def stop(self) -> None:
        self.inner.stop()

    def is_moving(self) -> bool:
        return self.inner.is_moving()

    def pose(self) -> GraspPose:
        return self.inner.pose()

    def __getattr__(self, name: str) -> Any:  # connect, activate, state, ... and what the simulator adds
        return getattr(self.inner, name)


BUILT: list[LoggingArm] = []
"""Every arm the builder made (one per robot), to look at what each was sent."""


def build_logging_arm(options: LoggingArmOptions, ctx: Any) -> LoggingArm:
    """The builder ``BACKEND`` names: called with the options and the build context (the world, the clock,
    the seeded generator, the devices built before); it creates the device, the session connects it."""
    from gws.sim_backend.options import SimWristArmConfig
    from gws.sim_backend.wrist import build_wrist

    BUILT.append(LoggingArm(build_wrist(SimWristArmConfig(), ctx), options.show))
    return BUILT[-1]


def main() -> int:
    gws.register_device_type("arm", "sim_logging_wrist", LoggingArmOptions)
    cfg = gws.load_config(overrides=["arm.type=sim_logging_wrist", "scan.n_scans=3", "scan.max_scans=4",
                                     "localization.n_particles=1000", "policy.max_trials=2"])
    result = gws.run_episodes(cfg, 1, seed=0)
    s = result.summaries[0]
    sent = BUILT[-1].sent
    print(f"episode 0: {s.object}: {s.outcome} after {s.trials} grasp(s); the arm was sent {len(sent)} commands "
          f"({sum(c == 'move_to' for c, _ in sent)} move_to, {sum(c == 'move_linear' for c, _ in sent)} move_linear)")
    return result.exit_code


if __name__ == "__main__":
    sys.exit(main())
