"""The Python API exported from ``gws``: cheap to import, documented in docs/api.md in one docstring style,
and the same episodes as gws-run."""

from __future__ import annotations

import inspect
import json
import subprocess
import sys
from pathlib import Path

import pytest

import gws

DOC = Path(gws.__file__).resolve().parent / "docs" / "api.md"


def test_import_gws_loads_neither_torch_nor_the_simulator() -> None:
    script = ("import sys, time; t0 = time.perf_counter(); import gws; dt = time.perf_counter() - t0\n"
              "print(dt, [m for m in ('torch', 'pybullet', 'gws.app', 'numpy') if m in sys.modules])\n"
              "gws.load_config; print([m for m in ('gws.api', 'gws.app.config') if m in sys.modules])")
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    first, second = r.stdout.splitlines()
    seconds, loaded = first.split(" ", 1)
    assert loaded == "[]" and float(seconds) < 0.5
    assert second == "['gws.api', 'gws.app.config']"  # a name loads what it needs when first used


def _public() -> list[tuple[str, object]]:
    names = [(f"gws.{n}", getattr(gws, n)) for n in gws.__all__ if n not in ("__version__", "eval")]
    names += [(f"gws.eval.{n}", getattr(gws.eval, n)) for n in ("grasping", "perception", "EvalError")]
    return names


def test_docs_api_names_every_public_name_and_each_has_its_docstring_sections() -> None:
    text = DOC.read_text()
    assert set(gws.__all__) == {"__version__", "eval", *(n.removeprefix("gws.") for n, _ in _public()
                                                         if not n.startswith("gws.eval."))}
    for name, obj in _public():
        assert f"`{name}" in text, f"docs/api.md does not name {name}"
        doc = inspect.getdoc(obj) or ""
        assert doc, f"{name} has no docstring"
        if inspect.isfunction(obj):
            for section in ("Args:", "Returns:", "Raises:"):
                assert f"\n{section}\n" in f"\n{doc}", f"{name}'s docstring has no {section} section"
        elif not issubclass(obj, Exception) or obj is gws.eval.EvalError:  # type: ignore[arg-type]
            assert "\nAttributes:\n" in doc, f"{name}'s docstring has no Attributes: section"


def test_load_config_and_build_tree_from_gws(tmp_path: Path) -> None:
    mine = tmp_path / "mine.yaml"
    mine.write_text("policy:\n  max_trials: 2\n")
    cfg = gws.load_config(mine, overrides={"policy.max_trials": 3})
    assert cfg.policy.max_trials == 3
    names = {node.name for node in gws.build_tree(cfg).iterate()}
    assert {"Scan", "Localize", "InitialGrasp", "Up to 3 trials", "SafeStop"} <= names
    with pytest.raises(gws.ConfigError, match="^--set: policy.max_trials = 0 is out of range"):
        gws.load_config(overrides=["policy.max_trials=0"])


@pytest.mark.slow
def test_run_episodes_gives_what_gws_run_gives_and_calls_back(tmp_path: Path, box_set: Path,
                                                              short_run: Path) -> None:
    from gws.app.run import main

    ticks: list[gws.Tick] = []
    trials: list[gws.Trial] = []
    episodes: list[tuple] = []
    cfg = gws.load_config(short_run)
    result = gws.run_episodes(cfg, 1, seed=4, objects=str(box_set), on_tick=ticks.append, on_trial=trials.append,
                              on_episode=lambda s, r: episodes.append((s, r)))
    assert result.exit_code == 0 and result.reason == "" and len(result.summaries) == len(result.records) == 1
    summary, record = result.summaries[0], result.records[0]
    assert episodes == [(summary, record)]
    assert [t.count for t in ticks] == list(range(1, len(ticks) + 1)) and ticks[-1].time_s > 1.0
    assert ticks[-1].root.status.value == "SUCCESS" and all(t.episode == 0 for t in ticks)
    assert [t.index for t in trials] == list(range(summary.trials))
    assert [t.record.haptics.shape for t in trials] == [g.haptics.shape for g in record.interactions]
    assert [t.trace.get("p") for t in trials] == [g.p_stable for g in record.interactions]
    # the command, on the same configuration, seed and objects: the same episode
    report = tmp_path / "r.json"
    assert main(["--sim", "--plain", "--no-record", "--config", str(short_run), "--objects", str(box_set),
                 "--seed", "4", "--report", str(report)]) == 0
    cli = json.loads(report.read_text())
    ours = {k: v for k, v in vars(summary).items() if k != "wall_time_s"}
    assert ours == {k: v for k, v in cli["episodes"][0].items() if k != "wall_time_s"}
    assert result.totals == cli["totals"]


def test_gws_eval_refuses_bad_input_with_the_commands_line(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="^gws.eval.grasping: no option bogus; expected some of allow_overlap, "):
        gws.eval.grasping(bogus=1)
    with pytest.raises(ValueError, match="^gws.eval.perception: embedding='umap': expected one of tsne, pca$"):
        gws.eval.perception(tmp_path, tmp_path, tmp_path, embedding="umap")
    with pytest.raises(gws.eval.EvalError) as info:
        gws.eval.perception(tmp_path, tmp_path, tmp_path / "nothing", tmp_path / "R.md")
    assert str(info.value) == f"gws-eval: {tmp_path / 'nothing'}: no such checkpoint folder"
    assert info.value.exit_code == 2
    with pytest.raises(gws.eval.EvalError, match="^gws-eval grasping: --sections 'nope'"):
        gws.eval.grasping(sections=["nope"])
    with pytest.raises(gws.eval.EvalError, match="^gws-eval grasping: --orientations -1: expected >= 0$"):
        gws.eval.grasping(orientations=-1)
    with pytest.raises(gws.eval.EvalError, match=r"^gws-eval: --object-folds 1 \(expected >= 2\)"):
        gws.eval.perception(tmp_path, tmp_path, tmp_path, object_folds=1)


@pytest.mark.slow
def test_gws_eval_grasping_returns_the_commands_report(tmp_path: Path, box_set: Path) -> None:
    report = gws.eval.grasping(objects=str(box_set), sections=["oracle"], conditions="random_grasp", orientations=1,
                               jobs=1, report=tmp_path / "g.json", out=tmp_path / "G.md")
    assert report == json.loads((tmp_path / "g.json").read_text())
    assert "| random grasp only |" in (tmp_path / "G.md").read_text()
    assert report["oracle"]["random_grasp"]["all"]["n"] == 1 and len(report["episodes"]) == 1
    assert report["settings"]["command"].startswith(f"gws-eval grasping --objects {box_set} --sections oracle")


def test_gws_eval_grasping_takes_overrides_and_names_them_in_errors() -> None:
    """A mapping is named ``overrides`` in the message, ``KEY=VALUE`` strings ``--set`` (load_config's rule)."""
    with pytest.raises(gws.eval.EvalError,
                       match=r"^gws-eval grasping: overrides: policy\.max_trials = 0 is out of range"):
        gws.eval.grasping(overrides={"policy.max_trials": 0})
    with pytest.raises(gws.eval.EvalError, match=r"^gws-eval grasping: --set: policy\.no_such_key = 1 is an unknown"):
        gws.eval.grasping(overrides=["policy.no_such_key=1"])


@pytest.mark.slow
def test_an_override_reaches_the_evaluations_workers(tmp_path: Path, box_set: Path) -> None:
    """``--set`` travels with the loaded configuration to the workers: a threshold of 0 judges the first grasp
    stable, so the learned loop lifts it (one trial); at 1 nothing is stable and every episode takes T_max."""
    trials = {}
    for p in (0.0, 1.0):
        report = gws.eval.grasping(objects=str(box_set), sections=["oracle"], conditions="learned_regrasp",
                                   orientations=2, jobs=2, overrides={"policy.p_threshold": p})
        trials[p] = [e["trials"] for e in report["episodes"]]
        assert report["settings"]["p_threshold"] == p
        assert f"--set policy.p_threshold={p} " in report["settings"]["command"]
    assert trials == {0.0: [1, 1], 1.0: [4, 4]}
