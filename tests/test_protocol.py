"""The evaluation protocol: the choices are made on the validation objects by docs/protocol/choose.py, by the
rules written there, and the defaults are the winners."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest
import yaml

from gws.app.config import load_config

ROOT = Path(__file__).resolve().parents[1]
CHOICES = ROOT / "docs" / "protocol" / "validation" / "choices.json"


@pytest.fixture(scope="module")
def choose():  # noqa: ANN201
    spec = importlib.util.spec_from_file_location("choose", ROOT / "docs" / "protocol" / "choose.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["choose"] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    yield module
    del sys.modules["choose"]


def _get(obj: object, dotted: str) -> object:
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def test_every_candidate_is_measured_on_the_validation_objects_only(choose) -> None:  # noqa: ANN001
    for choice in choose.CHOICES:
        for cand in choice.candidates:
            i = cand.command.index("--objects")
            assert cand.command[i + 1] == "validation", (choice.name, cand.name)
            assert "test" not in cand.command and "set_a" not in cand.command and "set_b" not in cand.command


def test_the_defaults_are_the_committed_winners(choose) -> None:  # noqa: ANN001
    summary = json.loads(CHOICES.read_text())
    assert [c["choice"] for c in summary["choices"]] == [c.name for c in choose.CHOICES]
    cfg = load_config()
    for c in summary["choices"]:
        assert _get(cfg, c["key"]) == c["value"], (c["key"], c["value"])
        # the winner is the best score by the rule (a tie: the default candidate)
        best = max(r["score"] for r in c["candidates"])
        assert next(r for r in c["candidates"] if r["candidate"] == c["winner"])["score"] == best


def test_every_committed_report_of_a_choice_ran_on_the_validation_objects(choose) -> None:  # noqa: ANN001
    for choice in choose.CHOICES:
        for cand in choice.candidates:
            report = json.loads((choose.OUT / choice.name / f"{cand.name}.json").read_text())
            objects = report["settings"]["objects"] if "settings" in report else report["objects"]
            assert objects == "validation", (choice.name, cand.name, objects)
            overlay = yaml.safe_load((choose.OUT / choice.name / f"{cand.name}.yaml").read_text())
            assert choose._value(overlay, choice.key) == choose._value(cand.overlay, choice.key)


def _fake(choose, tmp_path: Path, monkeypatch, rates: dict[str, float]):  # noqa: ANN001, ANN202
    """A choice whose candidates' reports already exist (nothing runs) with these oracle random-grasp rates."""
    monkeypatch.setattr(choose, "ROOT", tmp_path)
    monkeypatch.setattr(choose, "OUT", tmp_path / "validation")
    cands = tuple(choose.Candidate(name, {"policy": {"initial": {"type": "random", "dz_high": i / 100}}},
                                   ["gws-eval", "grasping", "--objects", "validation"])
                  for i, name in enumerate(rates))
    choice = choose.Choice("fake", "policy.initial.dz_high", cands,
                           score=lambda r: -abs(choose._rate(r, "oracle", "random_grasp") - 24.4),
                           default="b", rule="nearest 24.4")
    folder = tmp_path / "validation" / "fake"
    folder.mkdir(parents=True)
    for cand in cands:
        (folder / f"{cand.name}.yaml").write_text(yaml.safe_dump(cand.overlay, sort_keys=True))
        cell = {"rate": rates[cand.name], "n": 160, "successes": 0, "ci95": [0.0, 100.0]}
        (folder / f"{cand.name}.json").write_text(json.dumps({"oracle": {"random_grasp": {"all": cell}}}))
    return choice


def test_the_rule_picks_the_nearest_and_a_tie_keeps_the_default(choose, tmp_path: Path, monkeypatch) -> None:  # noqa: ANN001
    choice = _fake(choose, tmp_path, monkeypatch, {"a": 30.0, "b": 20.0, "c": 25.0})
    result = choose.run_choice(choice, {}, force=False)
    assert result["winner"] == "c" and result["value"] == 0.02
    assert result["overlay"] == {"policy": {"initial": {"type": "random", "dz_high": 0.02}}}


def test_a_tie_keeps_the_default_candidate(choose, tmp_path: Path, monkeypatch) -> None:  # noqa: ANN001
    choice = _fake(choose, tmp_path, monkeypatch, {"a": 20.4, "b": 28.4, "c": 30.0})
    assert choose.run_choice(choice, {}, force=False)["winner"] == "b"  # a and b both 4.0 points away


def test_a_report_made_under_other_earlier_choices_is_measured_again(choose, tmp_path: Path, monkeypatch) -> None:  # noqa: ANN001
    choice = _fake(choose, tmp_path, monkeypatch, {"a": 30.0, "b": 20.0})
    ran = []
    monkeypatch.setattr(choose.subprocess, "run", lambda cmd, **kw: ran.append(cmd))
    choose.run_choice(choice, {"localization": {"model": "disk"}}, force=False)
    assert len(ran) == 2 and all("--config" in c for c in ran)
    written = yaml.safe_load((tmp_path / "validation" / "fake" / "a.yaml").read_text())
    assert written["localization"] == {"model": "disk"}  # the earlier winner is laid under the candidate
