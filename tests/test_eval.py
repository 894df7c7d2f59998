"""gws-eval perception and the test-object collection preset: the splits, both tables on synthetic data of
known structure, bad input, the command end to end on tiny record files with a tiny auto-encoder, and
``gws-collect --protocol test``'s plan."""

from __future__ import annotations

import dataclasses
import json
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from gws.app.eval import main
from gws.app.perception_data import Part, episode_split, load_part, object_folds, windows_of
from gws.app.perception_eval import FEATURES, WINDOW_KEYS, Settings, evaluate_perception, step_count
from gws.app.perception_report import markdown
from gws.models.window import PRE_LIFT, WITH_LIFT

FAST = Settings(deep={"hidden": (64, 64, 32, 32, 16), "epochs": 20, "dropout": 0.0},
                sparse={"atoms": 6, "max_frames": 1000, "iterations": 10},
                bootstrap=100, object_folds=2, figures=False)


class MeanEncoder:
    """A stand-in for the auto-encoder: each channel's mean over the valid steps as H."""

    def __init__(self, window=PRE_LIFT) -> None:  # noqa: ANN001
        self.window = window

    def encode_batch(self, h: np.ndarray, c: np.ndarray, n: np.ndarray) -> np.ndarray:
        valid = (np.arange(h.shape[1])[None] < n[:, None])[:, :, None]
        return ((h * valid).sum(axis=1) / n[:, None]).astype(np.float32)

    def reconstruct_batch(self, h: np.ndarray, c: np.ndarray, n: np.ndarray) -> np.ndarray:
        valid = (np.arange(h.shape[1])[None] < n[:, None])[:, :, None]
        return np.broadcast_to(self.encode_batch(h, c, n)[:, None, :], h.shape) * valid


def synthetic(objects: int, per_object: int, seed: int, steps: int = 40, prefix: str = "obj") -> Part:
    """Every finger touches at step 10; the material (object index mod 4) adds a tangential force on one of
    four channels (linearly separable one-vs-rest), success one on finger B's Fx; the rest is noise. Two
    interactions per episode."""
    rng = np.random.default_rng(seed)
    rows: dict[str, list] = {k: [] for k in ("h", "c", "n", "s", "m", "e", "o")}
    for o in range(objects):
        mat = o % 4
        for k in range(per_object):
            ok = int(rng.random() < 0.6)
            n = int(rng.integers(steps - 5, steps + 1))
            h = rng.normal(0.2, 0.1, (steps, 12)).astype(np.float32)
            c = np.zeros((steps, 6), np.float32)
            c[:, 1] = 1.0
            for f in range(3):
                h[10:n, 4 * f] += 4.0
            h[10:n, (2, 3, 6, 7)[mat]] += 3.0
            h[10:n, 5] += 3.0 * ok
            c[:n, 3:6] = np.clip((np.arange(n) - 5) / 15, 0, 1)[:, None] * 0.6
            h[n:], c[n:] = 0.0, 0.0
            for key, v in zip("hcnsmeo", (h, c, n, ok, mat, 1000 * o + k // 2, f"{prefix}{o}"), strict=True):
                rows[key].append(v)
    return Part(np.stack(rows["h"]), np.stack(rows["c"]), np.asarray(rows["n"]), np.asarray(rows["s"]),
                np.asarray(rows["m"]), np.asarray(rows["e"]), np.asarray(rows["o"]), rate_hz=50.0,
                source=f"synthetic-{seed}")


def test_the_episode_split_keeps_episodes_whole() -> None:
    episode = np.repeat(np.arange(50), 2)
    tr, te = episode_split(episode, 0.8, seed=0)
    assert set(episode[tr]).isdisjoint(episode[te]) and len(set(episode[te])) == 10 and len(tr) + len(te) == 100


def test_object_folds_hold_each_object_once_and_spread_each_material() -> None:
    objects = np.repeat([f"o{i}" for i in range(12)], 3)
    material = np.repeat(np.arange(12) % 3, 3)  # 4 objects of each of 3 materials
    folds = object_folds(objects, material, 4, seed=0)
    for o in np.unique(objects):
        assert len(set(folds[objects == o])) == 1
    for m in range(3):
        assert sorted(set(folds[material == m])) == [0, 1, 2, 3]  # one object of each material per fold


@pytest.fixture(scope="module")
def report() -> dict:
    train, test = synthetic(8, 12, seed=0), synthetic(4, 10, seed=1, prefix="test")
    return evaluate_perception(train, test, train, test, MeanEncoder(), None, FAST)


def test_both_tables_hold_every_cell_with_intervals(report: dict) -> None:
    m, s = report["material"], report["stability"]
    assert set(m["windows"]) == set(WINDOW_KEYS) and m["headline"] == "held_out_objects"
    for key in WINDOW_KEYS:
        w = m["windows"][key]
        for fname in FEATURES:
            for cname in ("deep", "svm"):
                for cell in (w[fname], w[fname]["held_out_objects"], s[fname], s[fname]["with_lift"]):
                    lo, hi = cell[f"{cname}_ci"]
                    assert 0.0 <= lo <= cell[cname] <= hi <= 100.0
                # a confusion matrix per cell: 80/20 over its test items, objects held out over all of them
                c8020 = np.asarray(w[fname]["confusion"][cname])
                cho = np.asarray(w[fname]["held_out_objects"]["confusion"][cname])
                assert c8020.shape == cho.shape == (7, 7)
                assert c8020.sum() == m["n"] and cho.sum() == m["held_out_objects_n"]
            assert w[fname]["paper"] and s[fname]["paper"]
    assert m["n"] + m["n_train"] == 96 and m["held_out_objects_n"] == 96 and s["n"] == 40
    test_success = synthetic(4, 10, seed=1).success.mean()
    assert s["majority_rate"] == pytest.approx(100 * max(test_success, 1 - test_success), abs=0.01)
    # no second auto-encoder: the with-lift rows use the pre-lift one, and the report says so
    assert "deep" in s["autoencoder"]["with_lift"] and "run over the longer window" in report["encoders"]["with_lift"]
    assert m["windows"]["with_lift"]["encoder"] == report["encoders"]["with_lift"]
    assert m["absent_classes"] == ["wood", "glass", "ceramic"]
    json.dumps(report)  # plain JSON


def test_each_learned_vs_baseline_pair_has_a_paired_difference_and_a_mcnemar_p(report: dict) -> None:
    m, s = report["material"], report["stability"]
    blocks = [m["windows"][k]["paired"][p] for k in WINDOW_KEYS for p in ("held_out_objects", "split_80_20")]
    blocks += [s["paired"], s["with_lift"]["paired"]]
    for block in blocks:
        for cname in ("deep", "svm"):
            assert set(block[cname]) == {"sparse_coding", "hand_crafted"}
            for d in block[cname].values():
                lo, hi = d["ci"]
                assert -100.0 <= lo <= d["difference"] <= hi <= 100.0 and 0.0 <= d["mcnemar_p"] <= 1.0
    # the held-out pairs resample the 8 training objects; the pre-lift stability pairs the 4 test objects
    assert m["windows"]["pre_lift"]["paired"]["held_out_objects"]["deep"]["hand_crafted"]["objects"] == 8
    assert s["paired"]["svm"]["sparse_coding"]["objects"] == 4
    # the difference is the accuracy difference over the same items, as the two cells give it
    w = m["windows"]["pre_lift"]
    d = w["paired"]["held_out_objects"]["deep"]["hand_crafted"]
    assert d["difference"] == pytest.approx(w["autoencoder"]["held_out_objects"]["deep_accuracy"]
                                            - w["hand_crafted"]["held_out_objects"]["deep_accuracy"], abs=0.02)


def test_features_that_carry_the_labels_score_high(report: dict) -> None:
    m, s = report["material"], report["stability"]
    # one tangential channel is the material, finger B's Fx the outcome: H (the means) holds both
    for cname in ("deep", "svm"):
        for key in WINDOW_KEYS:
            assert m["windows"][key]["autoencoder"][cname] >= 90.0
            assert m["windows"][key]["autoencoder"]["held_out_objects"][cname] >= 90.0
        assert s["autoencoder"][cname] >= 90.0
        assert s["hand_crafted"][cname] >= 90.0  # the equilibrium forces hold both too
    assert s["majority_rate"] < 80.0


class _Spy:
    """A classifier that remembers which objects it was trained and tested on: channel 11's mean (an
    object's number, by construction of :func:`_tagged`) is the auto-encoder stand-in's 12th feature."""

    calls: list[tuple[frozenset, frozenset]] = []

    def __init__(self, **_: object) -> None:
        self.chosen_C = 1.0

    def fit(self, x: np.ndarray, y: np.ndarray, groups: np.ndarray | None = None) -> _Spy:
        self.train = frozenset(np.rint(x[:, 11]).astype(int).tolist()) if x.shape[1] == 12 else None
        return self

    def predict(self, x: np.ndarray) -> np.ndarray:
        if self.train is not None:
            _Spy.calls.append((self.train, frozenset(np.rint(x[:, 11]).astype(int).tolist())))
        return np.zeros(len(x), np.int64)


def _tagged(part: Part, offset: int) -> Part:
    """``part`` with channel 11 set to the object's number (+ offset) over the valid steps."""
    h = part.haptics.copy()
    numbers = {o: i + offset for i, o in enumerate(np.unique(part.objects))}
    for i, o in enumerate(part.objects):
        h[i, :part.lengths[i], 11] = numbers[o]
        h[i, part.lengths[i]:, 11] = 0.0
    return Part(h, part.controls, part.lengths, part.success, part.material, part.episode, part.objects,
                part.rate_hz, part.source)


def test_with_objects_held_out_no_object_is_ever_on_both_sides(monkeypatch: pytest.MonkeyPatch) -> None:
    import gws.app.perception_eval as ev

    train, test = _tagged(synthetic(8, 6, seed=3), 0), _tagged(synthetic(4, 4, seed=4, prefix="test"), 100)
    monkeypatch.setattr(ev, "_classifier", lambda name, settings, balanced, **fixed: _Spy())
    _Spy.calls = []
    settings = Settings(**{**FAST.__dict__, "object_folds": 4})
    rep = evaluate_perception(train, test, train, test, MeanEncoder(), None, settings)
    folds = rep["material"]["folds"]
    assert folds == 4 and sorted(o for f in rep["material"]["fold_objects"] for o in f) == sorted(set(train.objects))
    disjoint = [c for c in _Spy.calls if not (c[0] & c[1])]
    shared = [c for c in _Spy.calls if c[0] & c[1]]
    # per window and classifier: one 80/20 cell (the paper's split: its test objects are in training too),
    # the 4 held-out folds and the stability cell (trained on training objects, tested on the test objects)
    assert len(_Spy.calls) == 2 * 2 * (1 + folds + 1)
    assert len(shared) == 2 * 2 and len(disjoint) == 2 * 2 * (folds + 1)
    held_out = [c for c in disjoint if max(c[1]) < 100]
    assert len(held_out) == 2 * 2 * folds and all(len(tr) + len(te) == 8 for tr, te in held_out)


def test_the_lift_window_holds_the_samples_after_the_lift_and_the_pre_lift_window_none(tmp_path: Path) -> None:
    from gws.data.records import EpisodeEntry, InteractionEntry, write_episodes

    n, lift = 430, 2.79  # the default grasp: 0.3 s approach, 2.5 s close (lift at 2.8 s), 1.0 s lift, 0.5 s hold
    t = np.arange(n) / 100.0
    h = np.ones((n, 12), np.float32)
    h[t > lift + 1e-6] = 50.0  # every sample after the lift event
    ctl = np.zeros((n, 4), np.float32)
    events = {"approach": 0.0, "close": 0.31, "lift": lift, "hold": 3.8, "end": 4.3}
    it = InteractionEntry(kind="initial", pose=[0, 0, 0.1, 0], mode="basic", mode_index=1, t=t, haptics=h,
                          controls=ctl, success=True, events=events)
    write_episodes(tmp_path / "r.h5", [EpisodeEntry(id="e0", seed=0, outcome="collected", success=True,
                                                     interactions=[it], object_name="o", object_material="metal")])
    pre_w, with_w = windows_of(MeanEncoder(PRE_LIFT), None)  # the windows gws-eval perception loads
    pre, with_lift = load_part(tmp_path / "r.h5", pre_w), load_part(tmp_path / "r.h5", with_w)
    assert pre.haptics[0, :pre.lengths[0]].max() == 1.0 and pre.lengths[0] == 140  # to the lift (2.8 s of samples)
    valid = with_lift.haptics[0, :with_lift.lengths[0]]
    assert valid.max() == 50.0 and with_lift.lengths[0] == WITH_LIFT.steps(100.0) == 200  # 4.0 s, the lift in it
    assert (valid[:, 0] == 50.0).sum() >= 150 - 91  # noqa: E501  # the lift and the hold, 3 s from the approach


def test_the_markdown_report_has_the_papers_layout(report: dict) -> None:
    report = {**report, "timings_s": {"total": 1.0}}
    text = markdown(report)
    assert "| Hand crafted (Spiers et al. 2016) | 82.54 |" in text  # stability, beside the paper
    assert "with lift (detection)" in text and "Majority class" in text
    assert "Wilson" in text and "bootstrap" in text and "McNemar" in text
    # material: both windows, the paper's first, the objects-held-out column first, a confusion matrix each
    with_lift, pre_lift = text.index("### Paper's window, with the lift"), text.index("### Pre-lift window")
    assert with_lift < pre_lift
    assert "| Feature type | Deep network: objects held out | 80/20 | paper (80/20) |" in text
    assert text.count("Confusion matrix, auto-encoder + deep network, objects held out") == 2
    assert text.count("| true \\ predicted |") == 2
    assert text.count("Auto-encoder against each baseline, objects held out") == 2
    assert "run over the longer window" in text


# --- the command end to end --------------------------------------------------------------------------------
def _write_dataset(folder: Path, objects: list[tuple[str, str]], episodes: int, seed: int) -> Path:
    """Record files of grasp interactions with the collection's events and channels (100 Hz)."""
    from gws.data.records import EpisodeEntry, InteractionEntry, write_episodes

    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True)
    level = {"metal": 8.0, "hard_plastic": 5.0, "stuffed_fabric": 2.0}
    for name, material in objects:
        eps = []
        for e in range(episodes):
            its = []
            for kind in ("initial", "regrasp"):
                ok = bool(rng.random() < 0.5)
                t = np.arange(330) / 100.0
                h = rng.normal(0.2, 0.1, (330, 12)).astype(np.float32)
                h[60:180, [0, 4, 8]] += level[material]
                h[60:180, 5] += 3.0 * ok
                h[180:, [0, 4, 8]] += level[material] * ok
                ctl = np.zeros((330, 4), np.float32)
                ctl[:, 0] = 1
                ctl[:, 1:] = np.clip((np.arange(330) - 31) / 50, 0, 1)[:, None] * 150
                events = {"approach": 0.0, "close": 0.31, "lift": 1.81, "hold": 2.82, "end": 3.3}
                its.append(InteractionEntry(kind=kind, pose=[0, 0, 0.1, 0], mode="basic", mode_index=1, t=t,
                                            haptics=h, controls=ctl, success=ok, events=events,
                                            adjustment=None if kind == "initial" else [0.01, 0, 0, 0.1]))
            eps.append(EpisodeEntry(id=f"set1-{name}-{e:03d}", seed=e, outcome="collected", success=its[-1].success,
                                    interactions=its, object_name=name, object_material=material, collection="set1"))
        write_episodes(folder / f"set1-{name}.h5", eps)
    return folder


@pytest.fixture(scope="session")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Tiny train and test datasets and a 2-epoch auto-encoder checkpoint of each window."""
    train_mod = pytest.importorskip("gws.app.train", reason="gws-train features (helper A) is not there yet")
    root = tmp_path_factory.mktemp("eval")
    mats = ["metal", "hard_plastic", "stuffed_fabric"]
    data = _write_dataset(root / "train", [(f"t{i}", mats[i % 3]) for i in range(6)], episodes=5, seed=0)
    test = _write_dataset(root / "test", [(f"x{i}", mats[i % 3]) for i in range(3)], episodes=4, seed=1)
    cfg = root / "tiny.yaml"
    cfg.write_text("features: {hidden: 8, latent: 4, epochs: 2, batch: 16}\n")
    ckpt, ckpt_with = root / "ae", root / "ae_with"
    assert train_mod.main(["features", "--data", str(data), "--out", str(ckpt), "--config", str(cfg), "--plain",
                          "--threads", "1"]) == 0
    assert train_mod.main(["features", "--data", str(data), "--out", str(ckpt_with), "--config", str(cfg),
                           "--window", "lift", "--plain", "--threads", "1"]) == 0
    return {"root": root, "data": data, "test": test, "ckpt": ckpt, "ckpt_with": ckpt_with}


def _fast_args(tiny: dict[str, Path], name: str) -> list[str]:
    out = tiny["root"] / name
    return ["perception", "--data", str(tiny["data"]), "--test-data", str(tiny["test"]), "--features",
            str(tiny["ckpt"]), "--report", str(out / "report.json"), "--out", str(out / "REPORT.md"),
            "--epochs", "5", "--bootstrap", "50", "--object-folds", "2", "--embedding", "pca", "--plain"]


def test_gws_eval_perception_end_to_end(tiny: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    args = _fast_args(tiny, "run") + ["--features-with-lift", str(tiny["ckpt_with"])]
    assert main(args) == 0
    out = tiny["root"] / "run"
    rep = json.loads((out / "report.json").read_text())
    for cells in (rep["material"]["windows"]["with_lift"], rep["material"]["windows"]["pre_lift"], rep["stability"]):
        for fname in FEATURES:
            assert {"deep", "svm", "deep_ci", "svm_ci", "n"} <= set(cells[fname])
    assert "trained on the with-lift window" in rep["encoders"]["with_lift"]
    assert str(tiny["ckpt_with"]) in rep["material"]["windows"]["with_lift"]["encoder"]
    assert rep["stability"]["n"] == 3 * 4 * 2 and rep["stability"]["majority_rate"] >= 50.0
    assert "deep" in rep["stability"]["autoencoder"]["with_lift"]  # the second checkpoint fed that column
    assert rep["with_lift_window"] == WITH_LIFT.describe()
    for png in ("material_confusion_with_lift.png", "material_confusion_pre_lift.png", "features_embedding.png",
                "reconstruction.png"):
        assert (out / png).stat().st_size > 1000
    assert rep["reconstruction"]["test"]["l2_n"] > 0
    text = (out / "REPORT.md").read_text()
    assert "| Auto-encoder (ours) | 85.92 |" in text
    assert "wrote" in capsys.readouterr().out


TIMINGS = {"created_utc", "timings_s", "fit_s", "transform_s", "transform_ms_per_interaction"}


def _without_timings(x: object) -> object:
    if isinstance(x, dict):
        return {k: _without_timings(v) for k, v in x.items() if k not in TIMINGS}
    if isinstance(x, list):
        return [_without_timings(v) for v in x]
    return x


def test_the_engine_returns_the_commands_report_and_neither_prints_nor_writes(
        tiny: dict[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    from gws.models.encoder import FeatureEncoder

    assert main(_fast_args(tiny, "engine") + ["--no-figures"]) == 0
    command = json.loads((tiny["root"] / "engine" / "report.json").read_text())
    capsys.readouterr()
    enc = FeatureEncoder.load(tiny["ckpt"])
    pre_w, with_w = windows_of(enc, None)
    train_pre, test_pre, train_with, test_with = (load_part(p, w) for w in (pre_w, with_w)
                                                  for p in (tiny["data"], tiny["test"]))
    settings = Settings(object_folds=2, bootstrap=50, embedding="pca", figures=False, deep={"epochs": 5},
                        svm={"solver": "liblinear"})
    before = sorted(p for p in tiny["root"].rglob("*"))
    monkeypatch.chdir(tmp_path)
    steps: list[tuple[str, int, int]] = []
    report = evaluate_perception(train_pre, test_pre, train_with, test_with, enc, None, settings,
                                 progress=lambda what, done, total: steps.append((what, done, total)),
                                 encoder_names={"pre_lift": str(tiny["ckpt"]), "with_lift": str(tiny["ckpt"])})
    assert capsys.readouterr() == ("", "")  # nothing printed
    assert list(tmp_path.iterdir()) == [] and sorted(p for p in tiny["root"].rglob("*")) == before  # nothing written
    # each step told as it starts, the steps done before it and the total (the object folds made: 2)
    assert [d for _, d, _ in steps] == list(range(len(steps))) and {t for *_, t in steps} == {len(steps)}
    assert steps[0][0] == "autoencoder features, pre-lift window" and len(steps) == step_count(settings, 2)
    # the command's JSON, less the checkpoint paths it adds and the timings
    assert command.pop("features") == str(tiny["ckpt"]) and command.pop("features_with_lift") is None
    assert list(report) == list(command) and "figures" not in report and "reconstruction" not in report
    assert _without_timings(json.loads(json.dumps(report))) == _without_timings(command)
    assert report["material"]["windows"]["pre_lift"]["autoencoder"]["held_out_objects"]["n"] == 60


def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    common = ["--report", str(tmp_path / "r.json"), "--out", str(tmp_path / "R.md")]
    assert main(["perception", "--data", str(tmp_path), "--test-data", str(tmp_path), "--features",
                 str(tmp_path / "nothing"), *common]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"gws-eval: {tmp_path / 'nothing'}: no such checkpoint folder"
    assert not (tmp_path / "R.md").exists()


def test_a_missing_dataset_is_one_line_and_exit_2(tiny: dict[str, Path], tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    args = ["perception", "--data", str(tmp_path / "none"), "--test-data", str(tiny["test"]), "--features",
            str(tiny["ckpt"]), "--out", str(tmp_path / "R.md")]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("gws-eval: ") and "none" in err[0]


# --- gws-collect --protocol test -------------------------------------------------------------------------
def test_the_test_protocol_plans_about_29_grasps_of_each_test_object() -> None:
    from gws.app.collect import config_files, parse_args
    from gws.app.config import load_config
    from gws.data.plan import make_plan
    from gws.sim_backend.object_set import load_object_set, reserved_random_urdf

    cfg = load_config(config_files(parse_args(["--out", "x", "--protocol", "test"])))
    plan = make_plan(cfg, cfg.sim.seed)
    per_object = Counter()
    for shard in plan:
        per_object[shard.object_name] += shard.interactions
        assert shard.collection == "set1" and all(e.regrasps == 1 for e in shard.episodes)
    test_set = load_object_set("test.yaml").objects
    assert sorted(per_object) == sorted(o.name for o in test_set) and len(per_object) == 20
    assert all(28 <= n <= 30 for n in per_object.values())
    assert 560 <= sum(per_object.values()) <= 600  # the paper: 580 trials
    assert not any(o.urdf and reserved_random_urdf(o.urdf) is not None for o in test_set)
    train_names = {o.name for o in load_object_set("train.yaml").objects}
    assert train_names.isdisjoint(per_object)


def test_a_config_is_laid_over_the_protocol(tmp_path: Path) -> None:
    from gws.app.collect import config_files, parse_args
    from gws.app.config import load_config
    from gws.data.plan import make_plan

    mine = tmp_path / "mine.yaml"
    mine.write_text("collect: {set1: {grasps: [1, 1], only: [mug, duck]}}\n")
    cfg = load_config(config_files(parse_args(["--out", "x", "--protocol", "test", "--config", str(mine)])))
    plan = make_plan(cfg, 0)
    assert sorted(s.object_name for s in plan) == ["duck", "mug"] and sum(s.interactions for s in plan) == 4


def test_an_unknown_protocol_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    from gws.app.collect import main as collect_main

    with pytest.raises(SystemExit) as e:
        collect_main(["--out", "x", "--protocol", "nope"])
    assert e.value.code == 2 and "--protocol nope: expected one of loop, test" in capsys.readouterr().err


def test_stability_is_also_reported_without_the_test_objects_that_have_a_near_twin_in_training(report: dict) -> None:
    s = report["stability"]
    assert s["no_twins"] == {"n": s["n"], "left_out": []}  # no synthetic object is a test object with a twin
    for fname in FEATURES:
        assert s[fname]["deep_no_twins"] == s[fname]["deep"] and s[fname]["svm_no_twins"] == s[fname]["svm"]
    train, test = synthetic(8, 12, seed=0), synthetic(4, 10, seed=1, prefix="test")
    names = test.objects.astype("<U16")
    names[names == "test0"] = "soft-ball"  # a test object whose near-twin (rubber-ball) is in training
    test = dataclasses.replace(test, objects=names)
    twinned = evaluate_perception(train, test, train, test, MeanEncoder(), None, FAST)["stability"]
    assert twinned["no_twins"] == {"n": 30, "left_out": ["soft-ball"]}
    assert 0 <= twinned["autoencoder"]["deep_no_twins"] <= 100
    text = markdown({**report, "stability": twinned})
    assert "without the test objects that have a near-twin in training (soft-ball; n = 30)" in text
