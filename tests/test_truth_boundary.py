"""The truth boundary: inside a decision every channel to the simulator's truth fails loudly, naming the
channel and the decision; outside one (the labeller, the evaluation, the oracle condition) each answers.

Each spy is a decision maker of the kind the tree delegates to (encoder, stability estimator, initial-grasp
policy, the height-by-touch policy's descent and grasp, re-grasp policy, scan planner), run by the tree's own
node, that reads one truth channel."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import py_trees
import pytest

from gws.app.config import load_config
from gws.app.episodes import Interrupt, run_episode
from gws.app.tree import create_root
from gws.app.wiring import SimSession, episode_rng, tree_parts
from gws.behaviors.base import NAMESPACE
from gws.behaviors.decide import Encode, GraspMeasurement, Stability
from gws.behaviors.grasp import Adjust, InitialGrasp
from gws.behaviors.height import MeasureHeight
from gws.behaviors.scan import OracleLocation, ScanWorkspace
from gws.hal.types import GraspPose, GripperMode
from gws.skills.decisions import TruthLeak, deciding
from gws.skills.interaction import GraspRecord


@pytest.fixture(scope="module")
def session(box_set: Path):
    cfg = load_config([])
    s = SimSession(cfg, gui=False, seed=3, objects=str(box_set))
    s.start()
    cx, cy = cfg.workspace.center
    s.begin_episode(0, np.random.default_rng(0), placement=(cx, cy, 0.3))
    yield s, cfg
    s.close()


def channels(s: SimSession) -> dict[str, tuple[str, Callable[[], Any]]]:
    """Each truth channel: (what its TruthLeak names, a read of it)."""
    world = s.world
    return {
        "object_pose": ("world.object_pose", lambda: world.object_pose()),
        "object_xy": ("object_xy", lambda: s.object_xy()),
        "object_lifted": ("world.object_lifted", lambda: world.object_lifted(0.05)),
        "object_slot": ("world.object", lambda: world.object.height),
        "extras_world": ("robot.extras['world']", lambda: s.robot.extras["world"]),
        "extras_get": ("robot.extras['world']", lambda: s.robot.extras.get("world")),
        "client_via_world": ("world.client", lambda: world.client.getBasePositionAndOrientation(world.object.body_id)),
        "client_via_arm": ("world.client", lambda: s.robot.arm.world.client.getNumBodies()),
        "judge": ("the success judge", lambda: s.judge()),
        "blackboard_success": ("/gws/success", lambda: py_trees.blackboard.Blackboard.get(f"{NAMESPACE}/success")),
        "blackboard_record": ("/gws/record", lambda: py_trees.blackboard.Blackboard.storage[f"{NAMESPACE}/record"]),
    }


CHANNELS = ("object_pose", "object_xy", "object_lifted", "object_slot", "extras_world", "extras_get",
            "client_via_world", "client_via_arm", "judge", "blackboard_success", "blackboard_record")


def record() -> GraspRecord:
    z = np.zeros((0, 12), np.float32)
    return GraspRecord(GraspPose(0.7, 0.0, 0.86, 0.0), GripperMode.BASIC, np.zeros(0), z,
                       np.zeros((0, 4), np.float32), {}, success=True)


@pytest.fixture
def board():
    """The blackboard as a node sees it mid-episode: a labelled record, the success key, an estimate."""
    bb = py_trees.blackboard.Blackboard
    bb.clear()
    for k, v in {"record": record(), "features": None, "success": True, "estimate": (0.7, 0.0),
                 "grasp": GraspPose(0.7, 0.0, 0.86, 0.0), "mode": GripperMode.BASIC, "trial": 1}.items():
        bb.set(f"{NAMESPACE}/{k}", v)
    yield bb
    bb.clear()


class SpyEncoder:
    name = "spy encoder"

    def __init__(self, peek: Callable[[], Any]) -> None:
        self.peek = peek

    def encode(self, record: GraspRecord) -> np.ndarray | None:
        self.peek()
        return None


class SpyStability:
    name, after_lift = "spy stability", False

    def __init__(self, peek: Callable[[], Any]) -> None:
        self.peek = peek

    def probability(self, features: Any, record: GraspRecord) -> float:
        self.peek()
        return 0.9


class SpyInitial:
    def __init__(self, peek: Callable[[], Any]) -> None:
        self.peek = peek

    def __call__(self, x: float, y: float, *, rng: np.random.Generator,
                 footprint: Any = None) -> tuple[GraspPose, GripperMode]:
        self.peek()
        return GraspPose(x, y, 0.86, 0.0), GripperMode.BASIC


class SpyTouchInitial(SpyInitial):
    """A height-by-touch policy (``policy.initial: touch``): the descent's place and the grasp are decisions."""

    measures_height = True
    bottom = 0.74

    def descent(self, x: float, y: float, lead: float) -> Any:
        self.peek()
        from gws.planners.touch_height import Descent

        return Descent(x, y, -lead, 0.89, 0.74, 0.05)

    def __call__(self, x: float, y: float, *, rng: np.random.Generator, footprint: Any = None,
                 top: float | None = None) -> tuple[GraspPose, GripperMode]:
        self.peek()
        return GraspPose(x, y, 0.86, 0.0), GripperMode.BASIC


class SpyRegrasp:
    name = "spy regrasp"

    def __init__(self, peek: Callable[[], Any]) -> None:
        self.peek = peek

    def adjustment(self, features: Any, record: GraspRecord, rng: np.random.Generator) -> np.ndarray:
        self.peek()
        return np.zeros(4)


class SpyMeasurement:
    """The belief re-grasp's side the Grasp measurement leaf calls after each closed grasp."""

    name, last_reason = "spy belief re-grasp", ""

    def __init__(self, peek: Callable[[], Any]) -> None:
        self.peek = peek

    def forget(self) -> None:
        pass

    def measure(self, belief: Any, record: GraspRecord) -> dict[str, Any]:
        self.peek()
        xy = {"xy": [0.7, 0.0], "yaw": None, "spread": 0.01}
        return {"belief_before": xy, "belief_after": xy, "outcome": {}}


class SpyPlanner:
    n_planned = 10**6  # no extra lines after it

    def __init__(self, peek: Callable[[], Any]) -> None:
        self.peek = peek

    def next_line(self, *args: Any) -> None:
        self.peek()


def run_node(kind: str, s: SimSession, cfg: Any, peek: Callable[[], Any]) -> str:
    """Runs the tree's node of ``kind`` with a spy decision that calls ``peek``; the node's name."""
    g, rng = cfg.grasp, np.random.default_rng(0)
    if kind == "encoder":
        node = Encode(SpyEncoder(peek))
        node.update()
    elif kind == "stability":
        node = Stability(SpyStability(peek), 0.5, cfg.policy.max_trials)
        node.update()
    elif kind == "initial":
        node = InitialGrasp(SpyInitial(peek), g)
        node.setup(robot=s.robot, judge=s.judge, rng=rng)
        node.next_candidate()
    elif kind == "measure":
        parts = tree_parts(cfg)
        py_trees.blackboard.Blackboard.set(f"{NAMESPACE}/belief", parts.make_filter(rng))
        py_trees.blackboard.Blackboard.set(f"{NAMESPACE}/trace", [{"trial": 1}])
        node = GraspMeasurement(SpyMeasurement(peek))
        node.update()
    elif kind == "touch_initial":
        node = InitialGrasp(SpyTouchInitial(peek), g)
        node.setup(robot=s.robot, judge=s.judge, rng=rng)
        node.next_candidate()
    elif kind == "height":
        parts = tree_parts(cfg)
        node = MeasureHeight(SpyTouchInitial(peek), parts.probe, parts.scan, parts.floor_z)
        node.setup(robot=s.robot)
        node.initialise()
        node.stage = "posture-wait"
        for _ in range(300):  # until the gripper is still and the descent is planned
            node.step()
            if node.stage != "posture-wait":
                break
            s.robot.clock.sleep(0.01)
        s.robot.arm.stop()
    elif kind == "regrasp":
        node = Adjust(SpyRegrasp(peek), g, lambda p: p)
        node.setup(robot=s.robot, judge=s.judge, rng=rng)
        node.attempts = 0
        node.next_candidate()
    else:
        parts = tree_parts(cfg)
        node = ScanWorkspace(parts.scan, parts.make_filter, parts.box_center, parts.box_size, parts.floor_z,
                             parts.probe)
        node.setup(robot=s.robot, rng=rng)
        node.initialise()
        node.planner = SpyPlanner(peek)  # type: ignore[assignment]
        node.stage = "next"
        node.step()
        return "Scan planner"
    return node.name


@pytest.mark.parametrize("channel", CHANNELS)
def test_a_spy_decision_that_reads_a_truth_channel_fails_loudly_naming_it(session, board, channel: str) -> None:  # noqa: ANN001
    s, cfg = session
    named, peek = channels(s)[channel]
    with pytest.raises(TruthLeak, match="spy stability|Stability") as e:
        run_node("stability", s, cfg, peek)
    assert named in str(e.value) and "while deciding" in str(e.value)


@pytest.mark.parametrize("kind", ["encoder", "stability", "initial", "touch_initial", "height", "regrasp", "measure",
                                  "scan"])
@pytest.mark.parametrize("channel", ["object_pose", "client_via_world", "extras_world", "blackboard_success"])
def test_every_decision_maker_runs_behind_the_boundary(session, board, kind: str, channel: str) -> None:  # noqa: ANN001
    s, cfg = session
    named, peek = channels(s)[channel]
    with pytest.raises(TruthLeak) as e:
        run_node(kind, s, cfg, peek)
    assert named in str(e.value)


@pytest.mark.parametrize("kind", ["encoder", "stability", "initial", "touch_initial", "height", "regrasp", "measure",
                                  "scan"])
def test_a_decision_may_read_the_hal(session, board, kind: str) -> None:  # noqa: ANN001
    """The arm's pose and the gripper's status are what the robot observes: the simulated devices behind the
    HAL still reach the world inside a decision."""
    s, cfg = session
    seen: list[Any] = []
    run_node(kind, s, cfg, lambda: seen.append((s.robot.arm.pose(), s.robot.gripper.status())))
    assert len(seen) == 1 and seen[0][0].z > cfg.workspace.table_height


def test_the_labeller_and_the_evaluation_still_read_the_truth(session, board) -> None:  # noqa: ANN001
    """Outside a decision every channel answers, and after one the world is itself again."""
    s, cfg = session
    with pytest.raises(TruthLeak):
        with deciding("spy"):
            s.world.object_pose()
    for channel in CHANNELS:
        channels(s)[channel][1]()  # no error
    pos, _ = s.world.object_pose()
    assert s.object_xy() == pytest.approx((pos[0], pos[1]))
    assert s.judge() is False  # the box rests on the floor
    assert s.robot.extras["world"] is s.world and "client" in vars(s.world) and "object_pose" not in vars(s.world)
    assert py_trees.blackboard.Blackboard.get(f"{NAMESPACE}/success") is True


def test_the_oracle_goes_to_the_oracle_leaf_alone(session) -> None:  # noqa: ANN001
    s, cfg = session
    parts = tree_parts(cfg)
    with pytest.raises(ValueError, match="oracle= is for location='oracle' only"):
        create_root(parts, oracle=s.object_xy)
    root = create_root(parts, location="oracle", oracle=s.object_xy)
    holders = [n for n in root.iterate() if any(v == s.object_xy for v in vars(n).values())]
    assert [type(n) for n in holders] == [OracleLocation]
    with pytest.raises(KeyError, match="needs oracle="):
        OracleLocation().setup()


def test_an_oracle_episode_hands_the_oracle_to_no_other_node(session, monkeypatch) -> None:  # noqa: ANN001
    """run_episode's setup gives the nodes no oracle; the oracle condition still works (its estimate is the
    object's position), and the judge still labels the episode."""
    s, cfg = session
    given: list[dict] = []
    setup = py_trees.trees.BehaviourTree.setup

    def spy_setup(self, **kwargs: Any) -> None:  # noqa: ANN001
        given.append(kwargs)
        setup(self, **kwargs)

    monkeypatch.setattr(py_trees.trees.BehaviourTree, "setup", spy_setup)
    cx, cy = cfg.workspace.center
    parts = dataclasses.replace(tree_parts(cfg), stability=SpyStability(lambda: None), max_trials=1)
    summary, entry = run_episode(s, cfg, 0, episode_rng(5, 0), False, Interrupt(), parts=parts, location="oracle",
                                 placement=(cx, cy, 0.3))
    assert given and all("oracle" not in kw for kw in given)
    assert summary.outcome in ("success", "failure") and summary.spread_m == 0.0
    assert entry.estimate == pytest.approx(entry.true_pose[:2], abs=0.01)
    assert entry.interactions[-1].lifted and isinstance(entry.success, bool)
