"""The perception evaluation's data and protocol (:mod:`gws.app.perception_eval`): a dataset's interactions
over one window as arrays (:class:`Part`), what the evaluation needs of the auto-encoder (:class:`Encoder`),
the two windows it measures on, and the splits: episodes for the paper's 80/20 protocol, object folds for the
objects-held-out column."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from gws.data.dataset import HapticDataset, hold_out_episodes


class EvalInputError(ValueError):
    """Bad input to the evaluation: the message names the dataset, checkpoint or option."""


@dataclass
class Part:
    """The interactions of one dataset over one window, as arrays."""

    haptics: np.ndarray
    controls: np.ndarray
    lengths: np.ndarray
    success: np.ndarray
    """(N,) int 0/1."""
    material: np.ndarray
    """(N,) index into MATERIAL_CLASSES, -1 unknown."""
    episode: np.ndarray
    objects: np.ndarray
    """(N,) object names."""
    rate_hz: float = 100.0
    """Steps per second of the windows (the records' rate over the window's downsampling)."""
    source: str = ""

    def __len__(self) -> int:
        return int(self.lengths.shape[0])

    def take(self, idx: np.ndarray) -> Part:
        return dataclasses.replace(self, haptics=self.haptics[idx], controls=self.controls[idx],
                                   lengths=self.lengths[idx], success=self.success[idx],
                                   material=self.material[idx], episode=self.episode[idx],
                                   objects=self.objects[idx])

    def describe(self) -> str:
        return (f"{self.source}: {len(self)} interactions, {len(np.unique(self.episode))} episodes, "
                f"{len(np.unique(self.objects))} objects, success {100 * self.success.mean():.1f} %")


def load_part(path: str | Path, window: Any) -> Part:
    """A dataset folder (or record file) over ``window`` (a :class:`~gws.models.window.WindowSpec`)."""
    ds = HapticDataset(path, window=window)
    return Part(haptics=ds.haptics, controls=ds.controls, lengths=ds.lengths,
                success=ds.success.astype(np.int64), material=ds.material, episode=ds.episode,
                objects=np.asarray(ds.objects), rate_hz=float(ds.rate_hz) / int(window.downsample), source=str(path))


class Extractor(Protocol):
    """A feature type: fitted on the training interactions without labels, then applied to any
    (:mod:`gws.models.baselines`, :class:`EncoderFeatures`)."""

    def fit(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray) -> Any: ...

    def transform(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray) -> np.ndarray: ...


class Encoder(Protocol):
    """What the evaluation needs of :class:`gws.models.encoder.FeatureEncoder`."""

    window: Any

    def encode_batch(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray) -> np.ndarray: ...

    def reconstruct_batch(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray) -> np.ndarray: ...


@dataclass
class EncoderFeatures:
    """The auto-encoder's H as a feature extractor (learned already: ``fit`` does nothing)."""

    encoder: Encoder

    def fit(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray) -> EncoderFeatures:
        return self

    def transform(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        return np.asarray(self.encoder.encode_batch(haptics, controls, lengths), np.float32)


def windows_of(enc_pre: Encoder, enc_with: Encoder | None) -> tuple[Any, Any]:
    """(pre-lift window, with-lift window): the pre-lift encoder's, and the second encoder's or, without
    one, :data:`~gws.models.window.WITH_LIFT` at the pre-lift encoder's downsampling."""
    from gws.models.window import WITH_LIFT

    pre = enc_pre.window
    with_lift = enc_with.window if enc_with is not None else dataclasses.replace(WITH_LIFT, downsample=pre.downsample)
    return pre, with_lift


def episode_split(episode: np.ndarray, train_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(train, test) indices: ``train_fraction`` of the episodes (all their interactions) to train on."""
    n_eps = len(np.unique(episode))
    n_test = max(1, int(round((1.0 - train_fraction) * n_eps)))
    if n_test >= n_eps:
        raise EvalInputError(f"{n_eps} episodes: too few to hold {100 * (1 - train_fraction):.0f} % out")
    split = hold_out_episodes(episode, n_test, seed)
    return split.train, split.test


def object_folds(objects: np.ndarray, material: np.ndarray, folds: int, seed: int) -> np.ndarray:
    """Per interaction its fold (0..k-1): every object in one fold, each material's objects spread over the
    folds (shuffled with ``seed``), so each fold holds about 1/k of each material's objects."""
    names = np.unique(objects)
    k = max(2, min(folds, len(names)))
    mat_of = {n: int(material[objects == n][0]) for n in names}
    rng = np.random.default_rng(seed)
    fold_of: dict[str, int] = {}
    offset = 0
    for m in sorted(set(mat_of.values())):
        members = [n for n in names if mat_of[n] == m]
        rng.shuffle(members)
        for i, n in enumerate(members):
            fold_of[n] = (offset + i) % k
        offset += len(members)
    return np.array([fold_of[o] for o in objects], np.int64)
