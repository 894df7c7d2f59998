"""The grasp as a measurement: the likelihood of a closed grasp's outcome given a particle, the filter's update
with it, the belief re-grasp's choice, the trace, the evaluation's new condition and column, and bad options."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import py_trees
import pytest

from gws.app.config import ConfigError, build_policy, load_config
from gws.app.grasping_eval import CONDITIONS, PAIRS, EpisodeResult, cell, condition_config
from gws.app.grasping_report import markdown
from gws.behaviors.base import NAMESPACE
from gws.behaviors.decide import GraspMeasurement
from gws.behaviors.trace import trace_line
from gws.hal.types import GraspPose, GripperMode
from gws.models.belief_options import BeliefRegraspOptions
from gws.planners.belief_regrasp import BeliefRegrasp
from gws.planners.measurement.disk import DiskModel
from gws.planners.measurement.ellipse import EllipseModel
from gws.planners.measurement.grasp_outcome import (
    GraspOutcome,
    GraspOutcomeModel,
    configuration,
    finger_lines,
    pad_travel,
    travel_position,
)
from gws.planners.measurement.occupancy import MeasurementModel
from gws.planners.particle_filter import ParticleFilter
from gws.skills.interaction import GraspRecord

CENTER, SIZE = (0.70, 0.0), (0.40, 0.30)
POSE = (0.70, 0.0, 0.20, 0.0)
MODEL = GraspOutcomeModel()
SHARP = GraspOutcomeModel(stall_sigma=0.01, curl_sigma=0.03)
"""Stds half the shipped ones: the footprint's effects stand out."""


def outcome_of(centre: tuple[float, float], radius: float = 0.03, pose: tuple = POSE, pad: bool = True,
               model: GraspOutcomeModel = MODEL) -> GraspOutcome:
    """The outcome a disk at ``centre`` that stays put would give, as the model predicts it."""
    pos = model.predicted_positions(pose, "basic", centre, radius)
    forces = tuple(5.0 if (pad and p < 250) else 0.0 for p in pos)
    return GraspOutcome(pose, "basic", tuple(float(p) for p in pos), forces)  # type: ignore[arg-type]


def factors(outcome: GraspOutcome, xy: list[tuple[float, float]], radius: float = 0.03,
            model: GraspOutcomeModel = MODEL) -> np.ndarray:
    pts = np.asarray(xy, np.float32).T.copy()
    shapes = DiskModel(radius_range=(radius, radius))
    state = (np.full(pts.shape[1], radius, np.float32),)
    f, moved = model.measure(pts, state, outcome, shapes, np.float32([0.5, -0.15]), np.float32([0.9, 0.15]))
    assert moved is None
    return f


# --- the hand's kinematics ------------------------------------------------------------------------------------
def test_the_closing_path_is_the_simulated_fingers() -> None:
    """Position p is the simulated 3F's progress along its staged closing (gws.sim_backend.finger_model)."""
    from gws.sim_backend.finger_model import free_configuration, position_to_progress

    for p in (0, 30, 72, 100, 160, 255):
        assert configuration(p) == pytest.approx(free_configuration(position_to_progress(p)), abs=1e-9)


def test_the_pads_start_14_cm_apart_and_close_along_their_lines() -> None:
    starts, dirs = finger_lines(POSE, "basic")
    assert starts[0] - starts[1] == pytest.approx([-0.033, 0.140], abs=2e-3)  # A opposite B, 14 cm apart
    assert dirs[0] == pytest.approx([0, -1]) and dirs[1] == pytest.approx([0, 1])
    assert float(pad_travel(0)) == 0.0 and float(pad_travel(72)) == pytest.approx(0.117, abs=2e-3)
    assert np.all(np.diff(pad_travel(np.arange(256))) >= 0)
    assert float(pad_travel(travel_position(0.05))) == pytest.approx(0.05, abs=1e-6)
    _, pinch = finger_lines(POSE, "pinch")  # pinch turns B and C towards each other
    assert pinch[1][0] < 0 < pinch[2][0]
    turned, _ = finger_lines((0.7, 0.0, 0.2, math.pi / 2), "basic")
    assert turned[0] == pytest.approx([0.70 - 0.070, 0.0], abs=1e-3)  # yawed 90 degrees: A on -x
    with pytest.raises(ValueError, match="mode 'fist'"):
        finger_lines(POSE, "fist")


def test_an_outcome_reads_positions_and_pad_forces_from_the_record() -> None:
    n = 30
    t = np.linspace(0, 1.0, n)
    haptics = np.zeros((n, 12), np.float32)
    haptics[-5:, 0] = 4.0  # A's magnitude at the end
    controls = np.tile(np.float32([0, 20, 255, 30]), (n, 1))
    rec = GraspRecord(GraspPose(*POSE), GripperMode.PINCH, t, haptics, controls, {}, success=None)
    o = GraspOutcome.from_record(rec)
    assert o.positions == (20.0, 255.0, 30.0) and o.mode == "pinch" and o.pose == pytest.approx(POSE)
    assert o.forces[0] > 1.0 and o.forces[1] == 0.0 and o.peaks == (4.0, 0.0, 0.0)
    obs = MODEL.fingers(o)
    assert obs["stalled"].tolist() == [True, False, True] and obs["pad"].tolist() == [True, False, False]
    with pytest.raises(ValueError, match="no samples"):
        GraspOutcome.from_record(GraspRecord(GraspPose(*POSE), GripperMode.BASIC, np.zeros(0), np.zeros((0, 12)),
                                             np.zeros((0, 4)), {}, success=None))


# --- the likelihood -------------------------------------------------------------------------------------------
def test_a_particle_where_a_finger_stalled_is_likelier_than_one_it_would_have_closed_past() -> None:
    o = outcome_of((0.70, 0.01))
    f = factors(o, [(0.70, 0.01), (0.70, 0.05), (0.76, 0.0), (0.58, 0.0)])
    assert f[0] > 0.9  # the outcome's own object
    assert f[0] > 10 * f[1]  # 4 cm off along the closing line: the pads would have stalled elsewhere
    assert f[0] > 100 * f[2] and f[0] > 100 * f[3]  # beside the hand: A would have closed freely


def test_a_finger_that_met_nothing_rules_out_particles_in_its_path() -> None:
    free = GraspOutcome(POSE, "basic", (255.0, 255.0, 255.0), (0.0, 0.0, 0.0))
    model = GraspOutcomeModel(miss_weight=0.0)
    f = factors(free, [(0.70, 0.0), (0.70, 0.04), (0.80, 0.0), (0.60, 0.10)], model=model)
    assert f.tolist() == [0.0, 0.0, 1.0, 1.0]  # in A's or B's path: ruled out; beyond the hand: untouched
    f = factors(free, [(0.70, 0.0), (0.80, 0.0)])  # the shipped miss weight: the grasp may have passed over
    assert f == pytest.approx([MODEL.miss_weight, 1.0])
    # only A closed freely: a particle on A's line but clear of B and C is ruled out by A alone
    a_free = GraspOutcome(POSE, "basic", (255.0, 40.0, 40.0), (0.0, 5.0, 5.0))
    f = factors(a_free, [(0.70, 0.0)], model=model)
    assert f.tolist() == [0.0]
    # a free finger whose pad felt a touch on its way pushed the object aside: flagged, and still free
    pushed = GraspOutcome(POSE, "basic", (255.0, 255.0, 255.0), (0.0, 0.0, 0.0), peaks=(3.0, 0.0, 0.0))
    assert model.fingers(pushed)["pushed"].tolist() == [True, False, False]
    assert factors(pushed, [(0.70, 0.0)], radius=0.01, model=model).tolist() == [0.0]


def test_the_fingers_curl_on_so_a_travel_beyond_the_prediction_is_tolerated() -> None:
    """Under-actuation: the position counts the medial and distal curling on after the proximal met the object,
    so an object met earlier than the position says stays likely; one the pads could not have reached does not."""
    o = outcome_of((0.70, 0.0), radius=0.03)
    f = factors(o, [(0.70, 0.0)], radius=0.03), factors(o, [(0.70, 0.0)], radius=0.045), \
        factors(o, [(0.70, 0.0)], radius=0.015)
    assert f[0][0] > 0.9 and f[1][0] > 0.3 and f[2][0] < 0.1


def test_a_stall_without_a_pad_touch_is_weaker_evidence() -> None:
    model = GraspOutcomeModel(stall_sigma=0.01, link_sigma=0.02)  # the shipped 0.02 / 0.02 weigh them alike
    with_pad, without = outcome_of((0.70, 0.0), model=model), outcome_of((0.70, 0.0), pad=False, model=model)
    near = [(0.70, 0.0), (0.70, 0.02)]
    f_pad, f_link = factors(with_pad, near, model=model), factors(without, near, model=model)
    assert f_link[1] / f_link[0] > f_pad[1] / f_pad[0]


def test_the_likelihood_reads_the_footprint_of_any_shape_model() -> None:
    o = outcome_of((0.70, 0.0), radius=0.02, model=SHARP)
    pts = np.float32([[0.70], [0.0]])
    lo, hi = np.float32([0.5, -0.15]), np.float32([0.9, 0.15])
    small = SHARP.measure(pts, (np.float32([0.02]),), o, DiskModel(), lo, hi)[0]
    big = SHARP.measure(pts, (np.float32([0.05]),), o, DiskModel(), lo, hi)[0]
    assert small[0] > 10 * big[0]  # the disk of the right radius explains the stall positions
    pos = SHARP.predicted_positions(POSE, "basic", (0.70, 0.0), 0.05, 0.02, np.pi / 2)  # a 10 x 4 cm bar along y
    bar = GraspOutcome(POSE, "basic", tuple(float(p) for p in pos), (5.0, 5.0, 5.0))
    along_y = SHARP.measure(pts, (np.float32([0.05]), np.float32([0.4]), np.float32([np.pi / 2])), bar,
                            EllipseModel(), lo, hi)[0]
    along_x = SHARP.measure(pts, (np.float32([0.05]), np.float32([0.4]), np.float32([0.0])), bar, EllipseModel(),
                            lo, hi)[0]
    assert along_y[0] > 0.9 and along_y[0] > 10 * along_x[0]  # the pads stalled early: the bar lies along y
    point = outcome_of((0.70, 0.0), radius=SHARP.point_radius, model=SHARP)
    points = SHARP.measure(pts, (), point, MeasurementModel(), lo, hi)[0]
    assert points[0] > 0.9  # the occupancy model's points get point_radius


@pytest.mark.parametrize(("field", "value", "fragment"), [
    ("stall_sigma", 0.0, "stall_sigma = 0.0: allowed > 0"), ("miss_weight", 1.5, "miss_weight = 1.5"),
    ("closed_position", 300.0, "closed_position = 300.0"), ("reset_share", 1.0, "reset_share = 1.0")])
def test_bad_likelihood_parameters_are_refused(field: str, value: float, fragment: str) -> None:
    with pytest.raises(ValueError, match=fragment):
        GraspOutcomeModel(**{field: value})


# --- the filter -----------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("model", "share"), [(MODEL, 0.75), (SHARP, 0.5)], ids=["shipped", "sharp"])
def test_a_grasp_moves_the_belief_towards_the_truth(model: GraspOutcomeModel, share: float) -> None:
    truth = (0.70, 0.012)
    pf = ParticleFilter(CENTER, SIZE, 3000, model=DiskModel(radius_range=(0.025, 0.035)), rng=5)
    rng = np.random.default_rng(1)
    pf.set_belief(rng.normal((0.70, -0.01), 0.012, (3000, 2)))  # the scan's estimate 2.2 cm off
    before = math.dist(pf.estimate, truth)
    pose = (0.70, -0.01, 0.2, 0.0)  # the grasp at the estimate
    pf.update_outcome(outcome_of(truth, pose=pose, model=model), model, 0.002)
    after = math.dist(pf.estimate, truth)
    assert before > 0.02 and after < share * before
    assert pf.n_outcomes == 1 and pf.n_scans == 0 and pf.history == []
    assert np.allclose(pf.weights, 1.0 / pf.n_particles)  # resampled


def test_a_grasp_the_belief_cannot_explain_draws_particles_from_the_touch() -> None:
    truth = (0.70, 0.0)
    pf = ParticleFilter(CENTER, SIZE, 2000, model=DiskModel(radius_range=(0.03, 0.03)), rng=2)
    pf.set_belief(np.random.default_rng(0).normal((0.80, 0.10), 0.005, (2000, 2)))  # all 14 cm away
    pf.update_outcome(outcome_of(truth), MODEL, 0.0)
    assert pf.injected == 1
    near = np.hypot(*(pf.particles - np.float32(truth)).T) < 0.02
    assert near.mean() > 0.1  # some of the mass is where the fingers stalled


def test_scans_update_as_before_after_an_outcome_model_was_added() -> None:
    """The scan path of the filter is untouched: the same seed gives the same belief, bit for bit."""
    from gws.planners.touch_observations import ScanResult

    scans = [ScanResult((0.55, 0.0), (0.85, 0.0), contact=(0.66, 0.0)), ScanResult((0.7, -0.14), (0.7, 0.14))]
    runs = []
    for _ in range(2):
        pf = ParticleFilter(CENTER, SIZE, 500, model=EllipseModel(), rng=9)
        for s in scans:
            pf.update(s)
        runs.append(pf.particles.copy())
    assert np.array_equal(runs[0], runs[1])


# --- the policy -----------------------------------------------------------------------------------------------
class FixedStep:
    name = "fixed step"

    def __init__(self) -> None:
        self.last_bins = np.array([2, 3, 2, 2])

    def adjustment(self, features: object, record: object, rng: np.random.Generator) -> np.ndarray:
        return np.array([0.01, 0.0, -0.01, 0.2])


def _record(pose: tuple, positions: tuple, forces: tuple) -> GraspRecord:
    n = 10
    haptics = np.zeros((n, 12), np.float32)
    haptics[:, [0, 4, 8]] = forces
    controls = np.tile(np.float32([0, *positions]), (n, 1))
    return GraspRecord(GraspPose(*pose), GripperMode.BASIC, np.linspace(0, 1, n), haptics, controls, {}, success=None)


def _belief_at(xy: tuple[float, float], n: int = 2000) -> ParticleFilter:
    pf = ParticleFilter(CENTER, SIZE, n, model=DiskModel(radius_range=(0.03, 0.03)), rng=0)
    pf.set_belief(np.random.default_rng(3).normal(xy, 0.004, (n, 2)))
    return pf


def test_the_policy_recentres_on_a_belief_the_grasp_missed_by_more_than_a_step() -> None:
    policy = BeliefRegrasp(FixedStep(), MODEL, recentre_distance=0.025, grasp_sigma=0.0)
    pose = (0.66, 0.0, 0.2, 0.0)
    rec = _record(pose, (255.0, 255.0, 255.0), (0.0, 0.0, 0.0))  # closed on nothing
    pf = _belief_at((0.71, 0.0))
    fields = policy.measure(pf, rec)
    assert fields["outcome"]["stalled"] == [False, False, False]
    est = pf.estimate
    delta = policy.adjustment(None, rec, np.random.default_rng(0))
    assert delta == pytest.approx([est[0] - 0.66 + 0.01, est[1], -0.01, 0.2], abs=1e-9)
    assert policy.last_reason.startswith("re-centre") and policy.last_bins.tolist() == [2, 3, 2, 2]
    # the belief used once: the next adjustment without a new measurement is the learned step
    assert policy.adjustment(None, rec, np.random.default_rng(0)) == pytest.approx([0.01, 0.0, -0.01, 0.2])
    assert policy.last_reason == "learned step (no belief)"


def test_the_policy_keeps_the_learned_step_when_the_belief_is_under_the_grasp() -> None:
    policy = BeliefRegrasp(FixedStep(), MODEL, recentre_distance=0.025, grasp_sigma=0.0)
    pose = (0.70, 0.0, 0.2, 0.0)
    positions = MODEL.predicted_positions(pose, "basic", (0.70, 0.0), 0.03)
    rec = _record(pose, tuple(positions), (5.0, 5.0, 5.0))
    policy.measure(_belief_at((0.705, 0.0)), rec)
    assert policy.adjustment(None, rec, np.random.default_rng(0)) == pytest.approx([0.01, 0.0, -0.01, 0.2])
    assert policy.last_reason.startswith("learned step: the belief is")
    with pytest.raises(ValueError, match="recentre_distance = -1"):
        BeliefRegrasp(FixedStep(), MODEL, recentre_distance=-1)


# --- the tree's leaf and the trace ----------------------------------------------------------------------------
@pytest.fixture
def board():
    bb = py_trees.blackboard.Blackboard
    bb.clear()
    yield bb
    bb.clear()


def test_the_leaf_writes_the_belief_before_and_after_and_the_choice(board) -> None:  # noqa: ANN001
    policy = BeliefRegrasp(FixedStep(), MODEL, grasp_sigma=0.0)
    pf = _belief_at((0.71, 0.0))
    rec = _record((0.66, 0.0, 0.2, 0.0), (255.0, 255.0, 255.0), (0.0, 0.0, 0.0))
    for k, v in {"belief": pf, "record": rec, "trace": [{"trial": 1, "mode": "normal"}]}.items():
        board.set(f"{NAMESPACE}/{k}", v)
    leaf = GraspMeasurement(policy)
    leaf.update()
    first = board.get(f"{NAMESPACE}/trace")[-1]
    assert set(first) >= {"belief_before", "belief_after", "outcome"} and "choice" not in first
    assert first["belief_before"]["xy"] == pytest.approx([0.71, 0.0], abs=2e-3)
    assert first["belief_after"]["spread"] > 0 and first["belief_after"]["yaw"] is None
    policy.adjustment(None, rec, np.random.default_rng(0))  # Adjust asks the policy; the next grasp closes
    board.set(f"{NAMESPACE}/trace", [first, {"trial": 2, "mode": "normal"}])
    leaf.update()
    second = board.get(f"{NAMESPACE}/trace")[-1]
    assert second["choice"].startswith("re-centre")
    line = trace_line(second)
    assert "re-centre" in line and "belief (" in line and "-> (" in line


def test_the_leaf_does_nothing_without_a_belief(board) -> None:  # noqa: ANN001
    board.set(f"{NAMESPACE}/trace", [{"trial": 1}])
    leaf = GraspMeasurement(BeliefRegrasp(FixedStep(), MODEL))
    leaf.update()
    assert board.get(f"{NAMESPACE}/trace") == [{"trial": 1}]


def test_only_a_belief_regrasp_with_touch_localization_gets_the_leaf() -> None:
    from gws.app.tree import create_root
    from gws.app.wiring import tree_parts

    cfg = load_config([])
    names = lambda root: [n.name for n in root.iterate()]  # noqa: E731
    assert "Grasp measurement" not in names(create_root(tree_parts(cfg)))  # the shipped defaults: as before
    belief = cfg.with_overrides(policy={"regrasp": BeliefRegraspOptions()})
    parts = tree_parts(belief)
    assert isinstance(parts.regrasp, BeliefRegrasp)
    tree = names(create_root(parts))
    assert tree.index("Grasp ready?") < tree.index("Grasp measurement") < tree.index("Encode")
    assert "Grasp measurement" not in names(create_root(parts, location="oracle", oracle=lambda: (0.7, 0.0)))


# --- configuration and the evaluation -------------------------------------------------------------------------
def test_the_belief_type_is_configured_and_bad_values_are_one_line(tmp_path: Path) -> None:
    path = tmp_path / "c.yaml"
    path.write_text("policy:\n  regrasp: {type: belief, recentre_distance: 0.04, miss_weight: 0.5}\n")
    cfg = load_config([str(path)])
    assert cfg.policy.regrasp.type == "belief" and cfg.policy.regrasp.outcome_model().miss_weight == 0.5
    policy = build_policy(cfg.policy.regrasp, cfg)
    assert policy.recentre_distance == 0.04 and "pi_regrasp" in policy.name
    path.write_text("policy:\n  regrasp: {type: belief, miss_weight: 1.5}\n")
    with pytest.raises(ConfigError) as info:
        load_config([str(path)])
    assert info.value.key == "policy.regrasp.miss_weight" and "\n" not in str(info.value)


def test_the_touch_section_pairs_the_belief_regrasp_against_the_learned_one() -> None:
    assert CONDITIONS["touch"]["belief_regrasp"] == {"initial": "random", "stability": "learned", "regrasp": "belief",
                                                     "max_trials": 4}
    assert ("belief_regrasp", "learned_regrasp") in PAIRS["touch"]
    assert all("belief" not in s for s in ("oracle", "vision") for s in CONDITIONS[s])
    c = condition_config(load_config([]), CONDITIONS["touch"]["belief_regrasp"],
                         {"features": "F", "stability": "S", "regrasp": "R"})
    assert (c.policy.regrasp.type, c.policy.regrasp.checkpoint, c.policy.encoder.checkpoint) == ("belief", "R", "F")
    assert c.policy.max_trials == 4 and c.policy.stability.type == "learned"


def test_the_report_gives_the_localization_error_after_the_last_trial() -> None:
    def r(errors: list[float], loc: float) -> EpisodeResult:
        return EpisodeResult("touch", "belief_regrasp", 0, "o", "A", True, "success", len(errors), "success", loc,
                             [], errors)

    c = cell([r([0.03, 0.01], 0.02), r([0.02], 0.04)])
    assert c["localization_error_last_m"] == pytest.approx(0.015)
    assert c["localization_error_scan_m"] == pytest.approx(0.03)
    assert "localization_error_last_m" not in cell([r([], 0.02)])  # the paper's conditions: no new key
    report = {"touch": {"belief_regrasp": {"A": c, "B": cell([]), "all": c, "no_twins": c}},
              "paired": {}, "failure_causes": {"touch": {"belief_regrasp": {"success": 2}}},
              "per_object": {"touch": {"belief_regrasp": {"o": {"group": "A", **c}}}}}
    text = markdown(report, {"command": "x", "objects": "validation", "seed": 0, "episodes": 2, "wall_s": 60,
                             "jobs": 1})
    assert "3.00 cm after the scan, 1.50 cm after the last trial" in text


@pytest.mark.slow
def test_a_touch_episode_with_the_belief_regrasp_traces_and_scores_every_trial(box_set: Path) -> None:
    """One simulated touch episode of the evaluation's belief_regrasp: every trial's trace holds the belief
    before and after its grasp and, from the second on, the choice; the episode's errors are one per trial."""
    from gws.app.grasping_eval import CONDITIONS, Unit, run_unit

    ck = {"features": "default", "stability": "default", "regrasp": "default"}
    (result,) = run_unit(load_config([]), str(box_set), 4, Unit("touch", "belief_regrasp", 0, (0,), (None,)), ck,
                         {"belief_regrasp": CONDITIONS["touch"]["belief_regrasp"]})
    assert result.trials == len(result.trace) == len(result.belief_errors_m) >= 1
    for k, entry in enumerate(result.trace):
        assert {"belief_before", "belief_after", "outcome"} <= set(entry)
        assert len(entry["outcome"]["positions"]) == 3
        assert ("choice" in entry) == (k > 0)
    assert all(0.0 <= e < 0.5 for e in result.belief_errors_m)
