"""One scene, several decision makers, one scan: an episode that branches where the conditions part.

The touch conditions of the grasping evaluation differ only from the initial grasp on: every one of them
scans the same scene with the same seed, so every one of them makes the same scan (about four fifths of
a touch episode's time). :func:`run_branches` runs the scan once: the first run goes from the start, and
when its tree is about to begin the initial grasp the process forks (``os.fork``: the simulator, the
devices' state, the random generators and the blackboard are copied as they are, bit for bit), and each
child goes on from that moment in its own run's tree (:func:`gws.app.episodes.run_episode` with
``resume``), sends back what it gave and exits; the parent waits for it, then goes on with the first run.
Every run gives the episode it would have given alone (a test compares the evaluation with and without).

Where the process cannot fork (no ``os.fork``) or the episode never reaches the initial grasp (a fault in
the scan), the other runs are run from the start instead, each alone on a robot of its own. This is
exact because every episode of the evaluation starts on a fresh robot (:func:`gws.app.grasping_units.run_unit`):
what a branch inherits at the fork is what it would have had itself.
"""

from __future__ import annotations

import multiprocessing
import os
import traceback
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import py_trees

from gws.app.config import Config
from gws.app.episodes import EpisodeStart, EpisodeSummary, run_episode
from gws.app.tree import TreeParts
from gws.app.wiring import Session
from gws.behaviors.base import NAMESPACE
from gws.data.records import EpisodeEntry

Outcome = tuple[EpisodeSummary, EpisodeEntry, list[dict[str, Any]], Any]
"""What one run of an episode gave: its summary, its record, its trace (the trials) and what its observer
gathered (None without one)."""
Observer = Callable[[Session, TreeParts], tuple[Callable[[Any], None], Callable[[], Any]] | None]
"""Given a run's robot and decision makers: ``(on_tick, result)`` to watch its episode (``on_tick`` after
every tick, ``result()`` once it is over, picklable), or None: nothing to watch."""


class BranchError(RuntimeError):
    """A branch of an episode failed in its child process: the message holds the child's traceback."""


def can_branch() -> bool:
    """Whether this platform forks (POSIX)."""
    return hasattr(os, "fork")


def episode_trace() -> list[dict[str, Any]]:
    """The finished episode's trace from the blackboard, one dict per trial."""
    key = f"{NAMESPACE}/trace"
    trace = py_trees.blackboard.Blackboard.get(key) if py_trees.blackboard.Blackboard.exists(key) else []
    return [dict(t) for t in trace or []]


def run_branches(open_session: Callable[[], Session], runs: Sequence[tuple[Config, TreeParts]], index: int,
                 rng_of: Callable[[], np.random.Generator], *, location: str = "touch",
                 placement: tuple[float, float, float] | None = None,
                 observe: Observer | None = None) -> list[Outcome]:
    """Episode ``index`` under each of ``runs`` (configurations and decision makers that differ only from
    the initial grasp on), the scan made once; per run, in their order, what it gave. Each episode runs on
    a robot of its own from ``open_session()`` (a fresh simulated robot: the branches share the first
    run's, copied at the fork) and ``rng_of()``, the episode's random generator, made anew for each start."""
    outcomes: list[Outcome | None] = [None] * len(runs)

    def branch(start: EpisodeStart) -> None:
        for k in range(1, len(runs)):
            outcomes[k] = _in_child(session, runs[k], index, rng, start, observe)

    for k, (cfg, parts) in enumerate(runs):
        if outcomes[k] is not None:
            continue
        session, rng = open_session(), rng_of()
        try:
            session.start()
            fork = branch if k == 0 and len(runs) > 1 and can_branch() else None
            watch = observe(session, parts) if observe is not None else None
            summary, entry = run_episode(session, cfg, index, rng, quiet=True, parts=parts, location=location,
                                         placement=placement, branch=fork, on_tick=watch[0] if watch else None)
            outcomes[k] = (summary, entry, episode_trace(), watch[1]() if watch else None)
        finally:
            session.close()
    return [o for o in outcomes if o is not None]


def _in_child(session: Session, run: tuple[Config, TreeParts], index: int, rng: np.random.Generator,
              start: EpisodeStart, observe: Observer | None) -> Outcome:
    """Forks; the child goes on with the episode under ``run`` from ``start`` and sends back what it gave;
    the parent waits for it and returns that (or raises :class:`BranchError`)."""
    reader, writer = multiprocessing.Pipe(duplex=False)  # the objects travel as the process pool's do
    pid = os.fork()
    if pid == 0:  # the child: never returns
        reader.close()
        code = 0
        try:
            cfg, parts = run
            watch = observe(session, parts) if observe is not None else None
            summary, entry = run_episode(session, cfg, index, rng, quiet=True, parts=parts, resume=start,
                                         on_tick=watch[0] if watch else None)
            message: tuple[str, Any] = ("ok", (summary, entry, episode_trace(), watch[1]() if watch else None))
        except BaseException:  # noqa: BLE001 - everything goes back to the parent
            message, code = ("error", traceback.format_exc()), 1
        try:
            writer.send(message)
            writer.close()
        finally:
            os._exit(code)
    writer.close()
    try:
        kind, value = reader.recv()
    except EOFError:
        kind, value = "lost", None
    finally:
        reader.close()
        _, status = os.waitpid(pid, 0)
    if kind == "lost":
        raise BranchError(f"episode {index}: the branch's process ended with status {status} and sent nothing")
    if kind != "ok":
        raise BranchError(f"episode {index}: a branch failed:\n{value}")
    return value
