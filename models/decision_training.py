"""Training M_stability and pi_regrasp on the features H: seeded, deterministic on the CPU, resumable.

The inputs are H of a dataset's interactions (computed once by the features checkpoint's encoder, in the app
layer, which also splits the episodes): :func:`stability_data` takes every labelled interaction (not the
grasps let go before the lift, which have no label), label = its success; :func:`regrasp_data` takes every
labelled re-grasp i, with x = H of the grasp it adjusted (``previous[i]``, labelled or not), the bins of the
adjustment applied (:func:`~gws.planners.grasp_sampler.adjustment_bins`) and y = the re-grasp's own success.
:func:`train_decision` trains either net into a checkpoint folder with the conventions of
:mod:`gws.models.training`: a checkpoint after every epoch (weights, Adam's moments, history), a run that is
killed continues from its last epoch to the same weights bit for bit (initial weights from ``seed``, each
epoch's batch order and dropout from ``(seed, epoch)``, fixed threads, deterministic algorithms), and a
folder of another kind, configuration, dataset or features checkpoint is refused.

Final metrics (the checkpoint's ``metrics``; the held-out split is whole episodes, by default the features'
own held-out ones, so the encoder never saw them either):

* stability: loss and accuracy at 0.5 on both splits, the held-out AUC, the majority baseline (the training
  split's majority class, scored on the held-out episodes), and the p_threshold (:func:`choose_threshold`):
  the value of a grid 0.05, 0.06, ..., 0.95 that maximizes the held-out accuracy (ties: the one nearest 0.5),
  with its accuracy, precision and recall. It is chosen on the same episodes it is scored on, so that
  accuracy is optimistic by the grid's freedom; the accuracy at 0.5 beside it is not.
* re-grasp (:func:`regrasp_metrics`): the held-out loss; per dimension the policy's arg-max bins (how often
  each is chosen) and the held-out success rate of each applied bin; and an off-line estimate of what the
  policy gains: the held-out success rate of the re-grasps whose applied bins agree with the policy's arg-max
  bins on k of the 4 dimensions (k = 0..4) and per dimension, against the rate of all re-grasps, the same
  for the re-grasps after a failed grasp (the ones the loop makes), and the same against a constant policy
  (per dimension the bin of the highest training success rate), which tells what the features add.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from gws.models.checkpoint import META, WEIGHTS, CheckpointError, jsonable, load_checkpoint, save_checkpoint
from gws.models.decisions import (
    DIMENSIONS,
    REGRASP_KIND,
    STABILITY_KIND,
    RegraspNet,
    StabilityNet,
    applied_bin_loss,
    best_bins,
)
from gws.models.settings import DecisionNetConfig
from gws.models.training import (
    InitialWeights,
    configure_torch,
    init_problem,
    resume_progress,
    start_weights,
    training_state,
)
from gws.planners.grasp_sampler import REGRASP_BINS, adjustment_bins

KINDS = {"stability": STABILITY_KIND, "regrasp": REGRASP_KIND}
"""gws-train's command -> the checkpoint kind."""
DIMENSION_NAMES = ("dx", "dy", "dz", "dtheta")
THRESHOLD_GRID = np.round(np.arange(0.05, 0.951, 0.01), 2)
EVAL_BATCH = 1024


@dataclass
class DecisionData:
    """The samples of one net: ``features`` (N, D) float32, ``labels`` (N,) 0/1, the train / held-out
    indices, and what the checkpoint records: the dataset's content ``digest`` and ``source``, ``features``
    (the features checkpoint: its weights ``digest``, ``source``, window, rate), ``info`` (counts, split).
    Re-grasp samples also have ``bins`` (N, 4), the applied adjustment's bins, and ``after_failure`` (N,),
    whether the grasp it adjusted failed."""

    features: np.ndarray
    labels: np.ndarray
    train: np.ndarray
    held_out: np.ndarray
    digest: str
    features_info: dict[str, Any]
    source: str = ""
    bins: np.ndarray | None = None
    after_failure: np.ndarray | None = None
    info: dict[str, Any] = field(default_factory=dict)


def stability_data(H: np.ndarray, success: np.ndarray, train: np.ndarray, held_out: np.ndarray, digest: str,
                   features_info: dict[str, Any], source: str = "",
                   labelled: np.ndarray | None = None) -> DecisionData:
    """Every labelled interaction: x = its H, y = its success; the split as given (indices of interactions).
    ``labelled`` (N,) bool: False for a grasp let go before the lift (it has no label; default: all have)."""
    n = len(success)
    keep = np.arange(n) if labelled is None else np.flatnonzero(np.asarray(labelled, bool))
    position = np.full(n, -1, np.int64)
    position[keep] = np.arange(len(keep))

    def mapped(idx: np.ndarray) -> np.ndarray:
        p = position[np.asarray(idx, np.int64)]
        return p[p >= 0]

    return DecisionData(np.asarray(H, np.float32)[keep], np.asarray(success, np.float32)[keep], mapped(train),
                        mapped(held_out), digest, features_info, source,
                        info={"interactions": int(n), "unlabelled": int(n - len(keep))})


def regrasp_data(H: np.ndarray, success: np.ndarray, previous: np.ndarray, adjustment: np.ndarray,
                 train: np.ndarray, held_out: np.ndarray, digest: str, features_info: dict[str, Any],
                 source: str = "", labelled: np.ndarray | None = None) -> DecisionData:
    """Every labelled re-grasp i (``previous[i] >= 0``): x = H[previous[i]], bins = adjustment_bins(adjustment[i]),
    y = success[i]; a pair is held out when its re-grasp is (``train`` / ``held_out`` index interactions, an
    episode stays on one side, so the grasp before it too). The grasp before may be unlabelled (let go before
    the lift, as the loop does); ``after_failure`` marks the pairs whose grasp before was labelled a failure."""
    previous = np.asarray(previous, np.int64)
    lab = np.ones(len(previous), bool) if labelled is None else np.asarray(labelled, bool)
    regrasps = np.flatnonzero((previous >= 0) & lab)
    before = previous[regrasps]
    adj = np.asarray(adjustment, np.float64)[regrasps]
    if not np.isfinite(adj).all():
        raise ValueError(f"{int((~np.isfinite(adj).all(axis=1)).sum())} re-grasps without a finite adjustment")
    success = np.asarray(success, np.float32)
    return DecisionData(
        np.asarray(H, np.float32)[before], success[regrasps], np.flatnonzero(np.isin(regrasps, train)),
        np.flatnonzero(np.isin(regrasps, held_out)), digest, features_info, source, bins=adjustment_bins(adj),
        after_failure=lab[before] & (success[before] < 0.5),
        info={"interactions": int(len(success)), "regrasps": int((previous >= 0).sum()),
              "unlabelled_regrasps": int(((previous >= 0) & ~lab).sum())})


@dataclass
class EpochResult:
    epoch: int
    """1-based."""
    loss: float
    """The running training loss over the epoch's batches (each before its own update)."""
    held_out: dict[str, float] | None
    seconds: float

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def make_net(kind: str, cfg: DecisionNetConfig, features: int) -> StabilityNet | RegraspNet:
    if kind == STABILITY_KIND:
        return StabilityNet(features, cfg.hidden, cfg.dropout)
    if kind == REGRASP_KIND:
        return RegraspNet(features, cfg.hidden, cfg.dropout, bins=REGRASP_BINS)
    raise ValueError(f"kind {kind!r}: expected {STABILITY_KIND} or {REGRASP_KIND}")


def _section(kind: str) -> str:
    return "stability" if kind == STABILITY_KIND else "regrasp"


def _identity_problem(kind: str, meta: dict[str, Any], cfg: DecisionNetConfig, data: DecisionData) -> str | None:
    if meta.get("kind") != kind:
        return f"holds a {meta.get('kind')!r} checkpoint, not a {kind}"
    theirs = meta.get("training", {}).get("identity", {})
    for key, ours in cfg.identity().items():
        if theirs.get(key) != jsonable(ours):
            return (f"was trained with decisions.{_section(kind)}.{key} = {theirs.get(key)!r}, this run has "
                    f"{jsonable(ours)!r}")
    digest = meta.get("dataset", {}).get("digest")
    if digest != data.digest:
        return f"was trained on the dataset with content digest {digest}, this one's is {data.digest}"
    feats = meta.get("features", {}).get("digest")
    if feats != data.features_info.get("digest"):
        return (f"was trained on the features with weights digest {feats} ({meta.get('features', {}).get('source')}),"
                f" these are {data.features_info.get('digest')} ({data.features_info.get('source')})")
    return None


def resume_decision(kind: str, out_dir: Path, cfg: DecisionNetConfig, data: DecisionData,
                    init: InitialWeights | None = None) -> tuple[dict[str, torch.Tensor], dict[str, Any]] | None:
    """The checkpoint in ``out_dir`` to continue from (None: start afresh); CheckpointError when it is of another
    kind, configuration, dataset, features or initial weights, or the folder holds something else."""
    out_dir = Path(out_dir)
    if not (out_dir / WEIGHTS).exists():
        if out_dir.exists() and not out_dir.is_dir():
            raise CheckpointError(f"{out_dir}: is a file: expected a checkpoint folder (new, empty, or gws-train's)")
        return None
    state, meta = load_checkpoint(out_dir, repair=True)
    problem = _identity_problem(kind, meta, cfg, data) or init_problem(meta, init)
    if problem:
        raise CheckpointError(f"{out_dir / META}: this checkpoint folder {problem}: expected the same configuration, "
                              "dataset and features to continue (or use another --out)")
    return state, meta


def _loss(kind: str, net: torch.nn.Module, x: torch.Tensor, y: torch.Tensor, bins: torch.Tensor | None) -> torch.Tensor:
    if kind == STABILITY_KIND:
        return F.binary_cross_entropy_with_logits(net(x), y)
    assert bins is not None
    return applied_bin_loss(net(x), bins, y)


@torch.no_grad()
def _outputs(net: torch.nn.Module, x: np.ndarray) -> np.ndarray:
    """The net's logits over ``x`` (numpy), in eval mode."""
    net.eval()
    t = torch.from_numpy(np.ascontiguousarray(x, np.float32))
    outs = [net(t[i:i + EVAL_BATCH]) for i in range(0, len(t), EVAL_BATCH)]
    return torch.cat(outs).numpy() if outs else np.zeros((0,), np.float32)


def _bce(logits: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Element-wise binary cross-entropy of logits against 0/1 labels (float64)."""
    z = np.asarray(logits, np.float64)
    return np.maximum(z, 0) - z * y + np.log1p(np.exp(-np.abs(z)))


def _sigmoid(z: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.asarray(z, np.float64)))


def _held_out_scores(kind: str, net: torch.nn.Module, data: DecisionData) -> dict[str, float] | None:
    if not len(data.held_out):
        return None
    z = _outputs(net, data.features[data.held_out])
    y = data.labels[data.held_out].astype(np.float64)
    if kind == STABILITY_KIND:
        return {"loss": float(_bce(z, y).mean()), "accuracy": float(((z > 0) == (y > 0.5)).mean())}
    assert data.bins is not None
    picked = np.take_along_axis(z, data.bins[data.held_out][..., None], axis=-1)[..., 0]
    return {"loss": float(_bce(picked, y[:, None]).sum(axis=1).mean())}


def train_decision(kind: str, cfg: DecisionNetConfig, data: DecisionData, out_dir: str | Path, *,
                   extra_meta: dict[str, Any] | None = None, init: InitialWeights | None = None,
                   on_batch: Callable[[int, int, int, float], None] | None = None,
                   on_epoch: Callable[[EpochResult, dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Trains (or continues) M_stability (``kind`` :data:`~gws.models.decisions.STABILITY_KIND`) or pi_regrasp
    (:data:`~gws.models.decisions.REGRASP_KIND`) into ``out_dir``; returns the final metadata. ``extra_meta``
    (the command, say) is added to the metadata; ``init``: start from these weights (and their standardisation
    of H) instead of random ones, a fresh optimiser; ``on_batch(epoch, batch, n_batches, loss)`` after every
    step, ``on_epoch(result, meta)`` after every epoch's checkpoint is written."""
    out_dir = Path(out_dir)
    if len(data.train) == 0:
        raise ValueError("no training samples: the split left every episode out")
    if kind == REGRASP_KIND and data.bins is None:
        raise ValueError("re-grasp samples need the bins of their adjustments")
    configure_torch(cfg.threads)
    resumed = resume_decision(kind, out_dir, cfg, data, init)
    torch.manual_seed(int(cfg.seed))
    net = make_net(kind, cfg, int(data.features.shape[1]))
    optim = torch.optim.Adam(net.parameters(), lr=float(cfg.lr), weight_decay=float(cfg.weight_decay))
    x_all = torch.from_numpy(np.ascontiguousarray(data.features, np.float32))
    y_all = torch.from_numpy(np.ascontiguousarray(data.labels, np.float32))
    b_all = None if data.bins is None else torch.from_numpy(np.asarray(data.bins, np.int64))
    train_idx = torch.from_numpy(np.asarray(data.train, np.int64))
    if resumed is None and not start_weights(net, init):
        net.set_standardisation(data.features[data.train])
    history, start_epoch, spent = resume_progress(net, optim, resumed, out_dir)
    meta = _meta(kind, cfg, data, net, history, start_epoch, spent, extra_meta, init)
    batch = int(cfg.batch)
    n_batches = -(-len(train_idx) // batch)
    for epoch in range(start_epoch, int(cfg.epochs)):
        t0 = time.perf_counter()
        net.train()
        torch.manual_seed(int(cfg.seed) * 1_000_003 + epoch + 1)  # this epoch's dropout, whatever came before
        order = train_idx[torch.randperm(len(train_idx), generator=torch.Generator().manual_seed(
            int(cfg.seed) * 1_000_003 + epoch))]
        loss_sum = 0.0
        for b in range(n_batches):
            idx = order[b * batch:(b + 1) * batch]
            loss = _loss(kind, net, x_all[idx], y_all[idx], None if b_all is None else b_all[idx])
            optim.zero_grad(set_to_none=True)
            loss.backward()
            optim.step()
            value = loss.item()
            loss_sum += value * len(idx)
            if on_batch is not None:
                on_batch(epoch + 1, b + 1, n_batches, value)
        held = _held_out_scores(kind, net, data)
        seconds = time.perf_counter() - t0
        result = EpochResult(epoch + 1, loss_sum / len(train_idx), held, seconds)
        history.append(result.as_dict())
        spent += seconds
        meta = _meta(kind, cfg, data, net, history, epoch + 1, spent, extra_meta, init)
        if epoch + 1 == int(cfg.epochs):
            meta.update(final_metrics(kind, net, data))
        save_checkpoint(out_dir, training_state(net, optim), meta)
        if on_epoch is not None:
            on_epoch(result, meta)
    if "metrics" not in meta:  # already complete when started: the saved metadata stands
        meta = load_checkpoint(out_dir)[1] if (out_dir / META).exists() else meta
    return meta


def _meta(kind: str, cfg: DecisionNetConfig, data: DecisionData, net: StabilityNet | RegraspNet,
          history: list[dict[str, Any]], epoch: int, spent: float, extra: dict[str, Any] | None,
          init: InitialWeights | None = None) -> dict[str, Any]:
    return {
        **(extra or {}),
        "kind": kind,
        "config": asdict(cfg),
        "architecture": net.architecture(),
        "training": {"identity": cfg.identity(), "complete": epoch >= int(cfg.epochs),
                     "seeds": {"weights": int(cfg.seed), "batch_order": f"{int(cfg.seed)} * 1000003 + epoch",
                               "held_out_episodes": int(cfg.seed)},
                     "init": None if init is None else init.as_meta()},
        "dataset": {"digest": data.digest, "source": data.source, **data.info, "samples": int(len(data.labels)),
                    "train": int(len(data.train)), "held_out": int(len(data.held_out))},
        "features": dict(data.features_info),
        "epoch": int(epoch),
        "history": history,
        "training_seconds": float(spent),
    }


# --- final metrics -------------------------------------------------------------------------------------------
def final_metrics(kind: str, net: torch.nn.Module, data: DecisionData) -> dict[str, Any]:
    """``{"metrics": ...}`` (and ``"threshold"`` for stability) of the net's final weights."""
    z = _outputs(net, data.features)
    y = data.labels.astype(np.float64)
    if kind == STABILITY_KIND:
        metrics = stability_metrics(z[data.train], y[data.train], z[data.held_out], y[data.held_out])
        return {"metrics": metrics, "threshold": metrics["threshold"]}
    assert data.bins is not None and data.after_failure is not None
    return {"metrics": regrasp_metrics(z, data.bins, y, data.after_failure, data.train, data.held_out)}


def _auc(scores: np.ndarray, y: np.ndarray) -> float | None:
    if len(np.unique(y)) < 2:
        return None
    from sklearn.metrics import roc_auc_score

    return float(roc_auc_score(y, scores))


def choose_threshold(p: np.ndarray, y: np.ndarray, grid: np.ndarray = THRESHOLD_GRID) -> dict[str, Any]:
    """The threshold of ``grid`` with the highest accuracy of ``p > threshold`` against ``y`` (ties: nearest
    0.5), with its accuracy, precision and recall."""
    p, y = np.asarray(p, np.float64), np.asarray(y) > 0.5
    acc = np.array([((p > t) == y).mean() for t in grid])
    best = np.flatnonzero(acc == acc.max())
    t = float(grid[best[np.argmin(np.abs(grid[best] - 0.5))]])
    pred = p > t
    tp = int((pred & y).sum())
    return {"value": t, "rule": f"the p > t of the grid {grid[0]:g}, {grid[1]:g} .. {grid[-1]:g} with the highest "
                                "held-out accuracy (ties: nearest 0.5)",
            "held_out_accuracy": float(acc.max()), "precision": tp / int(pred.sum()) if pred.any() else None,
            "recall": tp / int(y.sum()) if y.any() else None, "held_out_samples": int(len(y))}


def stability_metrics(z_train: np.ndarray, y_train: np.ndarray, z_held: np.ndarray,
                      y_held: np.ndarray) -> dict[str, Any]:
    """Loss and accuracy at 0.5 of both splits; held-out AUC, majority baseline and the threshold."""
    def split(z: np.ndarray, y: np.ndarray) -> dict[str, Any]:
        return {"samples": int(len(y)), "loss": float(_bce(z, y).mean()), "accuracy_at_0.5":
                float(((z > 0) == (y > 0.5)).mean()), "success_rate": float(y.mean())}

    out: dict[str, Any] = {"train": split(z_train, y_train), "held_out": None}
    if len(y_held):
        majority = int(y_train.mean() >= 0.5)
        held = split(z_held, y_held)
        held["auc"] = _auc(z_held, y_held)
        held["majority_baseline"] = {"class": "success" if majority else "failure",
                                     "accuracy": float(((y_held > 0.5) == bool(majority)).mean())}
        out["held_out"] = held
        out["threshold"] = choose_threshold(_sigmoid(z_held), y_held)
    else:
        out["threshold"] = {"value": 0.5, "rule": "no held-out episodes: 0.5", "held_out_accuracy": None,
                            "precision": None, "recall": None, "held_out_samples": 0}
    return out


def _rate(y: np.ndarray) -> float | None:
    return float(y.mean()) if len(y) else None


def _agreement(agree: np.ndarray, y: np.ndarray) -> list[dict[str, Any]]:
    """Per k = 0..4: the re-grasps whose applied bins agree with the policy's on exactly k dimensions."""
    k = agree.sum(axis=1)
    return [{"dimensions": int(n), "pairs": int((k == n).sum()), "success_rate": _rate(y[k == n])}
            for n in range(DIMENSIONS + 1)]


def regrasp_metrics(logits: np.ndarray, bins: np.ndarray, y: np.ndarray, after_failure: np.ndarray,
                    train: np.ndarray, held_out: np.ndarray) -> dict[str, Any]:
    """The re-grasp policy's held-out loss, per-dimension bin statistics and off-line estimate (module doc).
    ``logits`` (N, 4, B) over every pair, ``bins`` (N, 4) applied, ``y`` (N,) their success."""
    picked = np.take_along_axis(logits, bins[..., None], axis=-1)[..., 0]  # (N, 4)
    best = best_bins(logits)
    n_bins = logits.shape[-1]
    prior = np.array([int(np.argmax([_rate(y[train][bins[train, d] == b]) or 0.0 for b in range(n_bins)]))
                      for d in range(DIMENSIONS)])

    def split(idx: np.ndarray) -> dict[str, Any] | None:
        if not len(idx):
            return None
        yy, bb, pp = y[idx], bins[idx], best[idx]
        agree = pp == bb
        prior_agree = prior[None, :] == bb
        fail = after_failure[idx]
        dims = []
        for d, name in enumerate(DIMENSION_NAMES):
            dims.append({
                "dimension": name,
                "policy_bin_counts": np.bincount(pp[:, d], minlength=n_bins).tolist(),
                "applied_pairs_by_bin": np.bincount(bb[:, d], minlength=n_bins).tolist(),
                "success_rate_by_applied_bin": [_rate(yy[bb[:, d] == b]) for b in range(n_bins)],
                "agree_pairs": int(agree[:, d].sum()), "agree_success_rate": _rate(yy[agree[:, d]]),
                "prior_agree_pairs": int(prior_agree[:, d].sum()),
                "prior_agree_success_rate": _rate(yy[prior_agree[:, d]]),
            })
        return {
            "pairs": int(len(idx)),
            "loss": float(_bce(picked[idx], yy[:, None]).sum(axis=1).mean()),
            "applied_bin_auc": _auc(picked[idx].reshape(-1), np.repeat(yy, DIMENSIONS)),
            "success_rate": _rate(yy),
            "per_dimension": dims,
            "agreement": _agreement(agree, yy),
            "prior_agreement": _agreement(prior_agree, yy),
            "after_failure": {"pairs": int(fail.sum()), "success_rate": _rate(yy[fail]),
                              "agreement": _agreement(agree[fail], yy[fail])},
        }

    return {"train": split(np.asarray(train)), "held_out": split(np.asarray(held_out)),
            "prior_bins": prior.tolist(), "dimensions": list(DIMENSION_NAMES), "bins": int(n_bins)}


def summary(kind: str, meta: dict[str, Any]) -> str:
    """One line of a finished checkpoint's headline metrics (gws-train prints it, the model card quotes it)."""
    m = meta.get("metrics") or {}
    held = m.get("held_out")
    if kind == STABILITY_KIND:
        t = meta.get("threshold") or {}
        if not held:
            return (f"no held-out episodes: threshold {t.get('value')}; train accuracy "
                    f"{m['train']['accuracy_at_0.5']:.3f}")
        return (f"held-out accuracy {t['held_out_accuracy']:.3f} at the chosen p_threshold {t['value']:.2f} "
                f"(precision {_pct(t['precision'])}, recall {_pct(t['recall'])}), {held['accuracy_at_0.5']:.3f} at "
                f"0.5, majority baseline {held['majority_baseline']['accuracy']:.3f}, AUC {_num(held['auc'])}; "
                f"train accuracy {m['train']['accuracy_at_0.5']:.3f}")
    if not held:
        return f"no held-out episodes; train loss {m['train']['loss']:.4f}"
    agree = held["agreement"]
    two_plus = [a for a in agree if a["dimensions"] >= 2]
    n2 = sum(a["pairs"] for a in two_plus)
    r2 = sum((a["success_rate"] or 0.0) * a["pairs"] for a in two_plus) / n2 if n2 else None
    per = ", ".join(f"{d['dimension']} {_pct(d['agree_success_rate'])} ({d['agree_pairs']})"
                    for d in held["per_dimension"])
    return (f"held-out loss {held['loss']:.4f} (train {m['train']['loss']:.4f}), {held['pairs']} re-grasps "
            f"succeeding {_pct(held['success_rate'])}; those agreeing with the arg-max bin, per dimension: {per}; "
            f"on >= 2 dimensions: {_pct(r2)} ({n2})")


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def _num(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f}"
