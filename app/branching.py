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
from collections.abc import Callable, Hashable, Sequence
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
                 observe: Observer | None = None, initial: Sequence[Hashable] | None = None) -> list[Outcome]:
    """Episode ``index`` under each of ``runs`` (configurations and decision makers that differ only from
    the first stage after localization on), the scan made once; per run, in their order, what it gave.

    ``initial[k]`` names run k's initial grasp (e.g. its policy's type): runs with the same one also share
    the initial grasp, and part once it has closed. The first run of each kind goes on from the first run's
    localization (a fork at the ``localized`` branch point), the others of its kind from its initial grasp
    (at ``grasped``). Each episode runs on a robot of its own from ``open_session()`` (a fresh simulated
    robot: a branch has its parent's, copied at the fork) and ``rng_of()``, the episode's random generator,
    made anew for each start. ``observe`` watches each run's episode (in its own process for a branch)."""
    kinds = list(initial) if initial is not None else list(range(len(runs)))
    outcomes: dict[int, Outcome] = {}
    if can_branch() and len(runs) > 1:
        outcomes.update(_run(open_session(), runs, 0, kinds, index, rng_of(), None, location, placement, observe))
    for k in range(len(runs)):  # never branched (a fork point not reached, or no fork): from the start, alone
        if k not in outcomes:
            outcomes.update(_run(open_session(), runs, k, [None] * len(runs), index, rng_of(), None, location,
                                 placement, observe, alone=True))
    return [outcomes[k] for k in range(len(runs))]


def _run(session: Session, runs: Sequence[tuple[Config, TreeParts]], k: int, kinds: Sequence[Hashable],
         index: int, rng: np.random.Generator, start: EpisodeStart | None, location: str,
         placement: tuple[float, float, float] | None, observe: Observer | None,
         alone: bool = False) -> dict[int, Outcome]:
    """Run ``k``'s episode (from the start, or resumed from ``start``) and, by forks at its branch points,
    those of the runs that go on from it: from its localization (started fresh only: the first run of each
    other kind) and from its initial grasp (the other runs of its kind). Returns what each gave, by run."""
    out: dict[int, Outcome] = {}
    first_of_kind = {kinds[j]: j for j in reversed(range(len(runs)))}
    own_kind = [j for j in range(len(runs)) if j != k and kinds[j] == kinds[k]]
    other_kinds = [j for j in range(len(runs)) if j != k and first_of_kind[kinds[j]] == j and kinds[j] != kinds[k]]

    def branch(here: EpisodeStart) -> None:
        if alone:
            return
        if here.stage == "localized" and start is None:
            for j in other_kinds:
                out.update(_in_child(session, runs, j, kinds, index, rng, here, location, placement, observe))
        elif here.stage == "grasped":
            for j in own_kind:
                out.update(_in_child(session, runs, j, [None] * len(runs), index, rng, here, location, placement,
                                     observe))

    cfg, parts = runs[k]
    try:
        if start is None:
            session.start()
        watch = observe(session, parts) if observe is not None else None
        summary, entry = run_episode(session, cfg, index, rng, quiet=True, parts=parts, location=location,
                                     placement=placement, branch=branch, resume=start,
                                     on_tick=watch[0] if watch else None)
        out[k] = (summary, entry, episode_trace(), watch[1]() if watch else None)
    finally:
        if start is None:
            session.close()
    return out


def _in_child(session: Session, runs: Sequence[tuple[Config, TreeParts]], k: int, kinds: Sequence[Hashable],
              index: int, rng: np.random.Generator, start: EpisodeStart, location: str,
              placement: tuple[float, float, float] | None, observe: Observer | None) -> dict[int, Outcome]:
    """Forks; the child goes on with run ``k``'s episode from ``start`` (forking again at its own branch
    points) and sends back what it and its branches gave; the parent waits for it and returns that (or
    raises :class:`BranchError`)."""
    reader, writer = multiprocessing.Pipe(duplex=False)  # the objects travel as the process pool's do
    pid = os.fork()
    if pid == 0:  # the child: never returns
        reader.close()
        code = 0
        try:
            message: tuple[str, Any] = ("ok", _run(session, runs, k, kinds, index, rng, start, location, placement,
                                                   observe))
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
