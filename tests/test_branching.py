"""The grasping evaluation's branches: conditions that part at the initial grasp share everything before
it (the scan) by forking there, and each branch gives exactly the episode it would have given alone; the
evaluation with shared scans gives the same report as without; an episode does not depend on the
episodes run before it (each starts on a fresh robot); a branch that fails says why, with its traceback."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import pytest

from gws.app.branching import BranchError, run_branches
from gws.app.config import load_config
from gws.app.grasping_eval import CONDITIONS, GraspingSettings, plan_grasping, run_grasping
from gws.app.grasping_units import Unit, condition_config, run_unit
from gws.app.wiring import SimSession, episode_rng, tree_parts

CHECKPOINTS = {"features": "default", "stability": "default", "regrasp": "default"}


def _same(a: Any, b: Any) -> bool:
    return json.dumps(a, sort_keys=True, default=str) == json.dumps(b, sort_keys=True, default=str)


def _runs(*conditions: str, section: str = "oracle") -> list[tuple[Any, Any]]:
    cfgs = [condition_config(load_config(), CONDITIONS[section][c], CHECKPOINTS) for c in conditions]
    return [(c, tree_parts(c)) for c in cfgs]


def _without_wall(outcome: tuple[Any, Any, Any, Any]) -> dict[str, Any]:
    summary, entry, trace, _ = outcome
    return {"summary": {k: v for k, v in vars(summary).items() if k != "wall_time_s"},
            "interactions": [{k: v for k, v in vars(i).items()} for i in entry.interactions],
            "trace": trace}


@pytest.mark.parametrize("first, second", [("random_grasp", "learned_regrasp"),
                                           ("touch_height_grasp", "learned_regrasp")])
def test_a_branch_gives_the_episode_it_would_have_given_alone(box_set: Path, first: str, second: str) -> None:
    """The fork is before the first stage after localization: before the height by touch where the first run
    measures it (the branch must not inherit the descent), else before the initial grasp."""
    runs = _runs(first, second)
    index = 3

    def robot() -> SimSession:
        return SimSession(runs[0][0], gui=False, seed=0, objects=str(box_set))

    placement = (0.75, 0.0, 0.6)
    both = run_branches(robot, runs, index, lambda: episode_rng(0, index), location="oracle", placement=placement)
    alone = [run_branches(robot, [run], index, lambda: episode_rng(0, index), location="oracle",
                          placement=placement)[0] for run in runs]
    assert both[0][0].trials == 1 and len(both[1][2]) == both[1][0].trials  # T_max 1; the branch's own trials
    for shared, single in zip(both, alone, strict=True):
        assert _same(_without_wall(shared), _without_wall(single))
    if first == "random_grasp":  # the branch went on from the first run's initial grasp: the same first grasp
        assert _same(both[0][2][0]["grasp"], both[1][2][0]["grasp"])
    else:  # the first measured the height and grasped lower; the branch grasped at the random height
        assert "height" in both[0][2][0] and "height" not in both[1][2][0]


def test_branches_of_one_initial_grasp_part_after_it_and_each_gives_its_own_episode(box_set: Path) -> None:
    """Four oracle conditions, three of one initial policy (they share the initial grasp and part when it has
    closed) and height by touch (it parts at the localization): each gives the episode it gives alone."""
    conditions = ("learned_regrasp", "random_grasp", "touch_height_grasp", "random_regrasp_lift_test")
    runs = _runs(*conditions)
    kinds = [CONDITIONS["oracle"][c]["initial"] for c in conditions]
    index, placement = 5, (0.75, 0.0, 2.4)

    def robot() -> SimSession:
        return SimSession(runs[0][0], gui=False, seed=0, objects=str(box_set))

    shared = run_branches(robot, runs, index, lambda: episode_rng(0, index), location="oracle", placement=placement,
                          initial=kinds)
    alone = [run_branches(robot, [run], index, lambda: episode_rng(0, index), location="oracle",
                          placement=placement)[0] for run in runs]
    for a, b in zip(shared, alone, strict=True):
        assert _same(_without_wall(a), _without_wall(b))
    first = [o[1].interactions[0] for o in shared]  # the same initial grasp where the policy is the same
    assert _same(first[0].haptics.tolist(), first[1].haptics.tolist())
    assert _same(first[0].haptics.tolist(), first[3].haptics.tolist())
    assert not _same(first[0].pose, first[2].pose)  # height by touch grasped elsewhere


def test_a_failing_branch_raises_with_its_traceback(box_set: Path) -> None:
    runs = _runs("random_grasp", "learned_regrasp")
    broken = (runs[1][0], dataclasses.replace(runs[1][1], grasp=None))  # the branch's tree cannot grasp

    def robot() -> SimSession:
        return SimSession(runs[0][0], gui=False, seed=0, objects=str(box_set))

    with pytest.raises(BranchError, match=r"(?s)episode 0: a branch failed:\n.*Traceback.*Error"):
        run_branches(robot, [runs[0], broken], 0, lambda: episode_rng(0, 0), location="oracle",
                     placement=(0.75, 0.0, 0.0))


def test_an_episode_does_not_depend_on_the_episodes_before_it(box_set: Path) -> None:
    cfg = load_config()
    spec = {"learned_regrasp": CONDITIONS["oracle"]["learned_regrasp"]}
    after = run_unit(cfg, str(box_set), 0, Unit("oracle", "learned_regrasp", 0, (0, 1), ((0.75, 0.0, 0.0),
                                                                                      (0.75, 0.0, 0.8))),
                     CHECKPOINTS, spec)
    first = run_unit(cfg, str(box_set), 0, Unit("oracle", "learned_regrasp", 0, (1,), ((0.75, 0.0, 0.8),)),
                     CHECKPOINTS, spec)
    assert _same(dataclasses.asdict(after[1]), dataclasses.asdict(first[0]))


@pytest.mark.slow
def test_shared_initial_grasps_give_the_report_of_separate_ones(box_set: Path) -> None:
    reports = []
    for share in (True, False):
        settings = GraspingSettings(objects=str(box_set), sections=("oracle", "vision"), orientations=1,
                                    vision_episodes=1, jobs=1, share_scans=share, bootstrap=50, beyond=True)
        reports.append(run_grasping(plan_grasping([], settings)))
    shared, separate = reports
    oracle = len(CONDITIONS["oracle"])
    assert shared["settings"]["shared_scans"] == (oracle - 1) + 1 and separate["settings"]["shared_scans"] == 0
    assert _same(shared["episodes"], separate["episodes"])
    assert _same({k: v for k, v in shared.items() if k != "settings"},
                 {k: v for k, v in separate.items() if k != "settings"})


@pytest.mark.slow
def test_shared_scans_give_the_report_of_separate_ones(box_set: Path) -> None:
    reports = []
    for share in (True, False):
        settings = GraspingSettings(objects=str(box_set), sections=("touch",), touch_episodes=1, jobs=1,
                                    share_scans=share, bootstrap=50, beyond=True)
        reports.append(run_grasping(plan_grasping([], settings, ["scan.n_scans=3", "scan.target_spread=1.0"])))
    shared, separate = reports
    touch = list(CONDITIONS["touch"])  # every touch condition branches from the first's scan
    assert shared["settings"]["shared_scans"] == len(touch) - 1 and separate["settings"]["shared_scans"] == 0
    assert [(e["condition"], e["episode"]) for e in shared["episodes"]] == [(c, 0) for c in touch]
    assert _same(shared["episodes"], separate["episodes"])
    assert _same({k: v for k, v in shared.items() if k != "settings"},
                 {k: v for k, v in separate.items() if k != "settings"})
