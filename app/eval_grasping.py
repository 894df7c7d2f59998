"""``gws-eval grasping``: the paper's grasping tables (docs/method.md#the-closed-loop), run with the whole
behaviour tree on the simulated robot, every rate with its episode count and a 95 % confidence interval.

Three sections, each a set of conditions that differ only in the decision makers, over the same scenes
(episode i of every condition meets the same object at the same pose, :func:`gws.app.wiring.episode_rng`):

- ``oracle``: the object's true position instead of touch localization, each object of the set at the box
  centre in ``--orientations`` canonical yaws (8: N, NE, E, ... every 45 degrees); a random initial
  grasp, then ``random_grasp`` (lift it: T_max = 1), ``random_regrasp`` (random adjustments stopped by the
  learned stability estimator, the paper's baseline), ``random_regrasp_lift_test`` (random adjustments
  stopped by the observable lift test) and ``learned_regrasp`` (the learned estimator and policy), T_max 4;
- ``touch``: touch localization (scan, particle filter), ``--touch-episodes`` random placements per object:
  ``random_grasp`` vs ``learned_regrasp``;
- ``vision``: the depth-image initial grasp (``policy.initial: vision``), ``--vision-episodes`` random
  placements per object: ``vision_grasp`` vs ``vision_learned_regrasp``.

The rates are per set (the objects' ``set:``, A and B, and ``all``), each ``{"rate": percent, "n":
episodes, "ci95": [lo, hi]}`` (Wilson score interval); the JSON (``--report``) also holds the paper's
numbers, per-object rates and the failure causes, the Markdown report (``--out``) the same as tables.
The learned models come from ``--features/--stability/--regrasp`` (default: the configuration's
``policy.*.checkpoint``, i.e. the shipped weights); the test objects (``--objects``, default the shipped
``test`` set) are never trained on.
"""

from __future__ import annotations

import argparse
import io
import math
import time
from collections import Counter, defaultdict
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from gws.app.config import POLICY_TYPES, Config, ConfigError, load_config, non_negative_int
from gws.app.runner import Runner, RunnerError, WorkerLost, default_jobs, run_units
from gws.config.atomic import replacing, write_json

SECTIONS = ("oracle", "touch", "vision")

CONDITIONS: dict[str, dict[str, dict[str, Any]]] = {
    "oracle": {
        "random_grasp": {"initial": "random", "stability": None, "regrasp": "random", "max_trials": 1},
        "random_regrasp": {"initial": "random", "stability": "learned", "regrasp": "random", "max_trials": 4},
        "random_regrasp_lift_test": {"initial": "random", "stability": "lift_test", "regrasp": "random",
                                     "max_trials": 4},
        "learned_regrasp": {"initial": "random", "stability": "learned", "regrasp": "learned", "max_trials": 4},
    },
    "touch": {
        "random_grasp": {"initial": "random", "stability": None, "regrasp": "random", "max_trials": 1},
        "learned_regrasp": {"initial": "random", "stability": "learned", "regrasp": "learned", "max_trials": 4},
    },
    "vision": {
        "vision_grasp": {"initial": "vision", "stability": None, "regrasp": "random", "max_trials": 1},
        "vision_learned_regrasp": {"initial": "vision", "stability": "learned", "regrasp": "learned",
                                   "max_trials": 4},
    },
}
"""Per section, per condition: the decision makers (types of ``policy:``) and T_max. ``stability: None``
with T_max 1: no decision at all, the one grasp is lifted."""

PAPER: dict[str, dict[str, dict[str, float]]] = {
    "oracle": {"random_grasp": {"A": 16.3, "B": 32.5, "all": 24.4},
               "random_regrasp": {"A": 17.5, "B": 28.8, "all": 23.2},
               "learned_regrasp": {"A": 33.8, "B": 41.3, "all": 37.5}},
    "touch": {"random_grasp": {"B": 26.0}, "learned_regrasp": {"B": 40.0}},
    "vision": {"vision_grasp": {"B": 51.3}, "vision_learned_regrasp": {"B": 61.9}},
}
"""The paper's grasping results, percent (docs/method.md#the-closed-loop; SPEC section 7)."""

GROUPS = ("A", "B", "all")


# --- one unit of work: one condition, one object, its episodes ------------------------------------------------
@dataclass(frozen=True)
class Unit:
    section: str
    condition: str
    object_index: int
    episodes: tuple[int, ...]
    """Episode indices (object_index + k * n_objects, so that the session places that object)."""
    placements: tuple[tuple[float, float, float] | None, ...]


@dataclass
class EpisodeResult:
    section: str
    condition: str
    episode: int
    object: str
    group: str
    success: bool
    outcome: str
    trials: int
    cause: str
    localization_error_m: float | None = None
    trace: list[dict[str, Any]] = field(default_factory=list)


def condition_config(cfg: Config, spec: dict[str, Any], checkpoints: dict[str, str]) -> Config:
    """The configuration of one condition: ``cfg`` with the policy section's types replaced."""
    def options(kind: str, type_name: str, **values: Any) -> Any:
        try:
            cls = POLICY_TYPES[kind][type_name]
        except KeyError:
            raise ConfigError(cfg.source, f"policy.{kind}.type", type_name,
                              f"one of {', '.join(POLICY_TYPES[kind])}") from None
        return cls(**values)

    learned = spec["stability"] == "learned" or spec["regrasp"] == "learned"
    encoder = (options("encoder", "autoencoder", checkpoint=checkpoints["features"]) if learned
               else options("encoder", "none"))
    if spec["stability"] == "learned":
        stability = options("stability", "learned", checkpoint=checkpoints["stability"])
    elif spec["stability"] == "lift_test":
        stability = cfg.policy.stability if cfg.policy.stability.type == "lift_test" else options("stability",
                                                                                                  "lift_test")
    else:  # T_max = 1: never asked; the lift test stands in
        stability = options("stability", "lift_test")
    if spec["regrasp"] == "learned":
        regrasp = options("regrasp", "learned", checkpoint=checkpoints["regrasp"])
    else:
        regrasp = options("regrasp", "random")
    initial = cfg.policy.initial if cfg.policy.initial.type == spec["initial"] else options("initial", spec["initial"])
    return cfg.with_overrides(policy={"initial": initial, "encoder": encoder, "stability": stability,
                                      "regrasp": regrasp, "max_trials": spec["max_trials"]})


def failure_cause(outcome: str, reason: str, trace: list[dict[str, Any]], success: bool,
                  max_trials: int = 4) -> str:
    """Why an episode failed, from its outcome and its last trial's trace."""
    if outcome == "safe_stop":
        return f"safe stop: {reason.split(':')[0] if reason else 'unknown'}"
    if success:
        return "success"
    if max_trials == 1:
        return "the one grasp dropped"
    last = trace[-1] if trace else {}
    decision = str(last.get("decision") or "")
    if decision.startswith("lift (T_max"):
        return "last grasp (T_max) dropped"
    if decision == "lift":
        return "judged stable, dropped"
    return "nothing held"


def run_unit(config_files: Sequence[str], objects: str, seed: int, unit: Unit,
             checkpoints: dict[str, str]) -> list[EpisodeResult]:
    """Runs the episodes of one unit in a fresh simulated robot (in a worker process)."""
    import logging

    import py_trees
    import torch

    from gws.app.run import Interrupt, run_episode
    from gws.app.wiring import SimSession, episode_rng, tree_parts
    from gws.behaviors.base import NAMESPACE

    torch.set_num_threads(1)
    logging.getLogger("gws").setLevel(logging.WARNING)
    base = load_config(list(config_files))
    cfg = condition_config(base, CONDITIONS[unit.section][unit.condition], checkpoints)
    parts = tree_parts(cfg)
    session = SimSession(cfg, gui=False, seed=seed, objects=objects)
    out: list[EpisodeResult] = []
    location = "oracle" if unit.section == "oracle" else "touch"
    try:
        session.start()
        for index, placement in zip(unit.episodes, unit.placements, strict=True):
            summary, entry = run_episode(session, cfg, index, episode_rng(seed, index), False, Interrupt(),
                                         stream=io.StringIO(), parts=parts, location=location, placement=placement)
            key = f"{NAMESPACE}/trace"
            trace = py_trees.blackboard.Blackboard.get(key) if py_trees.blackboard.Blackboard.exists(key) else []
            trace = [dict(t) for t in trace or []]
            out.append(EpisodeResult(unit.section, unit.condition, index, summary.object, summary.group,
                                     bool(summary.success), summary.outcome, summary.trials,
                                     failure_cause(summary.outcome, summary.reason, trace, bool(summary.success),
                                                   cfg.policy.max_trials),
                                     summary.localization_error_m, trace))
    finally:
        session.close()
    return out


def plan_units(sections: Sequence[str], n_objects: int, orientations: int, touch_episodes: int,
               vision_episodes: int, center: tuple[float, float]) -> list[Unit]:
    units = []
    for section in sections:
        for condition in CONDITIONS[section]:
            for i in range(n_objects):
                if section == "oracle":
                    eps = tuple(i + k * n_objects for k in range(orientations))
                    places: tuple = tuple((float(center[0]), float(center[1]), 2 * math.pi * k / orientations)
                                          for k in range(orientations))
                else:
                    k_max = touch_episodes if section == "touch" else vision_episodes
                    eps = tuple(i + k * n_objects for k in range(k_max))
                    places = (None,) * k_max
                if eps:
                    units.append(Unit(section, condition, i, eps, places))
    return units


# --- statistics and tables ------------------------------------------------------------------------------------
def wilson(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion, percent (0, 100 for n = 0)."""
    if n == 0:
        return (0.0, 100.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return (100 * lo, 100 * hi)


def cell(results: Sequence[EpisodeResult]) -> dict[str, Any]:
    n = len(results)
    k = sum(r.success for r in results)
    lo, hi = wilson(k, n)
    return {"rate": 100 * k / n if n else None, "n": n, "successes": k, "ci95": [lo, hi],
            "mean_trials": (sum(r.trials for r in results) / n) if n else None}


def summarize(results: Sequence[EpisodeResult]) -> dict[str, Any]:
    """The report: per section, condition and set a cell; per object; the failure causes."""
    by: dict[tuple[str, str], list[EpisodeResult]] = defaultdict(list)
    for r in results:
        by[(r.section, r.condition)].append(r)
    report: dict[str, Any] = {}
    per_object: dict[str, Any] = {}
    causes: dict[str, Any] = {}
    order = {(s, c): i for i, (s, c) in enumerate((s, c) for s in CONDITIONS for c in CONDITIONS[s])}
    for (section, condition), rs in sorted(by.items(), key=lambda kv: order.get(kv[0], len(order))):
        report.setdefault(section, {})[condition] = {
            "A": cell([r for r in rs if r.group == "A"]), "B": cell([r for r in rs if r.group == "B"]),
            "all": cell(rs)}
        objs: dict[str, list[EpisodeResult]] = defaultdict(list)
        for r in rs:
            objs[r.object].append(r)
        per_object.setdefault(section, {})[condition] = {
            name: {"group": v[0].group, **cell(v)} for name, v in sorted(objs.items())}
        causes.setdefault(section, {})[condition] = dict(Counter(r.cause for r in rs).most_common())
    report["per_object"] = per_object
    report["failure_causes"] = causes
    report["paper"] = PAPER
    return report


def _fmt(c: dict[str, Any] | None) -> str:
    if not c or not c.get("n"):
        return "-"
    lo, hi = c["ci95"]
    return f"{c['rate']:.1f} [{lo:.0f}, {hi:.0f}] (n={c['n']})"


def _paper(section: str, condition: str, group: str) -> str:
    v = PAPER.get(section, {}).get(condition, {}).get(group)
    return "-" if v is None else f"{v:.1f}"


LABELS = {
    "random_grasp": "random grasp only",
    "random_regrasp": "+ random re-grasps (<= 4), learned stability stops",
    "random_regrasp_lift_test": "+ random re-grasps (<= 4), observable lift test stops",
    "learned_regrasp": "+ learned re-grasp (<= 4)",
    "vision_grasp": "vision grasp",
    "vision_learned_regrasp": "vision grasp + learned re-grasp (<= 4)",
}
TITLES = {"oracle": "Oracle location, canonical orientations", "touch": "Touch localization",
          "vision": "Vision initial grasp"}


def markdown(report: dict[str, Any], settings: dict[str, Any]) -> str:
    lines = ["# Grasping (gws-eval grasping)", "",
             f"Command: `{settings['command']}`; objects {settings['objects']}, seed {settings['seed']}, "
             f"{settings['episodes']} episodes in {settings['wall_s'] / 60:.1f} min on {settings['jobs']} "
             "worker(s). Success rate percent, [95 % Wilson interval] (n = episodes); the paper's figure "
             "beside each.", ""]
    for section in SECTIONS:
        if section not in report:
            continue
        lines += [f"## {TITLES[section]}", "", "| condition | A | paper A | B | paper B | A+B | paper A+B | "
                  "mean grasps |", "|---|---|---|---|---|---|---|---|"]
        for condition, cells in report[section].items():
            mt = cells["all"].get("mean_trials")
            label = LABELS.get(condition, condition)
            lines.append(f"| {label} | {_fmt(cells['A'])} | {_paper(section, condition, 'A')}"
                         f" | {_fmt(cells['B'])} | {_paper(section, condition, 'B')} | {_fmt(cells['all'])} | "
                         f"{_paper(section, condition, 'all')} | {'-' if mt is None else f'{mt:.2f}'} |")
        lines += ["", "Failure causes:", ""]
        for condition, counts in report["failure_causes"][section].items():
            lines.append(f"- {LABELS.get(condition, condition)}: "
                         + ", ".join(f"{k} {v}" for k, v in counts.items()))
        lines += ["", "Per object (success / episodes):", "", "| object | set | "
                  + " | ".join(LABELS.get(c, c) for c in report[section]) + " |",
                  "|---|---|" + "---|" * len(report[section])]
        names = sorted({o for conds in report["per_object"][section].values() for o in conds})
        for name in names:
            row = []
            group = ""
            for condition in report[section]:
                c = report["per_object"][section][condition].get(name)
                group = group or (c or {}).get("group", "")
                row.append("-" if c is None else f"{c['successes']}/{c['n']}")
            lines.append(f"| {name} | {group or '-'} | " + " | ".join(row) + " |")
        lines.append("")
    return "\n".join(lines) + "\n"


def print_tables(console: Console, report: dict[str, Any]) -> None:
    for section in SECTIONS:
        if section not in report:
            continue
        t = Table(title=TITLES[section])
        for col in ("condition", "A", "B", "A+B", "paper (A / B / A+B)"):
            t.add_column(col)
        for condition, cells in report[section].items():
            paper = " / ".join(_paper(section, condition, g) for g in GROUPS)
            t.add_row(LABELS.get(condition, condition), _fmt(cells["A"]), _fmt(cells["B"]), _fmt(cells["all"]),
                      paper)
        console.print(t)


# --- the command ----------------------------------------------------------------------------------------------
def add_parser(sub: Any) -> None:
    from gws.app.config import add_config_argument

    g = sub.add_parser("grasping", help="the grasping tables: oracle / touch / vision x the decision makers",
                       description="Runs the behaviour tree on the simulated robot under each condition of the "
                                   "paper's grasping tables; rates with 95 % intervals.")
    add_config_argument(g)
    g.add_argument("--objects", default="test", help="object set: a shipped name or a file (default: test)")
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
    g.add_argument("--report", type=Path, metavar="FILE.json", help="the tables as JSON")
    g.add_argument("--out", type=Path, metavar="REPORT.md", help="the Markdown report")
    g.add_argument("--plain", action="store_true", help="no progress bar")


def _checkpoints(cfg: Config, args: argparse.Namespace) -> dict[str, str]:
    def configured(kind: str) -> str:
        opt = getattr(cfg.policy, kind)
        return str(getattr(opt, "checkpoint", "") or "default")

    return {"features": args.features or configured("encoder"), "stability": args.stability or configured("stability"),
            "regrasp": args.regrasp or configured("regrasp")}


def grasping_main(args: argparse.Namespace, console: Console, err: Console, argv: Sequence[str] = ()) -> int:

    from gws.sim_backend.objects import ObjectSetError, check_object_set, load_object_set

    sections = [s.strip() for s in args.sections.split(",") if s.strip()]
    bad = [s for s in sections if s not in SECTIONS]
    if bad or not sections:
        err.print(f"gws-eval grasping: --sections {args.sections!r}: expected a comma-separated list of "
                  f"{', '.join(SECTIONS)}", markup=False, highlight=False)
        return 2
    for name in ("orientations", "touch_episodes", "vision_episodes"):
        if getattr(args, name) < 0:
            err.print(f"gws-eval grasping: --{name.replace('_', '-')} must be >= 0", markup=False, highlight=False)
            return 2
    try:
        cfg = load_config(args.config)
        object_set = check_object_set(load_object_set(args.objects))
        checkpoints = _checkpoints(cfg, args)
        # every condition's decision makers load here once, so a bad checkpoint stops before any episode
        from gws.app.wiring import tree_parts

        for section in sections:
            for spec in CONDITIONS[section].values():
                tree_parts(condition_config(cfg, spec, checkpoints))
    except (ConfigError, ObjectSetError, ValueError) as e:
        err.print(f"gws-eval grasping: {e}", markup=False, highlight=False, soft_wrap=True)
        return 2
    units = plan_units(sections, len(object_set.objects), args.orientations, args.touch_episodes,
                       args.vision_episodes, tuple(cfg.workspace.center))
    wanted = {c.strip() for c in args.conditions.split(",") if c.strip()}
    known = {c for s in sections for c in CONDITIONS[s]}
    if wanted - known:
        err.print(f"gws-eval grasping: --conditions {', '.join(sorted(wanted - known))}: expected some of "
                  f"{', '.join(sorted(known))}", markup=False, highlight=False)
        return 2
    if wanted:
        units = [u for u in units if u.condition in wanted]
    total = sum(len(u.episodes) for u in units)
    jobs = args.jobs or default_jobs()
    runner = Runner(jobs=jobs, ray_address=args.ray)
    t0 = time.monotonic()
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TimeRemainingColumn())
    with Progress(*columns, console=console, disable=args.plain or not console.is_terminal) as progress:
        task = progress.add_task("episodes", total=total)
        files = [str(p) for p in (args.config or [])]

        def finished(i: int, episodes: list[EpisodeResult]) -> None:
            progress.advance(task, len(units[i].episodes))
            if args.plain:
                done = int(progress.tasks[0].completed)
                console.print(f"{units[i].section}/{units[i].condition}: "
                              f"{object_set.objects[units[i].object_index].name} done ({done}/{total})",
                              highlight=False)

        try:
            per_unit = run_units(run_unit, [(files, args.objects, args.seed, u, checkpoints) for u in units], runner,
                                 on_result=finished)
        except RunnerError as e:
            err.print(f"gws-eval grasping: {e}", markup=False, highlight=False, soft_wrap=True)
            return 2 if not isinstance(e, WorkerLost) else 1
        results = [r for unit_results in per_unit for r in unit_results]  # in the units' order, whatever the workers
    wall = time.monotonic() - t0
    report = summarize(results)
    settings = {"command": "gws-eval " + " ".join(argv) if argv else "gws-eval grasping", "objects": args.objects,
                "seed": args.seed, "episodes": total, "wall_s": wall,
                "jobs": jobs if args.ray is None else f"Ray at {args.ray}",
                "orientations": args.orientations, "touch_episodes": args.touch_episodes,
                "vision_episodes": args.vision_episodes, "checkpoints": checkpoints,
                "p_threshold": cfg.policy.p_threshold}
    report["settings"] = settings
    report["episodes"] = [asdict(r) for r in results]
    print_tables(console, report)
    console.print(f"{total} episodes in {wall / 60:.1f} min", highlight=False)
    if args.report:
        write_json(args.report, report)
    if args.out:
        with replacing(args.out) as tmp:
            Path(tmp).write_text(markdown(report, settings))
    return 0
