"""Motion planning: the collision model, RRTConnect and our EST around the box walls, clear errors for
impossible targets, and trajectories within the joint velocity and acceleration limits."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from gws.app.config import load_config
from gws.description.fetch import HOME, STOW, TUCK
from gws.hal.types import GraspPose
from gws.planners.collision import CollisionModel, box_scene, planning_robot
from gws.planners.est import biest, est
from gws.planners.kinematics import FetchKinematics, top_down
from gws.planners.motion import MotionPlanner, PlannerSettings, PlanningError
from gws.planners.trajectory import densify, time_parameterize

TRANSIT_Z = 0.917
"""Palm height over the default box: fingertips 2 cm over the wall tops (as the wrist's)."""
GOALS = [GraspPose(0.62, 0.04, 0.86, 1.2), GraspPose(0.79, -0.05, 0.90, -2.4), GraspPose(0.70, 0.0, 0.95, 0.0)]


def _planner(name: str = "rrtconnect", **kw: float) -> MotionPlanner:
    cfg = load_config()
    kin = FetchKinematics(0.38, (0.08, 0.0))
    settings = PlannerSettings(planner=name, seed=11, **kw)  # type: ignore[arg-type]
    return MotionPlanner(kin, planning_robot(), box_scene(cfg.workspace, 0.35, 1.4, 1.2), settings)


@pytest.fixture(scope="module")
def mp():
    planner = _planner()
    yield planner
    planner.close()


def _keepout_top(mp: MotionPlanner) -> float:
    return TRANSIT_Z - mp.finger_depth - 0.005


def test_collision_model_knows_the_table_the_walls_and_the_robot(mp: MotionPlanner) -> None:
    cm = mp.collision
    assert cm.valid(np.array(STOW)) and cm.valid(np.array(HOME))
    assert cm.valid(np.array(TUCK))  # the stock tuck, 5 mm from the torso
    down = mp.kin.ik(np.array([0.75, 0.0, 0.70]), top_down(0.0), np.array(HOME))  # fingers through the table top
    assert down is not None and not cm.valid(down) and "table" in cm.colliding(down)
    fold = np.array(HOME)
    fold[3] = 2.25  # elbow folded fully: the hand comes back onto the arm
    fold[5] = 2.16
    assert "the robot itself" in cm.colliding(fold)
    wall = mp.kin.ik(np.array([0.50, 0.0, 0.80]), top_down(0.0), np.array(HOME))  # palm over the near wall
    assert wall is not None and "box walls" in cm.colliding(wall)
    assert cm.stats.mean_us > 0 and not cm.stats.errors


def test_pruned_collision_pairs_refuse_exactly_what_the_full_check_refused(mp: MotionPlanner) -> None:
    """The pairs switched off in pybullet (unchecked self pairs, still links against obstacles) change no
    answer: random postures and the motions between them (many near a surface), every mode, with the
    keep-out block and a footprint, against a model that computes every pair."""
    cfg = load_config()
    full = CollisionModel(mp.kin, planning_robot(), box_scene(cfg.workspace, 0.35, 1.4, 1.2), pruned=False)
    pruned = mp.collision
    try:
        rng = np.random.default_rng(3)
        qs = rng.uniform(mp.kin.lower, mp.kin.upper, (600, 7))
        qs = np.concatenate([qs, *(qs[:150] + (qs[150:300] - qs[:150]) * s for s in np.linspace(0.1, 0.9, 7))])
        for footprint in (None, (0.70, 0.02)):
            for cm in (full, pruned):
                cm.set_keepout(_keepout_top(mp))
                cm.set_footprint(footprint, 0.04, 0.10)
            for mode in ("transit", "descent", "line"):
                want = [full.valid(q, mode) for q in qs]
                assert [pruned.valid(q, mode) for q in qs] == want
                assert 0.2 < np.mean(want) < 0.9  # both answers well represented
        assert not full.stats.errors and not pruned.stats.errors
    finally:
        pruned.set_keepout(None)
        pruned.set_footprint(None)
        full.close()


@pytest.mark.parametrize("planner", ["rrtconnect", "est"])
def test_plans_from_the_tuck_around_the_walls_to_grasp_poses(planner: str, mp: MotionPlanner) -> None:
    # EST's paths are checked here, not its speed (bench/bench_planning.py: 100 % within 1 s); the 5 s per
    # attempt keep a busy 2-core machine from failing the test on time alone
    planner_ = mp if planner == "rrtconnect" else _planner("est", time_limit=5.0)
    try:
        q = np.array(STOW)
        for goal in GOALS[:3] if planner == "rrtconnect" else GOALS[:2]:
            traj = planner_.move_to(q, goal, TRANSIT_Z, 0.25, 3.0)
            got = planner_.kin.grasp_pose(traj.end)
            assert math.dist((got.x, got.y, got.z), (goal.x, goal.y, goal.z)) < 1e-3
            assert abs(math.remainder(got.theta - goal.theta, 2 * math.pi)) < 5e-3
            rv, ra = traj.limit_ratios(planner_.max_velocity, planner_.max_acceleration)
            assert rv <= 1.0 + 1e-6 and ra <= 1.0 + 1e-6
            assert all(planner_.kin.within_limits(x) for x in traj.positions)
            # the whole route is collision-free with the open-hand envelope, walls and table padded
            assert planner_.valid_path(traj.positions[:: max(1, len(traj.positions) // 60)], "transit")
            assert planner_.last is not None and planner_.last.planner == planner
            q = traj.end
        if planner == "rrtconnect":  # and from the stock tuck, 5 mm from the torso
            traj = planner_.move_to(np.array(TUCK), GOALS[2], TRANSIT_Z, 0.25, 3.0)
            assert planner_.kin.grasp_pose(traj.end).z == pytest.approx(GOALS[2].z, abs=1e-3)
    finally:
        if planner_ is not mp:
            planner_.close()


def test_transit_stays_above_the_box_where_the_object_may_be(mp: MotionPlanner) -> None:
    """Between two grasps the hand rises out of the box, crosses above the keep-out block and goes down."""
    a, b = GOALS[0], GOALS[1]
    q0 = mp.ik(a, np.array(HOME), "descent")
    traj = mp.move_to(q0, b, TRANSIT_Z, 0.25, 3.0)
    lowest = []
    for q in traj.positions:
        pose = mp.kin.grasp_pose(q)
        if 0.52 < pose.x < 0.88 and -0.13 < pose.y < 0.13:
            lowest.append(pose.z)
    zs = np.array([mp.kin.grasp_pose(q).z for q in traj.positions])
    assert zs.max() >= TRANSIT_Z - 1e-3  # it went up to the transit height
    # in between, over the box, the palm never dipped below the transit height by more than the descent
    mid = zs[np.argmax(zs >= TRANSIT_Z - 1e-3): len(zs) - np.argmax(zs[::-1] >= TRANSIT_Z - 1e-3)]
    assert mid.min() >= TRANSIT_Z - mp.finger_depth * 0.1
    assert min(lowest) == pytest.approx(min(a.z, b.z), abs=2e-3)


def test_a_target_inside_an_obstacle_is_a_clear_planning_error(mp: MotionPlanner) -> None:
    cm = mp.collision
    goal_in_table = mp.kin.ik(np.array([0.75, 0.0, 0.70]), top_down(0.0), np.array(HOME))
    t0 = time.perf_counter()
    with pytest.raises(PlanningError) as err:
        mp.plan(np.array(HOME), goal_in_table, "descent")
    assert err.value.reason == "collision" and "table" in str(err.value)
    assert time.perf_counter() - t0 < 0.5  # refused up front, no search
    with pytest.raises(PlanningError) as err:  # a grasp whose open fingers would stand in the near wall
        mp.move_to(np.array(HOME), GraspPose(0.51, 0.0, 0.80, 0.0), TRANSIT_Z, 0.25, 3.0)
    assert err.value.reason in ("line", "collision") and "wall" in str(err.value)
    with pytest.raises(PlanningError) as err:
        mp.ik(GraspPose(1.6, 0.0, 0.9, 0.0), np.array(HOME))
    assert err.value.reason == "target" and "workspace" in str(err.value)
    assert not cm.stats.errors


@pytest.mark.parametrize("planner", ["rrtconnect", "est"])
def test_a_planning_timeout_is_an_error_not_a_hang(planner: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """No path exists (a wall across the pan joint's range): both planners give up at their time limit."""
    mp = _planner(planner, time_limit=0.05, attempts=2)
    try:
        real = mp.collision.valid
        monkeypatch.setattr(mp.collision, "valid", lambda q, mode="transit": abs(q[0]) > 0.1 and real(q, mode))
        start, goal = np.array(HOME), np.array(HOME)
        start[0], goal[0] = 0.3, -0.3
        t0 = time.perf_counter()
        with pytest.raises(PlanningError) as err:
            mp.plan(start, goal, "transit")
        assert err.value.reason == "timeout" and "2 attempts" in str(err.value)
        assert time.perf_counter() - t0 < 0.5
    finally:
        mp.close()


def test_est_finds_a_way_around_a_wall_in_the_plane() -> None:
    """Our EST on a 2-D toy: a wall across the square with a gap at the top."""
    def free(x: np.ndarray) -> bool:
        return not (abs(x[0]) < 0.05 and x[1] < 0.6)

    def motion(a: np.ndarray, b: np.ndarray) -> bool:
        return all(free(a + (b - a) * s) for s in np.linspace(0.0, 1.0, 30))

    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    path = est(motion, np.array([-0.5, -0.5]), np.array([0.5, -0.5]), lo, hi, 0.3, time.perf_counter() + 2.0,
               np.random.default_rng(0))
    assert path is not None
    np.testing.assert_allclose(path[0], [-0.5, -0.5])
    np.testing.assert_allclose(path[-1], [0.5, -0.5])
    assert all(motion(a, b) for a, b in zip(path, path[1:], strict=False))
    assert max(x[1] for x in path) > 0.6  # over the wall's end
    assert est(lambda a, b: False, np.zeros(2), np.ones(2) * 0.5, lo, hi, 0.3, time.perf_counter() + 0.05,
               np.random.default_rng(0)) is None
    for seed in range(3):  # the bidirectional EST: the same, and the same path for the same seed
        path = biest(motion, np.array([-0.5, -0.5]), np.array([0.5, -0.5]), lo, hi, 0.3, time.perf_counter() + 2.0,
                     np.random.default_rng(seed))
        assert path is not None
        np.testing.assert_allclose(path[0], [-0.5, -0.5])
        np.testing.assert_allclose(path[-1], [0.5, -0.5])
        assert all(motion(a, b) for a, b in zip(path, path[1:], strict=False))
        assert max(x[1] for x in path) > 0.6
        again = biest(motion, np.array([-0.5, -0.5]), np.array([0.5, -0.5]), lo, hi, 0.3, time.perf_counter() + 2.0,
                      np.random.default_rng(seed))
        np.testing.assert_array_equal(np.array(path), np.array(again))
    assert biest(lambda a, b: False, np.zeros(2), np.ones(2) * 0.5, lo, hi, 0.3, time.perf_counter() + 0.05,
                 np.random.default_rng(0)) is None


def test_time_parameterization_respects_velocity_and_acceleration_limits() -> None:
    rng = np.random.default_rng(5)
    vmax = np.array([1.256, 1.0, 1.57, 1.5, 1.57, 2.26, 2.26])
    amax = np.array([1.5, 1.0, 1.5, 1.5, 1.5, 2.5, 2.5])
    tightest = []
    for _ in range(10):
        path = np.cumsum(rng.uniform(-0.8, 0.8, (5, 7)), axis=0)
        traj = time_parameterize(path, vmax, amax, max_step=0.05)
        rv, ra = traj.limit_ratios(vmax, amax)
        assert rv <= 1.0 + 1e-6 and ra <= 1.0 + 1e-6
        tightest.append(max(rv, ra))
        np.testing.assert_allclose(traj.positions[0], path[0])
        np.testing.assert_allclose(traj.positions[-1], path[-1])
        assert np.all(np.diff(traj.times) > 0)
        assert np.all(traj.velocities[0] == 0) and np.all(traj.velocities[-1] == 0)
        assert np.max(np.abs(np.diff(traj.positions, axis=0))) <= 0.05 + 1e-9
        for vertex in path[1:-1]:  # it passes through every vertex of the path
            assert np.min(np.linalg.norm(traj.positions - vertex, axis=1)) < 1e-9
        mid = traj.sample(traj.duration / 2)
        assert mid.shape == (7,)
    assert min(tightest) > 0.9  # and it is not needlessly slow: a limit is reached
    straight = time_parameterize(np.array([np.zeros(7), np.full(7, 0.5)]), vmax, amax)
    assert straight.duration > 0 and straight.limit_ratios(vmax, amax)[1] <= 1.0 + 1e-6


def test_densify_and_cartesian_lines(mp: MotionPlanner) -> None:
    d = densify(np.array([np.zeros(7), np.ones(7)]), 0.1)
    assert len(d) == 11 and np.max(np.abs(np.diff(d, axis=0))) <= 0.1 + 1e-12
    start = GraspPose(0.70, 0.0, 0.95, 0.3)
    q0 = mp.ik(start, np.array(HOME), "line")
    end = GraspPose(0.70, 0.0, 0.85, 0.3)
    path = mp.line(q0, start, end)
    for q in path:  # straight down, the yaw kept
        pose = mp.kin.grasp_pose(q)
        assert abs(pose.x - 0.70) < 2e-4 and abs(pose.y) < 2e-4 and abs(pose.theta - 0.3) < 2e-3
    traj = mp.line_trajectory(path, start, end, 0.1, 3.0)
    tool = np.array([mp.kin.tool(q)[0] for q in traj.positions])
    speed = np.linalg.norm(np.diff(tool, axis=0), axis=1) / np.diff(traj.times)
    assert speed.max() <= 0.1 * 1.05 and traj.duration >= 0.1 / 0.1
    assert traj.limit_ratios(mp.max_velocity, mp.max_acceleration)[1] <= 1.0 + 1e-6
