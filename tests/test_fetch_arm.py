"""The simulated Fetch arm in the world: planned motions in simulated time within the joint limits, the
3F carried on the wrist, the force-guarded line, errors for impossible targets, a whole grasp."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gws.app.config import SimFetchArmConfig, load_config
from gws.description.fetch import PALM_IN_WRIST, STOW
from gws.hal.errors import MotionError
from gws.hal.types import GraspPose, GripperMode
from gws.hal.wait import wait_until
from gws.planners.planned_arm import PlannedArm
from gws.sim_backend.fetch_arm import SimFetchExecutor
from gws.sim_backend.object_set import load_object_set
from gws.sim_backend.sim_robot import make_sim_robot
from gws.skills.interaction import run_grasp


def _robot(**arm: object):
    cfg = load_config()
    return make_sim_robot(cfg.with_overrides(arm=SimFetchArmConfig(**arm)), seed=0)  # type: ignore[arg-type]


@pytest.fixture
def robot():
    r = _robot()
    r.connect()
    r.activate()
    yield r
    r.safe_stop()
    r.close()


def _wait(robot, timeout: float) -> None:
    wait_until(robot.clock, lambda: not robot.arm.is_moving(), timeout, what="the arm's motion")


def test_first_move_leaves_the_tuck_and_reaches_the_pose_in_simulated_time(robot) -> None:
    arm: PlannedArm = robot.arm
    assert isinstance(arm.executor, SimFetchExecutor)
    np.testing.assert_allclose(arm.joint_positions, STOW)
    start = robot.clock.now()
    goal = GraspPose(0.66, 0.03, 0.93, 0.7)
    arm.move_to(goal)
    traj = arm.trajectories[-1]
    assert arm.is_moving()
    _wait(robot, traj.duration + 1.0)
    elapsed = robot.clock.now() - start
    assert traj.duration <= elapsed <= traj.duration + 0.2  # the motion took its planned time, in sim time
    got = arm.pose()
    assert math.dist((got.x, got.y, got.z), (goal.x, goal.y, goal.z)) < 0.004
    assert abs(math.remainder(got.theta - goal.theta, 2 * math.pi)) < 0.02
    rv, ra = traj.limit_ratios(arm.kin.max_velocity, arm.kin.max_acceleration)
    assert rv <= 1.0 + 1e-6 and ra <= 1.0 + 1e-6
    # the 3F body sits on the arm's wrist: palm frame = wrist_roll_link * PALM_IN_WRIST
    c = arm.executor.world.client
    ls = c.getLinkState(arm.executor.fetch.body_id, arm.executor.fetch.wrist_link, computeForwardKinematics=True)
    want = c.multiplyTransforms(ls[4], ls[5], *PALM_IN_WRIST)[0]
    have = c.getBasePositionAndOrientation(arm.executor.body.body_id)[0]
    assert math.dist(want, have) < 0.003


def test_guarded_line_stops_on_the_table(robot) -> None:
    arm = robot.arm
    arm.move_to(GraspPose(0.70, 0.0, 0.90, 0.0))
    _wait(robot, 30.0)
    floor = arm.executor.world.table_z + 0.006
    arm.move_linear(0.70, 0.0, floor, speed=0.05, force_limit=5.0)  # the open fingertips meet the floor first
    _wait(robot, 10.0)
    assert arm.last_stop == "force"
    assert arm.pose().z > floor + 0.05
    z = arm.pose().z
    robot.clock.sleep(0.3)
    assert abs(arm.pose().z - z) < 0.003  # it holds there, not pushing on


def test_targets_outside_the_box_or_blocked_are_refused(robot) -> None:
    arm = robot.arm
    with pytest.raises(MotionError, match="outside the box"):
        arm.move_to(GraspPose(1.2, 0.0, 0.9, 0.0))
    with pytest.raises(MotionError, match="palm height"):
        arm.move_to(GraspPose(0.7, 0.0, 0.5, 0.0))
    with pytest.raises(MotionError, match="wall"):  # fingers open across the near wall
        arm.move_to(GraspPose(0.505, 0.0, 0.80, 0.0))
    assert not arm.is_moving()


def test_a_grasp_interaction_runs_on_the_fetch() -> None:
    r = _robot(start="home")
    try:
        r.connect()
        r.activate()
        world = r.extras["world"]
        spec = next(o for o in load_object_set("test.yaml").objects if o.name == "wood-box")  # type: ignore[attr-defined]
        world.place_object(spec, 0.70, 0.0, 0.0)
        r.clock.sleep(0.3)
        pose = GraspPose(0.70, 0.0, world.table_z + 0.018 + 0.117 + 0.01, 0.0)
        record = run_grasp(r, pose, GripperMode.BASIC, load_config().grasp, judge=lambda: world.object_lifted(0.08))
        assert record.reachable and record.n_samples > 200
        assert set(("approach", "close", "lift", "hold", "end")) <= set(record.events)
        assert record.success
    finally:
        r.safe_stop()
        r.close()
