"""The safe-stop branch: stage time-outs that raise a fault, the fault guard, and SafeStop itself."""

from __future__ import annotations

import py_trees
from py_trees.common import Status

from gws.behaviors.base import NAMESPACE, HardwareBehaviour, blackboard, read_key
from gws.hal.errors import HalError


def timeout_fired(node: py_trees.decorators.Timeout, status: Status | None = None) -> bool:
    """Whether a py_trees ``Timeout`` failed because its time ran out (not because its child failed): it
    then stops the running child, whose status becomes INVALID, and fails itself; a child's own failure
    leaves the child FAILURE (the decorator ticks its child before it decides, so a child it did not stop
    is never INVALID). Read from the statuses, not from py_trees' feedback text. ``status``: the node's
    status as its ``update`` is about to return it (default: the status it has)."""
    status = node.status if status is None else status
    return status is Status.FAILURE and node.decorated.status is Status.INVALID


class StageTimeout(py_trees.decorators.Timeout):
    """py_trees' Timeout that also writes ``/gws/fault`` (naming the stage), so the safe stop runs."""

    def __init__(self, child: py_trees.behaviour.Behaviour, duration: float) -> None:
        super().__init__(name=f"{child.name} ≤ {duration:g} s", child=child, duration=duration)
        self.stage, self.duration = child.name, duration
        self.bb = blackboard(self, write=("fault",))

    def update(self) -> Status:
        status = super().update()
        if timeout_fired(self, status):
            if read_key(self.bb, "fault") is None:
                self.bb.fault = f"stage {self.stage} timed out after {self.duration:g} s"
        return status


def fault_guard(child: py_trees.behaviour.Behaviour) -> py_trees.decorators.EternalGuard:
    """Fails ``child`` (stopping whatever runs in it) on the first tick where ``/gws/fault`` is set."""

    def no_fault(blackboard: py_trees.blackboard.Client) -> bool:
        key = f"{NAMESPACE}/fault"
        return read_key(blackboard, key) is None

    return py_trees.decorators.EternalGuard(name="No fault?", child=child, condition=no_fault,
                                            blackboard_keys=[f"{NAMESPACE}/fault"])


class SafeStop(HardwareBehaviour):
    """Stops the arm and opens the gripper (or, with the robot's ``on_fault`` = ``hold``, keeps its grip),
    then FAILS so the episode ends as a safe stop.

    It runs for any reason the pipeline failed; the reason is ``/gws/fault`` (or the pipeline's failure).
    Each step is tried even if an earlier one raised; problems are appended to the reason.

    Blackboard: reads and writes fault."""

    def __init__(self, open_timeout: float = 3.0, name: str = "SafeStop") -> None:
        super().__init__(name)
        self.open_timeout = open_timeout
        self.deadline = 0.0
        self.opens = True

    def initialise(self) -> None:
        assert self.robot is not None
        if self.get("fault") is None:
            self.bb.fault = "the grasp pipeline failed"
        problems = []
        self.opens = self.robot.on_fault != "hold"
        steps = [("stop arm", self.robot.arm.stop)] + ([("open gripper", self._open)] if self.opens else [])
        for what, action in steps:
            try:
                action()
            except HalError as e:
                problems.append(f"{what}: {e}")
        if problems:
            self.bb.fault = f"{self.bb.fault} (safe stop: {'; '.join(problems)})"
        self.deadline = self.robot.clock.now() + self.open_timeout
        self.feedback_message = self.bb.fault

    def _open(self) -> None:
        """The open command, then a status read: a gripper that cannot take it (a major fault wants a reset
        first) says so there, and the stop line names it."""
        assert self.robot is not None
        self.robot.gripper.go_to(0, speed=255, force=50)
        self.robot.gripper.status()

    def update(self) -> Status:
        assert self.robot is not None
        try:
            opening = self.opens and self.robot.gripper.status().moving
        except HalError:
            opening = False
        if opening and self.robot.clock.now() < self.deadline:
            return Status.RUNNING
        return Status.FAILURE
