"""gws-eval grasping: the statistics, the conditions' configurations, and a small run end to end."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from scipy.stats import binomtest

from gws.app.config import load_config
from gws.app.grasping_eval import (
    BEYOND,
    CONDITIONS,
    PAIRS,
    EpisodeResult,
    cell,
    condition_config,
    failure_cause,
    paired,
    plan_units,
    summarize,
)
from gws.app.grasping_report import markdown


@pytest.mark.parametrize(("k", "n"), [(0, 10), (3, 10), (10, 10), (37, 160), (1, 1)])
def test_cells_carry_the_wilson_interval_in_percent(k: int, n: int) -> None:
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    rs = [_r("learned_regrasp", "A", i < k) for i in range(n)]
    lo, hi = cell(rs)["ci95"]
    assert lo == pytest.approx(100 * ci.low, abs=1e-9) and hi == pytest.approx(100 * ci.high, abs=1e-9)
    assert lo <= 100 * k / n <= hi


def test_the_oracle_plan_puts_every_object_in_every_orientation_and_pairs_the_conditions() -> None:
    units = plan_units(["oracle"], 3, 8, 0, 0, (0.7, 0.0))
    assert len(units) == 3 * len(CONDITIONS["oracle"])
    by_condition = {}
    for u in units:
        assert all(e % 3 == u.object_index for e in u.episodes)  # the session picks object index mod n
        assert [p[2] for p in u.placements] == pytest.approx([k * math.pi / 4 for k in range(8)])
        by_condition.setdefault(u.condition, []).append((u.episodes, u.placements))
    first, *others = by_condition.values()
    assert all(o == first for o in others)  # every condition meets the same scenes


def test_conditions_configure_the_decision_makers() -> None:
    cfg = load_config([])
    ck = {"features": "F", "stability": "S", "regrasp": "R"}
    c = condition_config(cfg, CONDITIONS["oracle"]["random_regrasp"], ck)
    assert (c.policy.encoder.type, c.policy.encoder.checkpoint) == ("autoencoder", "F")
    assert (c.policy.stability.type, c.policy.stability.checkpoint) == ("learned", "S")
    assert c.policy.regrasp.type == "random" and c.policy.max_trials == 4
    c = condition_config(cfg, CONDITIONS["oracle"]["random_regrasp_lift_test"], ck)
    assert (c.policy.encoder.type, c.policy.stability.type, c.policy.regrasp.type) == ("none", "lift_test", "random")
    c = condition_config(cfg, CONDITIONS["vision"]["vision_learned_regrasp"], ck)
    assert (c.policy.initial.type, c.policy.regrasp.type, c.policy.regrasp.checkpoint) == ("vision", "learned", "R")
    c = condition_config(cfg, CONDITIONS["touch"]["random_grasp"], ck)
    assert c.policy.max_trials == 1 and c.policy.initial.type == "random"


def _r(cond: str, group: str, ok: bool, obj: str = "o", cause: str = "", episode: int = 0,
       section: str = "oracle") -> EpisodeResult:
    return EpisodeResult(section, cond, episode, obj, group, ok, "success" if ok else "failure", 2,
                         cause or ("success" if ok else "judged stable, dropped"))


def _pair_results() -> list[EpisodeResult]:
    """Oracle, 3 objects x 4 episodes (episode i: object i mod 3): learned wins 5 episodes the random
    re-grasp loses and loses 1 it wins; the lists come in a shuffled order, as workers return them."""
    objs = {0: ("a1", "A"), 1: ("b1", "B"), 2: ("b2", "B")}
    learned = [1, 1, 1, 0, 1, 1, 1, 0, 1, 0, 0, 1]
    random_ = [0, 1, 0, 0, 1, 0, 0, 0, 1, 1, 0, 0]
    out = []
    for e in reversed(range(12)):
        name, group = objs[e % 3]
        out.append(_r("learned_regrasp", group, bool(learned[e]), name, episode=e))
    for e in range(12):
        name, group = objs[e % 3]
        out.append(_r("random_regrasp", group, bool(random_[e]), name, episode=e))
    return out


def test_paired_matches_episodes_by_index_and_counts_the_discordant_ones() -> None:
    rep = paired(_pair_results(), n_boot=2000)
    assert set(rep) == {"oracle"} and set(rep["oracle"]) == {"learned_regrasp vs random_regrasp"}
    entry = rep["oracle"]["learned_regrasp vs random_regrasp"]
    c = entry["all"]
    assert (c["n"], c["objects"], c["learned_only"], c["baseline_only"]) == (12, 3, 5, 1)
    assert c["learned_rate"] == pytest.approx(100 * 8 / 12) and c["baseline_rate"] == pytest.approx(100 * 4 / 12)
    assert c["difference"] == pytest.approx(100 * 4 / 12)
    assert c["mcnemar_p"] == pytest.approx(binomtest(1, 6, 0.5).pvalue)  # 2 * 7 / 64
    lo, hi = c["ci95"]
    assert lo <= c["difference"] <= hi
    # set A is the one object a1 (episodes 0, 3, 6, 9): +1, 0, +1, -1 -> +25 points, no spread over objects
    a = entry["A"]
    assert (a["n"], a["objects"], a["learned_only"], a["baseline_only"]) == (4, 1, 2, 1)
    assert a["difference"] == pytest.approx(25.0) and a["ci95"] == pytest.approx([25.0, 25.0])
    assert entry["B"]["n"] == 8


def test_paired_refuses_conditions_that_met_different_scenes() -> None:
    rs = _pair_results()
    rs[0] = _r("learned_regrasp", "A", True, "elsewhere", episode=rs[0].episode)
    with pytest.raises(ValueError, match="did not run the same scenes"):
        paired(rs)


def test_summarize_and_markdown_hold_the_paired_comparisons() -> None:
    rep = summarize(_pair_results(), n_boot=500)
    assert rep["paired"]["oracle"]["learned_regrasp vs random_regrasp"]["all"]["learned_only"] == 5
    settings = {"command": "gws-eval grasping", "objects": "x", "seed": 0, "episodes": 24, "wall_s": 6.0, "jobs": 1}
    text = markdown(rep, settings)
    row = next(line for line in text.splitlines() if line.startswith("| + learned re-grasp") and "| A+B |" in line)
    assert "| 66.7 | 33.3 | +33.3 [" in row and "(n=12, 3 objects) | 5 / 1 | 0.219 |" in row
    assert all(pair[0].startswith(("learned", "vision_learned", "belief", "touch_height")) for pairs in PAIRS.values()
               for pair in pairs)


def test_summarize_counts_per_set_and_object() -> None:
    rs = [_r("learned_regrasp", "A", True, "a1"), _r("learned_regrasp", "A", False, "a1"),
          _r("learned_regrasp", "B", True, "b1"), _r("learned_regrasp", "B", True, "b2")]
    rep = summarize(rs)
    cells = rep["oracle"]["learned_regrasp"]
    assert (cells["A"]["rate"], cells["A"]["n"]) == (50.0, 2)
    assert (cells["B"]["rate"], cells["all"]["rate"], cells["all"]["n"]) == (100.0, 75.0, 4)
    assert rep["per_object"]["oracle"]["learned_regrasp"]["a1"]["successes"] == 1
    assert rep["failure_causes"]["oracle"]["learned_regrasp"] == {"success": 3, "judged stable, dropped": 1}
    assert rep["paper"]["oracle"]["learned_regrasp"]["all"] == 37.5


def test_failure_causes() -> None:
    assert failure_cause("safe_stop", "Adjust: arm: blocked", [], False) == "safe stop: Adjust"
    assert failure_cause("failure", "", [{"decision": "lift (T_max reached)"}], False) == "last grasp (T_max) dropped"
    assert failure_cause("failure", "", [{"decision": "lift"}], False) == "judged stable, dropped"
    assert failure_cause("failure", "", [{"decision": "lift"}], False, max_trials=1) == "the one grasp dropped"
    assert failure_cause("success", "", [], True) == "success"




def test_gws_eval_grasping_end_to_end_writes_the_tables(tmp_path: Path, box_set: Path, capsys) -> None:  # noqa: ANN001
    from gws.app.eval import main

    objects = box_set
    report, md = tmp_path / "g.json", tmp_path / "g.md"
    code = main(["grasping", "--objects", str(objects), "--sections", "oracle,vision", "--orientations", "2",
                 "--vision-episodes", "1", "--jobs", "1", "--plain", "--report", str(report), "--out", str(md)])
    assert code == 0
    r = json.loads(report.read_text())
    paper = {s: {c for c in CONDITIONS[s] if c not in BEYOND} for s in CONDITIONS}  # the default: the paper's
    assert set(r["oracle"]) == paper["oracle"] and set(r["vision"]) == paper["vision"]
    for section, n in (("oracle", 2), ("vision", 1)):
        for cells in r[section].values():
            assert set(cells) == {"A", "B", "all", "no_twins"}
            assert cells["B"]["n"] == cells["all"]["n"] == n and cells["A"]["n"] == 0  # the box is in set B
            assert cells["no_twins"] == cells["all"]  # the box has no near-twin in the training set
            lo, hi = cells["all"]["ci95"]
            assert 0 <= lo <= cells["all"]["rate"] <= hi <= 100
    assert r["oracle"]["random_grasp"]["all"]["mean_trials"] == 1.0
    episodes = [e for e in r["episodes"] if e["section"] == "oracle"]
    by = {}
    for e in episodes:
        by.setdefault(e["episode"], set()).add(e["condition"])
    assert all(len(v) == len(paper["oracle"]) for v in by.values())  # every condition ran the same scenes
    text = md.read_text()
    assert "## Oracle location" in text and "| random grasp only |" in text and "37.5" in text
    assert main(["grasping", "--objects", str(objects), "--sections", "nope"]) == 2
    assert "--sections 'nope'" in capsys.readouterr().err
    assert main(["grasping", "--objects", str(objects), "--sections", "oracle", "--conditions", "x"]) == 2
    assert set(r["paired"]["oracle"]) == {f"{a} vs {b}" for a, b in PAIRS["oracle"] if a in paper["oracle"]}
    assert r["paired"]["vision"]["vision_learned_regrasp vs vision_grasp"]["all"]["n"] == 1
    assert "McNemar p" in text


def test_gws_eval_grasping_refuses_objects_of_the_training_set(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    from gws.app.eval import main

    mixed = tmp_path / "mixed.yaml"
    mixed.write_text("name: mixed\nobjects:\n"
                     "  - {name: my-ball, primitive: {shape: sphere, radius: 0.03}, material: elastic_plastic}\n"
                     "  - {name: my-lump, urdf: 'pybullet_data:random_urdfs/041/041.urdf', scale: 0.6, mass: 0.1, "
                     "material: hard_plastic}\n"
                     "  - {name: new-box, primitive: {shape: box, size: [0.05, 0.06, 0.08]}, material: wood}\n")
    assert main(["grasping", "--objects", str(mixed), "--sections", "oracle", "--jobs", "1"]) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1
    line = lines[0]
    assert "2 object(s) shared with the training set" in line and "--allow-overlap" in line
    assert "my-ball ~ rubber-ball (same sphere (3 cm) elastic_plastic)" in line
    assert "my-lump ~ random-041 (same mesh 041.obj)" in line and "new-box" not in line
    # with --allow-overlap the set passes that check (and stops at the next bad option, before any episode)
    assert main(["grasping", "--objects", str(mixed), "--allow-overlap", "--sections", "oracle",
                 "--conditions", "x"]) == 2
    err = capsys.readouterr().err
    assert "--conditions x" in err and "shared" not in err
    assert main(["grasping", "--objects", "train", "--sections", "oracle", "--bootstrap", "0"]) == 2
    assert main(["grasping", "--objects", "train", "--sections", "oracle"]) == 2
    assert "52 object(s) shared" in capsys.readouterr().err


def test_the_cells_without_near_twins_leave_out_the_twinned_objects_rates_and_pairs() -> None:
    """b2 has a near-twin in training: the no-twins cells hold a1 and b1 only, and its pairs 8 episodes."""
    rep = summarize(_pair_results(), n_boot=500, twins=["b2"])
    cell = rep["oracle"]["learned_regrasp"]["no_twins"]
    assert cell["n"] == 8 and cell["rate"] == pytest.approx(50.0)  # learned: a1 2 of 4, b1 2 of 4
    pair = rep["paired"]["oracle"]["learned_regrasp vs random_regrasp"]["no_twins"]
    assert (pair["n"], pair["objects"]) == (8, 2)
    assert rep["oracle"]["learned_regrasp"]["all"]["n"] == 12  # the whole set is still reported
    text = markdown(rep, {"command": "c", "objects": "x", "seed": 0, "episodes": 24, "wall_s": 6.0, "jobs": 1})
    assert "| A+B without near-twins |" in text and "(n=8, 2 objects)" in text
    assert summarize(_pair_results(), n_boot=500)["oracle"]["learned_regrasp"]["no_twins"]["n"] == 12


def test_the_engine_raises_on_bad_input_and_prints_nothing(capsys) -> None:  # noqa: ANN001
    from gws.app.grasping_eval import GraspingInputError, GraspingSettings, plan_grasping

    with pytest.raises(GraspingInputError, match=r"52 object\(s\) shared with the training set"):
        plan_grasping([], GraspingSettings(objects="train", sections=("oracle",)))
    with pytest.raises(GraspingInputError, match="--sections 'nope': expected a comma-separated list of oracle, "
                                                 "touch, vision"):
        plan_grasping([], GraspingSettings(sections=("nope",)))
    with pytest.raises(GraspingInputError, match="^--touch-episodes -1: expected >= 0$"):
        plan_grasping([], GraspingSettings(touch_episodes=-1))
    with pytest.raises(GraspingInputError, match="^--bootstrap 0: expected a number of replicates >= 1$"):
        plan_grasping([], GraspingSettings(bootstrap=0))
    assert capsys.readouterr() == ("", "")
