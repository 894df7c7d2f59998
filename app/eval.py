"""``gws-eval perception``: the paper's two perception tables, ours beside the paper's numbers.

``gws-eval perception --data DIR --test-data DIR2 --features CKPT_DIR --report FILE.json --out REPORT.md``
and ``gws-eval grasping [--objects SET] [--sections ...] --report FILE.json --out REPORT.md``: the command
line of both evaluations (``gws-eval grasping --data DIR``: a collected dataset's own grasping rates, no
simulation, :mod:`gws.app.dataset_grasping`). It parses the options, loads the datasets and checkpoints, shows
the progress (a rich bar on a terminal, else a line per step), writes the JSON, REPORT.md and the figures. What the
evaluations measure, and how: :mod:`gws.app.perception_eval` (on :mod:`gws.app.perception_data`; its
report and figures :mod:`gws.app.perception_report`) and :mod:`gws.app.grasping_eval` (its report
:mod:`gws.app.grasping_report`); both run from Python without this module.

Exit codes: 0 done, 2 bad input (a dataset, a checkpoint, an option: one line naming it), 130 interrupted;
``grasping`` also 2 when its workers cannot start, 1 when one died.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from gws.app.config import ConfigError, non_negative_int
from gws.app.console import make_console
from gws.app.grasping_eval import GraspingSettings, plan_grasping, run_grasping
from gws.app.grasping_report import print_tables
from gws.app.grasping_report import write_report as write_grasping
from gws.app.perception_data import EvalInputError
from gws.app.perception_eval import Settings, step_count
from gws.app.perception_report import write_report as write_perception
from gws.app.perception_run import run_perception
from gws.app.runner import RunnerError, WorkerLost
from gws.app.stats import DEFAULT_BOOT
from gws.data.records import RecordError


# --- progress --------------------------------------------------------------------------------------------
class Steps:
    """The perception evaluation's progress: a rich bar on a terminal, else a line per step (a
    :data:`gws.app.perception_eval.Progress` callback)."""

    def __init__(self, console: Console, total: int, live: bool) -> None:
        self.console, self.live, self.total = console, live, total
        self.progress = Progress(TextColumn("[bold]evaluating"), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("{task.description}"), TimeElapsedColumn(), TextColumn("ETA"),
                                 TimeRemainingColumn(), console=console, disable=not live)
        self.task = self.progress.add_task("", total=total)
        self.t0 = time.perf_counter()

    def __call__(self, what: str, done: int, total: int) -> None:
        self.total = total
        if self.live:
            self.progress.update(self.task, completed=done, total=total, description=what)
        else:
            self.console.print(f"  [{done + 1}/{total}] {what} ({time.perf_counter() - self.t0:.0f} s)",
                               highlight=False, markup=False)

    def __enter__(self) -> Steps:
        self.progress.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        if exc[0] is None:  # the last step done
            self.progress.update(self.task, completed=self.total)
        self.progress.__exit__(*exc)


# --- gws-eval perception ---------------------------------------------------------------------------------
def perception_main(args: argparse.Namespace, console: Console, err: Console) -> int:
    from gws.models.checkpoint import CheckpointError

    settings = Settings(seed=args.seed, object_folds=args.object_folds, bootstrap=args.bootstrap,
                        embedding=args.embedding, figures=not args.no_figures, threads=args.threads)
    if args.epochs is not None:
        settings.deep["epochs"] = args.epochs
    settings.svm["solver"] = args.svm_solver
    live = console.is_terminal and not args.plain
    out = Path(args.out)
    try:
        with Steps(console, step_count(settings), live) as steps:
            report = run_perception(args.data, args.test_data, args.features, args.features_with_lift, settings,
                                    figures_dir=out.parent, progress=steps,
                                    log=lambda line: console.print(line, highlight=False, markup=False))
    except KeyboardInterrupt:
        err.print("gws-eval: interrupted", highlight=False)
        return 130
    except (EvalInputError, RecordError, CheckpointError) as e:
        err.print(f"gws-eval: {e}", markup=False, highlight=False)
        return 2
    write_perception(report, out, args.report)
    m, s = report["material"], report["stability"]
    ae = m["windows"]["with_lift"]["autoencoder"]
    console.print(f"gws-eval perception: material (mean class accuracy, with-lift window) AE deep objects held out "
                  f"{ae['held_out_objects']['deep']:.1f} % (80/20 {ae['deep']:.1f} %) / svm "
                  f"{ae['held_out_objects']['svm']:.1f} % (80/20 {ae['svm']:.1f} %) (paper, 80/20: 42.86 / 40.68); "
                  f"stability pre-lift AE deep "
                  f"{s['autoencoder']['deep']:.1f} % / svm {s['autoencoder']['svm']:.1f} % (majority "
                  f"{s['majority_rate']:.1f} %; paper 85.92 / 84.50); wrote {out}"
                  + (f" and {args.report}" if args.report else ""), highlight=False, markup=False)
    return 0


# --- gws-eval grasping -----------------------------------------------------------------------------------
def add_grasping_parser(sub: Any) -> None:
    from gws.app.config import add_config_options

    g = sub.add_parser("grasping", help="the grasping tables: oracle / touch / vision x the decision makers",
                       description="Runs the behaviour tree on the simulated robot under each condition of the "
                                   "paper's grasping tables; rates with 95 % intervals.")
    add_config_options(g)
    g.add_argument("--objects", default="test", help="object set: a shipped name (test, validation, set_a, set_b) "
                                                     "or a file (default: test); one that shares an object with the "
                                                     "training set is refused")
    g.add_argument("--allow-overlap", action="store_true",
                   help="evaluate on an --objects set that shares objects with the training set anyway")
    g.add_argument("--bootstrap", type=int, default=DEFAULT_BOOT,
                   help=f"replicates of the paired bootstrap over objects (default {DEFAULT_BOOT})")
    g.add_argument("--sections", default="oracle,touch,vision", help="comma-separated: oracle, touch, vision")
    g.add_argument("--conditions", default="", help="comma-separated condition names to run (default: all)")
    g.add_argument("--orientations", type=int, default=8, help="oracle: canonical yaws per object (default 8)")
    g.add_argument("--touch-episodes", type=int, default=3, help="touch: random placements per object (default 3)")
    g.add_argument("--vision-episodes", type=int, default=5, help="vision: random placements per object (default 5)")
    g.add_argument("--features", help="auto-encoder checkpoint (default: the config's policy.encoder or the shipped)")
    g.add_argument("--stability", help="stability checkpoint (default: the config's or the shipped)")
    g.add_argument("--regrasp", help="re-grasp policy checkpoint (default: the config's or the shipped)")
    g.add_argument("--seed", type=non_negative_int, default=0, help="episode seeds (default 0)")
    g.add_argument("--jobs", type=int, default=0, help="worker processes (default 0: one per core)")
    g.add_argument("--ray", metavar="ADDRESS", help="run the units as tasks on a Ray cluster (HOST:PORT or auto; "
                                                    "docs/cluster.md)")
    g.add_argument("--beyond", action="store_true",
                   help="also the conditions beyond the paper: height by touch (oracle, touch) and the belief "
                        "re-grasp (touch), each paired against the paper's condition it changes")
    g.add_argument("--no-shared-scans", action="store_true",
                   help="every touch condition scans its scene itself (default: they scan it once and branch where "
                        "they part, the same episodes in about half the time)")
    g.add_argument("--data", type=Path, metavar="DIR",
                   help="no simulation: the rates of the grasps a collected dataset holds (a robot's own, from "
                        "gws-collect): initial grasps and random re-grasps, by group, material and object")
    g.add_argument("--report", type=Path, metavar="FILE.json", help="the tables as JSON")
    g.add_argument("--out", type=Path, metavar="REPORT.md", help="the Markdown report")
    g.add_argument("--plain", action="store_true", help="no progress bar")


def grasping_main(args: argparse.Namespace, console: Console, err: Console, argv: Sequence[str] = ()) -> int:
    if args.data is not None:
        return dataset_main(args, console, err)
    from gws.sim_backend.object_set import ObjectSetError

    sections = [s.strip() for s in args.sections.split(",") if s.strip()]
    settings = GraspingSettings(
        objects=args.objects, allow_overlap=args.allow_overlap, sections=tuple(sections),
        conditions=tuple(c.strip() for c in args.conditions.split(",") if c.strip()),
        orientations=args.orientations, touch_episodes=args.touch_episodes, vision_episodes=args.vision_episodes,
        features=args.features, stability=args.stability, regrasp=args.regrasp, seed=args.seed,
        bootstrap=args.bootstrap, jobs=args.jobs, ray=args.ray, share_scans=not args.no_shared_scans,
        beyond=args.beyond,
        command="gws-eval " + " ".join(argv) if argv else "gws-eval grasping")
    try:
        plan = plan_grasping([str(p) for p in (args.config or [])], settings, args.set)
    except (ConfigError, ObjectSetError, ValueError) as e:  # GraspingInputError among them
        err.print(f"gws-eval grasping: {e}", markup=False, highlight=False, soft_wrap=True)
        return 2
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TimeRemainingColumn())
    with Progress(*columns, console=console, disable=args.plain or not console.is_terminal) as progress:
        task = progress.add_task("episodes", total=plan.episodes)

        def finished(what: str, done: int, total: int) -> None:
            progress.update(task, completed=done)
            if args.plain:
                console.print(f"{what} done ({done}/{total})", highlight=False)

        try:
            report = run_grasping(plan, finished)
        except RunnerError as e:
            err.print(f"gws-eval grasping: {e}", markup=False, highlight=False, soft_wrap=True)
            return 2 if not isinstance(e, WorkerLost) else 1
    print_tables(console, report)
    run = report["settings"]
    console.print(f"{run['episodes']} episodes in {run['wall_s'] / 60:.1f} min", highlight=False)
    write_grasping(report, args.out, args.report)
    return 0


def dataset_main(args: argparse.Namespace, console: Console, err: Console) -> int:
    """``gws-eval grasping --data DIR``: the dataset's own grasping rates (app/dataset_grasping.py), no simulation."""
    from gws.app.dataset_grasping import DatasetError, dataset_grasping, markdown, write_dataset_report

    try:
        report = dataset_grasping(args.data)
    except DatasetError as e:
        err.print(f"gws-eval grasping: --data {e}", markup=False, highlight=False, soft_wrap=True)
        return 2
    console.print(markdown(report), markup=False, highlight=False, soft_wrap=True)
    write_dataset_report(report, args.out, args.report)
    return 0


# --- the command -----------------------------------------------------------------------------------------
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="gws-eval", description=__doc__.split("\n\n")[0].replace("``", ""))
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("perception", help="the material and stability tables (3 features x 2 classifiers)")
    p.add_argument("--data", type=Path, required=True, help="the training dataset (gws-collect --out DIR)")
    p.add_argument("--test-data", type=Path, required=True,
                   help="the test objects' dataset (gws-collect --protocol test --out DIR2)")
    p.add_argument("--features", type=Path, required=True, help="the auto-encoder checkpoint (gws-train features)")
    p.add_argument("--features-with-lift", type=Path, metavar="CKPT_DIR2",
                   help="an auto-encoder checkpoint of the with-lift window (gws-train features --window lift; "
                        "without it the --features encoder runs over that window, as the report says)")
    p.add_argument("--report", type=Path, metavar="FILE.json", help="the tables as JSON")
    p.add_argument("--out", type=Path, required=True, metavar="REPORT.md",
                   help="the report (Markdown); the PNGs go beside it")
    p.add_argument("--seed", type=non_negative_int, default=0, help="splits, classifiers, bootstrap (default 0)")
    p.add_argument("--object-folds", type=int, default=5, help="folds of the held-out-objects column (default 5)")
    p.add_argument("--bootstrap", type=int, default=1000, help="bootstrap resamples (default 1000)")
    p.add_argument("--epochs", type=int, help="at most this many epochs of the deep network (default 200)")
    p.add_argument("--svm-solver", choices=("liblinear", "sgd"), default="liblinear",
                   help="the SVM's solver: LinearSVC (default) or SGD on the same hinge objective (faster)")
    p.add_argument("--embedding", choices=("tsne", "pca"), default="tsne", help="the plot of H (default tsne)")
    p.add_argument("--threads", type=int, default=1,
                   help="torch CPU threads (default 1: on a machine whose other cores are busy, more are slower)")
    p.add_argument("--no-figures", action="store_true", help="no PNGs")
    p.add_argument("--plain", action="store_true", help="no progress bar (also when stdout is not a terminal)")
    add_grasping_parser(sub)
    args = ap.parse_args(argv)
    console, err = make_console(), make_console(stderr=True)
    if args.command == "grasping":
        return grasping_main(args, console, err, list(sys.argv[1:] if argv is None else argv))
    return perception_main(args, console, err)


if __name__ == "__main__":
    sys.exit(main())
