"""M_stability and pi_regrasp: the paper's applied-bin loss, training that learns, resumes and refuses foreign
folders, the runtime plug-ins and their builders' refusals, gws-train stability / regrasp on a tiny
collection, and the shipped default weights."""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path

import numpy as np
import pytest
import torch

from gws.app.collection import collect
from gws.app.config import build_policy, load_config
from gws.app.train import main
from gws.app.wiring import tree_parts
from gws.data.dataset import content_digest
from gws.hal.types import GraspPose, GripperMode
from gws.models.autoencoder import AutoencoderConfig
from gws.models.checkpoint import (
    SHIPPED,
    CheckpointError,
    export_checkpoint,
    load_checkpoint,
    resolve_checkpoint,
    weights_digest,
)
from gws.models.decision_training import (
    choose_threshold,
    regrasp_data,
    resume_decision,
    stability_data,
    train_decision,
)
from gws.models.decisions import (
    REGRASP_KIND,
    STABILITY_KIND,
    LearnedRegrasp,
    LearnedStability,
    RegraspNet,
    applied_bin_loss,
)
from gws.models.encoder import FeatureEncoder
from gws.models.settings import DecisionNetConfig
from gws.models.training import TrainingData, train_autoencoder
from gws.models.window import WindowSpec
from gws.planners.grasp_sampler import REGRASP_BINS, REGRASP_LIMITS, adjustment_bins, bin_centres, bins_adjustment
from gws.skills.interaction import GraspRecord

SMALL = DecisionNetConfig(hidden=[16], dropout=0.0, epochs=25, batch=16, lr=0.01, weight_decay=0.0, held_out=0.3,
                          threads=1)
TINY_AE = AutoencoderConfig(window=WindowSpec(length_s=0.2), hidden=8, latent=3, epochs=1, batch=4, threads=1)
TINY_FEATURES = "features: {hidden: 8, latent: 3, epochs: 1, batch: 4, threads: 1, window: {length_s: 0.2}}\n"


def _record(success: bool = True) -> GraspRecord:
    n = 330
    t = (np.arange(n) + 0.5) / 100.0
    controls = np.zeros((n, 4), np.float32)
    controls[:, 0] = 1
    controls[:, 1:] = np.clip((t[:, None] - 0.3) * 300, 0, 120)
    haptics = np.random.default_rng(0).normal(0, 0.2, (n, 12)).astype(np.float32) + (t[:, None] > 0.6) * 8
    return GraspRecord(pose=GraspPose(0.7, 0.0, 0.85, 0.0), mode=GripperMode.BASIC, t=t, haptics=haptics,
                       controls=controls, events={"approach": 0.0, "close": 0.3, "lift": 1.8, "hold": 2.8},
                       success=success)


# --- the loss and the bins ---------------------------------------------------------------------------------------
def test_the_loss_gives_gradient_only_to_the_applied_bins() -> None:
    rng = np.random.default_rng(0)
    logits = torch.tensor(rng.normal(size=(6, 4, REGRASP_BINS)), dtype=torch.float32, requires_grad=True)
    bins = torch.tensor(rng.integers(0, REGRASP_BINS, (6, 4)))
    labels = torch.tensor([1, 0, 1, 1, 0, 0], dtype=torch.float32)
    loss = applied_bin_loss(logits, bins, labels)
    loss.backward()
    assert logits.grad is not None
    applied = torch.zeros_like(logits, dtype=torch.bool)
    applied.scatter_(2, bins.unsqueeze(-1), True)
    assert torch.all(logits.grad[~applied] == 0)
    assert torch.all(logits.grad[applied] != 0)
    # d/dz BCE(sigmoid(z), y) = sigmoid(z) - y, averaged over the batch
    picked = logits.detach().gather(2, bins.unsqueeze(-1)).squeeze(-1)
    torch.testing.assert_close(logits.grad[applied].view(6, 4), (torch.sigmoid(picked) - labels[:, None]) / 6)
    manual = -(labels[:, None] * torch.log(torch.sigmoid(picked))
               + (1 - labels[:, None]) * torch.log(1 - torch.sigmoid(picked))).sum(1).mean()
    torch.testing.assert_close(loss.detach(), manual)


def test_bins_and_adjustments_round_trip_within_the_limits() -> None:
    every = np.array(list(itertools.product(range(REGRASP_BINS), repeat=4)))
    adj = bins_adjustment(every)
    assert adj.shape == (REGRASP_BINS**4, 4)
    assert np.all(np.abs(adj) < REGRASP_LIMITS)
    np.testing.assert_array_equal(adjustment_bins(adj), every)
    np.testing.assert_allclose(bin_centres()[:, REGRASP_BINS // 2], 0.0, atol=1e-12)  # the middle bin: no change
    x = np.random.default_rng(1).uniform(-REGRASP_LIMITS, REGRASP_LIMITS, (500, 4))
    back = bins_adjustment(adjustment_bins(x))
    assert np.all(np.abs(back - x) <= REGRASP_LIMITS / REGRASP_BINS + 1e-12)  # within half a bin width


# --- training ----------------------------------------------------------------------------------------------------
def _episodes(n: int, per: int = 2) -> np.ndarray:
    return np.repeat(np.arange(n // per), per)


def _split(episode: np.ndarray, held: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    eps = np.unique(episode)
    test = np.random.default_rng(0).choice(eps, int(round(held * len(eps))), replace=False)
    mask = np.isin(episode, test)
    return np.flatnonzero(~mask), np.flatnonzero(mask)


def _separable_stability(n: int = 400) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(2)
    H = rng.normal(size=(n, 6)).astype(np.float32) * [3, 1, 1, 1, 1, 1] + 5
    return H, (H[:, 0] + 0.5 * H[:, 1] > 5).astype(np.float32), _episodes(n)


def test_stability_training_learns_a_separable_label_and_chooses_a_threshold(tmp_path: Path) -> None:
    H, y, ep = _separable_stability()
    train, held = _split(ep)
    data = stability_data(H, y, train, held, "d1g", {"digest": "f1"})
    meta = train_decision(STABILITY_KIND, SMALL, data, tmp_path / "s")
    m = meta["metrics"]
    assert m["held_out"]["accuracy_at_0.5"] > 0.9 and m["held_out"]["auc"] > 0.97
    assert m["held_out"]["majority_baseline"]["accuracy"] < 0.8  # the label is not one class
    t = meta["threshold"]
    assert 0.05 <= t["value"] <= 0.95 and t["held_out_accuracy"] >= m["held_out"]["accuracy_at_0.5"]
    assert meta["history"][-1]["loss"] < meta["history"][0]["loss"]
    assert meta["dataset"]["digest"] == "d1g" and meta["features"]["digest"] == "f1"


def test_the_threshold_is_the_most_accurate_one_nearest_a_half() -> None:
    p = np.array([0.1, 0.2, 0.3, 0.7, 0.8])
    y = np.array([0, 0, 1, 1, 1])
    t = choose_threshold(p, y)
    assert 0.2 <= t["value"] < 0.3 and t["held_out_accuracy"] == 1.0
    assert t["precision"] == 1.0 and t["recall"] == 1.0
    assert choose_threshold(np.array([0.2, 0.8]), np.array([0, 1]))["value"] == 0.5  # every t in [0.2, 0.8): 0.5


def _separable_regrasp(n: int = 600) -> tuple[np.ndarray, ...]:
    """Pairs (initial grasp, re-grasp): the re-grasp succeeds when its dx bin is 4 and H[0] > 0 of the grasp
    before, or its dx bin is 0 and H[0] < 0; the other dimensions do not matter."""
    rng = np.random.default_rng(3)
    H = rng.normal(size=(2 * n, 4)).astype(np.float32)
    previous = np.tile([-1, 0], n) + np.repeat(np.arange(n) * 2, 2) * np.tile([0, 1], n)
    adjustment = np.full((2 * n, 4), np.nan, np.float32)
    adjustment[1::2] = rng.uniform(-REGRASP_LIMITS, REGRASP_LIMITS, (n, 4))
    b = adjustment_bins(adjustment[1::2])
    h = H[0::2, 0]
    success = np.zeros(2 * n, np.float32)
    success[1::2] = ((b[:, 0] == 4) & (h > 0)) | ((b[:, 0] == 0) & (h < 0))
    return H, success, previous, adjustment, np.repeat(np.arange(n), 2)


def test_regrasp_training_learns_which_bin_succeeds(tmp_path: Path) -> None:
    H, success, previous, adjustment, ep = _separable_regrasp()
    train, held = _split(ep)
    data = regrasp_data(H, success, previous, adjustment, train, held, "d", {"digest": "f"})
    assert len(data.labels) == 600 and data.bins is not None and data.bins.shape == (600, 4)
    np.testing.assert_array_equal(data.features, H[0::2])  # x = H of the grasp before
    cfg = dataclasses.replace(SMALL, hidden=[32], epochs=40)
    meta = train_decision(REGRASP_KIND, cfg, data, tmp_path / "r")
    state, _ = load_checkpoint(tmp_path / "r")
    net = RegraspNet(4, [32])
    net.load_state_dict({k[6:]: v for k, v in state.items() if k.startswith("model.")})
    policy = LearnedRegrasp(net)
    choices = []
    for h in H[0::2][data.held_out]:
        d = policy.adjustment(h, _record(), np.random.default_rng())
        assert policy.last_bins is not None and policy.last_probabilities is not None
        assert policy.last_probabilities.shape == (4, REGRASP_BINS)
        np.testing.assert_allclose(d, bins_adjustment(policy.last_bins))
        choices.append(policy.last_bins[0])
    want = np.where(H[0::2][data.held_out, 0] > 0, 4, 0)
    assert np.mean(np.array(choices) == want) > 0.85
    held_m = meta["metrics"]["held_out"]
    dx = held_m["per_dimension"][0]
    assert dx["agree_success_rate"] > 2 * held_m["success_rate"]  # the off-line estimate sees the gain


def test_grasps_let_go_before_the_lift_give_no_label_but_may_be_the_grasp_before() -> None:
    H = np.arange(12, dtype=np.float32).reshape(6, 2)
    success = np.array([0, 1, 0, 1, 0, 0], np.float32)
    previous = np.array([-1, 0, -1, 2, -1, 4])
    adjustment = np.where(previous[:, None] >= 0, 0.01, np.nan) * np.ones((6, 4))
    labelled = np.array([False, True, True, True, True, False])
    train, held = np.array([0, 1, 2, 3]), np.array([4, 5])
    s = stability_data(H, success, train, held, "d", {"digest": "f"}, labelled=labelled)
    np.testing.assert_array_equal(s.features, H[1:5])
    np.testing.assert_array_equal(s.train, [0, 1, 2]) and np.testing.assert_array_equal(s.held_out, [3])
    assert s.info["unlabelled"] == 2
    r = regrasp_data(H, success, previous, adjustment, train, held, "d", {"digest": "f"}, labelled=labelled)
    np.testing.assert_array_equal(r.features, H[[0, 2]])  # the unlabelled initial grasp is an input
    np.testing.assert_array_equal(r.labels, [1, 1])  # the unlabelled re-grasp 5 is no sample
    np.testing.assert_array_equal(r.after_failure, [False, True])  # grasp 0 has no label, grasp 2 failed
    assert r.info["unlabelled_regrasps"] == 1 and len(r.held_out) == 0


def test_an_interrupted_run_resumes_to_the_same_weights(tmp_path: Path) -> None:
    H, y, ep = _separable_stability(200)
    train, held = _split(ep)
    data = stability_data(H, y, train, held, "d", {"digest": "f"})
    cfg = dataclasses.replace(SMALL, epochs=4, dropout=0.3)  # dropout too draws the same masks after a resume
    train_decision(STABILITY_KIND, cfg, data, tmp_path / "whole")

    class Kill(KeyboardInterrupt):
        pass

    def kill(result, meta) -> None:  # noqa: ANN001
        if result.epoch == 2:
            raise Kill

    with pytest.raises(Kill):
        train_decision(STABILITY_KIND, cfg, data, tmp_path / "cut", on_epoch=kill)
    assert load_checkpoint(tmp_path / "cut")[1]["epoch"] == 2
    meta = train_decision(STABILITY_KIND, cfg, data, tmp_path / "cut")
    a, b = load_checkpoint(tmp_path / "whole")[0], load_checkpoint(tmp_path / "cut")[0]
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    assert meta["epoch"] == 4 and len(meta["history"]) == 4


def test_a_folder_of_another_run_is_refused(tmp_path: Path) -> None:
    H, y, ep = _separable_stability(100)
    train, held = _split(ep)
    data = stability_data(H, y, train, held, "d", {"digest": "f", "source": "feats-A"})
    cfg = dataclasses.replace(SMALL, epochs=1)
    train_decision(STABILITY_KIND, cfg, data, tmp_path / "s")
    with pytest.raises(CheckpointError, match=r"decisions.stability.seed = 0, this run has 4"):
        resume_decision(STABILITY_KIND, tmp_path / "s", dataclasses.replace(cfg, seed=4), data)
    other = dataclasses.replace(data, features_info={"digest": "g", "source": "feats-B"})
    with pytest.raises(CheckpointError, match=r"features with weights digest f \(feats-A\), these are g"):
        resume_decision(STABILITY_KIND, tmp_path / "s", cfg, other)
    with pytest.raises(CheckpointError, match=r"dataset with content digest d, this one's is e"):
        resume_decision(STABILITY_KIND, tmp_path / "s", cfg, dataclasses.replace(data, digest="e"))
    with pytest.raises(CheckpointError, match=r"holds a 'stability_net' checkpoint, not a regrasp_net"):
        resume_decision(REGRASP_KIND, tmp_path / "s", cfg, data)
    assert resume_decision(STABILITY_KIND, tmp_path / "s", dataclasses.replace(cfg, epochs=9), data) is not None


# --- the runtime plug-ins and their builders -----------------------------------------------------------------
def _features_checkpoint(out: Path, seed: int = 0) -> Path:
    rng = np.random.default_rng(0)
    steps = TINY_AE.window.steps(100.0)
    haptics = rng.normal(0, 2, (12, steps, 12)).astype(np.float32)
    controls = np.zeros((12, steps, 6), np.float32)
    controls[:, :, 0] = 1
    data = TrainingData(haptics, controls, np.full(12, steps), np.arange(10), np.arange(10, 12), "dg", 100.0)
    train_autoencoder(dataclasses.replace(TINY_AE, seed=seed), data, out)
    return out


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Two tiny features checkpoints (A, B) and a stability and a re-grasp checkpoint trained on A's digest."""
    root = tmp_path_factory.mktemp("decisions")
    a = _features_checkpoint(root / "feat_a")
    b = _features_checkpoint(root / "feat_b", seed=1)
    info = {"digest": FeatureEncoder.load(a).weights_digest, "source": str(a)}
    rng = np.random.default_rng(4)
    H = rng.normal(size=(80, 3)).astype(np.float32)
    ep = _episodes(80)
    train, held = _split(ep)
    cfg = dataclasses.replace(SMALL, epochs=2)
    train_decision(STABILITY_KIND, cfg, stability_data(H, (H[:, 0] > 0).astype(np.float32), train, held, "d", info),
                   root / "stab")
    previous = np.where(np.arange(80) % 2 == 1, np.arange(80) - 1, -1)
    adjustment = np.where(previous[:, None] >= 0, rng.uniform(-REGRASP_LIMITS, REGRASP_LIMITS, (80, 4)), np.nan)
    train_decision(REGRASP_KIND, cfg, regrasp_data(H, rng.integers(0, 2, 80).astype(np.float32), previous,
                                                   adjustment, train, held, "d", info), root / "regr")
    return {"a": a, "b": b, "stab": root / "stab", "regr": root / "regr", "root": root}


def _config(tmp_path: Path, encoder: str, stability: str = "lift_test", regrasp: str = "random"):  # noqa: ANN202
    path = tmp_path / "policy.yaml"
    path.write_text(TINY_FEATURES + f"policy: {{encoder: {encoder}, stability: {stability}, regrasp: {regrasp}}}\n")
    return load_config(path)


def test_the_builders_load_the_checkpoints_and_decide_from_the_features(trained, tmp_path: Path) -> None:
    cfg = _config(tmp_path, f"{{type: autoencoder, checkpoint: {trained['a']}}}",
                  f"{{type: learned, checkpoint: {trained['stab']}}}",
                  f"{{type: learned, checkpoint: {trained['regr']}}}")
    parts = tree_parts(cfg)
    stab, regr = parts.stability, parts.regrasp
    assert isinstance(stab, LearnedStability) and isinstance(regr, LearnedRegrasp)
    assert stab.after_lift is False and stab.threshold == load_checkpoint(trained["stab"])[1]["threshold"]["value"]
    assert torch.get_num_threads() == 1
    h = parts.encoder.encode(_record())
    # the decisions read the features only, never the simulator's success label
    assert stab.probability(h, _record(True)) == stab.probability(h, _record(False))
    assert 0.0 <= stab.probability(h, _record()) <= 1.0
    d = regr.adjustment(h, _record(True), np.random.default_rng(0))
    assert d.shape == (4,) and np.all(np.abs(d) < regr.limits)
    assert np.any(np.isclose(d[:, None], bin_centres(regr.limits)), axis=1).all()  # bin centres of the step range
    np.testing.assert_array_equal(d, regr.adjustment(h, _record(False), np.random.default_rng(1)))
    with pytest.raises(ValueError, match="no haptic features"):
        stab.probability(None, _record())
    with pytest.raises(ValueError, match="no haptic features"):
        regr.adjustment(None, _record(), np.random.default_rng(0))


def test_the_builders_refuse_other_features_in_one_line_naming_the_file(trained, tmp_path: Path) -> None:
    stab = f"{{type: learned, checkpoint: {trained['stab']}}}"
    cases = [
        (_config(tmp_path, f"{{type: autoencoder, checkpoint: {trained['b']}}}", stab),
         rf"{trained['stab']}/meta.json: trained on the features of {trained['a']} .* "
         rf"policy.encoder.checkpoint = '{trained['b']}' .*expected the features checkpoint it was trained on"),
        (_config(tmp_path, "none", stab),
         rf"{trained['stab']}/meta.json: decides on the haptic features H, but policy.encoder is {{type: none}}: "
         rf"expected policy.encoder: {{type: autoencoder"),
        (_config(tmp_path, "none", f"{{type: learned, checkpoint: {trained['root'] / 'nothing'}}}"),
         rf"policy.stability.checkpoint: {trained['root'] / 'nothing'}: no such checkpoint folder"),
        (_config(tmp_path, "none", f"{{type: learned, checkpoint: {trained['regr']}}}"),
         rf"{trained['regr']}/meta.json: kind is 'regrasp_net': expected 'stability_net'"),
    ]
    for cfg, message in cases:
        with pytest.raises(CheckpointError, match=message) as e:
            build_policy(cfg.policy.stability, cfg)
        assert "\n" not in str(e.value)
    cfg = _config(tmp_path, f"{{type: autoencoder, checkpoint: {trained['b']}}}",
                  regrasp=f"{{type: learned, checkpoint: {trained['regr']}}}")
    with pytest.raises(CheckpointError, match=rf"{trained['regr']}/meta.json: trained on the features of"):
        build_policy(cfg.policy.regrasp, cfg)


def test_an_exported_checkpoint_keeps_the_weights_and_their_digest(trained, tmp_path: Path) -> None:
    state, meta = load_checkpoint(trained["stab"])
    export_checkpoint(trained["stab"], tmp_path / "shipped")
    small, small_meta = load_checkpoint(tmp_path / "shipped")
    assert not any(k.startswith("optimizer.") for k in small) and any(k.startswith("optimizer.") for k in state)
    assert weights_digest(small) == weights_digest(state)
    assert small_meta["saved_utc"] == meta["saved_utc"] and small_meta["exported"]["from"] == str(trained["stab"])
    assert resolve_checkpoint("default", "stability") == SHIPPED / "stability"
    assert resolve_checkpoint(str(tmp_path), "regrasp") == tmp_path


# --- gws-train stability / regrasp on a tiny collection, and the shipped weights -------------------------------
@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory, tiny_protocol: Path) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("train_decisions")
    collect(load_config(tiny_protocol), root / "ds", seed=7, workers=1)
    overlay = root / "tiny.yaml"
    overlay.write_text("features: {hidden: 8, latent: 4, epochs: 2, batch: 4, threads: 1, held_out: 0.3}\n"
                       "decisions:\n  stability: {hidden: [16, 8], epochs: 3, batch: 4, held_out: 0.3}\n"
                       "  regrasp: {hidden: [8], epochs: 3, batch: 4, held_out: 0.3}\n")
    assert main(["features", "--data", str(root / "ds"), "--out", str(root / "feat"), "--config", str(overlay),
                 "--plain"]) == 0
    return {"ds": root / "ds", "config": overlay, "features": root / "feat"}


@pytest.mark.parametrize("net", ["stability", "regrasp"])
def test_gws_train_writes_a_checkpoint_continues_and_refuses_another_run(tiny, tmp_path: Path, capsys,
                                                                         net: str) -> None:
    out = tmp_path / net
    args = [net, "--data", str(tiny["ds"]), "--features", str(tiny["features"]), "--out", str(out),
            "--config", str(tiny["config"]), "--plain"]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "(the features' own)" in text and "epoch 3/3: loss" in text and f"gws-train {net}: {out}: 3 epochs" in text
    state, meta = load_checkpoint(out)
    assert meta["kind"] == f"{net}_net" and meta["command"].startswith(f"gws-train {net} --data")
    assert meta["dataset"]["digest"] == content_digest(tiny["ds"])
    assert meta["features"]["digest"] == FeatureEncoder.load(tiny["features"]).weights_digest
    assert (out / "training_curve.png").read_bytes()[:4] == b"\x89PNG"
    if net == "stability":
        assert meta["dataset"]["samples"] == 18 and "majority_baseline" in meta["metrics"]["held_out"]
    else:
        assert meta["dataset"]["samples"] == meta["dataset"]["regrasps"] == 11
        assert len(meta["metrics"]["held_out"]["agreement"]) == 5
    assert main(args + ["--epochs", "4"]) == 0
    assert "continuing" in capsys.readouterr().out and load_checkpoint(out)[1]["epoch"] == 4
    assert main(args + ["--seed", "3"]) == 2
    err = capsys.readouterr().err.strip()
    assert f"decisions.{net}.seed = 0, this run has 3" in err and len(err.splitlines()) == 1
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("mine")
    assert main([*args[:6], str(foreign), *args[7:]]) == 2
    assert "no checkpoint" in capsys.readouterr().err and sorted(p.name for p in foreign.iterdir()) == ["thesis.tex"]
    assert main([*args[:4], str(tmp_path / "nowhere"), *args[5:]]) == 2
    assert "--features" in capsys.readouterr().err


def test_the_shipped_weights_build_and_decide() -> None:
    for kind in ("features", "stability", "regrasp"):
        assert (SHIPPED / kind / "weights.safetensors").is_file() and (SHIPPED / kind / "meta.json").is_file()
    cfg = load_config().with_overrides(policy={
        "encoder": build_policy_options("encoder"), "stability": build_policy_options("stability"),
        "regrasp": build_policy_options("regrasp")})
    enc, stab, regr = (build_policy(getattr(cfg.policy, k), cfg) for k in ("encoder", "stability", "regrasp"))
    assert stab.name.startswith("M_stability (shipped") and 0.05 <= stab.threshold <= 0.95
    h = enc.encode(_record())
    assert 0.0 <= stab.probability(h, _record()) <= 1.0
    assert np.all(np.abs(regr.adjustment(h, _record(), np.random.default_rng(0))) < regr.limits)
    np.testing.assert_allclose(regr.limits, [0.025, 0.025, 0.1, np.pi / 2])  # the chosen step range by default
    from gws.planners.policies import NoEncoderOptions

    bare = load_config().with_overrides(policy={"encoder": NoEncoderOptions(),
                                                "stability": build_policy_options("stability")})
    with pytest.raises(CheckpointError, match=r"expected policy.encoder: \{type: autoencoder, checkpoint: default\}"):
        build_policy(bare.policy.stability, bare)


def build_policy_options(name: str):  # noqa: ANN201
    from gws.models.settings import AutoencoderEncoderOptions, LearnedRegraspOptions, LearnedStabilityOptions

    return {"encoder": AutoencoderEncoderOptions, "stability": LearnedStabilityOptions,
            "regrasp": LearnedRegraspOptions}[name](checkpoint="default")


def test_gws_train_joins_datasets_given_twice(tiny, tmp_path: Path) -> None:
    """--data twice: the datasets are joined (twice the pairs), the digest is that of the pair, in order."""
    from gws.app.train import joined_digest

    out = tmp_path / "both"
    args = ["regrasp", "--data", str(tiny["ds"]), "--data", str(tiny["ds"]), "--features", str(tiny["features"]),
            "--out", str(out), "--config", str(tiny["config"]), "--plain"]
    assert main(args) == 0
    _, meta = load_checkpoint(out)
    assert meta["dataset"]["samples"] == 22
    assert meta["dataset"]["digest"] == joined_digest([tiny["ds"], tiny["ds"]]) != content_digest(tiny["ds"])
    assert joined_digest([tiny["ds"]]) == content_digest(tiny["ds"])


def test_the_step_range_scales_the_chosen_bins_centre_and_reaches_the_tree_through_both_regrasp_types() -> None:
    from gws.models.belief_options import BeliefRegraspOptions, build_belief_regrasp
    from gws.models.settings import PAPER_STEP, LearnedRegraspOptions

    cfg = load_config().with_overrides(policy={"encoder": build_policy_options("encoder")})
    enc = build_policy(cfg.policy.encoder, cfg)
    h = enc.encode(_record())
    paper = build_policy(LearnedRegraspOptions(checkpoint="default", **PAPER_STEP), cfg)
    wide = build_policy(LearnedRegraspOptions(checkpoint="default", step_xy=0.04, step_z=0.06, step_yaw_deg=90.0), cfg)
    d_paper = paper.adjustment(h, _record(), np.random.default_rng(0))
    d_wide = wide.adjustment(h, _record(), np.random.default_rng(0))
    np.testing.assert_array_equal(paper.last_bins, wide.last_bins)  # the same decision ...
    np.testing.assert_allclose(d_paper, bins_adjustment(paper.last_bins))  # ... the paper's range by default
    np.testing.assert_allclose(d_wide, d_paper * np.array([0.04, 0.04, 0.06, np.pi / 2]) / REGRASP_LIMITS)
    belief = build_belief_regrasp(BeliefRegraspOptions(step_z=0.06), cfg)
    np.testing.assert_allclose(belief.inner.limits, [0.025, 0.025, 0.06, np.pi / 2])
    with pytest.raises(ValueError, match="4 positive half-ranges"):
        LearnedRegrasp(paper.net, limits=[0.025, 0.025, 0.0, 0.7])


def test_a_step_range_out_of_its_bounds_is_one_line_naming_the_key() -> None:
    from gws.config import ConfigError

    with pytest.raises(ConfigError, match=r"policy\.regrasp\.step_z = 0\.5 is out of range: expected a number in "
                                          r"\[0\.005, 0\.1\]"):
        load_config(None, ["policy.regrasp.step_z=0.5"])


def test_the_evaluations_learned_and_belief_conditions_take_the_configurations_step_range() -> None:
    from gws.app.grasping_units import condition_config

    cfg = load_config(None, ["policy.regrasp.step_z=0.06", "policy.regrasp.step_xy=0.04"])
    checkpoints = {"features": "default", "stability": "default", "regrasp": "default"}
    for kind in ("learned", "belief"):
        spec = {"stability": "learned", "regrasp": kind, "initial": "random", "max_trials": 4}
        options = condition_config(cfg, spec, checkpoints).policy.regrasp
        assert (options.type, options.step_xy, options.step_z, options.step_yaw_deg) == (kind, 0.04, 0.06, 90.0)
