"""SimWorld (scene, time, callbacks, save/restore, object slot) and the SimWristArm's limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gws.app.config import PhysicsConfig, WorkspaceConfig, load_config
from gws.hal.errors import DeviceConnectionError, MotionError
from gws.hal.types import GraspPose
from gws.sim_backend.clock import SimClock
from gws.sim_backend.object_set import ObjectSpec
from gws.sim_backend.sim_robot import make_sim_robot
from gws.sim_backend.world import SimWorld

BOX = ObjectSpec(name="box-5x6x8", urdf=None, primitive={"shape": "box", "size": [0.05, 0.06, 0.08]},
                 scale=1.0, material="wood", mass=0.2)


@pytest.fixture
def world():
    w = SimWorld(PhysicsConfig(), WorkspaceConfig())
    yield w
    w.close()


@pytest.fixture(scope="module")
def robot():
    r = make_sim_robot(load_config())
    r.connect()
    r.activate()
    r.clock.sleep(0.3)
    yield r
    r.safe_stop()
    r.extras["world"].close()


def test_world_physics_is_fixed_and_client_is_private(world: SimWorld) -> None:
    params = world.client.getPhysicsEngineParameters()
    assert params["fixedTimeStep"] == pytest.approx(1 / 240)
    assert params["numSolverIterations"] == 50
    other = SimWorld()
    try:
        assert other.client._client != world.client._client
    finally:
        other.close()


@pytest.mark.parametrize("substeps", [2, 1])
def test_step_runs_callbacks_in_order_and_keeps_exact_time(substeps: int) -> None:
    """One tick is ``substeps`` physics steps (stepSimulation at 1/240 s each) between one run of the pre-
    and one of the post-step callbacks; the clock counts ticks (240 Hz by default, one sub-step; 120 Hz with 2)
    and its sleeps stay exact over many periods that are not whole ticks."""
    world = SimWorld(PhysicsConfig(substeps=substeps), WorkspaceConfig())
    try:
        hz = 240 // substeps
        assert (world.hz, world.physics_hz, world.dt) == (hz, 240, 1.0 / hz)
        calls: list[str] = []
        raw = world.client.stepSimulation
        world.client.stepSimulation = lambda: (calls.append("physics"), raw())[1]
        world.add_pre_step(lambda: calls.append("pre"))
        world.add_post_step(lambda: calls.append("post"))
        world.step(3)
        assert calls == (["pre"] + ["physics"] * substeps + ["post"]) * 3
        clock = SimClock(world)
        for _ in range(1000):
            clock.sleep(0.01)
        assert world.step_count == 3 + 10 * hz
        assert clock.now() == pytest.approx(10.0 + 3 / hz, abs=1e-12)
        assert calls.count("physics") == (3 + 10 * hz) * substeps  # the physics still runs at 240 Hz
    finally:
        world.close()


@pytest.mark.parametrize("substeps", [7, 0, 17])
def test_a_substep_count_that_does_not_divide_the_physics_rate_is_refused(tmp_path, substeps: int) -> None:
    from gws.config import ConfigError

    overlay = tmp_path / "bad.yaml"
    overlay.write_text(f"physics: {{substeps: {substeps}}}\n")
    with pytest.raises(ConfigError, match="physics.substeps") as err:
        load_config(overlay)
    assert str(overlay) in str(err.value)  # the error names the file the value came from
    if substeps == 7:
        assert "divisor of physics.timestep_hz" in str(err.value)


def test_object_slot_rest_lifted_and_save_restore(world: SimWorld) -> None:
    obj = world.place_object(BOX, 0.70, 0.02, 0.4)
    world.step(60)
    pos, _ = world.object_pose()
    assert pos[2] == pytest.approx(obj.rest_z, abs=2e-3)
    assert not world.object_lifted(0.01)
    state = world.save()
    t = world.time
    body = obj.body_id
    world.client.resetBasePositionAndOrientation(body, [0.6, 0.0, 0.9], [0, 0, 0, 1])
    world.step(10)
    assert not world.object_lifted(0.05)  # up, but not touching the gripper (there is none)
    world.restore(state)
    assert world.time == t
    assert np.allclose(world.object_pose()[0], pos, atol=1e-9)
    world.remove_object()
    assert world.object_pose() is None and not world.object_lifted(0.0)


def test_random_object_pose_stays_inside_the_box(world: SimWorld) -> None:
    rng = np.random.default_rng(3)
    x0, x1, y0, y1 = world.box_bounds
    for _ in range(200):
        x, y, yaw = world.random_object_pose(rng, margin=0.05)
        assert x0 + 0.05 <= x <= x1 - 0.05 and y0 + 0.05 <= y <= y1 - 0.05
        assert -math.pi <= yaw < math.pi


def test_close_disconnects(world: SimWorld) -> None:
    import pybullet

    client_id = world.client._client
    assert pybullet.isConnected(physicsClientId=client_id)
    world.close()
    assert world.closed
    with pytest.raises(DeviceConnectionError):
        world.step()
    assert not pybullet.isConnected(physicsClientId=client_id)  # the physics server is gone, not just flagged


def test_wrist_refuses_targets_outside_limits(robot) -> None:
    w = robot.extras["world"]
    cx, cy = w.workspace.center
    arm = robot.arm
    with pytest.raises(MotionError, match="palm height"):
        arm.move_linear(cx, cy, w.table_z - 0.01)
    with pytest.raises(MotionError, match="outside the box"):
        arm.move_to(GraspPose(cx + 0.5, cy, w.table_z + 0.15, 0.0))
    with pytest.raises(MotionError, match="outside"):
        arm.move_linear(cx, cy, w.table_z + 1.0)
    x1 = w.box_bounds[1]
    # palm 6 cm from the +x wall, yaw 90 deg: the splayed fingers B and C (knuckles 5.5 cm out) cross it
    with pytest.raises(MotionError, match="walls"):
        arm.move_to(GraspPose(x1 - 0.06, cy, w.table_z + 0.08, math.pi / 2))
    assert not arm.is_moving()


def test_wrist_moves_never_touch_the_walls(robot) -> None:
    w = robot.extras["world"]
    arm, clock = robot.arm, robot.clock
    x0, x1, y0, y1 = w.box_bounds
    c = w.client
    bid = w.gripper_body
    # the open hand spans about +-10 cm along the finger axis and +-5.5 cm across it
    goals = [GraspPose(x0 + 0.115, y0 + 0.065, w.table_z + 0.135, math.pi / 2 + 0.05),
             GraspPose(x1 - 0.115, y1 - 0.065, w.table_z + 0.135, -math.pi / 2),
             GraspPose(0.5 * (x0 + x1), 0.5 * (y0 + y1), w.table_z + 0.20, 2.5)]
    closest = math.inf
    for g in goals:
        arm.move_to(g)
        while arm.is_moving():
            clock.sleep(0.01)
            for pt in c.getClosestPoints(bid, w.walls_id, 0.05):
                closest = min(closest, pt[8])
        clock.sleep(0.1)
        p = arm.pose()
        assert (p.x, p.y, p.z) == pytest.approx((g.x, g.y, g.z), abs=3e-3)
        assert abs(math.remainder(p.theta - g.theta, 2 * math.pi)) < 0.01
    # a dynamic straight line down and back up
    g = goals[-1]
    arm.move_linear(g.x, g.y, w.table_z + 0.14, speed=0.2)
    while arm.is_moving():
        clock.sleep(0.01)
        for pt in c.getClosestPoints(bid, w.walls_id, 0.05):
            closest = min(closest, pt[8])
    assert arm.pose().z == pytest.approx(w.table_z + 0.14, abs=3e-3)
    assert arm.last_stop == "done"
    assert closest > 0.0


def test_move_linear_stops_on_contact_force(robot) -> None:
    w = robot.extras["world"]
    arm, clock = robot.arm, robot.clock
    cx, cy = w.workspace.center
    arm.move_to(GraspPose(cx, cy, w.table_z + 0.16, 0.0))
    while arm.is_moving():
        clock.sleep(0.01)
    # straight down towards the table: the fingertips meet it 11.7 cm below the palm
    arm.move_linear(cx, cy, w.table_z + 0.01, speed=0.1, force_limit=5.0)
    for _ in range(300):
        if not arm.is_moving():
            break
        clock.sleep(0.01)
    assert arm.last_stop == "force"
    assert arm.pose().z == pytest.approx(w.table_z + 0.117, abs=0.01)


def test_random_placement_keeps_the_whole_footprint_inside_the_walls(world: SimWorld) -> None:
    bar = ObjectSpec(name="bar-12cm", urdf=None, primitive={"shape": "box", "size": [0.12, 0.025, 0.03]},
                     scale=1.0, material="metal", mass=0.2)
    rng = np.random.default_rng(4)
    x0, x1, y0, y1 = world.box_bounds
    xs, ys = [], []
    for _ in range(60):
        placed = world.place_object_randomly(bar, rng, clearance=0.005)
        assert placed.radius == pytest.approx(math.hypot(0.06, 0.0125), abs=0.003)
        pos = world.object_pose()[0]
        r = placed.radius + 0.005
        assert x0 + r - 1e-9 <= pos[0] <= x1 - r + 1e-9 and y0 + r - 1e-9 <= pos[1] <= y1 - r + 1e-9
        xs.append(pos[0])
        ys.append(pos[1])
    # uniform over what is allowed: it gets near both ends on both axes
    assert min(xs) < x0 + 0.1 and max(xs) > x1 - 0.1 and min(ys) < y0 + 0.08 and max(ys) > y1 - 0.08


@pytest.mark.parametrize("substeps", [2, 1])
def test_a_sub_step_callback_runs_once_per_later_sub_step_while_on(substeps: int) -> None:
    """``sub_step_while(fn, on)`` is called every tick by a device: ``fn`` is registered once however often it
    is switched on, runs before each physics sub-step but a tick's first, and stops when switched off; with one
    sub-step there is no later sub-step and nothing is registered."""
    world = SimWorld(PhysicsConfig(substeps=substeps), WorkspaceConfig())
    try:
        calls: list[int] = []

        class Device:
            def sub(self) -> None:
                calls.append(world.step_count)

        dev = Device()
        for _ in range(3):  # a bound method is a new object each time: still one registration
            world.sub_step_while(dev.sub, True)
        world.step(4)
        assert calls == [t for t in range(4) for _ in range(substeps - 1)]
        world.sub_step_while(dev.sub, False)
        world.sub_step_while(dev.sub, False)
        world.step(2)
        assert len(calls) == 4 * (substeps - 1)
    finally:
        world.close()


def test_a_contact_summary_is_derived_once_per_step_and_never_from_a_stale_step(world: SimWorld) -> None:
    """contact_summary derives a value from a step's contacts once, however many read it that step, per
    name; the next step, or contacts invalidated within the step, derive it afresh."""
    obj = world.place_object(BOX, 0.70, 0.02, 0.0)
    world.step(30)  # at rest on the box floor: contact rows every step
    calls: list[int] = []

    def normal_sum(pts: tuple) -> float:
        calls.append(len(pts))
        return sum(c[9] for c in pts)

    first = world.contact_summary(obj.body_id, "normal", normal_sum)
    assert len(calls) == 1 and calls[0] > 0 and first > 0
    assert world.contact_summary(obj.body_id, "normal", normal_sum) is first and len(calls) == 1
    assert world.contact_summary(obj.body_id, "count", len) == calls[0]  # another name: its own value
    world.step()
    again = world.contact_summary(obj.body_id, "normal", normal_sum)
    assert len(calls) == 2 and again == sum(c[9] for c in world.contacts(obj.body_id))
    world.client.resetBasePositionAndOrientation(obj.body_id, [0.6, 0.0, 0.95], [0, 0, 0, 1])
    world.client.performCollisionDetection()
    world.invalidate_contacts()  # a teleport within the step: the rows are new
    assert world.contact_summary(obj.body_id, "normal", normal_sum) == 0 and len(calls) == 3
