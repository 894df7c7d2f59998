"""What every hardware behaviour shares: the robot handle, fault capture, the stop in ``terminate()``."""

from __future__ import annotations

from typing import Any

import py_trees
from py_trees.common import Access, Status

from gws.hal.errors import HalError
from gws.hal.robot import Robot, TruthGuardedDict

NAMESPACE = "/gws"


class DecisionSafeStorage(TruthGuardedDict):
    """py_trees' blackboard storage, closed to decisions: inside :func:`gws.hal.robot.deciding` a read of
    any key (``/gws/success``, the labelled ``record``, the ``interaction`` with its judge, ...) raises
    :class:`~gws.hal.robot.TruthLeak` naming the key. A decision gets what it needs as its arguments from
    the node that calls it; the nodes read the blackboard outside the decision."""

    def channel(self, key: Any = None) -> str:
        return "the blackboard" if key is None else f"the blackboard's {key}"


def close_blackboard_to_decisions() -> None:
    """Installs :class:`DecisionSafeStorage` as the blackboard's storage (its keys and values kept); every
    tree builder calls it, and it is idempotent."""
    bb = py_trees.blackboard.Blackboard
    if not isinstance(bb.storage, DecisionSafeStorage):
        bb.storage = DecisionSafeStorage(bb.storage)


close_blackboard_to_decisions()


def blackboard(node: py_trees.behaviour.Behaviour, read: tuple[str, ...] = (),
               write: tuple[str, ...] = ()) -> py_trees.blackboard.Client:
    """A blackboard client of ``node`` in the ``/gws`` namespace with these keys registered."""
    client = node.attach_blackboard_client(name=node.name, namespace=NAMESPACE)
    register(client, read, write)
    return client


def read_key(client: py_trees.blackboard.Client, key: str, default: Any = None) -> Any:
    """``client.get(key)``, or ``default`` where the key is not on the blackboard yet: one lookup, where
    ``exists`` then ``get`` make two (each a KeyError raised and caught for a missing key; the safety reads run
    every tick of every node). A key the client may not read raises AttributeError, as ``get`` does."""
    try:
        return client.get(key)
    except KeyError:
        return default


def register(client: py_trees.blackboard.Client, read: tuple[str, ...] = (), write: tuple[str, ...] = ()) -> None:
    for k in read:
        client.register_key(k, access=Access.READ)
    for k in write:
        client.register_key(k, access=Access.WRITE)


class HardwareBehaviour(py_trees.behaviour.Behaviour):
    """Base of the behaviours that command the robot.

    ``__init__`` takes configuration only; ``setup(robot=...)`` receives the HAL. ``update()`` calls
    ``step()`` (the subclass' non-blocking work) and turns a :class:`HalError` into ``/gws/fault`` plus
    FAILURE, so the safe-stop branch can act on it. Once a fault is on the blackboard, no hardware
    behaviour starts anything. When pre-empted (``terminate(INVALID)``, e.g. by a Timeout or the fault
    guard) ``halt()`` stops what the behaviour set in motion.

    Blackboard: reads and writes ``fault``.
    """

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.bb = blackboard(self, write=("fault",))
        self.robot: Robot | None = None

    def keys(self, read: tuple[str, ...] = (), write: tuple[str, ...] = ()) -> None:
        register(self.bb, read, write)

    def setup(self, **kwargs: Any) -> None:
        robot = kwargs.get("robot")
        if robot is None:
            raise KeyError(f"{self.name}: setup() needs robot=<gws.hal.robot.Robot>")
        self.robot = robot

    def get(self, key: str, default: Any = None) -> Any:
        return read_key(self.bb, key, default)

    @property
    def faulted(self) -> bool:
        return self.get("fault") is not None

    def update(self) -> Status:
        if self.faulted:
            self.feedback_message = "not started: a fault is pending"
            return Status.FAILURE
        try:
            return self.step()
        except HalError as e:
            self.bb.fault = f"{self.name}: {e}"
            self.feedback_message = str(e)
            self.halt()
            return Status.FAILURE

    def step(self) -> Status:  # pragma: no cover - every subclass overrides
        raise NotImplementedError

    def terminate(self, new_status: Status) -> None:
        if new_status is Status.INVALID and self.status is Status.RUNNING:
            self.halt()

    def halt(self) -> None:
        """Stops the motion this behaviour started. Never raises (the robot may be the problem)."""
        if self.robot is None:
            return
        for device in (self.robot.arm, self.robot.gripper):
            try:
                if device.is_active:
                    device.stop()
            except HalError as e:
                self.logger.warning(f"{self.name}: stopping {device.name} failed: {e}")
