"""The person beside the robot during a collection on the devices (``gws-collect`` on a real config).

The collection asks an :class:`Operator` two things: to place an object in the box (:meth:`Operator.place`,
one line naming it, answered by Enter), and at every safe point (between two grasps, the hand open and
clear) whether to pause (:meth:`Operator.pause_requested`); a pause waits for :meth:`Operator.wait_resume`.

- :class:`TerminalOperator`: the terminal. A reader thread takes the keys as they come (single keys on a
  terminal, in cbreak mode; whole lines from a pipe): Enter answers a placement, ``p`` asks for a pause at
  the next safe point, any key then resumes, ``q`` (or end of input) stops the collection at the next
  safe point (:class:`OperatorQuit`), with everything collected so far kept.
- :class:`ScriptedOperator`: for tests and rehearsals: ``place`` calls a function (the emulated harness puts
  the object into the simulated box), pauses come at the safe points it was given.
"""

from __future__ import annotations

import contextlib
import queue
import sys
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import IO, Protocol

PAUSE_KEY = "p"
QUIT_KEY = "q"


class OperatorQuit(Exception):  # noqa: N818 - the operator's answer, not an error
    """The operator stopped the collection (``q``, or the terminal's input ended)."""


@dataclass(frozen=True)
class ObjectToPlace:
    """What the operator is asked to put in the box."""

    name: str
    material: str
    index: int
    """The object's place in the plan (0-based), of ``count``."""
    count: int
    again: bool = False
    """It was placed before but the camera no longer sees it in the box (it fell out, or lies under the hand)."""

    def prompt(self) -> str:
        """The one line that asks for it."""
        what = f"{self.name} ({self.material.replace('_', ' ')}; object {self.index + 1} of {self.count})"
        if self.again:
            return f"the camera sees no object: put {what} back in the box, then press Enter (p pauses, q stops)"
        return f"put {what} in the box, alone, then press Enter (p pauses, q stops)"


class Operator(Protocol):
    def place(self, obj: ObjectToPlace) -> None:
        """Returns once ``obj`` is in the box; :class:`OperatorQuit` when the operator stops."""

    def pause_requested(self) -> bool:
        """At a safe point: whether to pause here (never blocks); :class:`OperatorQuit` to stop."""

    def wait_resume(self) -> None:
        """Blocks until the operator resumes; :class:`OperatorQuit` to stop instead."""


class TerminalOperator:
    """The terminal operator (module docstring). ``stream`` (default stdin) is read by a daemon thread;
    ``say`` prints a line (default: to stdout, flushed)."""

    def __init__(self, stream: IO[str] | None = None, say: Callable[[str], None] | None = None) -> None:
        self.stream = sys.stdin if stream is None else stream
        self.say = say or (lambda line: print(line, flush=True))
        self.keys: queue.Queue[str | None] = queue.Queue()
        self._pause = False
        self._quit = False
        self._restore: Callable[[], None] | None = None
        self._thread: threading.Thread | None = None

    def __enter__(self) -> TerminalOperator:
        self._cbreak()
        self._thread = threading.Thread(target=self._read, name="gws-operator", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._restore is not None:
            self._restore()
            self._restore = None

    def _cbreak(self) -> None:
        """Single keys without Enter on a terminal (restored on exit); nothing for a pipe."""
        try:
            import termios
            import tty

            fd = self.stream.fileno()
            if not self.stream.isatty():
                return
            old = termios.tcgetattr(fd)
            tty.setcbreak(fd)
            self._restore = lambda: termios.tcsetattr(fd, termios.TCSADRAIN, old)
        except (ImportError, OSError, ValueError, AttributeError):  # no terminal (a pipe, a StringIO, Windows)
            return

    def _read(self) -> None:
        while True:
            try:
                ch = self.stream.read(1)
            except (OSError, ValueError):
                ch = ""
            self.keys.put(ch or None)  # None: the input ended
            if not ch:
                return

    def _key(self, block: bool) -> str | None:
        """The next key (``""`` when none is waiting and ``block`` is False); quits on ``q`` or end of input."""
        try:
            ch = self.keys.get(block=block)
        except queue.Empty:
            return ""
        if ch is None or ch.lower() == QUIT_KEY:
            self._quit = True
            raise OperatorQuit("the operator stopped the collection" if ch else "the terminal's input ended")
        return ch

    def place(self, obj: ObjectToPlace) -> None:
        self.say(obj.prompt())
        while True:
            ch = self._key(block=True)
            if ch in ("\n", "\r"):
                return
            if ch and ch.lower() == PAUSE_KEY:
                self._pause = True

    def pause_requested(self) -> bool:
        if self._quit:
            raise OperatorQuit("the operator stopped the collection")
        while not self._pause:  # the keys typed since the last safe point, up to a pause (the rest stay queued)
            ch = self._key(block=False)
            if not ch:
                break
            if ch.lower() == PAUSE_KEY:
                self._pause = True
        pause, self._pause = self._pause, False
        return pause

    def wait_resume(self) -> None:
        self.say("paused between two grasps (the hand is open and clear): press any key to go on, q to stop")
        while True:
            ch = self._key(block=True)
            if ch and ch.lower() != PAUSE_KEY:
                self.say("going on")
                return


class ScriptedOperator:
    """A stand-in operator: ``placer(obj)`` puts the object in the box; a pause is requested at the safe points
    numbered in ``pauses`` (1 = the first safe point of the run) and resumed at once; ``at_safe_point(n)`` is
    called at each (a test stops a device there). ``placed`` and ``paused`` keep what happened."""

    def __init__(self, placer: Callable[[ObjectToPlace], None] | None = None, *, pauses: Iterable[int] = (),
                 at_safe_point: Callable[[int], None] | None = None, quit_at: int | None = None) -> None:
        self.placer, self.pauses, self.at_safe_point, self.quit_at = placer, set(pauses), at_safe_point, quit_at
        self.placed: list[str] = []
        self.paused: list[int] = []
        self.safe_points = 0

    def place(self, obj: ObjectToPlace) -> None:
        self.placed.append(obj.name)
        if self.placer is not None:
            self.placer(obj)

    def pause_requested(self) -> bool:
        self.safe_points += 1
        if self.at_safe_point is not None:
            self.at_safe_point(self.safe_points)
        if self.quit_at is not None and self.safe_points >= self.quit_at:
            raise OperatorQuit("the script stopped the collection")
        return self.safe_points in self.pauses

    def wait_resume(self) -> None:
        self.paused.append(self.safe_points)


@contextlib.contextmanager
def terminal_operator() -> Iterable[TerminalOperator]:
    """A :class:`TerminalOperator` on stdin, the terminal restored afterwards."""
    with TerminalOperator() as op:
        yield op
