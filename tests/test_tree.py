"""The episode tree, tick by tick, with scripted leaves and the in-memory fake robot."""

from __future__ import annotations

import time

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from gws.app.tree import Leaves, assemble
from gws.behaviors.base import NAMESPACE, HardwareBehaviour
from gws.behaviors.decide import Encode, FreshGrasp, Stability
from gws.behaviors.safety import SafeStop
from gws.hal.errors import DeviceConnectionError
from gws.hal.fake import fake_robot
from gws.hal.types import GraspPose, GripperMode
from gws.planners.policies import LiftTest, NoEncoder
from gws.skills.decisions import StabilityEstimator, stability_threshold
from gws.skills.interaction import GraspRecord


class Scripted(HardwareBehaviour):
    """Runs ``ticks`` RUNNING ticks then succeeds; raises ``error`` on its ``fail_at``-th run; counts runs.
    On success it books a fresh, un-judged grasp (as the real grasp behaviours do)."""

    def __init__(self, name: str, ticks: int = 1, fail_at: int | None = None, hang: bool = False) -> None:
        super().__init__(name)
        self.keys(write=("evaluated", "record"))
        self.ticks, self.fail_at, self.hang = ticks, fail_at, hang
        self.runs = 0
        self.halted = 0

    def initialise(self) -> None:
        self.runs += 1
        self.left = self.ticks

    def step(self) -> Status:
        if self.fail_at is not None and self.runs == self.fail_at:
            raise DeviceConnectionError("link dropped", device="gripper")
        if self.hang or self.left > 0:
            self.left -= 1
            self.robot.arm.move_to(self.robot.arm.pose())  # something to stop
            return Status.RUNNING
        self.bb.evaluated = False
        self.bb.record = empty_record()
        return Status.SUCCESS

    def halt(self) -> None:
        self.halted += 1
        super().halt()


def empty_record(success: bool | None = True) -> GraspRecord:
    return GraspRecord(pose=GraspPose(0.7, 0.0, 0.8, 0.0), mode=GripperMode.BASIC, t=np.zeros(0),
                       haptics=np.zeros((0, 12), np.float32), controls=np.zeros((0, 4), np.float32), events={},
                       success=success)


class Estimator:
    """p from a script: one value per evaluation."""

    name = "scripted"

    def __init__(self, ps: list[float]) -> None:
        self.ps = list(ps)
        self.calls = 0

    def probability(self, features, record) -> float:  # noqa: ANN001
        self.calls += 1
        return self.ps.pop(0) if self.ps else 0.0


@pytest.fixture(autouse=True)
def clean_blackboard():
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


def build(ps: list[float], max_trials: int = 4, grasp_timeout_s: float = 120.0, **scripts):
    names = ("scan", "initial", "adjust", "lift")
    stubs = {n: scripts.get(n) or Scripted(n.capitalize()) for n in names}
    est = Estimator(ps)
    leaves = Leaves(scan=stubs["scan"], localize=py_trees.behaviours.Success("Localize"),
                    initial=stubs["initial"], fresh=FreshGrasp(), adjust=stubs["adjust"],
                    encode=Encode(NoEncoder()), stability=Stability(est, 0.5, max_trials), lift=stubs["lift"],
                    safe_stop=SafeStop())
    root = assemble(leaves, max_trials=max_trials, scan_timeout_s=300.0, grasp_timeout_s=grasp_timeout_s)
    robot = fake_robot()
    robot.connect()
    robot.activate()
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(timeout=5.0, robot=robot)
    return tree, stubs, est, robot


def run(tree, robot, max_ticks: int = 500) -> list[Status]:
    seen = []
    for _ in range(max_ticks):
        tree.tick()
        robot.clock.sleep(0.01)
        seen.append(tree.root.status)
        if tree.root.status is not Status.RUNNING:
            break
    return seen


def bb(key: str):
    return py_trees.blackboard.Blackboard.get(f"{NAMESPACE}/{key}")


def test_a_stable_first_grasp_goes_straight_to_lift() -> None:
    tree, stubs, est, robot = build([0.9])
    statuses = run(tree, robot)
    assert statuses[-1] is Status.SUCCESS
    assert statuses[:-1] and all(s is Status.RUNNING for s in statuses[:-1])
    assert [stubs[n].runs for n in ("scan", "initial", "adjust", "lift")] == [1, 1, 0, 1]
    assert est.calls == 1 and bb("p_stable") == pytest.approx(0.9)


def test_each_tick_advances_one_step_and_the_first_ticks_are_scan() -> None:
    tree, stubs, _, robot = build([0.9], scan=Scripted("Scan", ticks=3))
    for _ in range(3):
        tree.tick()
        assert tree.root.status is Status.RUNNING
        assert stubs["scan"].status is Status.RUNNING and stubs["initial"].status is Status.INVALID
    tree.tick()
    assert stubs["scan"].status is Status.SUCCESS
    assert stubs["initial"].status is Status.RUNNING


def test_unstable_grasps_are_adjusted_until_stable() -> None:
    tree, stubs, est, robot = build([0.1, 0.2, 0.8])
    assert run(tree, robot)[-1] is Status.SUCCESS
    assert stubs["adjust"].runs == 2 and est.calls == 3 and stubs["lift"].runs == 1


@pytest.mark.parametrize("max_trials", [1, 2, 4])
def test_at_most_t_max_grasps_in_all_then_lift(max_trials: int) -> None:
    tree, stubs, est, robot = build([0.0] * 10, max_trials=max_trials)
    assert run(tree, robot)[-1] is Status.SUCCESS
    assert stubs["initial"].runs + stubs["adjust"].runs == max_trials
    assert est.calls == max_trials and stubs["lift"].runs == 1
    assert py_trees.blackboard.Blackboard.exists(f"{NAMESPACE}/fault") is False or bb("fault") is None


@pytest.mark.parametrize("stage", ["scan", "initial", "adjust", "lift"])
def test_a_hal_error_in_any_stage_ends_in_the_safe_stop(stage: str) -> None:
    failing = Scripted(stage.capitalize(), fail_at=1)
    tree, stubs, _, robot = build([0.1, 0.9], **{stage: failing})
    statuses = run(tree, robot)
    assert statuses[-1] is Status.FAILURE
    assert bb("fault") == f"{stage.capitalize()}: gripper: link dropped"
    assert robot.gripper.request == 0  # opened
    assert robot.arm.stops >= 1
    later = {"scan": ["initial", "adjust", "lift"], "initial": ["adjust", "lift"], "adjust": ["lift"],
             "lift": []}[stage]
    assert all(stubs[n].runs == 0 for n in later)


def test_a_stage_past_its_timeout_is_stopped_and_safe_stopped() -> None:
    hang = Scripted("Initial", hang=True)
    tree, stubs, _, robot = build([0.9], grasp_timeout_s=0.05, initial=hang)
    start = time.monotonic()
    statuses = run(tree, robot, max_ticks=100_000)
    assert statuses[-1] is Status.FAILURE and time.monotonic() - start < 5
    assert bb("fault") == "stage Initial timed out after 0.05 s"
    assert hang.halted == 1  # terminate() stopped what it started
    assert stubs["lift"].runs == 0 and robot.gripper.request == 0


def test_a_fault_raised_from_outside_pre_empts_the_running_stage() -> None:
    """What Ctrl-C does: the app writes /gws/fault; the next tick stops the running stage."""
    scan = Scripted("Scan", hang=True)
    tree, stubs, _, robot = build([0.9], scan=scan)
    for _ in range(3):
        tree.tick()
    assert scan.status is Status.RUNNING
    py_trees.blackboard.Blackboard.set(f"{NAMESPACE}/fault", "interrupted (Ctrl-C)")
    statuses = run(tree, robot)
    assert statuses[-1] is Status.FAILURE
    assert scan.halted == 1 and scan.status is Status.INVALID
    assert bb("fault") == "interrupted (Ctrl-C)"
    assert stubs["initial"].runs == 0


def test_encode_writes_features_for_the_stability_check() -> None:
    class Fixed:
        name = "fixed"

        def encode(self, record):  # noqa: ANN001
            return np.ones(8, np.float32)

    class UsesFeatures:
        name = "uses"

        def probability(self, features, record):  # noqa: ANN001
            return float(features.sum()) / 10.0

    py_trees.blackboard.Blackboard.set(f"{NAMESPACE}/record", empty_record())
    seq = py_trees.composites.Sequence("s", memory=True, children=[Encode(Fixed()), Stability(UsesFeatures(), 0.5, 4)])
    seq.tick_once()
    assert seq.status is Status.SUCCESS and bb("p_stable") == pytest.approx(0.8)


def test_p_threshold_null_is_resolved_once_to_the_estimators_own(tmp_path) -> None:  # noqa: ANN001
    """``policy.p_threshold: null`` means the estimator's declared threshold (StabilityEstimator.threshold),
    resolved in the wiring; the tree's parts and the leaf get that float."""
    from gws.app.config import DEFAULT_CONFIG, load_config
    from gws.app.wiring import tree_parts

    assert isinstance(LiftTest(), StabilityEstimator)
    assert stability_threshold(None, LiftTest()) == 0.5 and stability_threshold(0.7, LiftTest()) == 0.7
    fixed = tmp_path / "fixed.yaml"
    fixed.write_text("policy: {p_threshold: 0.7}\n")
    baselines = DEFAULT_CONFIG.parent / "config.baselines.yaml"
    assert load_config().policy.p_threshold is None  # the default, chosen on the validation objects
    assert tree_parts(load_config([baselines])).p_threshold == 0.5  # the lift test's own
    learned = tree_parts(load_config())
    assert learned.p_threshold == learned.stability.threshold != 0.5  # the shipped estimator's own (0.55)
    assert tree_parts(load_config([baselines, fixed])).p_threshold == 0.7
