"""``gws-run``: the tactile grasping pipeline as a behaviour tree, on the robot or (``--sim``) in
simulation.

Per episode: the tree is built (:func:`gws.app.tree.create_root`), set up with the robot, and ticked at
``run.tick_hz`` of robot time (:mod:`gws.app.episodes`), drawn live on a terminal (a plain log otherwise).
At the end: a summary per episode, the success rate, the run record (HDF5) and log under
``run.record_dir``; ``--report`` writes the same summary as JSON. Exit status: 0 when every episode ran to
its end, 1 after a safe stop, 2 for bad input, 130 after Ctrl-C, 143 after SIGTERM.
"""

from __future__ import annotations

import argparse
import logging
import shlex
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import yaml
from rich.console import Console
from rich.table import Table

from gws.app.config import Config, ConfigError, add_config_options, load_config, non_negative_int
from gws.app.console import make_console
from gws.app.display import rich_tree
from gws.app.episodes import EpisodeSummary, Interrupt, RunResult, run_session, totals
from gws.app.tree import TreeParts, create_root
from gws.app.wiring import open_session, tree_parts
from gws.config.atomic import write_json
from gws.data.records import EpisodeEntry, write_episodes
from gws.hal.errors import HalError

__all__ = ["Interrupt", "main", "print_summary", "totals_line"]

log = logging.getLogger("gws.run")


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
    add_config_options(ap)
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
        cfg = load_config(args.config, overrides=args.set)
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
        return _run(args, cfg, parts, seed, run_dir, console, err, drill, viewer)
    finally:
        if viewer is not None:
            viewer.close()
        if handler is not None:
            logging.getLogger("gws").removeHandler(handler)
            handler.close()


def _run(args: argparse.Namespace, cfg: Config, parts: TreeParts, seed: int, run_dir: Path | None,
         console: Console, err: Console, drill: Any = None, viewer: Any = None) -> int:
    """The episodes, the summary and the report; the run record and log go to ``run_dir`` (None: none);
    ``drill`` (a :class:`gws.app.faults.Drill`) is armed in each episode; ``viewer`` is shown each one."""
    log.info("gws-run %s in %s, seed %d, config %s", "--sim" if args.sim else "(robot)",
             run_dir or "(no record)", seed, cfg.source)
    live = False if args.plain else None
    result = RunResult()

    def plot(summary: EpisodeSummary, entry: EpisodeEntry) -> None:
        if args.plots and entry.beliefs:
            from gws.app.plots import plot_beliefs

            plot_beliefs(args.plots / f"episode_{summary.episode:04d}_belief.png", entry.probes, entry.beliefs,
                         cfg.workspace.center, cfg.workspace.size,
                         None if entry.true_pose is None else entry.true_pose[:2],
                         title=f"episode {summary.episode}: {summary.object}")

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
        try:
            run_session(session, cfg, args.episodes, seed, result=result, interrupt=interrupt, live=live,
                        instrument=None if drill is None else drill.attach, viewer=viewer, on_episode=plot,
                        parts=parts)
        finally:
            if drill is not None:
                drill.close()
            problems = session.close()
            if problems:
                log.error("safe stop problems: %s", "; ".join(problems))
            if result.records and run_dir is not None:
                write_episodes(run_dir / "episodes.h5", result.records,
                               config_yaml=yaml.safe_dump(asdict_config(cfg)))
    summaries, code, reason = result.summaries, result.exit_code, result.reason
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
