"""One contract per HAL Protocol, run over the in-memory fakes and the simulator (and, later, the real
devices, marked): what the tree relies on, whatever the backend."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gws.hal.errors import NotActivated, NotConnected
from gws.hal.fake import fake_robot
from gws.hal.lifecycle import DeviceState
from gws.hal.protocols import Arm, Clock, Gripper, TactileSensors
from gws.hal.robot import Robot
from gws.hal.types import GraspPose, GripperMode, GripperStatus, TactileSample
from gws.hal.wait import wait_until


def _sim() -> Robot:
    from gws.app.config import load_config
    from gws.sim_backend.sim_robot import make_sim_robot

    return make_sim_robot(load_config(), seed=0)


def _emulated(link: str, layout: str) -> Robot:
    """The simulator behind the device emulators, driven through the real Robotiq and OptoForce drivers."""
    from gws.app.config import SimOptoForceConfig, SimRobotiqConfig, load_config
    from gws.sim_backend.sim_robot import make_sim_robot

    cfg = load_config().with_overrides(gripper=SimRobotiqConfig(link=link), sensors=SimOptoForceConfig(layout=layout))
    return make_sim_robot(cfg, seed=0)


def _sim_fetch() -> Robot:
    """The simulated Fetch arm (planned joint trajectories) instead of the wrist, starting over the box."""
    from gws.app.config import SimFetchArmConfig, load_config
    from gws.sim_backend.sim_robot import make_sim_robot

    return make_sim_robot(load_config().with_overrides(arm=SimFetchArmConfig(start="home")), seed=0)


BACKENDS = {"fake": fake_robot, "sim": _sim, "sim_robotiq_tcp+optoforce": lambda: _emulated("tcp", "single"),
            "sim_robotiq_rtu+optoforce_quad": lambda: _emulated("rtu", "quad"), "sim_fetch": _sim_fetch}


@pytest.fixture(params=list(BACKENDS))
def robot(request):
    r = BACKENDS[request.param]()
    yield r
    r.safe_stop()
    r.close()  # stops what the builders started (emulators)
    if "world" in r.extras:
        r.extras["world"].close()


def wait(robot, done, timeout: float = 5.0) -> None:
    wait_until(robot.clock, done, timeout, what="the test's condition")


def test_devices_conform_to_their_protocols(robot) -> None:
    assert isinstance(robot.arm, Arm) and isinstance(robot.gripper, Gripper)
    assert isinstance(robot.sensors, TactileSensors) and isinstance(robot.clock, Clock)


def test_lifecycle_guards_reads_and_motion(robot) -> None:
    with pytest.raises(NotConnected):
        robot.gripper.status()
    with pytest.raises(NotConnected):
        robot.sensors.read()
    robot.connect()
    for d in robot.devices:
        assert d.state is DeviceState.INACTIVE
    assert isinstance(robot.gripper.status(), GripperStatus)
    with pytest.raises(NotActivated):
        robot.gripper.go_to(255)
    with pytest.raises(NotActivated):
        robot.arm.move_to(robot.arm.pose())
    robot.activate()
    assert all(d.state is DeviceState.ACTIVE for d in robot.devices)
    robot.safe_stop()
    assert all(d.state is DeviceState.DISCONNECTED for d in robot.devices)


def test_gripper_closes_to_the_maximum_on_nothing_and_opens(robot) -> None:
    robot.connect()
    robot.activate()
    g = robot.gripper
    wait(robot, lambda: g.status().ready)
    g.set_mode(GripperMode.PINCH)
    wait(robot, lambda: g.status().ready and g.status().mode is GripperMode.PINCH)
    g.go_to(255)
    wait(robot, lambda: not g.status().moving)
    st = g.status()
    assert min(st.positions) >= 250 and not any(st.contacts) and st.fault == 0
    g.go_to(0)
    wait(robot, lambda: not g.status().moving)
    assert max(g.status().positions) <= 5


def test_sensors_sample_on_an_even_clock(robot) -> None:
    robot.connect()
    robot.activate()
    s = robot.sensors
    s.read()
    robot.clock.sleep(0.5)
    samples = s.read()
    assert abs(len(samples) - 0.5 * s.rate_hz) <= 1
    assert all(isinstance(x, TactileSample) and x.values.shape == (12,) and x.values.dtype == np.float32
               for x in samples)
    t = np.array([x.t for x in samples])
    np.testing.assert_allclose(np.diff(t), 1.0 / s.rate_hz, atol=1e-9)
    for x in samples:  # F is the magnitude of (Fx, Fy, Fz) for every finger
        v = x.values.reshape(3, 4)
        np.testing.assert_allclose(v[:, 0], np.linalg.norm(v[:, 1:], axis=1), atol=1e-4)
    assert s.read() == []


def test_arm_reaches_a_pose_in_the_box_and_reports_it(robot) -> None:
    robot.connect()
    robot.activate()
    arm = robot.arm
    start = arm.pose()
    goal = GraspPose(start.x + 0.05, start.y - 0.03, start.z - 0.02, 0.5)
    arm.move_to(goal)
    wait(robot, lambda: not arm.is_moving())
    got = arm.pose()
    assert math.dist((got.x, got.y, got.z), (goal.x, goal.y, goal.z)) < 0.005
    assert abs(got.theta - goal.theta) < 0.02
    arm.move_linear(got.x, got.y, got.z + 0.05, speed=0.05)
    robot.clock.sleep(0.2)
    arm.stop()
    wait(robot, lambda: not arm.is_moving(), timeout=0.5)
    stopped = arm.pose().z
    robot.clock.sleep(0.3)
    assert abs(arm.pose().z - stopped) < 0.003 and stopped < got.z + 0.04
