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
episodes, "ci95": [lo, hi]}`` (Wilson score interval, :func:`gws.app.stats.wilson`). Every learned-vs-
baseline pair of a section (:data:`PAIRS`) is also compared episode by episode (``"paired"``: the
difference with a 95 % interval from a bootstrap over objects and the exact McNemar p-value, see
:func:`paired`). The JSON (``--report``) also holds the paper's numbers, per-object rates and the failure
causes, the Markdown report (``--out``) the same as tables.
The learned models come from ``--features/--stability/--regrasp`` (default: the configuration's
``policy.*.checkpoint``, i.e. the shipped weights). ``--objects`` (default the shipped ``test`` set; the
``validation`` set is where choices are made, docs/protocol.md) is refused when it shares an object with
the training set (:func:`gws.sim_backend.object_identity.overlap_message`) unless ``--allow-overlap``.
"""

from __future__ import annotations

import argparse
import math
import time
from collections import Counter, defaultdict
from collections.abc import Collection, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from gws.app.config import POLICY_TYPES, Config, ConfigError, load_config, non_negative_int
from gws.app.runner import Runner, RunnerError, WorkerLost, default_jobs, run_units
from gws.app.stats import DEFAULT_BOOT, mcnemar_exact, paired_bootstrap, wilson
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
NO_TWINS = "no_twins"
"""The cell of A+B without the objects that have a near-twin in the training set
(:func:`gws.sim_backend.object_identity.near_twins`)."""

PAIRS: dict[str, tuple[tuple[str, str], ...]] = {
    "oracle": (("learned_regrasp", "random_regrasp"), ("learned_regrasp", "random_regrasp_lift_test"),
               ("learned_regrasp", "random_grasp")),
    "touch": (("learned_regrasp", "random_grasp"),),
    "vision": (("vision_learned_regrasp", "vision_grasp"),),
}
"""Per section, the (learned, baseline) condition pairs compared episode by episode: the paper's (learned
vs random re-grasps with the oracle location), the learned re-grasp against the lift-test stop and against
the one random grasp, and each section's learned row against its grasp-only row. Only conditions of one
section are paired: the oracle's scenes (canonical yaws at the box centre) are not the touch or vision
sections' (random placements)."""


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
                                         quiet=True, parts=parts, location=location, placement=placement)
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
def cell(results: Sequence[EpisodeResult]) -> dict[str, Any]:
    """A rate: percent, episodes, successes, the 95 % Wilson interval (percent), the mean grasps."""
    n = len(results)
    k = sum(r.success for r in results)
    lo, hi = (100 * v for v in wilson(k, n))
    return {"rate": 100 * k / n if n else None, "n": n, "successes": k, "ci95": [lo, hi],
            "mean_trials": (sum(r.trials for r in results) / n) if n else None}


def _group_of(r: EpisodeResult, group: str, twins: Collection[str] = ()) -> bool:
    if group == NO_TWINS:
        return r.object not in twins
    return group == "all" or r.group == group


def paired(results: Sequence[EpisodeResult], n_boot: int = DEFAULT_BOOT, seed: int = 0,
           twins: Collection[str] = ()) -> dict[str, Any]:
    """Per section, per (learned, baseline) pair of :data:`PAIRS` that both ran, per set (A, B, all, and all
    without the objects named in ``twins``: :data:`NO_TWINS`): the paired comparison over the episodes both
    conditions ran.

    Episodes are matched by their index within the section: episode i of every condition of a section is
    the same scene (the same object, at the same canonical yaw for the oracle, or at the placement drawn
    first from :func:`gws.app.wiring.episode_rng` (seed, i) for touch and vision), which this checks by
    the object's name. Each cell holds both rates, the difference learned - baseline (percentage points)
    with its 95 % interval from a bootstrap over objects (:func:`gws.app.stats.paired_bootstrap`: objects
    resampled with their episodes), and the exact McNemar test on the discordant episodes
    (:func:`gws.app.stats.mcnemar_exact`)."""
    by: dict[tuple[str, str], dict[int, EpisodeResult]] = defaultdict(dict)
    for r in results:
        by[(r.section, r.condition)][r.episode] = r
    out: dict[str, Any] = {}
    for s_index, (section, pairs) in enumerate(PAIRS.items()):
        for p_index, (learned, baseline) in enumerate(pairs):
            la, ba = by.get((section, learned)), by.get((section, baseline))
            if not la or not ba:
                continue
            common = sorted(set(la) & set(ba))
            for e in common:
                if la[e].object != ba[e].object:
                    raise ValueError(f"{section} episode {e}: {learned} met {la[e].object!r}, {baseline} "
                                     f"{ba[e].object!r}: the conditions did not run the same scenes")
            entry: dict[str, Any] = {"learned": learned, "baseline": baseline}
            for g_index, group in enumerate((*GROUPS, NO_TWINS)):
                eps = [e for e in common if _group_of(la[e], group, twins)]
                a = np.array([la[e].success for e in eps], bool)
                b = np.array([ba[e].success for e in eps], bool)
                objs = [la[e].object for e in eps]
                c: dict[str, Any] = {"n": len(eps), "objects": len(set(objs))}
                if eps:
                    boot = paired_bootstrap(a, b, objs, n_boot=n_boot,
                                            rng=np.random.default_rng([seed, s_index, p_index, g_index]))
                    test = mcnemar_exact(a, b)
                    c.update({"learned_rate": 100 * float(a.mean()), "baseline_rate": 100 * float(b.mean()),
                              "difference": 100 * boot.difference, "ci95": [100 * v for v in boot.interval],
                              "learned_only": test.a_only, "baseline_only": test.b_only,
                              "mcnemar_p": test.p_value})
                entry[group] = c
            out.setdefault(section, {})[f"{learned} vs {baseline}"] = entry
    return out


def summarize(results: Sequence[EpisodeResult], n_boot: int = DEFAULT_BOOT, seed: int = 0,
              twins: Collection[str] = ()) -> dict[str, Any]:
    """The report: per section, condition and set a cell (A, B, all, and all without the objects named in
    ``twins``, :data:`NO_TWINS`); per object; the failure causes; the paired comparisons (:func:`paired`,
    ``n_boot`` replicates, bootstrap seeded with ``seed``)."""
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
            "all": cell(rs), NO_TWINS: cell([r for r in rs if r.object not in twins])}
        objs: dict[str, list[EpisodeResult]] = defaultdict(list)
        for r in rs:
            objs[r.object].append(r)
        per_object.setdefault(section, {})[condition] = {
            name: {"group": v[0].group, **cell(v)} for name, v in sorted(objs.items())}
        causes.setdefault(section, {})[condition] = dict(Counter(r.cause for r in rs).most_common())
    report["per_object"] = per_object
    report["failure_causes"] = causes
    report["paired"] = paired(results, n_boot, seed, twins)
    report["paper"] = PAPER
    return report


def _fmt(c: dict[str, Any] | None) -> str:
    if not c or not c.get("n"):
        return "-"
    lo, hi = c["ci95"]
    return f"{c['rate']:.1f} [{lo:.0f}, {hi:.0f}] (n={c['n']})"


def _fmt_pair(c: dict[str, Any]) -> str:
    """learned % | baseline % | difference [lo, hi] | a / b | p: the cells of one paired row."""
    if not c.get("n"):
        return "- | - | - | - | -"
    lo, hi = c["ci95"]
    return (f"{c['learned_rate']:.1f} | {c['baseline_rate']:.1f} | {c['difference']:+.1f} [{lo:+.1f}, {hi:+.1f}] "
            f"(n={c['n']}, {c['objects']} objects) | {c['learned_only']} / {c['baseline_only']} | "
            f"{_fmt_p(c['mcnemar_p'])}")


def _fmt_p(p: float) -> str:
    return f"{p:.2g}" if p < 0.001 else f"{p:.3f}"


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
             "beside each. Under each table the paired comparisons (the same scenes in every condition).", ""]
    for section in SECTIONS:
        if section not in report:
            continue
        lines += [f"## {TITLES[section]}", "", "| condition | A | paper A | B | paper B | A+B | paper A+B | "
                  "A+B without near-twins | mean grasps |", "|---|---|---|---|---|---|---|---|---|"]
        for condition, cells in report[section].items():
            mt = cells["all"].get("mean_trials")
            label = LABELS.get(condition, condition)
            lines.append(f"| {label} | {_fmt(cells['A'])} | {_paper(section, condition, 'A')}"
                         f" | {_fmt(cells['B'])} | {_paper(section, condition, 'B')} | {_fmt(cells['all'])} | "
                         f"{_paper(section, condition, 'all')} | {_fmt(cells.get(NO_TWINS))} | "
                         f"{'-' if mt is None else f'{mt:.2f}'} |")
        pairs = report.get("paired", {}).get(section, {})
        if pairs:
            lines += ["", "Paired, episode by episode over the same scenes: learned - baseline in percentage points, "
                      "[95 % interval of a bootstrap over objects (objects resampled with their episodes)]; "
                      "discordant episodes (learned only / baseline only) and the exact McNemar p-value.", "",
                      "| learned | baseline | set | learned % | baseline % | difference [95 % objects] | "
                      "discordant | McNemar p |", "|---|---|---|---|---|---|---|---|"]
            for entry in pairs.values():
                for group in (*GROUPS, NO_TWINS):
                    if group not in entry:
                        continue
                    label = {"all": "A+B", NO_TWINS: "A+B without near-twins"}.get(group, group)
                    lines.append(f"| {LABELS.get(entry['learned'], entry['learned'])} | "
                                 f"{LABELS.get(entry['baseline'], entry['baseline'])} | "
                                 f"{label} | {_fmt_pair(entry[group])} |")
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
        pairs = report.get("paired", {}).get(section, {})
        if pairs:
            t = Table(title=f"{TITLES[section]}: paired (learned - baseline, points)")
            for col in ("learned vs baseline", "A+B: difference [95 % objects]", "discordant", "McNemar p"):
                t.add_column(col)
            for name, entry in pairs.items():
                c = entry["all"]
                if not c.get("n"):
                    continue
                lo, hi = c["ci95"]
                t.add_row(name, f"{c['difference']:+.1f} [{lo:+.1f}, {hi:+.1f}] (n={c['n']})",
                          f"{c['learned_only']} / {c['baseline_only']}", _fmt_p(c["mcnemar_p"]))
            console.print(t)


# --- the command ----------------------------------------------------------------------------------------------
def add_parser(sub: Any) -> None:
    from gws.app.config import add_config_argument

    g = sub.add_parser("grasping", help="the grasping tables: oracle / touch / vision x the decision makers",
                       description="Runs the behaviour tree on the simulated robot under each condition of the "
                                   "paper's grasping tables; rates with 95 % intervals.")
    add_config_argument(g)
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

    from gws.sim_backend.object_set import ObjectSetError, load_object_set
    from gws.sim_backend.spawn import check_object_set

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
    if args.bootstrap < 1:
        err.print(f"gws-eval grasping: --bootstrap {args.bootstrap}: expected a number of replicates >= 1",
                  markup=False, highlight=False)
        return 2
    try:
        cfg = load_config(args.config)
        object_set = load_object_set(args.objects)
        if not args.allow_overlap:
            from gws.sim_backend.object_identity import overlap_message

            shared = overlap_message(object_set, load_object_set("train"))
            if shared:
                err.print(f"gws-eval grasping: {shared}: expected objects the models were not trained on "
                          "(--allow-overlap evaluates on them anyway)", markup=False, highlight=False, soft_wrap=True)
                return 2
        from gws.sim_backend.object_identity import twinned

        twins = sorted(twinned(object_set))
        object_set = check_object_set(object_set)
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
    t_stats = time.monotonic()
    report = summarize(results, args.bootstrap, args.seed, twins)
    stats_s = time.monotonic() - t_stats
    settings = {"command": "gws-eval " + " ".join(argv) if argv else "gws-eval grasping", "objects": args.objects,
                "allow_overlap": bool(args.allow_overlap), "seed": args.seed, "episodes": total, "wall_s": wall,
                "bootstrap": args.bootstrap, "statistics_s": stats_s,
                "jobs": jobs if args.ray is None else f"Ray at {args.ray}",
                "orientations": args.orientations, "touch_episodes": args.touch_episodes,
                "vision_episodes": args.vision_episodes, "checkpoints": checkpoints,
                "p_threshold": cfg.policy.p_threshold, "near_twins": twins}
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
