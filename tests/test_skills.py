"""The skills as state machines on the in-memory fakes: the release (put down, drop)."""

from __future__ import annotations

import pytest

from gws.hal.fake import fake_robot
from gws.hal.types import GraspPose
from gws.skills.release import DROP_RISE, PUT_DOWN_ABOVE, RELEASE_S, Release, ReleasePhase

GRASP = GraspPose(0.70, 0.0, 0.80, 0.0)


def held(robot, z: float) -> None:  # noqa: ANN001
    """The hand closed at height ``z`` above the grasp pose, as after a lift."""
    robot.connect()
    robot.activate()
    robot.arm.move_to(GraspPose(GRASP.x, GRASP.y, z, 0.0))
    robot.gripper.go_to(255)
    while robot.arm.is_moving() or robot.gripper.status().moving:
        robot.clock.sleep(0.01)


def run(release: Release, robot, limit_s: float = 10.0) -> list[tuple[ReleasePhase, float, int]]:  # noqa: ANN001
    """Ticks the release to its end: (phase, palm z, gripper position) after each tick."""
    trace = []
    for _ in range(int(limit_s / 0.01)):
        done = release.update()
        trace.append((release.phase, robot.arm.pose().z, robot.gripper.status().positions[0]))
        if done:
            return trace
        robot.clock.sleep(0.01)
    raise AssertionError(f"the release did not end within {limit_s} s (phase {release.phase})")


def test_put_down_lowers_then_opens_then_rises() -> None:
    robot = fake_robot(speed=0.2)
    held(robot, GRASP.z + 0.15)
    release = Release.put_down(robot, GRASP, open_force=150, approach_height=0.05, close_s=1.5)
    assert release.lowered
    trace = run(release, robot)
    phases = [p for p, _, _ in trace]
    assert phases.index(ReleasePhase.OPEN) < phases.index(ReleasePhase.RISE) < phases.index(ReleasePhase.DONE)
    opened_at = next(z for p, z, _ in trace if p is ReleasePhase.OPEN)
    assert opened_at == pytest.approx(GRASP.z + PUT_DOWN_ABOVE, abs=1e-6)  # down before letting go
    closed_while_lowering = [pos for p, _, pos in trace if p is ReleasePhase.LOWER]
    assert closed_while_lowering and min(closed_while_lowering) == 255
    assert trace[-1][1] == pytest.approx(GRASP.z + 0.05, abs=1e-6) and trace[-1][2] == 0


def test_put_down_refused_on_the_way_down_lets_go_where_it_is() -> None:
    robot = fake_robot(speed=0.2, blocked_below=GRASP.z + 0.10)  # a wall under the closed hand
    held(robot, GRASP.z + 0.15)
    release = Release.put_down(robot, GRASP, open_force=150, approach_height=0.05, close_s=1.5)
    assert not release.lowered
    trace = run(release, robot)
    assert all(z == pytest.approx(GRASP.z + 0.15, abs=1e-6) for _, z, _ in trace)  # opened in place
    assert trace[-1][2] == 0


def test_drop_opens_while_rising_and_ends_within_its_time() -> None:
    robot = fake_robot()
    robot.gripper.rate = 300.0  # positions per second: opening takes 0.85 s, longer than RELEASE_S
    lift_z = GRASP.z + 0.15
    held(robot, lift_z)
    t0 = robot.clock.now()
    release = Release.drop(robot, lift_z, open_force=150)
    assert release.phase is ReleasePhase.RISE
    trace = run(release, robot)
    assert robot.clock.now() - t0 == pytest.approx(RELEASE_S, abs=0.011)
    assert trace[-1][1] == pytest.approx(lift_z + DROP_RISE, abs=1e-6)  # risen (at DROP_SPEED)
    assert 0 < trace[-1][2] < 255  # still opening: the drop ended on its time, not on the fingers
