"""Running episodes: one episode's tree built, set up and ticked on a session, and a run of them.

:func:`run_episode` is one episode: a fresh tree on the session's robot, ticked at ``run.tick_hz`` of
robot time until it ends, then its :class:`EpisodeSummary` and its run record. :func:`run_session` runs
episodes 0..n-1 of a session and stops at the first safe stop; ``gws-run`` (:mod:`gws.app.run`) and the
Python API (:func:`gws.run_episodes`) both go through it. Callbacks see every tick (:class:`Tick`), every
trial once it is over (:class:`Trial`) and every episode; the live tree view, the 3-D view, signals and
fault drills are what the command adds.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status

from gws.app.config import Config
from gws.app.display import NullView, TreeView
from gws.app.interrupts import DriverBoard, Interrupt
from gws.app.sim_cli import class_figures, shape_classes
from gws.app.tree import TreeParts, create_root
from gws.app.wiring import Session, SimSession, episode_rng, tree_parts, truth_fields, watch_truth
from gws.behaviors.trace import trace_line
from gws.data.records import EpisodeEntry, InteractionEntry
from gws.hal.errors import HalError
from gws.hal.types import mode_index

log = logging.getLogger("gws.run")  # gws-run's log: run.log names its lines so

SHOWN_KEYS = ("trial", "estimate", "spread", "grasp", "mode", "p_stable", "trace", "success", "fault")


@dataclass
class EpisodeSummary:
    """One episode in figures: what gws-run's table and report show per episode.

    Attributes:
        episode: the episode's index.
        object: the object's name ("" on the robot).
        group: the object's set (A or B) where it has one.
        outcome: ``success``, ``failure`` (the episode ran to its end, the object not held) or ``safe_stop``.
        success: whether the object was held at the end.
        trials: grasps made, the initial one included.
        localization_error_m: the estimate's distance from the object when localization ended (m).
        spread_m: the belief's spread at the estimate (m).
        pushed_m: how far the scans moved the object (m; simulation only).
        sim_time_s: robot time the episode took (s).
        wall_time_s: wall-clock time it took (s).
        reason: why a safe stop happened ("" otherwise).
        shape_class: round, elongated or light (simulation only).
    """

    episode: int
    object: str
    group: str
    outcome: str
    success: bool
    trials: int
    localization_error_m: float | None
    """Estimate vs where the object is when localization ends (the scans may have pushed it)."""
    spread_m: float | None
    pushed_m: float | None
    """How far the scans moved the object (simulation only)."""
    sim_time_s: float
    wall_time_s: float
    reason: str = ""
    shape_class: str = ""
    """round, elongated or light (simulation only: :func:`gws.app.sim_cli.shape_class`)."""


@dataclass(frozen=True)
class Tick:
    """One tick of an episode's tree, as ``on_tick`` sees it, just after the tick.

    Attributes:
        episode: the episode's index.
        count: the ticks of this episode so far, this one included.
        time_s: robot time since the episode's tree started, in seconds.
        root: the tree's root behaviour (``root.status``; ``root.iterate()`` walks the nodes).
        robot: the :class:`~gws.hal.robot.Robot` the tree runs on.
    """

    episode: int
    count: int
    time_s: float
    root: Any
    robot: Any


@dataclass(frozen=True)
class Trial:
    """One grasp of an episode's re-grasp loop, as ``on_trial`` sees it once it is over (the next grasp
    has begun, or the episode has ended).

    Attributes:
        episode: the episode's index.
        index: 0 for the initial grasp, k for the k-th re-grasp.
        trace: the trial's trace entry (:mod:`gws.behaviors.trace`: grasp, mode, adjustment, p, decision,
            lifted, held, ...).
        record: the grasp's :class:`~gws.skills.interaction.GraspRecord` (pose, haptics, controls, events),
            or None when the grasp has none.
    """

    episode: int
    index: int
    trace: dict[str, Any]
    record: Any = None


READ_KEYS = (*SHOWN_KEYS, "records", "probes", "beliefs")
"""What an episode's driver reads from ``/gws`` once the tree has run (or to show it): through its own
registered client, as the leaves do."""


class EpisodeBoard(DriverBoard):
    """The episode driver's blackboard client: reads :data:`READ_KEYS`, writes only ``fault`` (an interrupt
    or the episode's time limit becomes the tree's safe stop). Made after the blackboard is cleared."""

    def __init__(self) -> None:
        super().__init__("episode", READ_KEYS)

    def values(self) -> dict[str, Any]:
        """What the tree view shows of the blackboard (:data:`SHOWN_KEYS`), formatted."""
        out: dict[str, Any] = {}
        for k in SHOWN_KEYS:
            if self.client.exists(k):
                v = self.client.get(k)
                if k == "grasp" and v is not None:
                    v = f"({v.x:.3f}, {v.y:.3f}, {v.z:.3f}, {math.degrees(v.theta):.0f}°)"
                elif k == "mode" and v is not None:
                    v = v.label
                elif k == "spread" and v is not None:
                    v = f"{100 * v:.2f} cm"
                elif k == "trace":
                    v = " | ".join(trace_line(e) for e in (v or []))
                out[k] = v
        return out


def run_episode(session: Session, cfg: Config, index: int, rng: np.random.Generator, view_live: bool | None = False,
                interrupt: Interrupt | None = None, stream: Any = None, *, parts: TreeParts | None = None,
                location: str = "touch", placement: tuple[float, float, float] | None = None,
                instrument: Callable[[Any, int, Any], None] | None = None, viewer: Any = None,
                quiet: bool = False, on_tick: Callable[[Tick], None] | None = None,
                on_trial: Callable[[Trial], None] | None = None,
                branch: Callable[[EpisodeStart], None] | None = None,
                resume: EpisodeStart | None = None) -> tuple[EpisodeSummary, EpisodeEntry]:
    """Builds, sets up and ticks the tree for one episode; returns its summary and record. ``parts`` (the
    decision makers, loaded once) default to the config's; ``location="oracle"`` and ``placement`` (x, y,
    yaw of the object) are evaluation conditions (simulation only). ``instrument(root, index, robot)`` is
    called once the tree is set up (a fault drill arms itself there: :mod:`gws.app.faults`). ``viewer`` (a
    :class:`gws.app.view.LiveView`) is shown the episode after every tick. ``quiet``: no tree view nor
    status log at all (an evaluation's workers, whose log nobody reads: about 4 % of an episode's time).
    ``interrupt`` (a command's :class:`Interrupt`): a signal becomes the tree's safe stop. ``on_tick`` is
    called after every tick, ``on_trial`` once per trial when it is over.

    ``branch(start)`` is called at the episode's two branch points, each once, with the episode's
    :class:`EpisodeStart` there (``start.stage``): ``localized``, when the first stage after localization is
    about to begin (the height by touch or the initial grasp: its leaf's first ``initialise``, inside that
    tick), and ``grasped``, when the initial grasp has closed (its leaf's first SUCCESS). The evaluation forks
    there to go on under other decision makers (:mod:`gws.app.branching`). ``resume`` (such a start) goes
    on with the episode from that moment, in a tree of ``parts`` whose localization stage is the estimate
    already on the blackboard (``location="localized"``) and, from ``grasped``, whose initial grasp is the
    one on the blackboard: no new scene, no new scan, no new initial grasp."""
    if resume is None:
        py_trees.blackboard.Blackboard.clear()
        board = EpisodeBoard()
        truth = session.begin_episode(index, rng, placement=placement)
        monitor = watch_truth(session)  # the labeller's view of the grasps (simulation only); no node sees it
    else:
        board, truth, monitor = resume.board, resume.truth, resume.monitor
        location = "localized"
    # the oracle (the object's true position) goes to the oracle condition's leaf alone; every node gets the
    # judge, which refuses inside a decision (gws.hal.robot: the truth boundary)
    oracle = session.object_xy if location == "oracle" else None
    grasped = resume is not None and resume.stage == "grasped"
    root = create_root(parts or tree_parts(cfg), location=location, oracle=oracle, grasped=grasped)
    tree = py_trees.trees.BehaviourTree(root)
    robot = session.robot
    tree.setup(timeout=30.0, robot=robot, judge=session.judge, rng=rng, on_event=session.on_event)
    if instrument is not None:
        instrument(root, index, robot)
    clock, period = robot.clock, 1.0 / cfg.run.tick_hz
    if resume is None:
        t0_sim, t0_wall = clock.now(), time.monotonic()
        deadline = t0_wall + cfg.run.episode_timeout_s
    else:
        t0_sim, t0_wall, deadline = resume.t0_sim, resume.t0_wall, resume.deadline
    localize = next((n for n in root.iterate() if n.name == "Localize"), None)  # localization error measured
    if resume is not None:  # measured as the episode it goes on from measured it
        localize = next((n for n in root.iterate() if n.name == "Localized"), None) if resume.localized else None
    located: tuple[float, float] | None = None  # where the object is when localization ends
    if grasped:
        located = resume.located  # type: ignore[union-attr]
    if branch is not None:
        def start(stage: str) -> EpisodeStart:
            return EpisodeStart(board, truth, monitor, t0_sim, t0_wall, deadline, localize is not None, stage,
                                located)

        _call_at_branch_points(root, lambda: branch(start("localized")), lambda: branch(start("grasped")))
    if viewer is not None:
        from gws.app.view import sim_truth

        viewer.begin_episode(index, root, robot, clock.now(), truth=sim_truth(session))
    tree_view = NullView() if quiet else TreeView(root, board.values, live=view_live, stream=stream,
                                                  clock=clock.now)
    ticks = trials = 0
    with tree_view as view:
        while True:
            if interrupt is not None and interrupt.count:
                board.raise_fault(interrupt.reason or "interrupted")
            if time.monotonic() > deadline:
                board.raise_fault(f"episode timed out after {cfg.run.episode_timeout_s:g} s")
            tree.tick()
            if located is None and localize is not None and localize.status is Status.SUCCESS:
                located = session.object_xy()
            view.update(force=root.status is not Status.RUNNING)
            if viewer is not None:
                viewer.tick(clock.now())
            ticks += 1
            if on_tick is not None:
                on_tick(Tick(index, ticks, clock.now() - t0_sim, root, robot))
            if on_trial is not None:
                trials = _trials_over(board, on_trial, index, trials, ended=False)
            if root.status is not Status.RUNNING:
                break
            clock.sleep(period)
    if viewer is not None:
        viewer.end_episode(clock.now())
    tree.shutdown()
    fault = board.get("fault")
    success = bool(board.get("success", False)) and root.status is Status.SUCCESS
    outcome = "safe_stop" if root.status is not Status.SUCCESS else ("success" if success else "failure")
    estimate = board.get("estimate")
    err = pushed = None
    if located is not None and estimate is not None:
        err = float(np.hypot(estimate[0] - located[0], estimate[1] - located[1]))
        if truth.xy is not None:
            pushed = float(np.hypot(located[0] - truth.xy[0], located[1] - truth.xy[1]))
    records = board.get("records", []) or []
    trace = board.get("trace", []) or []
    if on_trial is not None:
        _trials_over(board, on_trial, index, trials, ended=True)
    summary = EpisodeSummary(index, truth.name, truth.group, outcome, success, len(records), err,
                             board.get("spread"), pushed, clock.now() - t0_sim, time.monotonic() - t0_wall, fault or "")
    entry = EpisodeEntry(
        id=f"{index:04d}", seed=int(session.seed), outcome=outcome, success=success,
        interactions=[dataclasses.replace(_interaction(r, j, float(robot.sensors.rate_hz),
                                                       trace[j] if j < len(trace) else {}),
                                          **truth_fields(monitor, r))
                      for j, r in enumerate(records)],
        probes=board.get("probes", []) or [], beliefs=board.get("beliefs", []) or [], object_name=truth.name,
        object_material=truth.material, object_set=truth.set_name, object_group=truth.group,
        true_pose=truth.pose, estimate=estimate, localization_error=err, fault=fault or "",
        sim_time_s=summary.sim_time_s, wall_time_s=summary.wall_time_s)
    if monitor is not None:
        monitor.close()
    return summary, entry


@dataclass(frozen=True)
class EpisodeStart:
    """An episode as it began, for a branch of it to go on in another tree (:func:`run_episode`'s ``branch``
    and ``resume``): its blackboard client, the scene's truth (the labeller's), the truth monitor and its
    clocks."""

    board: EpisodeBoard
    truth: Any
    monitor: Any
    t0_sim: float
    t0_wall: float
    deadline: float
    localized: bool
    """Whether the episode measures its localization error (a touch episode: its Localize leaf)."""
    stage: str = "localized"
    """Where the episode branched: ``localized`` (before the first stage after localization) or ``grasped``
    (the initial grasp closed)."""
    located: tuple[float, float] | None = None
    """Where the object was when localization ended (the evaluation's truth), once known."""


def _call_at_branch_points(root: py_trees.behaviour.Behaviour, localized: Callable[[], None],
                           grasped: Callable[[], None]) -> None:
    """Calls ``localized()`` once, just before the first leaf after localization begins (its first
    ``initialise``: the height by touch where the initial policy measures it, else the initial grasp), and
    ``grasped()`` once, when the initial grasp's leaf first succeeds (inside its ``update``)."""
    from gws.behaviors.grasp import InitialGrasp
    from gws.behaviors.height import MeasureHeight

    nodes = list(root.iterate())
    initial = next((n for n in nodes if isinstance(n, InitialGrasp)), None)
    if initial is None:  # resumed after the initial grasp: no branch point left
        return
    first = next((n for n in nodes if isinstance(n, MeasureHeight)), None) or initial
    initialise, update = first.initialise, initial.update

    def initialise_first() -> None:
        first.initialise = initialise  # type: ignore[method-assign]
        localized()
        initialise()

    def update_until_grasped() -> Status:
        status = update()
        if status is Status.SUCCESS:
            initial.update = update  # type: ignore[method-assign]
            grasped()
        return status

    first.initialise = initialise_first  # type: ignore[method-assign]
    initial.update = update_until_grasped  # type: ignore[method-assign]


def _trials_over(board: EpisodeBoard, on_trial: Callable[[Trial], None], episode: int, done: int, *,
                 ended: bool) -> int:
    """Hands ``on_trial`` each trial of the trace past the first ``done`` that is over: a trial is over once
    the next one has begun, the last one when the episode has ended. Returns how many are handed over now."""
    trace = board.get("trace", []) or []
    records = board.get("records", []) or []
    over = len(trace) if ended else len(trace) - 1
    for k in range(done, over):
        on_trial(Trial(episode, k, dict(trace[k]), records[k] if k < len(records) else None))
    return max(done, over)


def _interaction(record: Any, j: int, rate_hz: float, trial: dict[str, Any]) -> InteractionEntry:
    """One trial as the run record keeps it: the record, from the trace its adjustment and p, and the trace
    entry itself (``decision``: what was decided and why). A grasp that was never lifted has no label
    (``lifted`` False, success False)."""
    return InteractionEntry(
        kind="initial" if j == 0 else "regrasp", pose=tuple(record.pose.as_array()), mode=record.mode.label,
        mode_index=mode_index(record.mode), t=record.t, haptics=record.haptics, controls=record.controls,
        success=bool(record.success), events=dict(record.events), adjustment=trial.get("adjustment"),
        p_stable=trial.get("p"), frames=getattr(record, "frames", {}) or {}, rate_hz=rate_hz,
        lifted=bool(getattr(record, "lifted", True)), decision=dict(trial))


@dataclass
class RunResult:
    """What a run of episodes gave, filled in as it goes.

    Attributes:
        summaries: per episode run, its :class:`EpisodeSummary` (object, outcome, success, trials,
            localization error, times).
        records: per episode run, its run record (:class:`~gws.data.records.EpisodeEntry`: the trials'
            haptics, poses and decisions, the scans, the beliefs), as ``episodes.h5`` keeps it.
        exit_code: 0 when every episode ran to its end; 1 after a safe stop or a device error; 130 or 143
            after a signal (gws-run's exit status).
        reason: why the run stopped early ("" when it did not).
    """

    summaries: list[EpisodeSummary] = field(default_factory=list)
    records: list[EpisodeEntry] = field(default_factory=list)
    exit_code: int = 0
    reason: str = ""

    @property
    def totals(self) -> dict[str, Any]:
        """The run's figures, as gws-run's report has them (:func:`totals`)."""
        return totals(self.summaries)


def run_session(session: Session, cfg: Config, episodes: int, seed: int, *, result: RunResult | None = None,
                interrupt: Interrupt | None = None, live: bool | None = False, quiet: bool = False,
                instrument: Callable[[Any, int, Any], None] | None = None, viewer: Any = None,
                on_tick: Callable[[Tick], None] | None = None, on_trial: Callable[[Trial], None] | None = None,
                on_episode: Callable[[EpisodeSummary, EpisodeEntry], None] | None = None,
                parts: TreeParts | None = None) -> RunResult:
    """Starts ``session`` and runs its episodes 0 to ``episodes - 1`` (episode i on :func:`episode_rng`
    (seed, i)), stopping after the first that ends in a safe stop; the session is left open.

    ``result`` is filled in as the episodes end (so what ran is kept when an error goes on); ``interrupt``
    (the command's :class:`Interrupt`) turns a signal into the tree's safe stop and ends the run; ``live``,
    ``quiet``, ``instrument`` and ``viewer`` go to :func:`run_episode`; ``on_tick`` and ``on_trial`` see
    every tick and trial, ``on_episode(summary, record)`` every episode. ``parts`` (the decision makers,
    default: the config's) are built once for every episode. A device error ends the run (exit code 1);
    without ``interrupt`` a KeyboardInterrupt goes on."""
    result = RunResult() if result is None else result
    parts = tree_parts(cfg) if parts is None else parts
    classes = shape_classes(cfg, session.object_set, episodes) if isinstance(session, SimSession) else {}
    try:
        session.start()
        for i in range(episodes):
            if interrupt is not None and interrupt.count:
                result.exit_code, result.reason = interrupt.exit_code, interrupt.reason
                break
            summary, entry = run_episode(session, cfg, i, episode_rng(seed, i), live, interrupt, instrument=instrument,
                                         viewer=viewer, quiet=quiet, on_tick=on_tick, on_trial=on_trial, parts=parts)
            if classes:
                summary = dataclasses.replace(summary, shape_class=classes.get(summary.object, ""))
            result.summaries.append(summary)
            result.records.append(entry)
            log.info("episode %d: %s", i, json.dumps(asdict(summary)))
            if on_episode is not None:
                on_episode(summary, entry)
            if summary.outcome == "safe_stop":
                result.exit_code = interrupt.exit_code if interrupt is not None and interrupt.count else 1
                result.reason = summary.reason
                break
    except KeyboardInterrupt:
        if interrupt is None:
            raise
        result.exit_code, result.reason = interrupt.exit_code or 130, "interrupted twice: stopped at once"
    except HalError as e:
        result.exit_code, result.reason = 1, f"device error: {e}"
    return result


def totals(summaries: list[EpisodeSummary]) -> dict[str, Any]:
    n = len(summaries)
    errs = [s.localization_error_m for s in summaries if s.localization_error_m is not None]
    out: dict[str, Any] = {
        "episodes": n,
        "successes": sum(s.success for s in summaries),
        "success_rate": (sum(s.success for s in summaries) / n) if n else None,
        "safe_stops": sum(s.outcome == "safe_stop" for s in summaries),
        "mean_localization_error_m": float(np.mean(errs)) if errs else None,
        "mean_trials": float(np.mean([s.trials for s in summaries])) if n else None,
    }
    located = [s for s in summaries if s.localization_error_m is not None]
    out["localization_by_class"] = class_figures(
        [{"shape_class": s.shape_class, "error_m": s.localization_error_m} for s in located])
    groups = sorted({s.group for s in summaries if s.group})
    out["success_rate_by_group"] = {g: float(np.mean([s.success for s in summaries if s.group == g]))
                                    for g in groups}
    return out

