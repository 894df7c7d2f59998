"""gws-eval grasping: the statistics, the conditions' configurations, and a small run end to end."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from scipy.stats import binomtest

from gws.app.config import load_config
from gws.app.eval_grasping import (
    CONDITIONS,
    EpisodeResult,
    condition_config,
    failure_cause,
    plan_units,
    summarize,
    wilson,
)


@pytest.mark.parametrize(("k", "n"), [(0, 10), (3, 10), (10, 10), (37, 160), (1, 1)])
def test_wilson_matches_scipy(k: int, n: int) -> None:
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    lo, hi = wilson(k, n)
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


def _r(cond: str, group: str, ok: bool, obj: str = "o", cause: str = "") -> EpisodeResult:
    return EpisodeResult("oracle", cond, 0, obj, group, ok, "success" if ok else "failure", 2,
                         cause or ("success" if ok else "judged stable, dropped"))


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
    assert set(r["oracle"]) == set(CONDITIONS["oracle"]) and set(r["vision"]) == set(CONDITIONS["vision"])
    for section, n in (("oracle", 2), ("vision", 1)):
        for cells in r[section].values():
            assert set(cells) == {"A", "B", "all"}
            assert cells["B"]["n"] == cells["all"]["n"] == n and cells["A"]["n"] == 0  # the box is in set B
            lo, hi = cells["all"]["ci95"]
            assert 0 <= lo <= cells["all"]["rate"] <= hi <= 100
    assert r["oracle"]["random_grasp"]["all"]["mean_trials"] == 1.0
    episodes = [e for e in r["episodes"] if e["section"] == "oracle"]
    by = {}
    for e in episodes:
        by.setdefault(e["episode"], set()).add(e["condition"])
    assert all(len(v) == 4 for v in by.values())  # every condition ran the same scenes
    text = md.read_text()
    assert "## Oracle location" in text and "| random grasp only |" in text and "37.5" in text
    assert main(["grasping", "--objects", str(objects), "--sections", "nope"]) == 2
    assert "--sections 'nope'" in capsys.readouterr().err
    assert main(["grasping", "--objects", str(objects), "--sections", "oracle", "--conditions", "x"]) == 2
