"""The haptic encoder of the tree's Encode node: H = M_ENC(O) from a ``gws-train features`` checkpoint.

:class:`FeatureEncoder` implements :class:`gws.skills.decisions.HapticEncoder`: ``encode(record)`` builds the
window of a live :class:`~gws.skills.interaction.GraspRecord` with the same function the training data was
built with (:func:`gws.models.window.window_record`), then runs the encoder. ``encode_batch`` and
``reconstruct_batch`` do the same for arrays (a dataset's windows), numpy in and out, without gradients.

``policy.encoder: {type: autoencoder, checkpoint: DIR}`` (:class:`~gws.models.settings.AutoencoderEncoderOptions`;
``checkpoint: default``: the shipped weights, :func:`~gws.models.checkpoint.resolve_checkpoint`) selects it;
:func:`build_autoencoder_encoder` loads the checkpoint when the tree is built and refuses, in
one line, one that does not fit the configuration (another window, sizes or sample rate).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from gws.models.autoencoder import ConditionalAutoencoder
from gws.models.checkpoint import WEIGHTS, CheckpointError, load_checkpoint, resolve_checkpoint, weights_digest
from gws.models.settings import AutoencoderConfig, AutoencoderEncoderOptions
from gws.models.training import KIND, MODEL_PREFIX, model_state
from gws.models.window import N_CONTROLS, N_HAPTICS, WindowSpec, rate_from_times, same_rate, window_record
from gws.skills.interaction import GraspRecord

__all__ = ["AutoencoderEncoderOptions", "FeatureEncoder", "build_autoencoder_encoder"]

class FeatureEncoder:
    """M_ENC of a trained conditional auto-encoder (and M_DEC, for reconstructions).

    ``name`` for the tree's display, ``window`` the window it encodes, ``latent`` the size of H, ``rate_hz``
    the sample rate of its training data, ``meta`` the checkpoint's metadata."""

    def __init__(self, model: ConditionalAutoencoder, window: WindowSpec, rate_hz: float, meta: dict[str, Any],
                 source: str | Path = "") -> None:
        self.model = model.eval()
        self.window = window
        self.latent = int(model.latent)
        self.rate_hz = float(rate_hz)
        self.steps = window.steps(self.rate_hz)
        self.meta = meta
        self.source = str(source)
        self.name = f"autoencoder ({Path(self.source).name or 'in memory'}, H {self.latent}-D)"

    @classmethod
    def load(cls, ckpt_dir: str | Path, expect: Mapping[str, Any] | None = None) -> FeatureEncoder:
        """The encoder of the checkpoint in ``ckpt_dir``; ``expect`` as :func:`~gws.models.checkpoint.load_checkpoint`
        takes it. Raises :class:`~gws.models.checkpoint.CheckpointError` (one line) when it does not fit."""
        ckpt_dir = Path(ckpt_dir)
        state, meta = load_checkpoint(ckpt_dir, expect={"kind": KIND, **dict(expect or {})})
        try:
            arch = meta["architecture"]
            window = WindowSpec(**arch["window"])
            cfg = AutoencoderConfig(window=window, hidden=int(arch["hidden"]), latent=int(arch["latent"]),
                                    layers=int(arch["layers"]))
            rate = float(meta["rate_hz"])
        except (KeyError, TypeError, ValueError) as e:
            raise CheckpointError(f"{ckpt_dir / 'meta.json'}: architecture or rate_hz unreadable ({e!r}): expected "
                                  "what gws-train features writes") from None
        for key, want in (("haptic_channels", N_HAPTICS), ("control_channels", N_CONTROLS)):
            if arch.get(key) != want:
                raise CheckpointError(f"{ckpt_dir / 'meta.json'}: architecture.{key} is {arch.get(key)!r}: "
                                      f"expected {want}")
        model = ConditionalAutoencoder.from_config(cfg)
        weights = model_state(state)
        wanted = {k: tuple(v.shape) for k, v in model.state_dict().items()}
        for name, shape in wanted.items():
            if name not in weights:
                raise CheckpointError(f"{ckpt_dir / WEIGHTS}: tensor {MODEL_PREFIX}{name} is missing: expected shape "
                                      f"{shape} (hidden {cfg.hidden}, latent {cfg.latent}, layers {cfg.layers})")
            if tuple(weights[name].shape) != shape:
                raise CheckpointError(f"{ckpt_dir / WEIGHTS}: tensor {MODEL_PREFIX}{name} has shape "
                                      f"{tuple(weights[name].shape)}: expected {shape} (hidden {cfg.hidden}, "
                                      f"latent {cfg.latent}, layers {cfg.layers})")
        extra = sorted(set(weights) - set(wanted))
        if extra:
            raise CheckpointError(f"{ckpt_dir / WEIGHTS}: unexpected tensors {', '.join(extra[:3])}: expected those "
                                  f"of a {cfg.layers}-layer auto-encoder")
        model.load_state_dict(weights, strict=True)
        return cls(model, window, rate, meta, ckpt_dir)

    @property
    def weights_digest(self) -> str:
        """:func:`~gws.models.checkpoint.weights_digest` of the weights, as that of their checkpoint (the
        identity a model trained on these features records, :mod:`gws.models.decisions`)."""
        return weights_digest({MODEL_PREFIX + k: v for k, v in self.model.state_dict().items()})

    # --- the HapticEncoder Protocol ------------------------------------------------------------------------
    def encode(self, record: GraspRecord) -> np.ndarray:
        """H (latent,) float32 of one live grasp record's window."""
        rate = rate_from_times(record.t)
        if rate is not None and not same_rate(rate, self.rate_hz):
            raise ValueError(f"{self.name}: the record is sampled at {rate:g} Hz, the encoder was trained at "
                             f"{self.rate_hz:g} Hz")
        w = window_record(record, self.window, self.rate_hz)
        return self.encode_batch(w.haptics[None], w.controls[None], np.array([w.length]))[0]

    # --- arrays ------------------------------------------------------------------------------------------
    def _tensors(self, haptics: np.ndarray, controls: np.ndarray,
                 lengths: np.ndarray) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        h = np.asarray(haptics, np.float32)
        c = np.asarray(controls, np.float32)
        if h.ndim != 3 or h.shape[2] != N_HAPTICS or c.shape != h.shape[:2] + (N_CONTROLS,):
            raise ValueError(f"haptics {h.shape} and controls {c.shape}: expected (N, L, {N_HAPTICS}) and "
                             f"(N, L, {N_CONTROLS})")
        return (torch.from_numpy(np.ascontiguousarray(h)), torch.from_numpy(np.ascontiguousarray(c)),
                torch.from_numpy(np.asarray(lengths, np.int64).reshape(-1)))

    @torch.no_grad()
    def encode_batch(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray,
                     batch: int = 512) -> np.ndarray:
        """H (N, latent) float32 of windows (N, L, 12) / (N, L, 6) / (N,)."""
        h, c, n = self._tensors(haptics, controls, lengths)
        out = [self.model.encode(h[i:i + batch], c[i:i + batch], n[i:i + batch]) for i in range(0, len(n), batch)]
        return (torch.cat(out) if out else torch.zeros((0, self.latent))).numpy().astype(np.float32)

    @torch.no_grad()
    def reconstruct_batch(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray,
                          batch: int = 512) -> np.ndarray:
        """The reconstructed haptics (N, L, 12) float32, in newtons."""
        h, c, n = self._tensors(haptics, controls, lengths)
        out = [self.model.reconstruct(h[i:i + batch], c[i:i + batch], n[i:i + batch])
               for i in range(0, len(n), batch)]
        return (torch.cat(out) if out else torch.zeros(h.shape)).numpy().astype(np.float32)


def build_autoencoder_encoder(options: AutoencoderEncoderOptions, config: Any) -> FeatureEncoder:
    """``policy.encoder: {type: autoencoder}``: the checkpoint's encoder, checked against the configuration's
    ``features:`` section (window and sizes) and its sensors' rate. The process's torch then runs on one
    thread: one window at a time is fastest so (0.46 ms against 0.69 ms on two, bench/bench_encode.py)."""
    if not options.checkpoint:
        raise CheckpointError("policy.encoder.checkpoint is empty: expected the folder gws-train features wrote, "
                              "or default")
    path = resolve_checkpoint(options.checkpoint, "features")
    try:
        encoder = FeatureEncoder.load(path)
    except CheckpointError as e:
        raise CheckpointError(f"policy.encoder.checkpoint: {e}") from None
    meta_path = path / "meta.json"
    features = getattr(config, "features", None)
    if features is not None:
        arch = encoder.meta["architecture"]
        for key, want in (("window", asdict(features.window)), ("hidden", features.hidden),
                          ("latent", features.latent), ("layers", features.layers)):
            if arch.get(key) != want:
                raise CheckpointError(f"{meta_path}: trained with architecture.{key} = {arch.get(key)!r}: expected "
                                      f"the config's features.{key} = {want!r}")
    rate = getattr(getattr(config, "sensors", None), "rate_hz", None)
    if rate is not None and not same_rate(rate, encoder.rate_hz):
        raise CheckpointError(f"{meta_path}: trained on data sampled at {encoder.rate_hz:g} Hz: expected the "
                              f"sensors' {float(rate):g} Hz (sensors.rate_hz)")
    torch.set_num_threads(1)
    return encoder
