"""Height by touch (``policy.initial: {type: touch}``): the guarded descent measures a box's top in the
simulator, falls back when it feels nothing, sees through a noise spike; the policy's palm height follows the
measured top; the tree runs the descent before the initial grasp and books it in the trace; bad options are
refused; the evaluation's new conditions sit beside the paper's."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from gws.app.config import ConfigError, load_config
from gws.app.episodes import Interrupt, run_episode
from gws.app.tree import create_root
from gws.app.wiring import SimSession, episode_rng, probe_geometry, tree_parts
from gws.behaviors.height import MeasureHeight, height_note
from gws.description.hand import FINGER_REACH
from gws.hal.types import GraspPose, TactileSample
from gws.planners.grasp_sampler import RandomGraspPolicy, grasp_floor_z
from gws.planners.touch_height import TouchHeightPolicy, build_touch_initial
from gws.skills.height_probe import HeightProbe

FLOOR = 0.72
TOUCH = ["policy.initial={type: touch, grip_depth: 0.03}"]


@pytest.fixture(autouse=True)
def clean_blackboard():
    py_trees.blackboard.Blackboard.clear()
    yield
    py_trees.blackboard.Blackboard.clear()


@pytest.fixture(scope="module")
def sim():
    """A simulated robot on the defaults, the gripper in the probe posture."""
    from gws.sim_backend.sim_robot import make_sim_robot

    cfg = load_config()
    robot = make_sim_robot(cfg, seed=3)
    robot.connect()
    robot.activate()
    probe = probe_geometry()
    robot.gripper.set_mode(probe.mode)
    for _ in range(300):
        robot.clock.sleep(0.01)
        if robot.gripper.status().ready and robot.gripper.status().mode is probe.mode:
            break
    robot.gripper.go_to(probe.position)
    for _ in range(300):
        robot.clock.sleep(0.01)
        status = robot.gripper.status()
        if status.ready and not status.moving:
            break
    yield cfg, robot
    robot.safe_stop()
    robot.extras["world"].close()


def place_box(robot, height: float | None, xy=(0.68, 0.02)):  # noqa: ANN001, ANN201
    from gws.sim_backend.object_set import ObjectSpec

    world = robot.extras["world"]
    robot.arm.teleport(GraspPose(0.70, 0.0, FLOOR + 0.30, 0.0))
    world.remove_object()
    if height is not None:
        box = ObjectSpec(name="box", urdf=None, primitive={"shape": "box", "size": [0.05, 0.06, height]}, scale=1.0,
                         material="wood", mass=0.2)
        world.place_object(box, *xy, 0.3)
    robot.clock.sleep(0.3)
    return world


def descend(robot, cfg, xy=(0.68, 0.02)) -> HeightProbe:  # noqa: ANN001
    hp = HeightProbe(robot, *xy, hover=FLOOR + cfg.workspace.max_object_height + 0.02,
                     bottom=FLOOR + cfg.scan.probe_height, speed=0.05, probe=probe_geometry(), settings=cfg.scan)
    for _ in range(3000):
        if hp.update():
            return hp
        robot.clock.sleep(0.01)
    raise AssertionError(f"the descent did not end: {hp.phase}")


# --- the skill, in the simulator --------------------------------------------------------------------------------
@pytest.mark.parametrize("height", [0.04, 0.11])
def test_the_descent_stops_at_the_top_of_a_box_of_known_height(sim, height: float) -> None:
    cfg, robot = sim
    world = place_box(robot, height)
    before = world.object_pose()[0][:2].copy()
    hp = descend(robot, cfg)
    o = hp.outcome
    assert o is not None and o.felt and o.sensor == "A", o
    assert o.top - FLOOR == pytest.approx(height, abs=0.003)
    assert o.force > cfg.scan.force_threshold and o.false_stops == 0
    assert o.xy == pytest.approx((0.68, 0.02), abs=0.002)
    assert float(np.hypot(*(world.object_pose()[0][:2] - before))) < 0.003  # not pushed
    assert robot.arm.pose().z == pytest.approx(hp.hover.z, abs=0.005)  # back up at the hover


def test_a_descent_that_feels_nothing_ends_at_its_bottom(sim) -> None:
    cfg, robot = sim
    place_box(robot, None)
    o = descend(robot, cfg).outcome
    assert o is not None and not o.felt and o.sensor == "" and o.top == pytest.approx(FLOOR + cfg.scan.probe_height)


def test_a_noise_spike_is_not_taken_for_the_top(sim, monkeypatch) -> None:
    """One sample of finger B over the threshold high above the box: the descent goes on and still finds the top."""
    cfg, robot = sim
    place_box(robot, 0.05)
    read = robot.sensors.read
    state = {"spiked": False}

    def spiky():  # noqa: ANN202
        samples = read()
        pose = robot.arm.pose()
        if samples and not state["spiked"] and robot.arm.is_moving() and pose.z - 0.118 < FLOOR + 0.15:
            v = samples[0].values.copy()
            v[4], v[7] = 3.0, 3.0  # finger B: F and Fz
            samples = [TactileSample(samples[0].t, v), *samples[1:]]
            state["spiked"] = True
        return samples

    monkeypatch.setattr(robot.sensors, "read", spiky)
    o = descend(robot, cfg).outcome
    assert state["spiked"] and o is not None and o.felt and o.false_stops == 1
    assert o.sensor == "A" and o.top - FLOOR == pytest.approx(0.05, abs=0.003)


# --- the policy ----------------------------------------------------------------------------------------------
def policy(grip_depth: float = 0.03) -> TouchHeightPolicy:
    cfg = load_config(None, [f"policy.initial={{type: touch, grip_depth: {grip_depth}}}"])
    return build_touch_initial(cfg.policy.initial, cfg)


@pytest.mark.parametrize("top", [0.07, 0.10, 0.13])
def test_the_palm_height_follows_the_measured_top(top: float) -> None:
    p = policy(0.03)
    pose, mode = p(0.7, 0.0, rng=np.random.default_rng(4), top=FLOOR + top)
    assert pose.z == pytest.approx(FLOOR + top - 0.03 + FINGER_REACH)
    deeper, _ = policy(0.05)(0.7, 0.0, rng=np.random.default_rng(4), top=FLOOR + top)
    assert deeper.z == pytest.approx(pose.z - 0.02)


def test_a_low_top_is_cut_at_the_grasp_floor() -> None:
    pose, _ = policy(0.03)(0.7, 0.0, rng=np.random.default_rng(4), top=FLOOR + 0.02)
    assert pose.z == pytest.approx(grasp_floor_z(FLOOR))


def test_x_y_yaw_and_mode_are_the_random_policys_draws_and_nothing_felt_is_its_height() -> None:
    """With the same stream the touch grasp is the random grasp at another height; with no top, the same grasp."""
    cfg = load_config()
    random = RandomGraspPolicy(FLOOR, align_aspect=cfg.policy.initial.align_aspect)
    foot = (0.06, 0.02, 0.4)
    r_pose, r_mode = random(0.7, 0.01, rng=np.random.default_rng(9), footprint=foot)
    t_pose, t_mode = policy()(0.7, 0.01, rng=np.random.default_rng(9), footprint=foot, top=FLOOR + 0.07)
    f_pose, f_mode = policy()(0.7, 0.01, rng=np.random.default_rng(9), footprint=foot, top=None)
    assert (t_pose.x, t_pose.y, t_pose.theta, t_mode) == (r_pose.x, r_pose.y, r_pose.theta, r_mode)
    assert t_pose.z != r_pose.z and (f_pose, f_mode) == (r_pose, r_mode)


def test_the_descent_turns_the_hand_inside_the_box() -> None:
    p = policy()
    lead = probe_geometry().lead
    d = p.descent(0.85, 0.10, lead)  # near the +x +y corner: the probe leads outwards, the hand trails inwards
    probe_dir = d.yaw + lead
    assert math.cos(probe_dir) > 0 and math.sin(probe_dir) > 0
    assert d.hover > d.bottom and d.bottom == pytest.approx(FLOOR + load_config().scan.probe_height)


@pytest.mark.parametrize("override, key", [
    ("{type: touch, grip_depth: 0.5}", "policy.initial.grip_depth"),
    ("{type: touch, grip_depth: -0.01}", "policy.initial.grip_depth"),
    ("{type: touch, descent_speed: 0}", "policy.initial.descent_speed"),
    ("{type: touch, grip: 0.02}", "policy.initial.grip"),
    ("{type: touch, dz_low: 0.1, dz_high: 0.0}", "policy.initial.dz_low"),
])
def test_bad_options_are_refused_with_one_line(override: str, key: str) -> None:
    with pytest.raises(ConfigError) as e:
        load_config(None, [f"policy.initial={override}"])
    assert key in str(e.value) and "\n" not in str(e.value)


def test_the_default_stays_the_papers_random_grasp() -> None:
    cfg = load_config()
    assert cfg.policy.initial.type == "random"
    names = [n.name for n in create_root(tree_parts(cfg)).iterate()]
    assert "Height by touch" not in names


def test_the_tree_measures_the_height_after_localizing_and_before_the_initial_grasp() -> None:
    for location in ("touch", "oracle"):
        root = create_root(tree_parts(load_config(None, TOUCH)), location=location,
                           oracle=(lambda: (0.7, 0.0)) if location == "oracle" else None)
        pipeline = next(n for n in root.iterate() if n.name == "Pipeline")
        names = [c.name for c in pipeline.children]
        i = names.index("Height by touch ≤ 120 s")
        assert names[i - 1] in ("Localize", "Oracle location") and names[i + 1].startswith("InitialGrasp")


def test_height_note() -> None:
    assert height_note({"felt": True, "above_floor": 0.0712, "sensor": "A", "force": 4.2}) == \
        "top at 7.1 cm by A (4.2 N)"
    assert "random height" in height_note({"felt": False, "why": "down to 2.0 cm above the floor"})


# --- end to end: one oracle episode and one without an object under the estimate -------------------------------
@pytest.fixture(scope="module")
def session(box_set: Path):
    cfg = load_config(None, TOUCH)
    s = SimSession(cfg, gui=False, seed=3, objects=str(box_set))
    s.start()
    yield s, cfg
    s.close()


def test_an_oracle_episode_grasps_at_the_measured_height_and_books_it_in_the_trace(session) -> None:  # noqa: ANN001
    s, cfg = session
    parts = dataclasses.replace(tree_parts(cfg), max_trials=1)
    cx, cy = cfg.workspace.center
    summary, entry = run_episode(s, cfg, 0, episode_rng(5, 0), False, Interrupt(), parts=parts, location="oracle",
                                 placement=(cx, cy, 0.3))
    assert summary.outcome in ("success", "failure")
    trace = py_trees.blackboard.Blackboard.get("/gws/trace")
    height = trace[0]["height"]
    assert height["felt"] and height["sensor"] in ("A", "B", "C", "arm")
    assert height["above_floor"] == pytest.approx(0.08, abs=0.004)  # the 5 x 6 x 8 cm box
    assert trace[0]["grasp"][2] == pytest.approx(parts.initial_policy.palm_z(height["top"]), abs=1e-6)
    assert entry.interactions[0].pose[2] == pytest.approx(trace[0]["grasp"][2])


def test_nothing_felt_falls_back_to_the_random_height_and_says_so(session) -> None:  # noqa: ANN001
    """The estimate 12 cm off the box: the descent reaches its bottom, the grasp takes the random policy's
    height (the same draw as the random policy's from the same stream)."""
    s, cfg = session
    parts = tree_parts(cfg)
    s.begin_episode(0, np.random.default_rng(0), placement=(0.62, -0.08, 0.0))
    py_trees.blackboard.Blackboard.set("/gws/estimate", (0.78, 0.06))
    node = MeasureHeight(parts.initial_policy, parts.probe, parts.scan, parts.floor_z)
    node.setup(robot=s.robot)
    for _ in range(5000):
        node.tick_once()
        if node.status is not Status.RUNNING:
            break
        s.robot.clock.sleep(0.01)
    height = py_trees.blackboard.Blackboard.get("/gws/height")
    assert node.status is Status.SUCCESS and height["felt"] is False and height["top"] is None
    assert "random height" in node.feedback_message and "above the floor" in height["why"]
    pose, _ = parts.initial_policy(0.78, 0.06, rng=np.random.default_rng(2), top=height["top"])
    random = RandomGraspPolicy(FLOOR, align_aspect=cfg.policy.initial.align_aspect)
    assert pose == random(0.78, 0.06, rng=np.random.default_rng(2))[0]


# --- the evaluation's conditions ---------------------------------------------------------------------------------
def test_the_touch_height_conditions_pair_with_the_papers_rows() -> None:
    from gws.app.grasping_eval import CONDITIONS, PAIRS, condition_config
    from gws.app.grasping_report import LABELS

    for section in ("oracle", "touch"):
        spec = CONDITIONS[section]["touch_height_learned_regrasp"]
        assert spec == {**CONDITIONS[section]["learned_regrasp"], "initial": "touch"}
        assert CONDITIONS[section]["touch_height_grasp"] == {**CONDITIONS[section]["random_grasp"], "initial": "touch"}
        assert ("touch_height_learned_regrasp", "learned_regrasp") in PAIRS[section]
        assert ("touch_height_grasp", "random_grasp") in PAIRS[section]
    assert "touch_height_grasp" in LABELS and "touch_height_learned_regrasp" in LABELS
    cfg = load_config()
    ckpt = {"features": "f", "stability": "s", "regrasp": "r"}
    assert condition_config(cfg, CONDITIONS["oracle"]["touch_height_grasp"], ckpt).policy.initial.type == "touch"
    assert condition_config(cfg, CONDITIONS["oracle"]["random_grasp"], ckpt).policy.initial == cfg.policy.initial
    touch_cfg = load_config(None, ["policy.initial={type: touch, grip_depth: 0.02}"])
    chosen = condition_config(touch_cfg, CONDITIONS["oracle"]["touch_height_grasp"], ckpt).policy.initial
    assert chosen.grip_depth == 0.02  # a --set policy.initial reaches the touch conditions
