"""The labeller's truth monitor: a grasp that closes on the object touched it before the lift, one that
closes beside it or above it did not; the peak static force comes from the arm's truth counter, NaN without
one."""

from __future__ import annotations

import math

import pytest

from gws.description.hand import FINGER_REACH
from gws.hal.types import GraspPose, GripperMode
from gws.sim_backend.truth_monitor import TruthMonitor, sim_arm_truth
from gws.skills.interaction import run_grasp


@pytest.fixture(scope="module")
def scene(box_robot):  # noqa: ANN001
    """The box at the box centre (yaw 0.2), a monitor on the world and the arm, the settled scene saved."""
    r, cfg = box_robot(2)
    w = r.extras["world"]
    monitor = TruthMonitor(w, r.arm)
    state = w.save()
    yield r, cfg, w, monitor, state
    monitor.close()
    r.safe_stop()
    w.close()


def _grasp(scene, dx: float = 0.0, dz: float = 0.0, theta: float = 0.2 + math.pi / 2):  # noqa: ANN001, ANN202
    """A grasp closed (paused before the lift) at the box's nominal pose moved by dx, dz; its record."""
    r, cfg, w, monitor, state = scene
    w.restore(state)
    monitor.reset()
    cx, cy = w.workspace.center
    pose = GraspPose(cx + dx, cy, w.table_z + FINGER_REACH + 0.018 + dz, theta)
    return run_grasp(r, pose, GripperMode.BASIC, cfg.grasp, lambda: False, pause_before_lift=True)


def test_a_grasp_on_the_object_touched_it_before_the_lift(scene) -> None:  # noqa: ANN001
    monitor = scene[3]
    rec = _grasp(scene)
    assert rec.reachable and "lift" in rec.events
    truth = monitor.interaction_truth(rec)
    assert truth["truth_touched_before_lift"] is True
    # the touch is inside the window, not before it: nothing touched in the second before the approach
    assert not monitor.touched_between(rec.t0 - 1.0, rec.t0 - 0.05)
    assert monitor.touched_between(rec.t0 + rec.events["close"], rec.t0 + rec.events["lift"])


# beside: 12 cm off along x with the fingers spread along y (the open hand reaches about 10 cm from the
# palm's centre, so the box-aligned yaw 9 cm off still lands a fingertip on the box)
@pytest.mark.parametrize(("dx", "dz", "theta"), [(0.12, 0.0, 0.2), (0.0, 0.12, 0.2 + math.pi / 2)],
                         ids=["beside", "above"])
def test_a_grasp_that_closes_beside_or_above_the_object_never_touched_it(scene, dx: float, dz: float,  # noqa: ANN001
                                                                         theta: float) -> None:
    monitor = scene[3]
    rec = _grasp(scene, dx, dz, theta)
    assert rec.reachable and "lift" in rec.events
    assert rec.haptics[:, [0, 4, 8]].max() < 1.5  # the pads felt only their noise
    assert monitor.interaction_truth(rec)["truth_touched_before_lift"] is False


def test_a_record_without_a_lift_or_from_before_the_reset_is_unknown(scene) -> None:  # noqa: ANN001
    monitor = scene[3]

    class Rec:
        events = {"approach": 0.0, "close": 0.3}
        t0 = monitor.world.time

    assert monitor.interaction_truth(Rec())["truth_touched_before_lift"] is None
    Rec.events = {"approach": 0.0, "lift": 1.8}
    Rec.t0 = monitor.world.time - 100.0  # began before the last reset
    assert monitor.interaction_truth(Rec())["truth_touched_before_lift"] is None


class _Counter:
    """A stand-in for the simulated arm's truth counter: a pre-step callback sets this tick's force."""

    def __init__(self) -> None:
        self.peak_static_force = 0.0
        self.resets = 0
        self.script: dict[int, float] = {}

    def reset_peak_static_force(self) -> None:
        self.peak_static_force = 0.0
        self.resets += 1


def test_the_peak_static_force_is_the_arms_counter_per_tick_and_nan_without_one(scene) -> None:  # noqa: ANN001
    w = scene[2]
    counter = _Counter()
    monitor = TruthMonitor(w, counter)
    try:
        start = w.step_count
        counter.script = {start + 3: 12.0, start + 5: 70.0, start + 9: 30.0}

        def press() -> None:
            f = counter.script.get(w.step_count + 1, 0.0)
            counter.peak_static_force = max(counter.peak_static_force, f)

        w.add_pre_step(press)
        t_before = w.time
        w.step(12)
        w.remove_callback(press)
        assert monitor.knows_static_force
        assert monitor.peak_static_force_between() == pytest.approx(70.0)
        # per tick: the 30 N after the 70 N peak is still seen in a window that holds only it
        t9 = t_before + 9 * w.dt
        assert monitor.peak_static_force_between(t9 - 0.5 * w.dt, t9 + 0.5 * w.dt) == pytest.approx(30.0)
        assert monitor.peak_static_force_between(t_before, t_before + 2.5 * w.dt) == 0.0
        monitor.reset()
        assert monitor.peak_static_force_between() == 0.0
    finally:
        monitor.close()
    assert sim_arm_truth(object()) is None
    unknown = TruthMonitor(w, object())  # an arm without the counter (the real robot's, or older code)
    try:
        w.step(2)
        assert not unknown.knows_static_force and math.isnan(unknown.peak_static_force_between())
    finally:
        unknown.close()


def test_the_run_record_helpers_watch_a_simulated_session_only(scene) -> None:  # noqa: ANN001
    from types import SimpleNamespace

    from gws.app.wiring import truth_fields, watch_truth

    r, cfg, w, _, state = scene
    assert watch_truth(SimpleNamespace(robot=r)) is None  # the real robot: no world, no truth
    assert truth_fields(None, object()) == {}
    monitor = watch_truth(SimpleNamespace(world=w, robot=r))
    w.step(5)
    w.restore(state)  # turns the world's clock back: the monitor forgets what came after
    try:
        assert isinstance(monitor, TruthMonitor)
        cx, cy = w.workspace.center
        pose = GraspPose(cx, cy, w.table_z + FINGER_REACH + 0.018, 0.2 + math.pi / 2)
        rec = run_grasp(r, pose, GripperMode.BASIC, cfg.grasp, lambda: False, pause_before_lift=True)
        assert truth_fields(monitor, rec)["truth_touched_before_lift"] is True
    finally:
        monitor.close()


def test_a_grasp_driven_onto_the_table_records_the_arms_static_force(scene) -> None:  # noqa: ANN001
    r, monitor = scene[0], scene[3]
    if sim_arm_truth(r.arm) is None:
        pytest.skip("the simulated arm has no peak_static_force counter yet")
    on_it = monitor.interaction_truth(_grasp(scene))
    pressed = monitor.interaction_truth(_grasp(scene, dz=-0.03))  # 3 cm low: the fingertips reach the floor
    assert math.isfinite(on_it["truth_peak_static_force"]) and on_it["truth_peak_static_force"] >= 0.0
    assert pressed["truth_peak_static_force"] > max(5.0, on_it["truth_peak_static_force"])
