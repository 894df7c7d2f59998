"""What a driver of the tree needs around it, on the robot and in simulation alike: signals turned into the
tree's safe stop (:class:`Interrupt`) and its own blackboard client that may write only the fault
(:class:`DriverBoard`). No simulator here (the collection on the devices uses both)."""

from __future__ import annotations

import signal
from types import FrameType
from typing import Any

import py_trees

from gws.behaviors.base import NAMESPACE, read_key, register


class Interrupt:
    """SIGINT (Ctrl-C) and SIGTERM (``kill``, a process manager stopping the run) -> a flag the tick loop
    turns into ``/gws/fault`` (so the tree's safe stop runs and the record is written). A second signal
    raises KeyboardInterrupt at once, and so does the first while ``ticking`` is False (between episodes,
    where there is no tree to stop). ``reason`` and ``exit_code`` (130 for SIGINT, 143 for SIGTERM) say
    which came first. Outside the main thread no handler is installed."""

    SIGNALS = {signal.SIGINT: ("interrupted (Ctrl-C)", 130), signal.SIGTERM: ("terminated (SIGTERM)", 143)}

    def __init__(self, ticking: bool = True) -> None:
        self.count = 0
        self.reason, self.exit_code = "", 0
        self.ticking = ticking
        self._old: dict[int, Any] = {}

    def __enter__(self) -> Interrupt:
        for sig in self.SIGNALS:
            try:
                self._old[sig] = signal.signal(sig, self._handler)
            except ValueError:  # not the main thread
                pass
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)

    def _handler(self, signum: int, frame: FrameType | None) -> None:
        self.count += 1
        if self.count == 1:
            self.reason, self.exit_code = self.SIGNALS.get(signal.Signals(signum), ("interrupted", 130))
        if self.count > 1 or not self.ticking:
            raise KeyboardInterrupt


class DriverBoard:
    """A tree driver's blackboard client named ``name``: reads ``read`` (``fault`` too), writes only ``fault``.
    Made after the blackboard is cleared."""

    def __init__(self, name: str, read: tuple[str, ...]) -> None:
        self.client = py_trees.blackboard.Client(name=name, namespace=NAMESPACE)
        register(self.client, read=tuple(k for k in read if k != "fault"), write=("fault",))

    def get(self, key: str, default: Any = None) -> Any:
        return read_key(self.client, key, default)

    def raise_fault(self, reason: str) -> None:
        """Writes ``fault`` unless one is there already."""
        if self.get("fault") is None:
            self.client.set("fault", reason)
