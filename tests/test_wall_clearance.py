"""The open fingers stay off the box walls: every grasp pose keeps the open hand's footprint inside them.

At every grasp height the open fingers hang below the walls' top, so a grasp whose footprint crosses a wall
drives an open finger onto it during the approach; the arm's effort guard, 40 ms late, stops that only past
its limit (121-137 N against 60 N in the traced collection grasps). ``off_walls`` moves the palm inwards
(``pose_limits`` applies it to every initial grasp and re-grasp); the footprint it uses is measured again
here on the simulated hand, and a grasp at an object against each wall approaches without touching it,
where the same grasp not moved does touch it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gws.app.config import load_config
from gws.app.wiring import pose_limits
from gws.description.hand import OPEN_HALF_EXTENTS
from gws.hal.limits import WALL_MARGIN, box_bounds, off_walls, open_footprint
from gws.hal.types import GRASP_MODES, GraspPose, GripperMode
from gws.sim_backend.object_set import ObjectSpec
from gws.sim_backend.sim_robot import make_sim_robot
from gws.skills.interaction import run_grasp

CFG = load_config([])
WS = CFG.workspace
X0, X1, Y0, Y1 = box_bounds(WS)


def test_the_footprint_is_the_open_hands_in_every_mode() -> None:
    robot = make_sim_robot(CFG, seed=0)
    robot.connect()
    robot.activate()
    world, body = robot.extras["world"], robot.extras["gripper_body"]
    c = world.client
    cx, cy = WS.center
    seen = []
    try:
        for mode in GRASP_MODES:
            robot.gripper.set_mode(mode)
            robot.clock.sleep(0.6)
            robot.arm.move_to(GraspPose(cx, cy, world.table_z + 0.2, 0.0))
            robot.clock.sleep(0.3)
            pos, _ = c.getBasePositionAndOrientation(body.body_id)
            boxes = np.array([c.getAABB(body.body_id, j) for j in range(c.getNumJoints(body.body_id))])
            half = np.maximum(np.abs(boxes[:, 0, :2] - pos[:2]), np.abs(boxes[:, 1, :2] - pos[:2])).max(axis=0)
            seen.append(half)
    finally:
        robot.safe_stop()
        robot.close()
    widest = np.max(seen, axis=0)
    assert np.all(widest <= np.array(OPEN_HALF_EXTENTS) + 1e-4), widest
    assert np.all(widest >= np.array(OPEN_HALF_EXTENTS) - 0.003), widest  # not loose either


@settings(max_examples=300, deadline=None)
@given(st.floats(X0 - 0.05, X1 + 0.05), st.floats(Y0 - 0.05, Y1 + 0.05), st.floats(-math.pi, math.pi))
def test_off_walls_keeps_the_footprint_inside_and_moves_no_more_than_it_must(x: float, y: float, theta: float) -> None:
    ex, ey = open_footprint(theta)
    nx, ny = off_walls(x, y, theta, WS)
    assert X0 + ex + WALL_MARGIN - 1e-9 <= nx <= X1 - ex - WALL_MARGIN + 1e-9
    assert Y0 + ey + WALL_MARGIN - 1e-9 <= ny <= Y1 - ey - WALL_MARGIN + 1e-9
    if X0 + ex + WALL_MARGIN <= x <= X1 - ex - WALL_MARGIN:
        assert nx == x  # already clear: untouched
    if Y0 + ey + WALL_MARGIN <= y <= Y1 - ey - WALL_MARGIN:
        assert ny == y
    clipped = pose_limits(CFG)(GraspPose(x, y, WS.table_height + 0.14, theta))
    assert (clipped.x, clipped.y) == (nx, ny)


def test_the_footprint_turns_with_the_yaw() -> None:
    hx, hy = OPEN_HALF_EXTENTS
    assert open_footprint(0.0) == pytest.approx((hx, hy))
    assert open_footprint(math.pi / 2) == pytest.approx((hy, hx))
    assert open_footprint(math.pi / 4)[0] == pytest.approx((hx + hy) / math.sqrt(2))


BOX = ObjectSpec(name="wall-box", urdf=None, primitive={"shape": "box", "size": [0.04, 0.04, 0.06]},
                 scale=1.0, material="wood", mass=0.2)


def _approach_wall_force(robot, pose: GraspPose) -> float:
    """The largest normal force between the hand and the walls while the grasp at ``pose`` approaches."""
    world, body = robot.extras["world"], robot.extras["gripper_body"]
    c = world.client
    phase = {"now": ""}
    peak = {"approach": 0.0}

    def watch() -> None:
        if phase["now"] == "before":  # from the approach to the close (on_event: before, during, after)
            f = sum(p[9] for p in c.getContactPoints(bodyA=body.body_id, bodyB=world.walls_id))
            peak["approach"] = max(peak["approach"], f)

    def on_event(name: str) -> None:
        phase["now"] = name

    world.add_post_step(watch)
    try:
        rec = run_grasp(robot, pose, GripperMode.BASIC, CFG.grasp, lambda: False, on_event)
    finally:
        world.remove_callback(watch)
    assert rec.reachable and "close" in rec.events
    return peak["approach"]


@pytest.mark.parametrize("side", ["x0", "x1", "y0", "y1"])
def test_a_grasp_at_an_object_against_a_wall_approaches_without_touching_it(side: str) -> None:
    robot = make_sim_robot(CFG, seed=0)
    robot.connect()
    robot.activate()
    world = robot.extras["world"]
    cx, cy = WS.center
    gap = 0.02 + 0.005  # the box's half width and 5 mm to the wall
    x, y = {"x0": (X0 + gap, cy), "x1": (X1 - gap, cy), "y0": (cx, Y0 + gap), "y1": (cx, Y1 - gap)}[side]
    theta = 0.0 if side.startswith("y") else math.pi / 2  # the hand's long side against the wall
    z = WS.table_height + 0.14
    try:
        world.place_object(BOX, x, y, 0.0)
        robot.clock.sleep(0.3)
        moved = pose_limits(CFG)(GraspPose(x, y, z, theta))
        assert math.hypot(moved.x - x, moved.y - y) > 0.03  # the footprint crossed the wall: moved in
        assert _approach_wall_force(robot, moved) == 0.0
        world.place_object(BOX, x, y, 0.0)
        robot.clock.sleep(0.3)
        assert _approach_wall_force(robot, GraspPose(x, y, z, theta)) > 1.0  # not moved: onto the wall
    finally:
        robot.safe_stop()
        robot.close()
