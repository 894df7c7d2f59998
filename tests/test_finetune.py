"""Fine-tuning (``gws-train ... --init``) and mixing datasets (``--mix``, ``--mix-ratio``): a run starts
from the given weights and their normalisation, records them and refuses to continue a run started from
others; weights of another kind or architecture are refused in one line; the held-out episodes of a mixed
run are the own dataset's alone, and about ``ratio`` times its training interactions come from the other."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from gws.app.train import main
from gws.data.dataset import HapticDataset, mixed_split
from gws.models.checkpoint import SHIPPED, load_checkpoint, weights_digest
from gws.models.training import MODEL_PREFIX

TINY = "features: {hidden: 16, latent: 4, epochs: 2, batch: 4, threads: 1, held_out: 0.3, lr: 0.01}\n"


@pytest.fixture(scope="module")
def trained(tiny_reference: Path, tmp_path_factory: pytest.TempPathFactory) -> SimpleNamespace:
    """A tiny features checkpoint trained from random weights on the tiny reference collection."""
    root = tmp_path_factory.mktemp("finetune")
    (root / "tiny.yaml").write_text(TINY)
    base = root / "base"
    assert main(["features", "--data", str(tiny_reference), "--out", str(base), "--config", str(root / "tiny.yaml"),
                 "--plain"]) == 0
    return SimpleNamespace(ds=tiny_reference, config=root / "tiny.yaml", base=base)


def _features(t: SimpleNamespace, out: Path, *extra: str) -> list[str]:
    return ["features", "--data", str(t.ds), "--out", str(out), "--config", str(t.config), "--plain", *extra]


def _model(path: Path) -> dict[str, torch.Tensor]:
    return {k: v for k, v in load_checkpoint(path)[0].items() if k.startswith(MODEL_PREFIX)}


def test_features_fine_tune_from_the_given_weights_and_keep_their_normalisation(trained, tmp_path: Path,
                                                                                capsys) -> None:
    base = _model(trained.base)
    tuned, fresh = tmp_path / "tuned", tmp_path / "fresh"
    assert main(_features(trained, tuned, "--init", str(trained.base), "--epochs", "1")) == 0
    assert f"from {trained.base} (" in capsys.readouterr().out
    assert main(_features(trained, fresh, "--epochs", "1")) == 0
    _, meta = load_checkpoint(tuned)
    assert meta["training"]["init"] == {"path": str(trained.base), "digest": weights_digest(base),
                                        "trained_on": load_checkpoint(trained.base)[1]["dataset"]["digest"]}
    assert load_checkpoint(fresh)[1]["training"]["init"] is None
    after = _model(tuned)
    for key in ("model.mean", "model.std"):  # the normalisation is the initial weights' own
        assert torch.equal(after[key], base[key])
    moved = [k for k in base if not torch.equal(after[k], base[k])]
    assert moved, "one epoch of fine-tuning left every weight as it was"
    # it started from the trained weights: its first epoch's loss is below a random start's
    first = meta["history"][0]["loss"]
    assert first < load_checkpoint(fresh)[1]["history"][0]["loss"]
    # the same folder without --init (or with other weights) is another run: refused in one line
    assert main(_features(trained, tuned, "--epochs", "2")) == 2
    err = capsys.readouterr().err.strip()
    assert "was started from the initial weights" in err and "this run from random ones (--init)" in err
    assert len(err.splitlines()) == 1
    assert main(_features(trained, tuned, "--init", str(trained.base), "--epochs", "2")) == 0
    assert load_checkpoint(tuned)[1]["epoch"] == 2


def test_init_refuses_weights_of_another_kind_or_architecture_in_one_line(trained, tmp_path: Path, capsys) -> None:
    assert main(_features(trained, tmp_path / "a", "--init", str(SHIPPED / "stability"))) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"gws-train: --init {SHIPPED / 'stability'}: holds a 'stability_net' checkpoint: expected "
                          "a conditional_autoencoder") and len(err.splitlines()) == 1
    assert main(_features(trained, tmp_path / "b", "--init")) == 2  # the shipped features: 64 units, latent 32
    err = capsys.readouterr().err.strip()
    assert "weights of another architecture: hidden 64 (this run 16), latent 32 (this run 4)" in err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_the_shipped_stability_net_fine_tunes_on_a_dataset(trained, tmp_path: Path) -> None:
    """``--init`` alone: the shipped weights of the net, on the shipped features (one short epoch)."""
    out = tmp_path / "stability"
    assert main(["stability", "--data", str(trained.ds), "--features", "default", "--out", str(out), "--init",
                 "--epochs", "1", "--plain"]) == 0
    _, meta = load_checkpoint(out)
    assert meta["training"]["init"]["digest"] == weights_digest(load_checkpoint(SHIPPED / "stability")[0])
    assert meta["training"]["init"]["path"] == str(SHIPPED / "stability")


def test_a_mixed_run_holds_out_the_own_episodes_only(trained, tmp_path: Path) -> None:
    out = tmp_path / "mixed"
    assert main(_features(trained, out, "--mix", str(trained.ds), "--mix-ratio", "0.5", "--epochs", "1")) == 0
    _, meta = load_checkpoint(out)
    own = HapticDataset(trained.ds)
    split = own.split_by_episode(0.3, seed=0)
    d = meta["dataset"]
    assert d["held_out"] == len(split.test) and d["windows"] == 2 * len(own)
    assert len(split.train) + 0.5 * len(split.train) - 3 <= d["train"] <= len(split.train) + len(own)
    assert "mix ratio 0.5" in d["source"]


def test_mixed_split_takes_whole_episodes_of_the_other_by_ratio() -> None:
    episode = np.repeat(np.arange(20), 3)  # 20 episodes of 3 interactions; 0-9 our own, 10-19 the other's
    data = SimpleNamespace(episode=episode)
    own = episode < 10
    split = mixed_split(data, own, 0.2, seed=1, ratio=0.5)  # type: ignore[arg-type]
    assert set(split.test) <= set(np.flatnonzero(own)) and len(split.test) == 6  # 2 own episodes held out
    other = [i for i in split.train if not own[i]]
    assert len(other) == 12  # 0.5 x 24 own training interactions, in whole episodes of 3
    assert all(np.isin(np.flatnonzero(episode == episode[i]), split.train).all() for i in other)
    assert len(mixed_split(data, own, 0.2, seed=1, ratio=10.0).train) == 24 + 30  # all of the other's
    assert len(mixed_split(data, own, 0.2, seed=1, ratio=0.0).train) == 24
    with pytest.raises(ValueError, match=r"--mix-ratio -1: expected a number >= 0"):
        mixed_split(data, own, 0.2, seed=1, ratio=-1.0)  # type: ignore[arg-type]
