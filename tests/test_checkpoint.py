"""Checkpoints: safetensors weights and JSON metadata round-trip; a checkpoint that does not fit is one
CheckpointError line naming the file; a pickle is never executed; the encoder policy loads and checks
its checkpoint when the tree is built."""

from __future__ import annotations

import json
import os
import pickle
from pathlib import Path

import numpy as np
import pytest
import torch

from gws.app.config import build_policy, load_config
from gws.models.checkpoint import META, WEIGHTS, CheckpointError, load_checkpoint, save_checkpoint
from gws.models.encoder import FeatureEncoder
from gws.models.settings import AutoencoderConfig
from gws.models.training import TrainingData, train_autoencoder
from gws.models.window import WindowSpec


class Payload:
    """Unpickling this creates the marker file: the proof that a pickle ran."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):  # noqa: ANN204
        return (os.system, (f"touch {self.marker}",))


def _state() -> dict[str, torch.Tensor]:
    return {"a.weight": torch.arange(6, dtype=torch.float32).reshape(2, 3), "a.bias": torch.tensor([1.5, -2.0])}


def test_round_trip_keeps_tensors_and_metadata(tmp_path: Path) -> None:
    save_checkpoint(tmp_path / "ck", _state(), {"config": {"latent": 4}, "dataset": {"digest": "abc"},
                                                "metrics": {"rms_n": 0.5}})
    assert sorted(p.name for p in (tmp_path / "ck").iterdir()) == sorted([WEIGHTS, META])  # no temporary file left
    state, meta = load_checkpoint(tmp_path / "ck", expect={"config.latent": 4, "dataset.digest": "abc"},
                                  shapes={"a.weight": (2, 3)})
    for k, v in _state().items():
        assert torch.equal(state[k], v)
    assert meta["metrics"] == {"rms_n": 0.5} and meta["format"] == "gws-checkpoint"
    assert meta["gws_version"] and meta["saved_utc"].endswith("Z")
    assert json.loads((tmp_path / "ck" / META).read_text()) == meta


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"expect": {"config.latent": 8}}, r"meta.json: config.latent is 4: expected 8"),
    ({"expect": {"config.window": {"end": "lift"}}}, r"meta.json: config.window is missing: expected"),
    ({"shapes": {"a.weight": (3, 3)}}, r"weights.safetensors: tensor a.weight has shape \(2, 3\): expected \(3, 3\)"),
    ({"shapes": {"b.weight": (1,)}}, r"weights.safetensors: tensor b.weight is missing"),
])
def test_what_does_not_fit_is_one_line_naming_the_file(tmp_path: Path, kwargs: dict, message: str) -> None:
    save_checkpoint(tmp_path, _state(), {"config": {"latent": 4}})
    with pytest.raises(CheckpointError, match=message) as e:
        load_checkpoint(tmp_path, **kwargs)
    assert "\n" not in str(e.value) and str(tmp_path) in str(e.value)


def test_missing_unreadable_and_mismatched_files_are_refused(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match="no such checkpoint folder"):
        load_checkpoint(tmp_path / "nowhere")
    save_checkpoint(tmp_path / "a", _state(), {"n": 1})
    save_checkpoint(tmp_path / "b", _state(), {"n": 2})
    (tmp_path / "a" / META).write_text("{not json")
    with pytest.raises(CheckpointError, match=r"a/meta.json: unreadable: expected JSON"):
        load_checkpoint(tmp_path / "a")
    (tmp_path / "a" / META).write_bytes((tmp_path / "b" / META).read_bytes())  # another save's metadata
    with pytest.raises(CheckpointError, match="does not belong to weights.safetensors"):
        load_checkpoint(tmp_path / "a")
    # a save killed between its two files: the trainer's repair takes the copy inside the weights
    assert load_checkpoint(tmp_path / "a", repair=True)[1]["n"] == 1
    assert load_checkpoint(tmp_path / "a")[1]["n"] == 1
    (tmp_path / "b" / META).unlink()
    with pytest.raises(CheckpointError, match="meta.json: missing"):
        load_checkpoint(tmp_path / "b")


def test_a_pickle_payload_is_refused_and_never_executed(tmp_path: Path) -> None:
    marker = tmp_path / "PWNED"
    evil = pickle.dumps(Payload(marker))
    # 1. a weights.safetensors that is really a pickle
    ck = tmp_path / "ck"
    save_checkpoint(ck, _state(), {"n": 1})
    (ck / WEIGHTS).write_bytes(evil)
    with pytest.raises(CheckpointError, match="not a safetensors file .it starts like a pickle") as e:
        load_checkpoint(ck)
    assert str(ck / WEIGHTS) in str(e.value)
    # 2. a torch-style .pt beside the metadata instead of the safetensors
    (ck / WEIGHTS).unlink()
    (ck / "weights.pt").write_bytes(evil)
    with pytest.raises(CheckpointError, match="weights.safetensors: missing.*weights.pt may hold a pickle"):
        load_checkpoint(ck)
    # 3. a good checkpoint with a pickle next to it: loads, and the pickle is never opened
    save_checkpoint(ck, _state(), {"n": 1})
    state, _ = load_checkpoint(ck)
    assert torch.equal(state["a.bias"], _state()["a.bias"])
    with pytest.raises(CheckpointError):
        FeatureEncoder.load(ck)  # not an auto-encoder's checkpoint
    assert not marker.exists()
    pickle.loads(evil)  # the payload is real: unpickling it does create the marker
    assert marker.exists()


def _tiny_checkpoint(out: Path, cfg: AutoencoderConfig) -> Path:
    rng = np.random.default_rng(0)
    steps = cfg.window.steps(100.0)
    haptics = rng.normal(0, 2, (12, steps, 12)).astype(np.float32)
    controls = np.zeros((12, steps, 6), np.float32)
    controls[:, :, 0] = 1
    lengths = np.full(12, steps)
    data = TrainingData(haptics, controls, lengths, np.arange(10), np.arange(10, 12), "d1g35t", 100.0, "synthetic")
    train_autoencoder(cfg, data, out)
    return out


TINY = AutoencoderConfig(window=WindowSpec(length_s=0.2), hidden=8, latent=3, epochs=1, batch=4, threads=1)


def test_the_encoder_policy_loads_and_checks_its_checkpoint_when_built(tmp_path: Path) -> None:
    ck = _tiny_checkpoint(tmp_path / "ck", TINY)
    features = ("features: {hidden: 8, latent: 3, epochs: 1, batch: 4, threads: 1, window: {length_s: 0.2}}\n")
    good = tmp_path / "good.yaml"
    good.write_text(features + f"policy: {{encoder: {{type: autoencoder, checkpoint: {ck}}}}}\n")
    cfg = load_config(good)
    enc = build_policy(cfg.policy.encoder, cfg)
    assert isinstance(enc, FeatureEncoder) and enc.latent == 3 and enc.window == TINY.window
    assert "autoencoder" in enc.name
    # another latent size in the config than the checkpoint has
    other = tmp_path / "other.yaml"
    other.write_text(features.replace("latent: 3", "latent: 32") +
                     f"policy: {{encoder: {{type: autoencoder, checkpoint: {ck}}}}}\n")
    cfg = load_config(other)
    expected = r"meta.json: trained with architecture.latent = 3: expected the config's features.latent = 32"
    with pytest.raises(CheckpointError, match=expected) as e:
        build_policy(cfg.policy.encoder, cfg)
    assert "\n" not in str(e.value)
    # another window
    cfg = load_config(good).with_overrides(features={"window": WindowSpec(length_s=0.4)})
    with pytest.raises(CheckpointError, match="architecture.window = .* expected the config's features.window"):
        build_policy(cfg.policy.encoder, cfg)
    # another sensor rate
    cfg = load_config(good).with_overrides(sensors={"rate_hz": 200.0})
    with pytest.raises(CheckpointError, match="sampled at 100 Hz: expected the sensors' 200 Hz"):
        build_policy(cfg.policy.encoder, cfg)
    # a missing checkpoint
    missing = tmp_path / "missing.yaml"
    missing.write_text(features + f"policy: {{encoder: {{type: autoencoder, checkpoint: {tmp_path / 'no'}}}}}\n")
    cfg = load_config(missing)
    with pytest.raises(CheckpointError, match="no such checkpoint folder"):
        build_policy(cfg.policy.encoder, cfg)


def test_weights_of_the_wrong_shape_are_named(tmp_path: Path) -> None:
    ck = _tiny_checkpoint(tmp_path / "ck", TINY)
    state, meta = load_checkpoint(ck)
    state["model.to_latent.weight"] = torch.zeros(5, 8)
    clean = {k: v for k, v in meta.items() if k not in ("format", "format_version", "gws_version", "git_commit",
                                                          "saved_utc")}
    save_checkpoint(ck, state, clean)
    with pytest.raises(CheckpointError, match=r"tensor model.to_latent.weight has shape \(5, 8\): expected \(3, 8\)"):
        FeatureEncoder.load(ck)
