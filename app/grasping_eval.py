"""The grasping evaluation (``gws-eval grasping``): the paper's grasping tables (docs/method.md#the-closed-loop),
run with the whole behaviour tree on the simulated robot, every rate with its episode count and a 95 %
confidence interval.

:func:`evaluate_grasping` (or :func:`plan_grasping`, which checks the input and loads every decision maker
once, then :func:`run_grasping`) takes the configuration files and the :class:`GraspingSettings` and returns
the report (the JSON of ``--report``); it prints nothing and writes no file, a callback hears of each unit
of episodes as it finishes. REPORT.md is :mod:`gws.app.grasping_report`'s.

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

import math
import time
from collections import Counter, defaultdict
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gws.app.config import Config, load_config
from gws.app.grasping_units import (  # noqa: F401 - the units are part of this module's interface
    EpisodeResult,
    Unit,
    condition_config,
    failure_cause,
    run_unit,
    shared_units,
)
from gws.app.runner import Runner, default_jobs, run_units
from gws.app.stats import DEFAULT_BOOT, paired_comparison, wilson

SECTIONS = ("oracle", "touch", "vision")

CONDITIONS: dict[str, dict[str, dict[str, Any]]] = {
    "oracle": {
        "random_grasp": {"initial": "random", "stability": None, "regrasp": "random", "max_trials": 1},
        "random_regrasp": {"initial": "random", "stability": "learned", "regrasp": "random", "max_trials": 4},
        "random_regrasp_lift_test": {"initial": "random", "stability": "lift_test", "regrasp": "random",
                                     "max_trials": 4},
        "learned_regrasp": {"initial": "random", "stability": "learned", "regrasp": "learned", "max_trials": 4},
        "touch_height_grasp": {"initial": "touch", "stability": None, "regrasp": "random", "max_trials": 1},
        "touch_height_learned_regrasp": {"initial": "touch", "stability": "learned", "regrasp": "learned",
                                         "max_trials": 4},
    },
    "touch": {
        "random_grasp": {"initial": "random", "stability": None, "regrasp": "random", "max_trials": 1},
        "learned_regrasp": {"initial": "random", "stability": "learned", "regrasp": "learned", "max_trials": 4},
        "belief_regrasp": {"initial": "random", "stability": "learned", "regrasp": "belief", "max_trials": 4},
        "touch_height_grasp": {"initial": "touch", "stability": None, "regrasp": "random", "max_trials": 1},
        "touch_height_learned_regrasp": {"initial": "touch", "stability": "learned", "regrasp": "learned",
                                         "max_trials": 4},
    },
    "vision": {
        "vision_grasp": {"initial": "vision", "stability": None, "regrasp": "random", "max_trials": 1},
        "vision_learned_regrasp": {"initial": "vision", "stability": "learned", "regrasp": "learned",
                                   "max_trials": 4},
    },
}
"""Per section, per condition: the decision makers (types of ``policy:``) and T_max. ``stability: None``
with T_max 1: no decision at all, the one grasp is lifted. The ``touch_height_*`` conditions (beyond the
paper) are the random grasp and the learned loop with the initial height measured by touch
(``policy.initial: touch``, docs/method.md#height-by-touch)."""

PAPER: dict[str, dict[str, dict[str, float]]] = {
    "oracle": {"random_grasp": {"A": 16.3, "B": 32.5, "all": 24.4},
               "random_regrasp": {"A": 17.5, "B": 28.8, "all": 23.2},
               "learned_regrasp": {"A": 33.8, "B": 41.3, "all": 37.5}},
    "touch": {"random_grasp": {"B": 26.0}, "learned_regrasp": {"B": 40.0}},
    "vision": {"vision_grasp": {"B": 51.3}, "vision_learned_regrasp": {"B": 61.9}},
}
"""The paper's grasping results, percent (docs/method.md#the-closed-loop; SPEC section 7)."""

BEYOND = frozenset({"touch_height_grasp", "touch_height_learned_regrasp", "belief_regrasp"})
"""The conditions beyond the paper (height by touch, the belief re-grasp): run with ``--beyond`` (or named in
``--conditions``); the default runs the paper's tables alone."""

GROUPS = ("A", "B", "all")
NO_TWINS = "no_twins"
"""The cell of A+B without the objects that have a near-twin in the training set
(:func:`gws.sim_backend.object_identity.near_twins`)."""

PAIRS: dict[str, tuple[tuple[str, str], ...]] = {
    "oracle": (("learned_regrasp", "random_regrasp"), ("learned_regrasp", "random_regrasp_lift_test"),
               ("learned_regrasp", "random_grasp"), ("touch_height_learned_regrasp", "learned_regrasp"),
               ("touch_height_grasp", "random_grasp")),
    "touch": (("learned_regrasp", "random_grasp"), ("belief_regrasp", "learned_regrasp"),
              ("touch_height_learned_regrasp", "learned_regrasp"), ("touch_height_grasp", "random_grasp")),
    "vision": (("vision_learned_regrasp", "vision_grasp"),),
}
"""Per section, the (learned, baseline) condition pairs compared episode by episode: the paper's (learned
vs random re-grasps with the oracle location), the learned re-grasp against the lift-test stop and against
the one random grasp, and each section's learned row against its grasp-only row; with the oracle and touch
localization, the height by touch against the random height (its loop against the learned loop, its one
grasp against the random grasp). Only conditions of one
section are paired: the oracle's scenes (canonical yaws at the box centre) are not the touch or vision
sections' (random placements)."""


# --- the plan's units --------------------------------------------------------------------------------------------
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
    out = {"rate": 100 * k / n if n else None, "n": n, "successes": k, "ci95": [lo, hi],
           "mean_trials": (sum(r.trials for r in results) / n) if n else None}
    last = [r.belief_errors_m[-1] for r in results if r.belief_errors_m]
    if last:  # beyond the paper: the belief after the last trial (belief_regrasp), vs the truth then
        out["localization_error_last_m"] = float(np.mean(last))
        out["localization_error_scan_m"] = float(np.mean([r.localization_error_m for r in results
                                                          if r.belief_errors_m and r.localization_error_m is not None]
                                                         or [math.nan]))
    return out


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
                    c.update(paired_comparison(a, b, objs, n_boot=n_boot,
                                               rng=np.random.default_rng([seed, s_index, p_index, g_index])))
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


# --- the evaluation -------------------------------------------------------------------------------------------
class GraspingInputError(ValueError):
    """Bad input to the grasping evaluation: the message names the option or the object set."""


@dataclass(frozen=True)
class GraspingSettings:
    """What the evaluation runs and how (the command's options)."""

    objects: str = "test"
    """The object set: a shipped name (test, validation, set_a, set_b) or a file."""
    allow_overlap: bool = False
    """Evaluate on a set that shares objects with the training set anyway."""
    sections: tuple[str, ...] = SECTIONS
    conditions: tuple[str, ...] = ()
    """The condition names to run (none: every condition of the sections)."""
    orientations: int = 8
    """Oracle: canonical yaws per object."""
    touch_episodes: int = 3
    """Touch: random placements per object."""
    vision_episodes: int = 5
    """Vision: random placements per object."""
    features: str | None = None
    """The auto-encoder checkpoint (None: the configuration's ``policy.encoder``, else the shipped one)."""
    stability: str | None = None
    regrasp: str | None = None
    seed: int = 0
    """The episodes' seeds, and the paired bootstrap's."""
    bootstrap: int = DEFAULT_BOOT
    """Replicates of the paired bootstrap over objects."""
    jobs: int = 0
    """Worker processes (0: one per core)."""
    ray: str | None = None
    """The address of a Ray cluster to run the units on instead (docs/cluster.md)."""
    beyond: bool = False
    """Also the conditions beyond the paper (:data:`BEYOND`); they take about as long again."""
    share_scans: bool = True
    """The touch conditions of one scene scan it once and branch where they part (:mod:`gws.app.branching`):
    the same episodes, in about half the touch section's time. Not on Ray, nor where the platform cannot fork."""
    command: str = "gws-eval grasping"
    """The command line the report names."""


@dataclass(frozen=True)
class GraspingPlan:
    """A checked evaluation, ready to run: what :func:`plan_grasping` made of the settings."""

    settings: GraspingSettings
    config: Config
    """The loaded configuration (the files, then the overrides): the workers run on it as it is."""
    object_names: tuple[str, ...]
    """The set's objects, in the order of :attr:`Unit.object_index`."""
    near_twins: list[str]
    """The set's objects with a near-twin in the training set (:func:`gws.sim_backend.object_identity.twinned`)."""
    checkpoints: dict[str, str]
    units: list[Unit]

    @property
    def episodes(self) -> int:
        return sum(len(u.episodes) for u in self.units)


Progress = Callable[[str, int, int], None]
"""Told as each unit finishes (in the order they finish): which (``section/condition: object``), the
episodes done and the episodes in all."""


def _checkpoints(cfg: Config, settings: GraspingSettings) -> dict[str, str]:
    def configured(kind: str) -> str:
        opt = getattr(cfg.policy, kind)
        return str(getattr(opt, "checkpoint", "") or "default")

    return {"features": settings.features or configured("encoder"),
            "stability": settings.stability or configured("stability"),
            "regrasp": settings.regrasp or configured("regrasp")}


def plan_grasping(config_files: Sequence[str | Path], settings: GraspingSettings,
                  overrides: Mapping[str, Any] | Sequence[str] | None = None) -> GraspingPlan:
    """The evaluation's units, its input checked first: the configuration, the object set (refused when it
    shares an object with the training set, unless ``settings.allow_overlap``), every condition's decision
    makers (loaded here once, so a bad checkpoint stops before any episode) and the condition names.
    ``overrides``: single keys laid over the files (``--set``, :func:`~gws.app.config.load_config`). Raises
    :class:`GraspingInputError`, :class:`~gws.app.config.ConfigError`,
    :class:`~gws.sim_backend.object_set.ObjectSetError` or another ``ValueError`` naming what is wrong."""
    from gws.app.wiring import tree_parts
    from gws.sim_backend.object_identity import overlap_message, twinned
    from gws.sim_backend.object_set import load_object_set
    from gws.sim_backend.spawn import check_object_set

    bad = [s for s in settings.sections if s not in SECTIONS]
    if bad or not settings.sections:
        raise GraspingInputError(f"--sections {','.join(settings.sections)!r}: expected a comma-separated list of "
                                 f"{', '.join(SECTIONS)}")
    for name in ("orientations", "touch_episodes", "vision_episodes"):
        if getattr(settings, name) < 0:
            raise GraspingInputError(f"--{name.replace('_', '-')} {getattr(settings, name)}: expected >= 0")
    if settings.bootstrap < 1:
        raise GraspingInputError(f"--bootstrap {settings.bootstrap}: expected a number of replicates >= 1")
    cfg = load_config([str(p) for p in config_files], overrides=overrides)
    object_set = load_object_set(settings.objects)
    if not settings.allow_overlap:
        shared = overlap_message(object_set, load_object_set("train"))
        if shared:
            raise GraspingInputError(f"{shared}: expected objects the models were not trained on "
                                     "(--allow-overlap evaluates on them anyway)")
    twins = sorted(twinned(object_set))
    object_set = check_object_set(object_set)
    checkpoints = _checkpoints(cfg, settings)
    for section in settings.sections:
        for spec in CONDITIONS[section].values():
            tree_parts(condition_config(cfg, spec, checkpoints))
    units = plan_units(settings.sections, len(object_set.objects), settings.orientations, settings.touch_episodes,
                       settings.vision_episodes, tuple(cfg.workspace.center))
    wanted = set(settings.conditions)
    known = {c for s in settings.sections for c in CONDITIONS[s]}
    if wanted - known:
        raise GraspingInputError(f"--conditions {', '.join(sorted(wanted - known))}: expected some of "
                                 f"{', '.join(sorted(known))}")
    if wanted:
        units = [u for u in units if u.condition in wanted]
    elif not settings.beyond:
        units = [u for u in units if u.condition not in BEYOND]
    return GraspingPlan(settings, cfg, tuple(o.name for o in object_set.objects), twins, checkpoints, units)


def pieces(grouped: Sequence[tuple[Unit, tuple[str, ...]]]) -> list[tuple[Unit, tuple[str, ...]]]:
    """The units as the workers take them: one episode each (every episode starts on a fresh robot, so
    the grouping changes no result), the longest first: the touch scans, those shared by the most
    conditions first, so that no worker is left with a long one at the end."""
    out = [(Unit(u.section, u.condition, u.object_index, (e,), (p,)), shares)
           for u, shares in grouped for e, p in zip(u.episodes, u.placements, strict=True)]
    return sorted(out, key=lambda item: (item[0].section != "touch", -len(item[1])))


def run_grasping(plan: GraspingPlan, progress: Progress | None = None) -> dict[str, Any]:
    """Runs the plan's units on its workers and returns the report: :func:`summarize`'s, with the settings
    (wall time and workers among them) and every episode. A worker that cannot start or dies raises
    :class:`~gws.app.runner.RunnerError` (:class:`~gws.app.runner.WorkerLost`)."""
    s, units, total = plan.settings, plan.units, plan.episodes
    jobs = s.jobs or default_jobs()
    runner = Runner(jobs=jobs, ray_address=s.ray)
    t0 = time.monotonic()
    done = 0

    grouped = shared_units(units, CONDITIONS, plan.config, plan.checkpoints) if s.share_scans and s.ray is None \
        else [(u, ()) for u in units]
    schedule = pieces(grouped)
    by_episode: dict[tuple[str, str, int], EpisodeResult] = {}

    def finished(k: int, episodes: list[EpisodeResult]) -> None:
        nonlocal done
        unit = schedule[k][0]
        for r in episodes:
            by_episode[(r.section, r.condition, r.episode)] = r
            done += 1
            if progress is not None:
                progress(f"{r.section}/{r.condition}: {plan.object_names[unit.object_index]}", done, total)

    calls = [(plan.config, s.objects, s.seed, u, plan.checkpoints,
              {c: CONDITIONS[u.section][c] for c in (u.condition, *shares)}) for u, shares in schedule]
    run_units(run_unit, calls, runner, on_result=finished)
    # in the plan's order (units, then their episodes), whatever the workers' order
    results = [by_episode[(u.section, u.condition, e)] for u in units for e in u.episodes]
    wall = time.monotonic() - t0
    t_stats = time.monotonic()
    report = summarize(results, s.bootstrap, s.seed, plan.near_twins)
    stats_s = time.monotonic() - t_stats
    report["settings"] = {
        "command": s.command, "objects": s.objects, "allow_overlap": bool(s.allow_overlap), "seed": s.seed,
        "episodes": total, "wall_s": wall, "bootstrap": s.bootstrap, "statistics_s": stats_s,
        "jobs": jobs if s.ray is None else f"Ray at {s.ray}",
        "shared_scans": sum(len(shares) * len(u.episodes) for u, shares in grouped), "beyond": bool(s.beyond),
        "orientations": s.orientations, "touch_episodes": s.touch_episodes, "vision_episodes": s.vision_episodes,
        "checkpoints": plan.checkpoints, "p_threshold": plan.config.policy.p_threshold, "near_twins": plan.near_twins}
    report["episodes"] = [asdict(r) for r in results]
    return report


def evaluate_grasping(config_files: Sequence[str | Path], settings: GraspingSettings,
                      progress: Progress | None = None,
                      overrides: Mapping[str, Any] | Sequence[str] | None = None) -> dict[str, Any]:
    """The grasping tables as a dict (the JSON report): :func:`plan_grasping`, then :func:`run_grasping`."""
    return run_grasping(plan_grasping(config_files, settings, overrides), progress)
