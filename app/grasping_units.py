"""The grasping evaluation's units of work (:mod:`gws.app.grasping_eval`): one condition, one object, its
episodes, run in a fresh simulated robot on a worker; which units share their scans
(:mod:`gws.app.branching`); and what each episode gave (:class:`EpisodeResult`)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from gws.app.config import POLICY_TYPES, Config, ConfigError
from gws.models.settings import step_options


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
    belief_errors_m: list[float] = field(default_factory=list)
    """Beyond the paper (``belief_regrasp``): per trial, the belief's estimate after the grasp was folded in vs
    where the object was then (the simulator's truth, for the report only); empty without such updates."""


def condition_config(cfg: Config, spec: dict[str, Any], checkpoints: dict[str, str]) -> Config:
    """The configuration of one condition: ``cfg`` with the policy section's types replaced."""
    def options(kind: str, type_name: str, **values: Any) -> Any:
        try:
            cls = POLICY_TYPES[kind][type_name]
        except KeyError:
            raise ConfigError(cfg.source, f"policy.{kind}.type", type_name,
                              f"one of {', '.join(POLICY_TYPES[kind])}") from None
        return cls(**values)

    learned = spec["stability"] == "learned" or spec["regrasp"] in ("learned", "belief")
    encoder = (options("encoder", "autoencoder", checkpoint=checkpoints["features"]) if learned
               else options("encoder", "none"))
    if spec["stability"] == "learned":
        stability = options("stability", "learned", checkpoint=checkpoints["stability"])
    elif spec["stability"] == "lift_test":
        stability = cfg.policy.stability if cfg.policy.stability.type == "lift_test" else options("stability",
                                                                                                  "lift_test")
    else:  # T_max = 1: never asked; the lift test stands in
        stability = options("stability", "lift_test")
    if spec["regrasp"] in ("learned", "belief"):
        # the configuration's options where it names the type, its checkpoint ours; the learned step range
        # (step_xy, step_z, step_yaw_deg) is the configuration's under either type
        ours = cfg.policy.regrasp
        base = ours if ours.type == spec["regrasp"] else options("regrasp", spec["regrasp"])
        regrasp = dataclasses.replace(base, checkpoint=checkpoints["regrasp"], **step_options(ours))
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


def run_unit(base: Config, objects: str, seed: int, unit: Unit, checkpoints: dict[str, str],
             specs: Mapping[str, dict[str, Any]]) -> list[EpisodeResult]:
    """Runs the episodes of one unit (in a worker process), each in a fresh simulated robot, on the
    configuration the driver loaded (its files and overrides): every episode starts from the same robot and
    world whatever ran before it, so episode i of every condition meets the same robot, object and pose,
    and an episode's result does not depend on how the episodes are grouped into units. ``specs``: per
    condition its decision makers (:data:`gws.app.grasping_eval.CONDITIONS`), the unit's own first; the
    others run on the same episodes as branches of them (:func:`gws.app.branching.run_branches`: the scan
    made once), their results after the unit's own, condition by condition."""
    import logging

    import torch

    from gws.app.branching import run_branches
    from gws.app.wiring import SimSession, episode_rng, tree_parts

    torch.set_num_threads(1)
    logging.getLogger("gws").setLevel(logging.WARNING)
    conditions = tuple(specs)
    if conditions[0] != unit.condition:
        raise ValueError(f"specs: the unit's condition {unit.condition} first, got {', '.join(conditions)}")
    cfgs = [condition_config(base, specs[c], checkpoints) for c in conditions]
    runs = [(c, tree_parts(c)) for c in cfgs]

    def fresh_robot() -> SimSession:
        return SimSession(cfgs[0], gui=False, seed=seed, objects=objects)

    out: dict[str, list[EpisodeResult]] = {c: [] for c in conditions}
    location = "oracle" if unit.section == "oracle" else "touch"
    for index, placement in zip(unit.episodes, unit.placements, strict=True):
        outcomes = run_branches(fresh_robot, runs, index, lambda i=index: episode_rng(seed, i), location=location,
                                placement=placement, observe=belief_errors,
                                initial=[specs[c]["initial"] for c in conditions])
        for condition, cfg, (summary, _, trace, errors) in zip(conditions, cfgs, outcomes, strict=True):
            out[condition].append(EpisodeResult(
                unit.section, condition, index, summary.object, summary.group, bool(summary.success),
                summary.outcome, summary.trials,
                failure_cause(summary.outcome, summary.reason, trace, bool(summary.success), cfg.policy.max_trials),
                summary.localization_error_m, trace, list(errors or [])))
    return [r for c in conditions for r in out[c]]


def belief_errors(session: Any, parts: Any) -> tuple[Callable[[Any], None], Callable[[], list[float]]] | None:
    """Where the re-grasp policy folds each grasp into the belief (``policy.regrasp: belief``): an ``on_tick``
    that, after a tick whose trial has its ``belief_after``, measures that estimate against where the object
    is then (the simulator's truth: the report's, never a decision's), and the errors so far; else None."""
    import py_trees

    from gws.behaviors.base import NAMESPACE

    if not callable(getattr(parts.regrasp, "measure", None)):
        return None
    key = f"{NAMESPACE}/trace"
    errors: list[float] = []

    def on_tick(tick: Any) -> None:
        trace = py_trees.blackboard.Blackboard.get(key) if py_trees.blackboard.Blackboard.exists(key) else []
        if trace and len(trace) > len(errors) and "belief_after" in trace[-1]:
            xy, truth = trace[-1]["belief_after"]["xy"], session.object_xy()
            if truth is not None:
                errors.append(float(math.hypot(xy[0] - truth[0], xy[1] - truth[1])))

    return on_tick, lambda: list(errors)


def shared_units(units: Sequence[Unit], specs: Mapping[str, Mapping[str, dict[str, Any]]], base: Config,
                 checkpoints: dict[str, str]) -> list[tuple[Unit, tuple[str, ...]]]:
    """The units as they run: each unit with the other conditions of its section and object that branch from
    its episodes (``(unit, shares)``: they share the scan, and those of the same initial policy the initial
    grasp too). Conditions branch only where their configurations differ in ``policy`` alone (what comes
    before the branch points reads none of it) and the platform forks. ``specs``: per section, per
    condition, its decision makers."""
    from gws.app.branching import can_branch

    def scene_config(unit: Unit) -> Config:
        return dataclasses.replace(condition_config(base, specs[unit.section][unit.condition], checkpoints),
                                   policy=base.policy)

    groups: dict[tuple[str, int, tuple, tuple], list[Unit]] = {}
    out: list[tuple[Unit, tuple[str, ...]]] = []
    for u in units:
        if can_branch():
            groups.setdefault((u.section, u.object_index, u.episodes, u.placements), []).append(u)
        else:
            out.append((u, ()))
    for members in groups.values():
        first, rest = members[0], members[1:]
        alike = [u for u in rest if scene_config(u) == scene_config(first)]
        out.append((first, tuple(u.condition for u in alike)))
        out += [(u, ()) for u in rest if u not in alike]
    return out
