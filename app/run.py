"""``gws-run``: the tactile grasping pipeline as a behaviour tree, on the robot or (``--sim``) in
simulation.

Per episode: the tree is built (:func:`gws.app.tree.create_root`), set up with the robot, and ticked at
``run.tick_hz`` of robot time, drawn live on a terminal (a plain log otherwise). At the end: a summary per
episode, the success rate, the run record (HDF5) and log under ``run.record_dir``; ``--report`` writes the
same summary as JSON. Exit status: 0 when every episode ran to its end, 1 after a safe stop, 2 for bad
input, 130 after Ctrl-C, 143 after SIGTERM.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import shlex
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import py_trees
import yaml
from py_trees.common import Status
from rich.console import Console
from rich.table import Table

from gws.app.collection import truth_fields, watch_truth
from gws.app.config import Config, ConfigError, add_config_argument, load_config, non_negative_int
from gws.app.console import make_console
from gws.app.display import NullView, TreeView, rich_tree
from gws.app.sim_cli import class_figures, shape_classes
from gws.app.tree import TreeParts, create_root
from gws.app.wiring import Session, SimSession, episode_rng, open_session, tree_parts
from gws.behaviors.base import NAMESPACE
from gws.behaviors.trace import trace_line
from gws.config.atomic import write_json
from gws.data.records import EpisodeEntry, InteractionEntry, write_episodes
from gws.hal.errors import HalError
from gws.hal.types import mode_index

log = logging.getLogger("gws.run")

SHOWN_KEYS = ("trial", "estimate", "spread", "grasp", "mode", "p_stable", "trace", "success", "fault")


@dataclass
class EpisodeSummary:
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


class Interrupt:
    """SIGINT (Ctrl-C) and SIGTERM (``kill``, a process manager stopping the run) -> a flag the tick loop
    turns into ``/gws/fault`` (so the tree's safe stop runs and the record is written). A second signal
    raises KeyboardInterrupt at once. ``reason`` and ``exit_code`` (130 for SIGINT, 143 for SIGTERM) say
    which came first."""

    SIGNALS = {signal.SIGINT: ("interrupted (Ctrl-C)", 130), signal.SIGTERM: ("terminated (SIGTERM)", 143)}

    def __init__(self) -> None:
        self.count = 0
        self.reason, self.exit_code = "", 0
        self._old: dict[int, Any] = {}

    def __enter__(self) -> Interrupt:
        for sig in self.SIGNALS:
            self._old[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)

    def _handler(self, signum: int, frame: FrameType | None) -> None:
        self.count += 1
        if self.count == 1:
            self.reason, self.exit_code = self.SIGNALS.get(signal.Signals(signum), ("interrupted", 130))
        if self.count > 1:
            raise KeyboardInterrupt


def blackboard_values() -> dict[str, Any]:
    bb = py_trees.blackboard.Blackboard
    out: dict[str, Any] = {}
    for k in SHOWN_KEYS:
        key = f"{NAMESPACE}/{k}"
        if bb.exists(key):
            v = bb.get(key)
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


def _bb(key: str, default: Any = None) -> Any:
    full = f"{NAMESPACE}/{key}"
    return py_trees.blackboard.Blackboard.get(full) if py_trees.blackboard.Blackboard.exists(full) else default


def run_episode(session: Session, cfg: Config, index: int, rng: np.random.Generator, view_live: bool | None,
                interrupt: Interrupt, stream: Any = None, *, parts: TreeParts | None = None,
                location: str = "touch", placement: tuple[float, float, float] | None = None,
                instrument: Callable[[Any, int, Any], None] | None = None, viewer: Any = None,
                quiet: bool = False) -> tuple[EpisodeSummary, EpisodeEntry]:
    """Builds, sets up and ticks the tree for one episode; returns its summary and record. ``parts`` (the
    decision makers, loaded once) default to the config's; ``location="oracle"`` and ``placement`` (x, y,
    yaw of the object) are evaluation conditions (simulation only). ``instrument(root, index, robot)`` is
    called once the tree is set up (a fault drill arms itself there: :mod:`gws.app.faults`). ``viewer`` (a
    :class:`gws.app.view.LiveView`) is shown the episode after every tick. ``quiet``: no tree view nor
    status log at all (an evaluation's workers, whose log nobody reads: about 4 % of an episode's time)."""
    py_trees.blackboard.Blackboard.clear()
    truth = session.begin_episode(index, rng, placement=placement)
    monitor = watch_truth(session)  # the labeller's view of the grasps (simulation only); no node sees it
    # the oracle (the object's true position) goes to the oracle condition's leaf alone; every node gets the
    # judge, which refuses inside a decision (gws.hal.robot: the truth boundary)
    oracle = session.object_xy if location == "oracle" else None
    root = create_root(parts or tree_parts(cfg), location=location, oracle=oracle)
    tree = py_trees.trees.BehaviourTree(root)
    robot = session.robot
    tree.setup(timeout=30.0, robot=robot, judge=session.judge, rng=rng, on_event=session.on_event)
    if instrument is not None:
        instrument(root, index, robot)
    clock, period = robot.clock, 1.0 / cfg.run.tick_hz
    t0_sim, t0_wall = clock.now(), time.monotonic()
    deadline = t0_wall + cfg.run.episode_timeout_s
    localize = next((n for n in root.iterate() if n.name == "Localize"), None)
    located: tuple[float, float] | None = None  # where the object is when localization ends
    if viewer is not None:
        from gws.app.view import sim_truth

        viewer.begin_episode(index, root, robot, clock.now(), truth=sim_truth(session))
    tree_view = NullView() if quiet else TreeView(root, blackboard_values, live=view_live, stream=stream,
                                                  clock=clock.now)
    with tree_view as view:
        while True:
            if interrupt.count and _bb("fault") is None:
                py_trees.blackboard.Blackboard.set(f"{NAMESPACE}/fault", interrupt.reason or "interrupted")
            if time.monotonic() > deadline and _bb("fault") is None:
                py_trees.blackboard.Blackboard.set(
                    f"{NAMESPACE}/fault", f"episode timed out after {cfg.run.episode_timeout_s:g} s")
            tree.tick()
            if located is None and localize is not None and localize.status is Status.SUCCESS:
                located = session.object_xy()
            view.update(force=root.status is not Status.RUNNING)
            if viewer is not None:
                viewer.tick(clock.now())
            if root.status is not Status.RUNNING:
                break
            clock.sleep(period)
    if viewer is not None:
        viewer.end_episode(clock.now())
    tree.shutdown()
    fault = _bb("fault")
    success = bool(_bb("success", False)) and root.status is Status.SUCCESS
    outcome = "safe_stop" if root.status is not Status.SUCCESS else ("success" if success else "failure")
    estimate = _bb("estimate")
    err = pushed = None
    if located is not None and estimate is not None:
        err = float(np.hypot(estimate[0] - located[0], estimate[1] - located[1]))
        if truth.xy is not None:
            pushed = float(np.hypot(located[0] - truth.xy[0], located[1] - truth.xy[1]))
    records = _bb("records", []) or []
    trace = _bb("trace", []) or []
    summary = EpisodeSummary(index, truth.name, truth.group, outcome, success, len(records), err,
                             _bb("spread"), pushed, clock.now() - t0_sim, time.monotonic() - t0_wall, fault or "")
    entry = EpisodeEntry(
        id=f"{index:04d}", seed=int(session.seed), outcome=outcome, success=success,
        interactions=[dataclasses.replace(_interaction(r, j, float(robot.sensors.rate_hz),
                                                       trace[j] if j < len(trace) else {}),
                                          **truth_fields(monitor, r))
                      for j, r in enumerate(records)],
        probes=_bb("probes", []) or [], beliefs=_bb("beliefs", []) or [], object_name=truth.name,
        object_material=truth.material, object_set=truth.set_name, object_group=truth.group,
        true_pose=truth.pose, estimate=estimate, localization_error=err, fault=fault or "",
        sim_time_s=summary.sim_time_s, wall_time_s=summary.wall_time_s)
    if monitor is not None:
        monitor.close()
    return summary, entry


def _interaction(record: Any, j: int, rate_hz: float, trial: dict[str, Any]) -> InteractionEntry:
    """One trial as the run record keeps it: the record, and from the trace its adjustment and p. A grasp
    that was never lifted has no label (``lifted`` False, success False)."""
    return InteractionEntry(
        kind="initial" if j == 0 else "regrasp", pose=tuple(record.pose.as_array()), mode=record.mode.label,
        mode_index=mode_index(record.mode), t=record.t, haptics=record.haptics, controls=record.controls,
        success=bool(record.success), events=dict(record.events), adjustment=trial.get("adjustment"),
        p_stable=trial.get("p"), frames=getattr(record, "frames", {}) or {}, rate_hz=rate_hz,
        lifted=bool(getattr(record, "lifted", True)))


def print_summary(console: Console, summaries: list[EpisodeSummary]) -> None:
    table = Table(title="gws-run episodes")
    for col in ("#", "object", "set", "outcome", "trials", "loc. error", "pushed", "time (sim / wall)"):
        table.add_column(col)
    for s in summaries:
        err = "-" if s.localization_error_m is None else f"{100 * s.localization_error_m:.1f} cm"
        pushed = "-" if s.pushed_m is None else f"{100 * s.pushed_m:.1f} cm"
        table.add_row(str(s.episode), s.object, s.group or "-", s.outcome, str(s.trials), err, pushed,
                      f"{s.sim_time_s:.1f} s / {s.wall_time_s:.1f} s")
    console.print(table)
    console.print(totals_line(summaries))
    for c, v in totals(summaries)["localization_by_class"].items():
        console.print(f"  localization, {c}: mean {100 * v['mean_m']:.2f} cm, median {100 * v['median_m']:.2f} cm, "
                      f"90th percentile {100 * v['p90_m']:.2f} cm over {v['episodes']} episodes")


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


def totals_line(summaries: list[EpisodeSummary]) -> str:
    t = totals(summaries)
    if not t["episodes"]:
        return "no episodes"
    err = t["mean_localization_error_m"]
    err_txt = f", mean localization error {100 * err:.2f} cm" if err is not None else ""
    by = "".join(f", set {g}: {100 * r:.0f} %" for g, r in t["success_rate_by_group"].items())
    return (f"success rate {100 * t['success_rate']:.1f} % ({t['successes']}/{t['episodes']}){by}"
            f"{err_txt}, mean trials {t['mean_trials']:.2f}")


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="gws-run", description=__doc__.split("\n\n")[0])
    ap.add_argument("--sim", action="store_true", help="run on the simulated robot (pybullet)")
    add_config_argument(ap)
    ap.add_argument("--episodes", type=int, default=1, help="episodes to run (default 1)")
    ap.add_argument("--objects", help="object set for --sim: a shipped name (test, set_a, ...) or a file")
    ap.add_argument("--seed", type=non_negative_int, help="seed of object placement and policies (default: sim.seed)")
    ap.add_argument("--gui", action="store_true", help="--sim: open the pybullet GUI")
    ap.add_argument("--report", type=Path, help="write the summary as JSON to this file")
    ap.add_argument("--render-tree", action="store_true", help="print the tree's structure and exit")
    ap.add_argument("--plots", type=Path, help="write a belief plot per episode (PNG) into this folder")
    ap.add_argument("--record-dir", type=Path, help="override run.record_dir")
    ap.add_argument("--no-record", action="store_true",
                    help="write nothing under run.record_dir (no run record, no log)")
    ap.add_argument("--plain", action="store_true", help="plain log instead of the live tree")
    ap.add_argument("--dry", action="store_true", help="plan and log every arm motion, move no arm (arm.dry_run)")
    ap.add_argument("--inject", metavar="KIND@STAGE[:EPISODE]",
                    help="--sim: a fault drill, e.g. sensor_unplug@grasp (gws.app.faults: the kinds and stages)")
    ap.add_argument("--view", choices=("rerun",),
                    help="stream the episode to a 3-D view (rerun, the optional extra viz: docs/view.md)")
    ap.add_argument("--save", type=Path, metavar="FILE.rrd", help="--view rerun: write the recording to this file "
                    "instead of spawning a viewer")
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.save is not None and args.view is None:
        ap.error("--save needs --view rerun")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    args.command_line = shlex.join(["gws-run", *(sys.argv[1:] if argv is None else argv)])
    console, err = make_console(), make_console(stderr=True)
    try:
        cfg = load_config(args.config)
    except ConfigError as e:
        err.print(f"gws-run: {e}", markup=False, highlight=False, soft_wrap=True)
        return 2
    if args.dry:
        if not hasattr(cfg.arm, "dry_run"):
            err.print(f"gws-run: --dry needs an arm that can run dry (arm.type={cfg.arm.type} cannot)",
                      markup=False, highlight=False)
            return 2
        cfg = cfg.with_overrides(arm={"dry_run": True})
    try:  # the decision makers load now (a learned one's checkpoint too), so a bad one stops before the robot
        parts = tree_parts(cfg)
    except (ConfigError, ValueError) as e:
        err.print(f"gws-run: {e}", markup=False, highlight=False, soft_wrap=True)
        return 2
    if args.render_tree:
        console.print(rich_tree(create_root(parts), with_status=False))
        return 0
    drill = None
    if args.inject:
        from gws.app.faults import Drill, DrillError

        try:
            if not args.sim:
                raise DrillError("--inject needs --sim: a fault drill runs on the simulated robot")
            drill = Drill.parse(args.inject)
        except DrillError as e:
            err.print(f"gws-run: {e}", markup=False, highlight=False, soft_wrap=True)
            return 2
    seed = cfg.sim.seed if args.seed is None else args.seed
    if args.sim:  # the object set is checked now, before anything is created or started
        from gws.sim_backend.object_set import ObjectSetError, load_object_set
        from gws.sim_backend.spawn import check_object_set

        try:
            check_object_set(load_object_set(args.objects or cfg.sim.objects))
        except (ObjectSetError, ConfigError, ValueError) as e:
            err.print(f"gws-run: {e}", markup=False, highlight=False, soft_wrap=True)
            return 2
    viewer = None
    if args.view:  # before the robot starts: a missing extra or a bad --save path stops here
        from gws.app.view import LiveView, ViewError, open_recording

        try:
            viewer = LiveView(open_recording(args.save), cfg.workspace)
        except ViewError as e:
            err.print(f"gws-run: {e}", markup=False, highlight=False, soft_wrap=True)
            return 2
    run_dir: Path | None = None
    handler: logging.Handler | None = None
    if not args.no_record:
        base = Path(args.record_dir or cfg.run.record_dir)
        run_dir = _unique(base / time.strftime("%Y%m%d-%H%M%S"))
        try:
            run_dir.mkdir(parents=True)
        except OSError as e:
            if viewer is not None:
                viewer.close()
            err.print(f"gws-run: run.record_dir {base}: cannot create the run's folder {run_dir.name} there "
                      f"({e.strerror or e}): expected a writable folder (or --record-dir DIR, or --no-record)",
                      markup=False, highlight=False, soft_wrap=True)
            return 2
        handler = logging.FileHandler(run_dir / "run.log")
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        logging.getLogger("gws").addHandler(handler)
    logging.getLogger("gws").setLevel(logging.INFO)
    try:
        return _run(args, cfg, seed, run_dir, console, err, drill, viewer)
    finally:
        if viewer is not None:
            viewer.close()
        if handler is not None:
            logging.getLogger("gws").removeHandler(handler)
            handler.close()


def _run(args: argparse.Namespace, cfg: Config, seed: int, run_dir: Path | None, console: Console,
         err: Console, drill: Any = None, viewer: Any = None) -> int:
    """The episodes, the summary and the report; the run record and log go to ``run_dir`` (None: none);
    ``drill`` (a :class:`gws.app.faults.Drill`) is armed in each episode; ``viewer`` is shown each one."""
    log.info("gws-run %s in %s, seed %d, config %s", "--sim" if args.sim else "(robot)",
             run_dir or "(no record)", seed, cfg.source)
    summaries: list[EpisodeSummary] = []
    entries: list[EpisodeEntry] = []
    code, reason = 0, ""
    live = False if args.plain else None
    with Interrupt() as interrupt:  # from here on, Ctrl-C is turned into the tree's safe stop
        try:
            session = open_session(cfg, sim=args.sim, gui=args.gui, seed=seed, objects=args.objects)
        except (ConfigError, ValueError) as e:
            err.print(f"gws-run: {e}", markup=False, highlight=False)
            return 2
        except HalError as e:
            err.print(f"gws-run: cannot start the robot: {e}", markup=False, highlight=False)
            return 1
        if drill is not None:
            from gws.app.faults import DrillError

            try:
                drill.check_robot(session.robot)
            except DrillError as e:
                session.close()
                err.print(f"gws-run: {e}", markup=False, highlight=False, soft_wrap=True)
                return 2
        classes = shape_classes(cfg, session.object_set, args.episodes) if isinstance(session, SimSession) else {}
        try:
            session.start()
            for i in range(args.episodes):
                if interrupt.count:
                    code, reason = interrupt.exit_code, interrupt.reason
                    break
                summary, entry = run_episode(session, cfg, i, episode_rng(seed, i), live, interrupt,
                                             instrument=None if drill is None else drill.attach, viewer=viewer)
                if classes:
                    summary = dataclasses.replace(summary, shape_class=classes.get(summary.object, ""))
                summaries.append(summary)
                entries.append(entry)
                log.info("episode %d: %s", i, json.dumps(asdict(summary)))
                if args.plots and entry.beliefs:
                    from gws.app.plots import plot_beliefs

                    plot_beliefs(args.plots / f"episode_{i:04d}_belief.png", entry.probes, entry.beliefs,
                                 cfg.workspace.center, cfg.workspace.size,
                                 None if entry.true_pose is None else entry.true_pose[:2],
                                 title=f"episode {i}: {summary.object}")
                if summary.outcome == "safe_stop":
                    code = interrupt.exit_code if interrupt.count else 1
                    reason = summary.reason
                    break
        except KeyboardInterrupt:
            code, reason = interrupt.exit_code or 130, "interrupted twice: stopped at once"
        except HalError as e:
            code, reason = 1, f"device error: {e}"
        finally:
            if drill is not None:
                drill.close()
            problems = session.close()
            if problems:
                log.error("safe stop problems: %s", "; ".join(problems))
            if entries and run_dir is not None:
                write_episodes(run_dir / "episodes.h5", entries, config_yaml=yaml.safe_dump(asdict_config(cfg)))
    if summaries:
        print_summary(console, summaries)
    if drill is not None and drill.fired_at is None and not code:
        code, reason = 1, f"the fault drill {args.inject} never fired: stage {drill.stage} did not run in episode " \
                          f"{drill.episode}"
    report = {"command": args.command_line, "objects": args.objects, "config": cfg.source, "seed": seed,
              "run_dir": None if run_dir is None else str(run_dir),
              "exit_code": code,
              "reason": reason, "episodes": [asdict(s) for s in summaries], "totals": totals(summaries)}
    if drill is not None:
        report["drill"] = {"kind": drill.kind, "stage": drill.stage, "episode": drill.episode,
                           "fired_at_s": drill.fired_at,
                           "aftermath": None if drill.aftermath is None else asdict(drill.aftermath)}
    if args.report:
        write_json(args.report, report)
    if run_dir is not None:
        console.print(f"run record: {run_dir}", highlight=False)
    if code:
        log.error("stopped: %s", reason)
        err.print(f"gws-run: safe stop: {reason}", markup=False, highlight=False, soft_wrap=True)
    return code


def asdict_config(cfg: Config) -> dict[str, Any]:
    return {k: v for k, v in asdict(cfg).items() if k != "source"}


def _unique(path: Path) -> Path:
    candidate, n = path, 1
    while candidate.exists():
        n += 1
        candidate = path.with_name(f"{path.name}-{n}")
    return candidate


if __name__ == "__main__":
    sys.exit(main())
