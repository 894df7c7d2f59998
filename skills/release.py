"""The release skill: letting go of what the hand holds, as a tickable state machine.

Two ways, one machine (:class:`ReleasePhase` LOWER -> OPEN -> RISE -> DONE):

- :meth:`Release.put_down`: the tree's way of ending a trial that holds the object (before a re-grasp, and
  after the final verification): straight down to just above the grasp height, open, then rise to the
  approach height. Where the arm refuses the way down (a wall beside the closed hand) it opens where it is.
- :meth:`Release.drop`: the collection protocol's way after the hold: open while rising 2 cm above the lift
  height, for at most :data:`RELEASE_S`; the object falls back into the box.

``update()`` does one control period of work and returns True once the hand is open and clear.
"""

from __future__ import annotations

from enum import Enum

from gws.hal.errors import HalError, MotionError
from gws.hal.robot import Robot
from gws.hal.types import GraspPose

RELEASE_S = 0.4
"""Seconds a drop gives to opening and rising after the hold."""
DROP_RISE = 0.02
"""m a drop rises above the lift height."""
DROP_SPEED = 0.3
"""m/s of the drop's rise."""
PUT_DOWN_ABOVE = 0.01
"""m above the grasp height where a put-down opens the hand."""


class ReleasePhase(Enum):
    LOWER = "lower"
    OPEN = "open"
    RISE = "rise"
    DONE = "done"


class Release:
    """Lets go of the object (see the module docstring); build it with :meth:`put_down` or :meth:`drop`."""

    def __init__(self, robot: Robot, *, open_force: int, rise_to: float, open_timeout: float,
                 phase: ReleasePhase, timeout: float | None = None) -> None:
        self.robot = robot
        self.open_force, self.rise_to, self.open_timeout, self.timeout = open_force, rise_to, open_timeout, timeout
        self.phase = phase
        self.t_phase = robot.clock.now()
        self.lowered = False

    @classmethod
    def put_down(cls, robot: Robot, pose: GraspPose, open_force: int, approach_height: float,
                 close_s: float) -> Release:
        """Lower to ``pose.z`` + 1 cm, open (waiting at most ``close_s``), rise to ``pose.z + approach_height``."""
        release = cls(robot, open_force=open_force, rise_to=pose.z + approach_height, open_timeout=close_s,
                      phase=ReleasePhase.LOWER)
        here = robot.arm.pose()
        try:
            robot.arm.move_linear(here.x, here.y, pose.z + PUT_DOWN_ABOVE)
        except MotionError:  # the way down is refused (a wall beside the closed hand): let go from here
            release.lowered = False
        else:
            release.lowered = True
        return release

    @classmethod
    def drop(cls, robot: Robot, lift_z: float, open_force: int) -> Release:
        """Open and rise to ``DROP_RISE`` above ``lift_z`` (or above where the hand is) at once; done after
        :data:`RELEASE_S` or when both have stopped."""
        robot.gripper.go_to(0, speed=255, force=open_force)
        cur = robot.arm.pose()
        try:
            robot.arm.move_linear(cur.x, cur.y, max(cur.z, lift_z) + DROP_RISE, speed=DROP_SPEED)
        except HalError:
            pass  # already at the height limit: opening alone releases
        return cls(robot, open_force=open_force, rise_to=max(cur.z, lift_z) + DROP_RISE, open_timeout=RELEASE_S,
                   phase=ReleasePhase.RISE, timeout=RELEASE_S)

    @property
    def done(self) -> bool:
        return self.phase is ReleasePhase.DONE

    def update(self) -> bool:
        """One control period; True once released."""
        arm, gripper, clock = self.robot.arm, self.robot.gripper, self.robot.clock
        if self.phase is ReleasePhase.LOWER and not arm.is_moving():
            gripper.go_to(0, speed=255, force=self.open_force)
            self._enter(ReleasePhase.OPEN)
        elif self.phase is ReleasePhase.OPEN:
            if not gripper.status().moving or clock.now() - self.t_phase > self.open_timeout:
                here = arm.pose()
                try:
                    arm.move_linear(here.x, here.y, max(here.z, self.rise_to))
                except MotionError:
                    self._enter(ReleasePhase.DONE)  # already as high as allowed
                    return True
                self._enter(ReleasePhase.RISE)
        elif self.phase is ReleasePhase.RISE:
            if self.timeout is not None:  # a drop: open and rise together, for at most the timeout
                if (clock.now() - self.t_phase >= self.timeout - 1e-9
                        or (not arm.is_moving() and not gripper.status().moving)):
                    self._enter(ReleasePhase.DONE)
            elif not arm.is_moving():
                self._enter(ReleasePhase.DONE)
        return self.phase is ReleasePhase.DONE

    def _enter(self, phase: ReleasePhase) -> None:
        self.phase, self.t_phase = phase, self.robot.clock.now()
