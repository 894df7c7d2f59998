"""Training the conditional auto-encoder: seeded, deterministic on the CPU, resumable from its last checkpoint.

:func:`train_autoencoder` takes the windows as numpy arrays (the app layer loads the dataset and computes its
content digest) and a checkpoint folder. After every epoch it saves the weights, the optimizer's state and
the history there (:mod:`gws.models.checkpoint`), so a run that is killed continues, when started again with
the same configuration and data, from the last finished epoch, and ends with the same weights, bit for bit,
as one that never stopped: the initial weights come from ``seed``, each epoch's batch order from
``(seed, epoch)`` alone, torch runs with deterministic algorithms on a fixed number of threads, and Adam's
moments are saved. A folder that holds another configuration's or another dataset's checkpoint is refused.

Per epoch: the training loss (normalised MSE), the training reconstruction error (the running value over
the epoch's batches, each measured before its own update) and the held-out one (after the epoch), both in
newtons (:class:`~gws.models.autoencoder.ReconstructionError`). At the end, both errors again over the
whole splits with the final weights: the checkpoint's ``metrics``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from gws.models.autoencoder import (
    AutoencoderConfig,
    ConditionalAutoencoder,
    ErrorAccumulator,
    ReconstructionError,
    loss_terms,
    normalisation,
    reconstruction_error,
)
from gws.models.checkpoint import (
    META,
    OPTIMIZER_PREFIX,
    WEIGHTS,
    CheckpointError,
    State,
    jsonable,
    load_checkpoint,
    save_checkpoint,
    weights_digest,
)

KIND = "conditional_autoencoder"
MODEL_PREFIX = "model."


@dataclass
class EpochResult:
    epoch: int
    """1-based."""
    loss: float
    train: ReconstructionError
    held_out: ReconstructionError | None
    seconds: float

    def as_dict(self) -> dict[str, Any]:
        return {"epoch": self.epoch, "loss": self.loss, "train": self.train.as_dict(),
                "held_out": None if self.held_out is None else self.held_out.as_dict(), "seconds": self.seconds}


@dataclass
class TrainingData:
    """The windows (N, L, 12) / (N, L, 6) / (N,) of a dataset, its train / held-out indices, and what the
    checkpoint records of it (content digest, sample rate, where it came from)."""

    haptics: np.ndarray
    controls: np.ndarray
    lengths: np.ndarray
    train: np.ndarray
    held_out: np.ndarray
    digest: str
    rate_hz: float
    source: str = ""


@dataclass(frozen=True)
class InitialWeights:
    """Weights a training starts from instead of random ones (``gws-train ... --init DIR``: fine-tuning a
    trained model, the shipped one by default, on another dataset). The optimiser starts afresh; the
    normalisation of the inputs stays the one the weights were trained with."""

    path: str
    state: dict[str, torch.Tensor]
    """The model's tensors (no optimiser state), as ``model.state_dict()`` holds them."""
    digest: str
    """:func:`~gws.models.checkpoint.weights_digest` of the weights: part of the run's identity."""
    trained_on: str | None
    """The content digest of the dataset the weights were trained on."""

    def as_meta(self) -> dict[str, Any]:
        return {"path": self.path, "digest": self.digest, "trained_on": self.trained_on}


def initial_weights(path: str | Path, kind: str, architecture: dict[str, Any]) -> InitialWeights:
    """The checkpoint in ``path`` as :class:`InitialWeights` for a model of ``kind`` and ``architecture``
    (the new run's): CheckpointError naming ``--init`` when it is of another kind or shape."""
    path = Path(path)
    try:
        state, meta = load_checkpoint(path)
    except CheckpointError as e:
        raise CheckpointError(f"--init {path}: {e}") from None
    if meta.get("kind") != kind:
        raise CheckpointError(f"--init {path}: holds a {meta.get('kind')!r} checkpoint: expected a {kind}")
    theirs, ours = meta.get("architecture"), jsonable(architecture)
    if theirs != ours:
        keys = sorted(k for k in set(theirs or {}) | set(ours) if (theirs or {}).get(k) != ours.get(k))
        diff = ", ".join(f"{k} {(theirs or {}).get(k)!r} (this run {ours.get(k)!r})" for k in keys)
        raise CheckpointError(f"--init {path}: weights of another architecture: {diff}: expected the same sizes "
                              "and window to fine-tune")
    return InitialWeights(str(path), model_state(state), weights_digest(state),
                          meta.get("dataset", {}).get("digest"))


def start_weights(model: torch.nn.Module, init: InitialWeights | None) -> bool:
    """Loads ``init`` into ``model`` (True), or does nothing without one (False)."""
    if init is None:
        return False
    try:
        model.load_state_dict(init.state, strict=True)
    except RuntimeError as e:
        first = str(e).strip().splitlines()
        raise CheckpointError(f"--init {init.path}: does not fit the model: {' '.join(first[:2])}") from None
    return True


def init_problem(meta: dict[str, Any], init: InitialWeights | None) -> str | None:
    """Why a checkpoint's run cannot be continued with ``init`` (None: it can): a run started from other
    initial weights, or from none, is another run."""
    theirs = (meta.get("training", {}).get("init") or {}).get("digest")
    ours = None if init is None else init.digest
    if theirs == ours:
        return None
    what = "random initial weights" if theirs is None else f"the initial weights {theirs}"
    return f"was started from {what}, this run from {'random ones' if ours is None else ours} (--init)"


def configure_torch(threads: int) -> None:
    """Deterministic CPU torch on ``threads`` threads (process-wide)."""
    torch.set_num_threads(int(threads))
    torch.use_deterministic_algorithms(True)


def _identity_problem(meta: dict[str, Any], cfg: AutoencoderConfig, data: TrainingData) -> str | None:
    if meta.get("kind") != KIND:
        return f"holds a {meta.get('kind')!r} checkpoint, not a {KIND}"
    theirs = meta.get("training", {}).get("identity", {})
    for key, ours in cfg.identity().items():
        if theirs.get(key) != jsonable(ours):
            return f"was trained with features.{key} = {theirs.get(key)!r}, this run has {jsonable(ours)!r}"
    digest = meta.get("dataset", {}).get("digest")
    if digest != data.digest:
        return f"was trained on the dataset with content digest {digest}, this one's is {data.digest}"
    return None


def resume_state(out_dir: Path, cfg: AutoencoderConfig, data: TrainingData,
                 init: InitialWeights | None = None) -> tuple[State, dict[str, Any]] | None:
    """The checkpoint in ``out_dir`` to continue from (None: start afresh); raises CheckpointError when it
    belongs to another configuration, dataset or initial weights, or the folder holds something else."""
    if not (out_dir / WEIGHTS).exists():
        if out_dir.exists() and not out_dir.is_dir():
            raise CheckpointError(f"{out_dir}: is a file: expected a checkpoint folder (new, empty, or gws-train's)")
        return None
    state, meta = load_checkpoint(out_dir, repair=True)  # a kill between its two files: the weights' copy
    problem = _identity_problem(meta, cfg, data) or init_problem(meta, init)
    if problem:
        raise CheckpointError(f"{out_dir / META}: this checkpoint folder {problem}: expected the same "
                              "configuration and dataset to continue (or use another --out)")
    return state, meta


def train_autoencoder(cfg: AutoencoderConfig, data: TrainingData, out_dir: str | Path, *,
                      init: InitialWeights | None = None,
                      on_batch: Callable[[int, int, int, float], None] | None = None,
                      on_epoch: Callable[[EpochResult, dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Trains (or continues training) the auto-encoder into ``out_dir``; returns the final metadata.

    ``init``: start from these weights (and their normalisation) instead of random ones, a fresh optimiser.
    ``on_batch(epoch, batch, n_batches, loss)`` after every step, ``on_epoch(result, meta)`` after every epoch's
    checkpoint is written."""
    out_dir = Path(out_dir)
    if len(data.train) == 0:
        raise ValueError("no training windows: the split left every episode out")
    configure_torch(cfg.threads)
    resumed = resume_state(out_dir, cfg, data, init)
    torch.manual_seed(int(cfg.seed))
    model = ConditionalAutoencoder.from_config(cfg)
    optim = torch.optim.Adam(model.parameters(), lr=float(cfg.lr))
    haptics = torch.from_numpy(np.ascontiguousarray(data.haptics, np.float32))
    controls = torch.from_numpy(np.ascontiguousarray(data.controls, np.float32))
    lengths = torch.from_numpy(np.asarray(data.lengths, np.int64))
    train_idx = torch.from_numpy(np.asarray(data.train, np.int64))
    if resumed is None and not start_weights(model, init):
        mean, std = normalisation(data.haptics[data.train], data.lengths[data.train])
        model.set_normalisation(mean, std)
    history, start_epoch, spent = resume_progress(model, optim, resumed, out_dir)
    meta = _meta(cfg, data, history, start_epoch, spent, init)
    n_batches = -(-len(train_idx) // int(cfg.batch))
    for epoch in range(start_epoch, int(cfg.epochs)):
        t0 = time.perf_counter()
        model.train()
        order = train_idx[torch.randperm(len(train_idx), generator=torch.Generator().manual_seed(
            int(cfg.seed) * 1_000_003 + epoch))]
        acc, loss_sum, entries = ErrorAccumulator(), 0.0, 0.0
        for b in range(n_batches):
            idx = order[b * int(cfg.batch):(b + 1) * int(cfg.batch)]
            h, c, n = haptics[idx], controls[idx], lengths[idx]
            loss, recon, count = loss_terms(model, h, c, n)
            optim.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.grad_clip > 0:
                torch.nn.utils.clip_grad_norm_(model.parameters(), float(cfg.grad_clip))
            optim.step()
            with torch.no_grad():
                acc.add(recon.detach() * model.std + model.mean, h, n)
            value = loss.item()
            loss_sum += value * float(count)
            entries += float(count)
            if on_batch is not None:
                on_batch(epoch + 1, b + 1, n_batches, value)
        held = (reconstruction_error(model, data.haptics[data.held_out], data.controls[data.held_out],
                                     data.lengths[data.held_out]) if len(data.held_out) else None)
        seconds = time.perf_counter() - t0
        result = EpochResult(epoch + 1, loss_sum / max(entries, 1.0), acc.result(), held, seconds)
        history.append(result.as_dict())
        spent += seconds
        meta = _meta(cfg, data, history, epoch + 1, spent, init)
        if epoch + 1 == int(cfg.epochs):
            meta["metrics"] = _final_metrics(model, data)
        save_checkpoint(out_dir, training_state(model, optim), meta)
        if on_epoch is not None:
            on_epoch(result, meta)
    if "metrics" not in meta:  # already complete when started: the saved metadata stands
        meta = load_checkpoint(out_dir)[1] if (out_dir / META).exists() else meta
    return meta


def _final_metrics(model: ConditionalAutoencoder, data: TrainingData) -> dict[str, Any]:
    train = reconstruction_error(model, data.haptics[data.train], data.controls[data.train], data.lengths[data.train])
    out: dict[str, Any] = {"train": train.as_dict(), "held_out": None}
    if len(data.held_out):
        out["held_out"] = reconstruction_error(model, data.haptics[data.held_out], data.controls[data.held_out],
                                               data.lengths[data.held_out]).as_dict()
    return out


def _meta(cfg: AutoencoderConfig, data: TrainingData, history: list[dict[str, Any]], epoch: int,
          spent: float, init: InitialWeights | None = None) -> dict[str, Any]:
    return {
        "kind": KIND,
        "config": asdict(cfg),
        "architecture": cfg.architecture(),
        "rate_hz": float(data.rate_hz),
        "steps": int(data.haptics.shape[1]),
        "training": {"identity": cfg.identity(), "complete": epoch >= int(cfg.epochs),
                     "init": None if init is None else init.as_meta()},
        "dataset": {"digest": data.digest, "source": data.source, "windows": int(len(data.lengths)),
                    "train": int(len(data.train)), "held_out": int(len(data.held_out))},
        "epoch": int(epoch),
        "history": history,
        "training_seconds": float(spent),
    }


def training_state(model: torch.nn.Module, optim: torch.optim.Optimizer) -> dict[str, torch.Tensor]:
    """The tensors of a training checkpoint: the model's (``model.``) and Adam's moments (``optimizer.``)."""
    state = {MODEL_PREFIX + k: v for k, v in model.state_dict().items()}
    params = list(model.parameters())
    for i, p in enumerate(params):
        for k, v in optim.state.get(p, {}).items():
            state[f"{OPTIMIZER_PREFIX}{i}.{k}"] = torch.as_tensor(v).clone()
    return state


def model_state(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The model's own tensors of a training checkpoint's state (the optimizer's left out)."""
    return {k[len(MODEL_PREFIX):]: v for k, v in state.items() if k.startswith(MODEL_PREFIX)}


def resume_progress(model: torch.nn.Module, optim: torch.optim.Optimizer,
                    resumed: tuple[dict[str, Any], dict[str, Any]] | None,
                    out_dir: Any) -> tuple[list[dict[str, Any]], int, float]:
    """(history, first epoch to run, seconds spent so far) of a run: a fresh one's, or a resumed one's with
    its weights and optimiser state loaded into ``model`` and ``optim``."""
    if resumed is None:
        return [], 0, 0.0
    state, meta = resumed
    load_training_state(model, optim, state, out_dir)
    return list(meta.get("history", [])), int(meta.get("epoch", 0)), float(meta.get("training_seconds", 0.0))


def load_training_state(model: torch.nn.Module, optim: torch.optim.Optimizer, state: dict[str, torch.Tensor],
                        out_dir: Path) -> None:
    """Puts a :func:`training_state` back into ``model`` and ``optim``; CheckpointError when it does not fit."""
    try:
        model.load_state_dict(model_state(state), strict=True)
    except RuntimeError as e:
        first = str(e).strip().splitlines()
        raise CheckpointError(f"{out_dir / WEIGHTS}: does not fit the model: {' '.join(first[:2])}") from None
    params = list(model.parameters())
    for i, p in enumerate(params):
        entries = {k.split(".", 2)[2]: v for k, v in state.items() if k.startswith(f"{OPTIMIZER_PREFIX}{i}.")}
        if entries:
            optim.state[p] = {k: v.clone() for k, v in entries.items()}
