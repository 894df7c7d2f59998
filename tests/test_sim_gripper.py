"""SimGripper: lifecycle guards, activation and mode-change timing, scissor geometry, 0..255 mapping."""

from __future__ import annotations

import numpy as np
import pytest

from gws.app.config import load_config
from gws.hal.errors import NotActivated
from gws.hal.types import GraspPose, GripperMode, InitStatus, MotionStatus, ObjectStatus
from gws.hal.wait import wait_until
from gws.sim_backend.finger_model import TRAVEL, free_configuration, progress, progress_to_position
from gws.sim_backend.object_set import ObjectSpec
from gws.sim_backend.sim_robot import make_sim_robot

BOX5 = ObjectSpec(name="box-5cm", urdf=None, primitive={"shape": "box", "size": [0.05, 0.05, 0.08]},
                  scale=1.0, material="wood", mass=0.2)


def _robot(**safety):
    cfg = load_config()
    if safety:
        cfg = cfg.with_overrides(safety=safety)
    r = make_sim_robot(cfg)
    r.connect()
    return r


@pytest.fixture
def robot():
    r = _robot()
    yield r
    r.extras["world"].close()


def _wait(robot, done, timeout: float = 3.0) -> None:
    wait_until(robot.clock, done, timeout, what="the test's condition")


def _pad_positions(robot) -> np.ndarray:
    w = robot.extras["world"]
    body = robot.extras["gripper_body"]
    return np.array([w.client.getLinkState(body.body_id, link)[4] for link in body.pad_links])


def test_commands_before_activate_raise(robot) -> None:
    g = robot.gripper
    with pytest.raises(NotActivated):
        g.go_to(255)
    with pytest.raises(NotActivated):
        g.set_mode(GripperMode.PINCH)
    with pytest.raises(NotActivated):
        g.stop()
    assert g.status().init is InitStatus.RESET and not g.status().activated


def test_activation_and_mode_change_take_their_time(robot) -> None:
    g, clock = robot.gripper, robot.clock
    act = robot.gripper.cfg.activation_s
    g.activate()
    t0 = clock.now()
    assert g.status().init is InitStatus.ACTIVATING
    clock.sleep(act - 0.02)
    assert g.status().init is InitStatus.ACTIVATING
    _wait(robot, lambda: g.status().ready)
    assert clock.now() - t0 == pytest.approx(act, abs=0.015)
    g.set_mode(GripperMode.PINCH)
    t1 = clock.now()
    assert g.status().init is InitStatus.MODE_CHANGE
    _wait(robot, lambda: g.status().ready)
    assert clock.now() - t1 == pytest.approx(robot.gripper.cfg.mode_change_s, abs=0.015)
    assert g.status().mode is GripperMode.PINCH


def test_modes_change_the_spread_of_b_and_c(robot) -> None:
    g, clock = robot.gripper, robot.clock
    g.activate()
    _wait(robot, lambda: g.status().ready)
    spread = {}
    for mode in (GripperMode.BASIC, GripperMode.PINCH, GripperMode.WIDE):
        g.set_mode(mode)
        # half closed on nothing: the fingertips point inwards, where the scissor angle shows most
        g.go_to(120, speed=255, force=100)
        _wait(robot, lambda: g.status().ready and not g.status().moving)
        st = g.status()
        assert st.motion is MotionStatus.AT_REQUEST
        assert all(abs(p - 120) <= 4 for p in st.positions)
        clock.sleep(0.1)
        pads = _pad_positions(robot)
        spread[mode] = float(np.linalg.norm(pads[1] - pads[2]))
        g.go_to(0)
        _wait(robot, lambda: not g.status().moving)
    assert spread[GripperMode.PINCH] < spread[GripperMode.BASIC] - 0.01
    assert spread[GripperMode.WIDE] > spread[GripperMode.BASIC] + 0.01


def test_position_mapping_is_consistent() -> None:
    assert progress(*free_configuration(0.0)) == pytest.approx(0.0)
    assert progress_to_position(progress(*free_configuration(TRAVEL))) == 255
    for u in np.linspace(0, TRAVEL, 11):
        assert progress(*free_configuration(float(u))) == pytest.approx(float(u))


def test_closing_on_nothing_reads_255_and_opening_reads_0(robot) -> None:
    g = robot.gripper
    g.activate()
    _wait(robot, lambda: g.status().ready)
    g.go_to(255, speed=255, force=150)
    assert g.status().motion is MotionStatus.MOVING
    _wait(robot, lambda: not g.status().moving)
    st = g.status()
    assert st.motion is MotionStatus.AT_REQUEST
    assert min(st.positions) >= 250
    assert all(f.object is ObjectStatus.AT_REQUEST for f in st.fingers)
    g.go_to(0)
    _wait(robot, lambda: not g.status().moving)
    assert max(g.status().positions) <= 5


def test_closing_on_a_box_stops_early_and_flags_contacts(robot) -> None:
    g, arm, clock = robot.gripper, robot.arm, robot.clock
    w = robot.extras["world"]
    robot.activate()
    _wait(robot, lambda: g.status().ready)
    cx, cy = w.workspace.center
    w.place_object(BOX5, cx, cy, 0.0)
    clock.sleep(0.2)
    arm.move_to(GraspPose(cx, cy, w.table_z + 0.135, 0.0))
    _wait(robot, lambda: not arm.is_moving())
    g.go_to(255, speed=255, force=150)
    clock.sleep(1.5)
    st = g.status()
    assert st.motion in (MotionStatus.ALL_STOPPED_EARLY, MotionStatus.SOME_STOPPED_EARLY)
    assert sum(f.object is ObjectStatus.CONTACT_CLOSING for f in st.fingers) >= 2
    assert max(st.positions) < 200
    assert robot.sensors.latest().magnitudes.max() > 2.0


def test_the_speed_register_maps_onto_the_3f_fingertip_speed() -> None:
    """The Robotiq manuals: 22 mm/s at 0, 110 mm/s at 255, 0.34 mm/s per count (linear)."""
    from gws.sim_backend.finger_model import fingertip_speed, joint_rates

    assert fingertip_speed(0) == pytest.approx(0.022)
    assert fingertip_speed(255) == pytest.approx(0.110)
    assert (fingertip_speed(255) - fingertip_speed(0)) / 255 == pytest.approx(0.000345, rel=0.01)
    assert fingertip_speed(128) == pytest.approx(0.022 + 0.088 * 128 / 255)
    assert fingertip_speed(-5) == fingertip_speed(0) and fingertip_speed(300) == fingertip_speed(255)
    prox, med, dist = joint_rates(255)
    assert prox < med < dist  # the shorter the lever to the pad, the faster the joint turns


@pytest.mark.parametrize("speed, mm_s", [(0, 22.0), (255, 110.0)])
def test_a_finger_closing_on_nothing_moves_its_pad_at_the_registers_fingertip_speed(speed: int, mm_s: float) -> None:
    """Finger A closing on nothing, the pad centre measured in the palm frame at every physics step: in each of
    the three stages (proximal, medial, distal) the middle half of the stage moves at the 3F's fingertip speed
    of the register, within 7 %."""
    from gws.hal.types import FINGERS

    r = _robot()
    try:
        g, w = r.gripper, r.extras["world"]
        body = r.extras["gripper_body"]
        c, bid, pad = w.client, body.body_id, body.pads[FINGERS[0]]
        g.activate()
        _wait(r, lambda: g.status().ready)
        rows: list[tuple[float, int, tuple]] = []

        def sample() -> None:
            pos, orn = c.getBasePositionAndOrientation(bid)
            inv = c.invertTransform(pos, orn)
            rows.append((w.time, g.controller.state.fingers[0].stage,
                         c.multiplyTransforms(*inv, c.getLinkState(bid, pad)[4], (0, 0, 0, 1))[0]))

        w.add_post_step(sample)
        g.go_to(255, speed=speed, force=150)
        _wait(r, lambda: not g.status().moving, timeout=15.0)
        assert g.status().positions[0] >= 250
        t = np.array([row[0] for row in rows])
        stage = np.array([row[1] for row in rows])
        xyz = np.array([row[2] for row in rows])
        v = np.linalg.norm(np.diff(xyz, axis=0), axis=1) / np.diff(t) * 1000.0
        for k in range(3):
            vk = v[stage[1:] == k]
            assert len(vk) > 40, f"stage {k}: {len(vk)} steps"
            mid = vk[len(vk) // 4: 3 * len(vk) // 4]
            assert float(mid.mean()) == pytest.approx(mm_s, rel=0.07), f"stage {k}"
    finally:
        r.extras["world"].close()


def test_force_command_is_capped_by_safety() -> None:
    r = _robot(max_grip_force=100)
    try:
        r.gripper.activate()
        _wait(r, lambda: r.gripper.status().ready)
        r.gripper.go_to(255, speed=200, force=255)
        assert r.gripper.command == (255, 200, 100)
    finally:
        r.extras["world"].close()


def test_a_finger_blocked_while_opening_reports_contact_opening(robot) -> None:
    """A finger jammed against an obstacle while opening stops with gDTx = 1 instead of moving forever."""
    import pybullet as p

    g = robot.gripper
    w = robot.extras["world"]
    g.activate()
    _wait(robot, lambda: g.status().ready)
    g.go_to(255)
    _wait(robot, lambda: not g.status().moving)
    palm = robot.arm.pose()
    c = w.client
    wall = c.createCollisionShape(p.GEOM_BOX, halfExtents=[0.02, 0.005, 0.04])
    c.createMultiBody(baseMass=0, baseCollisionShapeIndex=wall,
                      basePosition=[palm.x + 0.033, palm.y - 0.085, palm.z - 0.08])  # in B's opening path
    g.go_to(0)
    _wait(robot, lambda: not g.status().moving, timeout=2.0)
    a, b, cc = g.status().fingers
    assert b.object is ObjectStatus.CONTACT_OPENING and b.position > 10
    assert a.object is ObjectStatus.AT_REQUEST and cc.object is ObjectStatus.AT_REQUEST
    assert a.position <= 5 and cc.position <= 5


def _opening_finger(goal=(0.0, 0.0, 0.0)):
    from gws.sim_backend.gripper_state import FingerState

    fs = FingerState(opening=True, status=ObjectStatus.MOVING, open_goal=goal)
    fs.hold = list(goal)  # the position ramp has reached the goal: only the finger lags
    return fs


def _controller(dt: float):
    """What ``FingerController._open_finger`` reads of its controller: the durations in ticks of ``dt``."""
    from types import SimpleNamespace

    from gws.sim_backend.finger_control import Ticks

    return SimpleNamespace(_ticks=Ticks.at(dt))


@pytest.mark.parametrize("dt", [1 / 120, 1 / 240])
def test_an_opening_finger_that_jitters_in_place_is_stopped_by_contact(dt: float) -> None:
    """Jammed against a wall a finger can shake (|dq| above the stall rate) without getting any closer:
    the 3F reports that as stopped by contact while opening, rather than moving for ever, after
    ``OPEN_STUCK_S`` (0.25 s) whatever the control tick."""
    from gws.sim_backend.finger_control import OPEN_STUCK_S, FingerController

    fs = _opening_finger()
    steps = 0
    while fs.opening and steps < 1000:
        dq = [0.3 if steps % 2 else -0.3, 0.0, 0.0]
        q = [0.5 + (0.002 if steps % 2 else -0.002), 0.2, -0.2]
        FingerController._open_finger(_controller(dt), fs, (0, 1, 2), q, dq, 4.0, dt, {})
        steps += 1
    assert fs.status is ObjectStatus.CONTACT_OPENING
    ticks = round(OPEN_STUCK_S / dt)
    assert ticks <= steps <= ticks + 2


@pytest.mark.parametrize("dt", [1 / 120, 1 / 240])
def test_an_opening_finger_that_keeps_gaining_ground_keeps_opening(dt: float) -> None:
    from gws.sim_backend.finger_control import FingerController

    fs = _opening_finger()
    statuses = []
    for k in range(round(200 * dt * 240)):
        q = [max(0.0, 0.8 - 1.2 * dt * k), 0.0, 0.0]  # slow but steady: 1.2 rad/s towards the goal
        FingerController._open_finger(_controller(dt), fs, (0, 1, 2), q, [-1.2, 0.0, 0.0], 4.0, dt, {})
        statuses.append(fs.status)
        if not fs.opening:
            break
    assert fs.status is ObjectStatus.AT_REQUEST
    assert ObjectStatus.CONTACT_OPENING not in statuses


def test_the_remembered_status_is_the_status_the_joints_give_at_every_tick(robot, monkeypatch) -> None:
    """status() hands out one object per distinct status (it is read every control period): through a mode
    change, a closing on a box, a hold and an opening, at every control tick the remembered status equals the
    one built afresh from that tick's joint states and controller state, and an unchanged status is the same
    object. The memory is kept small here, so it also starts afresh many times."""
    from gws.sim_backend import gripper as sim_gripper

    monkeypatch.setattr(sim_gripper, "STATUS_MEMO", 16)
    sizes: list[int] = []

    g, arm = robot.gripper, robot.arm
    w = robot.extras["world"]
    robot.activate()
    cx, cy = w.workspace.center
    w.place_object(BOX5, cx, cy, 0.0)
    arm.move_to(GraspPose(cx, cy, w.table_z + 0.135, 0.0))
    seen: set[tuple] = set()
    handed_out: list = []  # every status object status() returned, kept alive so their ids stay unique
    reused = 0

    def check_ticks(seconds: float) -> None:
        nonlocal reused
        for _ in range(w.steps_for(seconds)):
            w.step()
            remembered = g.status()
            memo, g._status_memo = g._status_memo, {}
            fresh = g.status()  # built from scratch
            g._status_memo = memo
            assert remembered == fresh, f"at t = {w.time:.4f} s"
            assert g.status() is remembered  # nothing changed since: the same object
            reused += any(remembered is old for old in handed_out[-400:])  # made at an earlier tick
            handed_out.append(remembered)
            sizes.append(len(g._status_memo))
            seen.add((fresh.mode, fresh.init, fresh.motion, fresh.positions,
                      tuple(f.current for f in fresh.fingers), tuple(f.object for f in fresh.fingers)))

    check_ticks(0.3)  # activation
    g.set_mode(GripperMode.PINCH)
    check_ticks(0.4)
    g.set_mode(GripperMode.BASIC)
    check_ticks(0.4)
    g.go_to(255, speed=255, force=150)
    check_ticks(1.5)
    g.go_to(0)
    check_ticks(1.0)
    modes = {s[0] for s in seen}
    assert {GripperMode.PINCH, GripperMode.BASIC} <= modes
    assert {InitStatus.ACTIVATING, InitStatus.MODE_CHANGE, InitStatus.READY} <= {s[1] for s in seen}
    assert any(ObjectStatus.CONTACT_CLOSING in s[5] for s in seen)  # the box was gripped
    assert len({s[3] for s in seen}) > 20  # the fingers moved through many positions
    assert reused > 0  # ... and some statuses repeated, from the memory
    assert max(sizes) == 16 and min(sizes[100:]) < 16  # full, and started afresh
    before = g.status()
    g.controller.state.fingers[0].status = ObjectStatus.CONTACT_OPENING  # only a finger's flag changes
    after = g.status()
    assert after.positions == before.positions and after.fingers[0].object is ObjectStatus.CONTACT_OPENING
