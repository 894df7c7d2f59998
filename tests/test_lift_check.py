"""The observable lift test (gws.skills.lift_check): the rule on hand-built records, its agreement with the
simulator's truth on real pybullet grasps, the record and live forms on the same samples, and the LiftTest
baseline that uses it (never the record's label)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from gws.hal.types import (
    FingerStatus,
    GraspPose,
    GripperMode,
    GripperStatus,
    InitStatus,
    ObjectStatus,
    TactileSample,
    motion_status,
)
from gws.planners.policies import LiftTest, LiftTestOptions
from gws.skills.interaction import GraspRecord
from gws.skills.lift_check import LiftCheck

RATE = 100.0
EVENTS = {"approach": 0.0, "close": 0.3, "during": 1.8, "lift": 1.8, "hold": 2.8, "end": 3.3, "after": 3.3}


def record(positions=(80.0, 90.0, 255.0), pads=(6.0, 5.0, 0.3), *, early_pads=None, early_positions=None,
           events=EVENTS, success: bool | None = True) -> GraspRecord:
    """A 3.3 s interaction at 100 Hz: closing from open during the close phase, then ``positions`` and pad
    force magnitudes ``pads`` (N) through the lift and the hold; ``early_*`` replace them for the hold's first
    0.25 s (so the last 0.25 s alone shows ``positions`` and ``pads``)."""
    t = np.arange(0.0, 3.3 + 1e-9, 1.0 / RATE)
    n = t.size
    haptics = np.zeros((n, 12), np.float32)
    controls = np.zeros((n, 4), np.float32)
    controls[:, 0] = 1.0  # normal
    closing = (t >= events.get("close", 0.3)) & (t < events.get("during", 1.8))
    controls[closing, 1:] = np.linspace(0.0, 1.0, int(closing.sum()))[:, None] * np.asarray(positions)
    after = t >= events.get("during", 1.8)
    controls[after, 1:] = positions
    haptics[np.ix_(after, [0, 4, 8])] = pads
    if early_pads is not None or early_positions is not None:
        early = (t >= events.get("hold", 2.8)) & (t < events.get("hold", 2.8) + 0.25)
        if early_pads is not None:
            haptics[np.ix_(early, [0, 4, 8])] = early_pads
        if early_positions is not None:
            controls[early, 1:] = early_positions
    return GraspRecord(pose=GraspPose(0.7, 0.0, 0.85, 0.0), mode=GripperMode.BASIC, t=t, haptics=haptics,
                       controls=controls, events=dict(events), success=success)


def status(positions=(80, 90, 255)) -> GripperStatus:
    fingers = tuple(FingerStatus(255, int(p), 0, ObjectStatus.AT_REQUEST if p >= 250 else ObjectStatus.CONTACT_CLOSING)
                    for p in positions)
    return GripperStatus(activated=True, mode=GripperMode.BASIC, go_to=True, init=InitStatus.READY,
                         motion=motion_status(f.object for f in fingers), fingers=fingers)  # type: ignore[arg-type]


# --- the rule on hand-built records ------------------------------------------------------------------------------
def test_fingers_stopped_short_of_closed_mean_held() -> None:
    assert LiftCheck().held_in_record(record((80.0, 90.0, 255.0)))
    assert LiftCheck().held_in_record(record((255.0, 255.0, 120.0), pads=(0.3, 0.3, 0.3)))  # links, not pads
    assert LiftCheck(min_fingers=2).held_in_record(record((80.0, 90.0, 255.0)))
    assert not LiftCheck(min_fingers=3).held_in_record(record((80.0, 90.0, 255.0)))


def test_fingers_closed_on_nothing_mean_dropped() -> None:
    assert not LiftCheck().held_in_record(record((255.0, 255.0, 255.0), pads=(0.3, 0.4, 0.3)))
    assert not LiftCheck().held_in_record(record((252.0, 255.0, 250.0), pads=(0.3, 0.4, 0.3)))
    # a force on fully closed fingers (pads pressed on each other) is no object either
    assert not LiftCheck().held_in_record(record((255.0, 255.0, 255.0), pads=(20.0, 15.0, 15.0)))


def test_the_end_of_the_hold_decides() -> None:
    # held through the lift and the start of the hold, slipped out before its end: dropped
    slipped = record((255.0, 255.0, 255.0), pads=(0.3, 0.3, 0.3), early_positions=(80.0, 90.0, 255.0),
                     early_pads=(8.0, 8.0, 0.3))
    assert not LiftCheck().held_in_record(slipped)
    # the force floors read only the last window_s: strong early, nothing at the end
    faded = record((80.0, 90.0, 255.0), pads=(0.3, 0.3, 0.3), early_pads=(30.0, 30.0, 30.0))
    assert LiftCheck().held_in_record(faded)
    assert not LiftCheck(min_force=3.0).held_in_record(faded)
    assert LiftCheck(min_force=3.0, window_s=0.5).held_in_record(faded)  # the whole hold: mean above 3 N


def test_force_floors() -> None:
    light = record((80.0, 90.0, 255.0), pads=(1.0, 1.5, 0.2))
    assert LiftCheck(min_force=2.5).held_in_record(light)
    assert not LiftCheck(min_force=3.0).held_in_record(light)
    assert LiftCheck(finger_force=1.2).held_in_record(light)  # B (short, 1.5 N) holds
    assert not LiftCheck(finger_force=1.2, min_fingers=2).held_in_record(light)
    assert not LiftCheck(finger_force=2.0).held_in_record(light)


def test_a_record_that_was_not_lifted_is_refused() -> None:
    pre_lift = {k: v for k, v in EVENTS.items() if k in ("approach", "close", "during", "lift")}
    with pytest.raises(ValueError, match="not lifted"):
        LiftCheck().held_in_record(record(events=pre_lift, success=None))
    empty = GraspRecord(pose=GraspPose(0.7, 0.0, 0.85, 0.0), mode=GripperMode.PINCH, t=np.zeros(0),
                        haptics=np.zeros((0, 12), np.float32), controls=np.zeros((0, 4), np.float32), events={},
                        success=False, reachable=False, note="refused")
    with pytest.raises(ValueError, match="not lifted"):
        LiftCheck().held_in_record(empty)
    late = dict(EVENTS, hold=5.0)
    with pytest.raises(ValueError, match="no sample after its hold"):
        LiftCheck().held_in_record(record(events=late))


@pytest.mark.parametrize("kwargs", [{"window_s": 0.0}, {"closed_position": 300}, {"min_fingers": 0},
                                    {"min_fingers": 4}, {"finger_force": -1.0}, {"min_force": -0.1}])
def test_thresholds_out_of_range_are_refused(kwargs) -> None:  # noqa: ANN001
    name = next(iter(kwargs))
    with pytest.raises(ValueError, match=f"LiftCheck.{name}"):
        LiftCheck(**kwargs)


# --- the live form: the same rule on the same quantities ----------------------------------------------------------
def test_the_live_form_reads_the_status_and_the_latest_samples() -> None:
    rec = record((80.0, 90.0, 255.0), pads=(1.0, 1.5, 0.2))
    window = rec.t >= rec.t[-1] - 0.2 - 1e-6
    rows = rec.haptics[window]
    samples = [TactileSample(float(t), v) for t, v in zip(rec.t + 100.0, rec.haptics, strict=True)]
    for check in (LiftCheck(), LiftCheck(min_force=2.5), LiftCheck(min_force=3.0), LiftCheck(finger_force=1.2),
                  LiftCheck(finger_force=1.2, min_fingers=2)):
        expected = check.held_in_record(rec)
        assert check.held_now(status((80, 90, 255)), rows) == expected
        assert check.held_now(status((80, 90, 255)), samples) == expected  # trimmed to its last window_s
    np.testing.assert_allclose(LiftCheck().live_quantities(status((80, 90, 255)), samples)[1],
                               LiftCheck().record_quantities(rec)[1])
    assert not LiftCheck().held_now(status((255, 255, 255)), rows[-1])  # one (12,) sample
    with pytest.raises(ValueError, match="at least one force sample"):
        LiftCheck().held_now(status(), np.zeros((0, 12)))


# --- the baseline that uses it --------------------------------------------------------------------------------------
def test_lift_test_never_reads_the_label() -> None:
    policy = LiftTest()
    assert policy.after_lift
    for rec in (record((80.0, 90.0, 255.0)), record((255.0, 255.0, 255.0), pads=(0.3, 0.3, 0.3))):
        p = policy.probability(None, rec)
        assert p in (0.0, 1.0)
        assert policy.probability(None, dataclasses.replace(rec, success=not rec.success)) == p
        assert policy.probability(None, rec.observed()) == p
        unlabelled = SimpleNamespace(t=rec.t, haptics=rec.haptics, controls=rec.controls, events=rec.events)
        assert policy.probability(None, unlabelled) == p  # a record with no success attribute at all
    assert policy.probability(None, record((80.0, 90.0, 255.0), success=False)) == 1.0
    assert policy.probability(None, record((255.0, 255.0, 255.0), success=True)) == 0.0


def test_the_options_mirror_the_check_and_come_from_the_config(tmp_path: Path) -> None:
    from gws.app.config import ConfigError, build_policy, load_config

    check_fields = {f.name: f.default for f in dataclasses.fields(LiftCheck)}
    option_fields = {f.name: f.default for f in dataclasses.fields(LiftTestOptions) if f.name != "type"}
    assert option_fields == check_fields  # same names, same (calibrated) defaults
    assert LiftTestOptions().check() == LiftCheck()
    path = tmp_path / "lift.yaml"
    path.write_text("policy:\n  stability: lift_test\n")
    cfg = load_config(path)
    assert build_policy(cfg.policy.stability, cfg).check == LiftCheck()
    path.write_text("policy:\n  stability: {type: lift_test, min_force: 2.0, min_fingers: 2}\n")
    cfg = load_config(path)
    built = build_policy(cfg.policy.stability, cfg)
    assert isinstance(built, LiftTest) and built.check == LiftCheck(min_force=2.0, min_fingers=2)
    path.write_text("policy:\n  stability: {type: lift_test, min_fingers: 5}\n")
    with pytest.raises(ConfigError, match="min_fingers"):
        load_config(path)


# --- against the simulator's truth -------------------------------------------------------------------------------
OBJECTS = ("lego-brick", "jenga-block", "plastic-bottle", "plush-ball", "wood-dowel", "metal-cube",
           "ceramic-bowl", "rubber-block")
"""Training objects (sim_backend/object_sets/train.yaml) of several shapes and materials."""
N_GRASPS = 40
AGREEMENT = 0.9
"""The calibration on the 7,554 training interactions agrees 95.5 % (docs/lift_check.md); 36 of 40 leaves
room for a few grasps that slid in the hand (held, but not 8 cm up)."""


@pytest.fixture(scope="module")
def sim_grasps():  # noqa: ANN201
    """N_GRASPS random grasps (RandomGraspPolicy, +-1.5 cm about the object) on training objects at the box
    centre: per grasp the record, the simulator's truth, and the real robot's labeller (Session.judge) as it
    answers on the simulated robot at the end of the hold."""
    from gws.app.config import load_config
    from gws.app.wiring import Session
    from gws.planners.grasp_sampler import RandomGraspPolicy
    from gws.sim_backend.object_set import load_object_set
    from gws.sim_backend.sim_robot import make_sim_robot
    from gws.skills.interaction import run_grasp

    cfg = load_config()
    robot = make_sim_robot(cfg, seed=3)
    robot.connect()
    robot.activate()
    robot.clock.sleep(0.3)
    world = robot.extras["world"]
    labeller = Session(robot)
    specs = {o.name: o for o in load_object_set("train.yaml").objects}
    rng = np.random.default_rng(0)
    policy = RandomGraspPolicy(cfg.workspace.table_height, dxy=0.015, rng=rng)
    cx, cy = world.workspace.center
    out = []
    try:
        for k in range(N_GRASPS):
            placed = world.place_object(specs[OBJECTS[k % len(OBJECTS)]], cx, cy, float(rng.uniform(-np.pi, np.pi)))
            robot.clock.sleep(0.2)
            pose, mode = policy(cx, cy, placed.height)
            seen: dict[str, object] = {}

            def judge(seen=seen) -> bool:  # noqa: ANN001
                seen["status"] = robot.gripper.status()
                seen["live"] = labeller.judge()
                seen["truth"] = bool(world.object_lifted(cfg.grasp.success_height))
                return bool(seen["truth"])

            rec = run_grasp(robot, pose, mode, cfg.grasp, judge)
            if rec.reachable:
                out.append((rec, seen))
    finally:
        robot.safe_stop()
        robot.close()
    return out


def test_the_rule_agrees_with_the_simulators_truth(sim_grasps) -> None:  # noqa: ANN001
    assert len(sim_grasps) >= N_GRASPS - 4
    truth = np.array([bool(seen["truth"]) for _, seen in sim_grasps])
    assert truth.sum() >= 8 and (~truth).sum() >= 8  # both outcomes, so neither constant answer passes
    held = np.array([LiftCheck().held_in_record(rec) for rec, _ in sim_grasps])
    agreement = float((held == truth).mean())
    assert agreement >= AGREEMENT, f"{agreement:.1%} of {truth.size}; false held {(held & ~truth).sum()}, " \
                                   f"false dropped {(~held & truth).sum()}"


def test_the_record_and_the_live_form_agree_on_the_same_grasps(sim_grasps) -> None:  # noqa: ANN001
    floors = (LiftCheck(), LiftCheck(min_force=3.0), LiftCheck(finger_force=1.0, min_fingers=2))
    for rec, seen in sim_grasps:
        st = seen["status"]
        assert tuple(rec.controls[-1, 1:]) == st.positions  # the record's last row is the status at the judge
        assert seen["live"] == LiftCheck().held_in_record(rec)  # the robot's labeller, Session.judge
        window = rec.t >= rec.t[-1] - 0.2 - 1e-6
        for check in floors:
            assert check.held_now(st, rec.haptics[window]) == check.held_in_record(rec)
