"""The closed loop on the simulated robot: it decides before the lift, T_max bounds it, the trace says what
happened, and no decision can read the simulator's truth."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from gws.app.config import load_config
from gws.app.episodes import Interrupt, run_episode
from gws.app.wiring import SimSession, episode_rng, tree_parts
from gws.planners.grasp_sampler import REGRASP_LIMITS, adjustment_bins
from gws.skills.decisions import TruthLeak


class Spy:
    """A stability estimator with a script of p values that notes what it saw at each decision: the
    record's events, its label, and how high the palm was."""

    name = "spy"
    after_lift = False

    def __init__(self, robot, ps: list[float], judge=None) -> None:  # noqa: ANN001
        self.robot, self.ps, self.judge = robot, list(ps), judge
        self.seen: list[dict] = []

    def probability(self, features, record) -> float:  # noqa: ANN001
        if self.judge is not None:
            self.judge()  # a leak: must raise
        self.seen.append({"events": dict(record.events), "success": record.success,
                          "palm_z": self.robot.arm.pose().z, "grasp_z": record.pose.z})
        return self.ps.pop(0) if self.ps else 0.0


@pytest.fixture(scope="module")
def session(box_set: Path):
    cfg = load_config([])
    s = SimSession(cfg, gui=False, seed=3, objects=str(box_set))
    s.start()
    yield s, cfg
    s.close()


def episode(session, cfg, ps: list[float], max_trials: int = 4, judge_leak: bool = False):  # noqa: ANN001, ANN201
    s = session
    spy = Spy(s.robot, ps, judge=s.judge if judge_leak else None)
    parts = dataclasses.replace(tree_parts(cfg), stability=spy, max_trials=max_trials, p_threshold=0.5)
    cx, cy = cfg.workspace.center
    summary, entry = run_episode(s, cfg, 0, episode_rng(5, 0), False, Interrupt(), parts=parts, location="oracle",
                                 placement=(cx, cy, 0.3))
    return summary, entry, spy


def test_a_stable_first_grasp_is_lifted_once_and_decided_before_the_lift(session) -> None:  # noqa: ANN001
    s, cfg = session
    summary, entry, spy = episode(s, cfg, [0.9])
    assert summary.outcome in ("success", "failure") and summary.trials == 1
    (seen,) = spy.seen
    assert "lift" in seen["events"] and "hold" not in seen["events"] and "end" not in seen["events"]
    assert seen["success"] is None  # the decision saw no label
    assert seen["palm_z"] < seen["grasp_z"] + 0.01  # the hand had not risen
    (it,) = entry.interactions
    assert it.lifted and "end" in it.events and it.p_stable == pytest.approx(0.9)
    assert it.success == summary.success  # the one lifted grasp carries the episode's label


@pytest.mark.parametrize("max_trials", [1, 3])
def test_never_stable_grasps_end_after_t_max_with_the_last_lifted(session, max_trials: int) -> None:  # noqa: ANN001
    s, cfg = session
    summary, entry, spy = episode(s, cfg, [0.0] * 10, max_trials=max_trials)
    assert summary.trials == max_trials and len(spy.seen) == max_trials
    assert all("hold" not in seen["events"] for seen in spy.seen)
    assert [it.lifted for it in entry.interactions] == [False] * (max_trials - 1) + [True]
    steps = np.asarray(cfg.policy.regrasp.step_limits())  # the learned step's range (the config's)
    assert steps[2] > REGRASP_LIMITS[2]  # the default's height step is longer than the paper's
    for prev, it in zip(entry.interactions, entry.interactions[1:], strict=False):
        delta = np.asarray(it.adjustment)
        assert np.all(np.abs(delta) <= steps + 1e-9)
        moved = np.abs(np.asarray(it.pose)[:3] - np.asarray(prev.pose)[:3])
        assert np.all(moved <= np.abs(delta[:3]) + 1e-6)  # g + delta, clipped into the box at most
    assert all(it.p_stable == 0.0 for it in entry.interactions)


def test_an_unstable_grasp_is_adjusted_then_a_stable_one_lifted(session) -> None:  # noqa: ANN001
    s, cfg = session
    summary, entry, spy = episode(s, cfg, [0.2, 0.7])
    assert summary.trials == 2 and len(spy.seen) == 2
    first, second = entry.interactions
    assert not first.lifted and second.lifted and second.kind == "regrasp"
    assert second.adjustment is not None
    bins = adjustment_bins(np.asarray(second.adjustment))
    assert bins.shape == (4,) and np.all((bins >= 0) & (bins < 5))


def test_a_decision_that_reads_the_simulators_truth_fails_loudly(session) -> None:  # noqa: ANN001
    s, cfg = session
    with pytest.raises(TruthLeak, match="Stability.*success judge"):
        episode(s, cfg, [0.9], judge_leak=True)


def test_the_judge_still_labels_outside_decisions(session) -> None:  # noqa: ANN001
    """Outside a decision the guarded judge answers: the box, put down by the last episode, is not lifted."""
    s, _ = session
    assert s.judge() is False


def test_the_default_pipeline_runs_with_the_guard_in_place(session, tmp_path: Path) -> None:  # noqa: ANN001
    """The configured decision makers (whatever config.yaml names) run a whole oracle episode without the
    truth guard firing."""
    s, cfg = session
    cx, cy = cfg.workspace.center
    summary, entry = run_episode(s, cfg, 1, episode_rng(5, 1), False, Interrupt(), location="oracle",
                                 placement=(cx + 0.05, cy, 1.0))
    assert summary.outcome in ("success", "failure") and 1 <= summary.trials <= cfg.policy.max_trials


class FixedRegrasp:
    """A deterministic re-grasp policy (as a learned one is for one H) that counts its calls."""

    name = "fixed"

    def __init__(self) -> None:
        self.calls = 0

    def adjustment(self, features, record, rng) -> np.ndarray:  # noqa: ANN001
        self.calls += 1
        return np.array([0.01, 0.0, -0.01, 0.2])


def test_a_refused_adjustment_is_replaced_by_a_uniform_one_not_proposed_again(session, monkeypatch) -> None:  # noqa: ANN001
    from gws.hal.errors import MotionError

    s, cfg = session
    arm = s.robot.arm
    real_move_to, calls = arm.move_to, {"n": 0}

    def move_to(pose, speed=None):  # noqa: ANN001, ANN202 - the second grasp's first pose is refused
        calls["n"] += 1
        if calls["n"] == 2:
            raise MotionError("fingers into the wall (test)", device="arm")
        return real_move_to(pose, speed)

    monkeypatch.setattr(arm, "move_to", move_to)
    policy = FixedRegrasp()
    spy = Spy(s.robot, [0.0, 0.9])
    parts = dataclasses.replace(tree_parts(cfg), stability=spy, regrasp=policy, max_trials=2, p_threshold=0.5)
    cx, cy = cfg.workspace.center
    summary, entry = run_episode(s, cfg, 0, episode_rng(5, 0), False, Interrupt(), parts=parts, location="oracle",
                                 placement=(cx, cy, 0.3))
    assert summary.outcome in ("success", "failure") and summary.trials == 2
    assert policy.calls == 1  # asked once; the refused proposal was not asked for again
    adjustment = np.asarray(entry.interactions[1].adjustment)
    assert not np.allclose(adjustment, [0.01, 0.0, -0.01, 0.2])  # the uniform fallback
    assert np.all(np.abs(adjustment) <= REGRASP_LIMITS + 1e-9)


def test_the_default_tree_lifts_an_easy_object(session) -> None:  # noqa: ANN001
    """The shipped decision makers on the 5 x 6 x 8 cm wooden box at the box centre, six yaws: it is lifted
    (9 of 12 such episodes on this machine over four seeds; at least one of six is asked, so that physics'
    bit differences across CPUs cannot flip the test, while a pipeline that never grasps fails it)."""
    import math

    s, cfg = session
    cx, cy = cfg.workspace.center
    outcomes = []
    for k in range(6):
        summary, entry = run_episode(s, cfg, 10 + k, episode_rng(0, k), False, Interrupt(), location="oracle",
                                     placement=(cx, cy, k * math.pi / 3))
        assert summary.outcome in ("success", "failure") and 1 <= summary.trials <= 4
        assert entry.interactions[-1].lifted and all(not it.lifted for it in entry.interactions[:-1])
        outcomes.append(summary.success)
    assert any(outcomes), outcomes
