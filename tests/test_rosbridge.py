"""The Fetch rosbridge backend against the rosbridge emulator over a real loopback websocket: success,
aborted goals, a link dropped mid-goal, stalls, the torso, the force guard, dry runs, reconnects; and the
protocol codec."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from gws.app.config import FetchRosbridgeConfig, load_config
from gws.description.fetch import HOME
from gws.hal.builders import WallClock
from gws.hal.emulators.rosbridge_server import ARM, TORSO, RosbridgeEmulator
from gws.hal.errors import DeviceConnectionError, DeviceTimeout, MotionError, NotActivated
from gws.hal.fetch import messages
from gws.hal.fetch.rosbridge import FetchRosbridgeExecutor
from gws.hal.types import GraspPose
from gws.planners.planned_arm import PlannedArm

CFG = load_config()
AT_HOME = {TORSO: 0.38, **dict(zip(ARM, HOME, strict=True))}


def _arm(port: int, **kw: object) -> PlannedArm:
    opts = dict(port=port, host="127.0.0.1", base_position=[0.08, 0.0], table_edge=0.35, velocity_scaling=1.0,
                acceleration_scaling=1.0, connect_timeout=1.0, server_timeout=0.5, goal_slack=0.5, speed=0.2)
    opts.update(kw)
    cfg = FetchRosbridgeConfig(**opts)  # type: ignore[arg-type]
    return PlannedArm(FetchRosbridgeExecutor(cfg, CFG.safety, CFG.workspace, WallClock()), cfg)


@pytest.fixture
def emu():
    e = RosbridgeEmulator(positions=AT_HOME, rate_hz=100.0).start()
    yield e
    e.stop()


@pytest.fixture
def arm(emu):
    a = _arm(emu.port)
    a.connect()
    a.activate()
    yield a
    a.disconnect()
    a.close()


def _soon(done, timeout: float = 1.0) -> None:  # noqa: ANN001 - a predicate
    """Waits for what the emulator receives (messages cross the socket asynchronously)."""
    deadline = time.monotonic() + timeout
    while not done():
        assert time.monotonic() < deadline, "the emulator did not get it"
        time.sleep(0.005)


def _run(arm: PlannedArm, timeout: float) -> float:
    t0 = time.monotonic()
    while arm.is_moving():
        assert time.monotonic() - t0 < timeout, "the goal did not finish"
        time.sleep(0.01)
    return time.monotonic() - t0


def test_codec_builds_and_reads_the_ros_messages() -> None:
    assert messages.ros_time(1.25) == {"secs": 1, "nsecs": 250_000_000}
    assert messages.ros_time(0.9999999999) == {"secs": 1, "nsecs": 0}
    assert messages.seconds({"secs": 2, "nsecs": 5}) == pytest.approx(2.000000005)
    topics = messages.action_topics("arm_controller/follow_joint_trajectory", messages.TRAJECTORY_ACTION)
    assert topics["goal"] == ("/arm_controller/follow_joint_trajectory/goal",
                              "control_msgs/FollowJointTrajectoryActionGoal")
    assert topics["cancel"][1] == "actionlib_msgs/GoalID" and topics["status"][1] == "actionlib_msgs/GoalStatusArray"
    goal = messages.trajectory_goal(["a", "b"], np.array([0.0, 0.5]), np.zeros((2, 2)), np.ones((2, 2)))
    assert goal["trajectory"]["points"][1]["time_from_start"] == {"secs": 0, "nsecs": 500_000_000}
    assert goal["trajectory"]["joint_names"] == ["a", "b"]
    states = messages.parse_status_array({"status_list": [{"goal_id": {"id": "g1"}, "status": 4, "text": "boom"}]})
    assert states["g1"].status is messages.GoalStatus.ABORTED and states["g1"].status.terminal
    gid, st = messages.parse_result({"status": {"goal_id": {"id": "g2"}, "status": 4, "text": ""},
                                     "result": {"error_code": -4, "error_string": "tolerance"}})
    assert gid == "g2" and "PATH_TOLERANCE_VIOLATED" in st.describe() and "tolerance" in st.describe()
    js = messages.parse_joint_state({"name": ["x", "y"], "position": [1.0, 2.0], "effort": [3.0]})
    assert js["y"].position == 2.0 and js["x"].effort == 3.0 and js["y"].effort == 0.0


def test_a_planned_trajectory_is_executed_through_the_action(emu, arm) -> None:
    goal = GraspPose(0.66, 0.03, 0.92, 0.3)
    with pytest.raises(MotionError, match="outside the box"):
        arm.move_to(GraspPose(1.3, 0.0, 0.9, 0.0))
    arm.move_to(goal)
    _soon(lambda: emu.goals)
    sent = emu.goals[-1]
    assert sent["controller"] == "arm_controller" and sent["joint_names"] == ARM
    assert sent["points"] == len(arm.trajectories[-1].times) and sent["duration"] == pytest.approx(
        arm.trajectories[-1].duration, abs=1e-6)
    took = _run(arm, arm.trajectories[-1].duration + 2.0)
    assert took == pytest.approx(arm.trajectories[-1].duration, abs=0.3)
    got = arm.pose()
    assert math.dist((got.x, got.y, got.z), (goal.x, goal.y, goal.z)) < 1e-3
    assert arm.last_stop == "done" and not emu.cancels
    arm.move_linear(got.x, got.y, got.z - 0.02, speed=0.1)
    _run(arm, 2.0)
    assert arm.pose().z == pytest.approx(goal.z - 0.02, abs=1e-3)
    checks = dict((name, ok) for name, ok, _ in arm.self_check())
    assert all(checks.values()), checks


def test_an_aborted_goal_is_a_motion_error(emu, arm) -> None:
    emu.fail_next_goal(after=0.1, text="PATH_TOLERANCE_VIOLATED at shoulder_lift_joint")
    here = arm.pose()
    arm.move_linear(here.x, here.y, here.z - 0.05, speed=0.05)
    t0 = time.monotonic()
    with pytest.raises(MotionError, match="aborted.*PATH_TOLERANCE_VIOLATED"):
        _run(arm, 3.0)
    assert time.monotonic() - t0 < 0.5
    assert not arm.is_moving()


def test_a_link_dropped_mid_goal_is_a_clear_error_and_the_stop_is_sent(emu, arm) -> None:
    here = arm.pose()
    arm.move_linear(here.x, here.y, here.z - 0.08, speed=0.05)
    _soon(lambda: emu.active_goal() is not None)
    gid = emu.active_goal()
    emu.drop_after = 0.2
    t0 = time.monotonic()
    with pytest.raises(DeviceConnectionError, match="dropped during a trajectory; reconnected and cancelled"):
        _run(arm, 5.0)
    assert time.monotonic() - t0 < 0.2 + 1.0 + 0.5  # drop, then within the connect timeout
    _soon(lambda: ("arm_controller", gid) in emu.cancels)
    assert emu.active_goal() is None
    assert emu.connections == 2
    arm.move_linear(here.x, here.y, here.z - 0.01, speed=0.1)  # resubscribed: it works on
    _run(arm, 2.0)
    assert arm.pose().z == pytest.approx(here.z - 0.01, abs=1e-3)


def test_a_stalled_goal_times_out_and_is_cancelled(emu, arm) -> None:
    emu.stall_next_goal()
    here = arm.pose()
    arm.move_linear(here.x, here.y, here.z - 0.02, speed=0.1)
    duration = arm.trajectories[-1].duration
    t0 = time.monotonic()
    with pytest.raises(DeviceTimeout, match="did not finish"):
        _run(arm, 5.0)
    assert time.monotonic() - t0 == pytest.approx(duration + 0.5, abs=0.3)
    _soon(lambda: emu.cancels)
    assert emu.active_goal() is None


def test_stop_cancels_and_the_controller_holds(emu, arm) -> None:
    here = arm.pose()
    arm.move_linear(here.x, here.y, here.z - 0.08, speed=0.05)
    time.sleep(0.4)
    arm.stop()
    _soon(lambda: emu.cancels)
    time.sleep(0.05)
    assert emu.active_goal() is None
    z = arm.pose().z
    assert here.z - 0.08 < z < here.z - 0.005
    time.sleep(0.2)
    assert arm.pose().z == pytest.approx(z, abs=1e-4) and not arm.is_moving() and arm.last_stop == "stopped"


def test_the_guarded_line_stops_on_an_effort_rise(emu, arm) -> None:
    here = arm.pose()
    arm.move_linear(here.x, here.y, here.z - 0.08, speed=0.05, force_limit=20.0)
    time.sleep(0.3)
    emu.external_effort["shoulder_lift_joint"] = 25.0  # about 40 N at the hand, 0.6 m out
    _run(arm, 3.0)
    assert arm.last_stop == "force" and emu.cancels
    assert arm.pose().z > here.z - 0.06


def test_connect_errors_are_quick_and_clear(emu) -> None:
    closed = _arm(1)  # nothing listens on port 1
    t0 = time.monotonic()
    with pytest.raises(DeviceConnectionError, match="cannot connect"):
        closed.connect()
    assert time.monotonic() - t0 < 1.0
    closed.close()
    emu.silent = True
    quiet = _arm(emu.port)
    with pytest.raises(DeviceTimeout, match="no action server"):
        quiet.connect()
    quiet.close()
    emu.silent = False
    a = _arm(emu.port)
    a.connect()
    with pytest.raises(NotActivated):
        a.move_to(a.pose())
    a.disconnect()
    a.close()


def test_activation_raises_the_torso_first(emu) -> None:
    emu.positions[TORSO] = 0.34
    a = _arm(emu.port)
    a.connect()
    a.activate()
    _soon(lambda: emu.goals)
    assert emu.goals[-1]["controller"] == "torso_controller" and emu.positions[TORSO] == pytest.approx(0.38)
    a.disconnect()
    a.close()


def test_dry_run_plans_and_sends_nothing(emu) -> None:
    a = _arm(emu.port, dry_run=True)
    a.connect()
    a.activate()
    goal = GraspPose(0.70, -0.03, 0.94, -0.2)
    a.move_to(goal)
    assert a.is_moving() and not emu.goals
    _run(a, a.trajectories[-1].duration + 1.0)
    got = a.pose()
    assert math.dist((got.x, got.y, got.z), (goal.x, goal.y, goal.z)) < 1e-3
    assert emu.positions[ARM[0]] == pytest.approx(HOME[0])  # the (emulated) arm never moved
    a.disconnect()
    a.close()


def test_arm_with_torso_controller_holds_the_torso_in_the_goal(emu) -> None:
    a = _arm(emu.port, controller="arm_with_torso_controller")
    a.connect()
    a.activate()
    here = a.pose()
    a.move_linear(here.x, here.y, here.z - 0.01, speed=0.1)
    _run(a, 2.0)
    assert emu.goals[-1]["joint_names"] == (TORSO, *ARM) and emu.positions[TORSO] == pytest.approx(0.38)
    a.disconnect()
    a.close()


def test_an_idle_drop_reconnects_on_the_next_command(emu, arm) -> None:
    emu.drop_connections()
    time.sleep(0.1)
    assert arm.executor.link.lost.is_set()
    here = arm.pose()  # stale states: it reconnects and reads fresh ones
    arm.move_linear(here.x, here.y, here.z - 0.01, speed=0.1)
    _run(arm, 2.0)
    assert emu.connections == 2 and arm.pose().z == pytest.approx(here.z - 0.01, abs=1e-3)
