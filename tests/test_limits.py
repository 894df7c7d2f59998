"""The target and speed limits every Arm backend shares (hal/limits.py)."""

from __future__ import annotations

import math

import pytest

from gws.app.config import load_config
from gws.hal.errors import MotionError
from gws.hal.limits import box_bounds, check_target, checked_speed, floored_limit, workspace_transit_z


def test_targets_in_the_box_and_band_pass_and_others_are_named() -> None:
    cfg = load_config()
    ws, safety = cfg.workspace, cfg.safety
    x0, x1, y0, y1 = box_bounds(ws)
    assert (x0, x1, y0, y1) == pytest.approx((0.5, 0.9, -0.15, 0.15))
    z = ws.table_height + 0.1
    check_target(0.7, 0.0, z, workspace=ws, safety=safety, device="arm")
    check_target(x0 - 0.001, y1 + 0.001, z, workspace=ws, safety=safety, device="arm")  # a nudged palm
    with pytest.raises(MotionError, match=r"outside the box \[0.500, 0.900\]"):
        check_target(x0 - 0.003, 0.0, z, workspace=ws, safety=safety, device="arm")
    with pytest.raises(MotionError, match="palm height"):
        check_target(0.7, 0.0, ws.table_height + safety.max_palm_height + 0.01, workspace=ws, safety=safety,
                     device="arm")
    with pytest.raises(MotionError, match="not finite"):
        check_target(math.nan, 0.0, z, workspace=ws, safety=safety, device="arm")


def test_speeds_are_capped_and_must_be_positive() -> None:
    safety = load_config().safety
    assert checked_speed(None, 0.1, safety, "arm") == pytest.approx(0.1)
    assert checked_speed(99.0, 0.1, safety, "arm") == pytest.approx(safety.max_speed)
    for bad in (0.0, -1.0, math.inf):
        with pytest.raises(MotionError, match="positive"):
            checked_speed(bad, 0.1, safety, "arm")


def test_guard_limits_are_floored_and_transit_comes_from_the_workspace() -> None:
    assert floored_limit(5.0, 15.0) == 15.0 and floored_limit(60.0, 15.0) == 60.0
    ws = load_config().workspace
    table = ws.table_height
    # the open fingertips (0.117 m below the palm) 2 cm over the tallest object the box is specified for
    assert workspace_transit_z(ws, 0.12, 0.117, 0.45) == pytest.approx(table + ws.max_object_height + 0.137)
    assert workspace_transit_z(ws, 0.40, 0.117, 0.45) == pytest.approx(table + 0.40)  # a higher transit_height wins
    assert workspace_transit_z(ws, 0.12, 0.117, 0.25) == pytest.approx(table + 0.25)  # never above max_palm_height


def test_finite_samples_passes_good_samples_and_faults_on_nan_or_inf() -> None:
    import numpy as np

    from gws.hal.errors import DeviceFault
    from gws.hal.limits import finite_samples
    from gws.hal.types import TactileSample

    good = [TactileSample(0.01 * i, np.zeros(12, np.float32)) for i in range(3)]
    assert finite_samples(good) is good and finite_samples([]) == []
    for bad_value in (np.nan, np.inf, -np.inf):
        values = np.zeros(12, np.float32)
        values[7] = bad_value
        with pytest.raises(DeviceFault, match="sensors: a fingertip sample at t = 0.020 s is not finite"):
            finite_samples([*good[:2], TactileSample(0.02, values)])


def test_the_stall_watch_faults_after_its_limit_without_samples() -> None:
    import numpy as np

    from gws.hal.errors import DeviceTimeout
    from gws.hal.limits import StallWatch
    from gws.hal.types import TactileSample

    w = StallWatch(10.0, limit_s=0.5)
    one = [TactileSample(10.0, np.zeros(12, np.float32))]
    assert w.feed([], 10.4) == [] and w.feed(one, 10.45) == one  # a gap under the limit, then samples again
    assert w.feed([], 10.9) == []  # 0.45 s since the last sample
    with pytest.raises(DeviceTimeout, match="sensors: no fingertip sample for 0.51 s"):
        w.feed([], 10.96)


# --- the limits from every arm and both grippers (issue 14, deliverable 4) ----------------------------------------
ARMS = ("sim_wrist", "sim_fetch", "fetch_rosbridge")
"""The sim wrist, the simulated Fetch and the real Fetch driver (against the rosbridge emulator on loopback)."""


@pytest.fixture(scope="module", params=ARMS)
def any_arm(request):  # noqa: ANN001, ANN201 - a pytest fixture
    """(name, the arm, connected and activated, the config) for each of :data:`ARMS`."""
    from gws.app.config import FetchRosbridgeConfig, SimFetchArmConfig

    cfg = load_config()
    if request.param == "fetch_rosbridge":
        from gws.description.fetch import HOME
        from gws.hal.builders import WallClock
        from gws.hal.emulators.rosbridge_server import ARM, TORSO, RosbridgeEmulator
        from gws.hal.fetch.rosbridge import FetchRosbridgeExecutor
        from gws.planners.planned_arm import PlannedArm

        emu = RosbridgeEmulator(positions={TORSO: 0.38, **dict(zip(ARM, HOME, strict=True))}, rate_hz=100.0).start()
        opts = FetchRosbridgeConfig(port=emu.port, host="127.0.0.1", base_position=[0.08, 0.0], table_edge=0.35,
                                    connect_timeout=1.0, server_timeout=0.5, goal_slack=0.5, speed=0.2)
        arm = PlannedArm(FetchRosbridgeExecutor(opts, cfg.safety, cfg.workspace, WallClock()), opts)
        arm.connect()
        arm.activate()
        yield request.param, arm, cfg, emu
        arm.disconnect()
        arm.close()
        emu.stop()
        return
    from gws.sim_backend.sim_robot import make_sim_robot

    run_cfg = cfg.with_overrides(arm=SimFetchArmConfig()) if request.param == "sim_fetch" else cfg
    robot = make_sim_robot(run_cfg, seed=0)
    robot.connect()
    robot.activate()
    yield request.param, robot.arm, run_cfg, None
    robot.safe_stop()
    robot.close()


def _refusal(call) -> str:  # noqa: ANN001 - a command
    """The message of the MotionError ``call()`` raises, without its device prefix."""
    with pytest.raises(MotionError) as info:
        call()
    return str(info.value).removeprefix(f"{info.value.device}: ")


BAD_TARGETS = {
    "out of the box": (0.45, 0.0, 0.10, "target x, y = (0.450, 0.000) is outside the box [0.500, 0.900] x "
                       "[-0.150, 0.150]"),
    "above the band": (0.70, 0.0, 0.50, "target palm height z = 1.220 is outside [0.725, 1.170] (table top 0.720 + "
                       "safety limits)"),
    "below the band": (0.70, 0.0, 0.001, "target palm height z = 0.721 is outside [0.725, 1.170] (table top "
                       "0.720 + safety limits)"),
    "not finite": (math.nan, 0.0, 0.10, "target (nan, 0.0, {z}) is not finite"),
}
"""(x, y, height above the table, the message every arm refuses it with)."""


@pytest.mark.parametrize("what", list(BAD_TARGETS))
def test_every_arm_refuses_the_same_targets_with_the_same_message(any_arm, what: str) -> None:  # noqa: ANN001
    from gws.hal.types import GraspPose

    _, arm, cfg, emu = any_arm
    x, y, dz, message = BAD_TARGETS[what]
    z = cfg.workspace.table_height + dz
    message = message.replace("{z}", repr(z))
    before = arm.pose()
    goals = len(emu.goals) if emu is not None else 0
    assert _refusal(lambda: arm.move_to(GraspPose(x, y, z, 0.0))) == message
    assert _refusal(lambda: arm.move_linear(x, y, z)) == message
    assert not arm.is_moving() and (emu is None or len(emu.goals) == goals)  # nothing was sent
    assert arm.pose().x == pytest.approx(before.x, abs=1e-3)


@pytest.mark.parametrize("speed", [0.0, -0.2, math.inf, math.nan])
def test_every_arm_refuses_a_bad_speed_and_caps_an_excessive_one(any_arm, speed: float) -> None:  # noqa: ANN001
    from gws.hal.types import GraspPose

    _, arm, cfg, _ = any_arm
    z = cfg.workspace.table_height + 0.2
    assert _refusal(lambda: arm.move_to(GraspPose(0.7, 0.0, z, 0.0), speed=speed)) == \
        f"speed {speed!r} must be a positive number"
    assert _refusal(lambda: arm.move_linear(0.7, 0.0, z, speed=speed)) == f"speed {speed!r} must be a positive number"
    assert arm._speed(99.0) == pytest.approx(cfg.safety.max_speed)  # the one function every arm speed goes through
    assert arm._speed(None) <= cfg.safety.max_speed


@pytest.mark.parametrize("joint, value, message", [
    (3, 3.0, "joint target elbow_flex_joint = 3.000 rad (point 1) is outside its limits [-2.251, 2.251]"),
    (1, -1.5, "joint target shoulder_lift_joint = -1.500 rad (point 1) is outside its limits [-1.221, 1.518]"),
    (5, math.nan, "joint target wrist_flex_joint = nan (point 1) is not finite"),
])
def test_both_fetch_executors_refuse_a_joint_target_past_the_limits(any_arm, joint: int, value: float,
                                                                    message: str) -> None:  # noqa: ANN001
    import numpy as np

    from gws.planners.trajectory import JointTrajectory

    name, arm, _, emu = any_arm
    if name == "sim_wrist":
        pytest.skip("the wrist has no joints")
    ex = arm.executor
    q0 = np.asarray(ex.current_q(), dtype=np.float64)
    q1 = q0.copy()
    q1[joint] = value
    traj = JointTrajectory(np.array([0.0, 1.0]), np.stack([q0, q1]), np.zeros((2, 7)))
    goals = len(emu.goals) if emu is not None else 0
    assert _refusal(lambda: ex.execute(traj, "a bad trajectory")) == message
    assert not arm.is_moving() and (emu is None or len(emu.goals) == goals)
    assert np.allclose(ex.current_q(), q0, atol=1e-3)
    if hasattr(ex, "teleport_joints"):
        assert _refusal(lambda: ex.teleport_joints(q1)) == message.replace(" (point 1)", " (point 0)")


def test_the_grip_force_cap_is_one_function() -> None:
    from gws.hal.limits import grip_command, grip_force_cap

    safety = load_config().safety
    assert grip_force_cap(safety) == safety.max_grip_force
    assert grip_command(300, -5, 255, 120) == (255, 0, 120)
    assert grip_command(100.7, 255, 50, 120) == (100, 255, 50)
    for bad in (math.nan, math.inf, "x"):
        with pytest.raises(MotionError, match="is not a finite number"):
            grip_command(bad, 255, 100, 120)


def test_the_sim_gripper_caps_the_force() -> None:
    from gws.sim_backend.sim_robot import make_sim_robot

    cfg = load_config().with_overrides(safety={"max_grip_force": 120})
    robot = make_sim_robot(cfg, seed=0)
    try:
        robot.connect()
        robot.activate()
        robot.gripper.go_to(255, speed=300, force=255)
        s = robot.gripper.controller.state
        assert robot.gripper.command == (255, 255, 120) or s.pending == (255, 255, 120)
    finally:
        robot.safe_stop()
        robot.close()


def test_the_real_robotiq_driver_writes_the_capped_force_register() -> None:
    from gws.hal.builders import WallClock
    from gws.hal.emulators.robotiq_model import Kinematic3F, KinematicSettings
    from gws.hal.emulators.robotiq_server import RobotiqServer
    from gws.hal.limits import grip_force_cap
    from gws.hal.robotiq.codec import AxisCommand, Command
    from gws.hal.robotiq.device import DriverSettings, Robotiq3F
    from gws.hal.robotiq.transport import tcp_transport

    cfg = load_config().with_overrides(safety={"max_grip_force": 120})
    model = Kinematic3F(KinematicSettings(activation_s=0.05, mode_change_s=0.05, close_s=0.1, slow_close_s=0.4))
    server = RobotiqServer(model).start()
    settings = DriverSettings(activation_timeout_s=2.0, mode_change_timeout_s=1.0, motion_timeout_s=2.0,
                              ack_timeout_s=0.3, poll_s=0.005, max_force=grip_force_cap(cfg.safety))
    g = Robotiq3F(tcp_transport(server.host, server.port, timeout=0.2, retries=1), WallClock(), settings)
    try:
        g.connect()
        g.activate()
        g.go_to(255, speed=300, force=255)
        regs = model.command_registers(0, 8)[0].to_bytes(2, "big") + bytes(
            b for r in model.command_registers(1, 2) for b in r.to_bytes(2, "big"))
        assert Command.decode(regs).a == AxisCommand(255, 255, 120)  # the force register holds the cap
    finally:
        g.transport.close()
        server.stop()
