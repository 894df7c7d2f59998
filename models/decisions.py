"""M_stability and pi_regrasp on the haptic features H (SPEC sections 3-4; docs/method.md#re-grasping), and the
tree's plug-ins that run them.

:class:`StabilityNet`: fully connected layers (by default 512, 512, 256, 128, 64 units, ReLU) and one output,
the logit of "this grasp holds"; trained with the binary cross-entropy. :class:`RegraspNet`: an MLP with 4 x 5
outputs, one logit per (dimension, bin) of the adjustment (dx, dy, dz, dtheta; :data:`REGRASP_BINS` bins
over +-:data:`REGRASP_LIMITS` each), each read through a sigmoid as "if I apply this bin on this dimension,
will the re-grasp succeed?". Its loss, :func:`applied_bin_loss`, scores only the bin of the adjustment that
was applied, per dimension, against that re-grasp's success label. At run time the policy picks per
dimension the bin with the highest predicted success and applies its centre (:func:`bins_adjustment`). Both
nets standardise H with the mean and spread of their training split (buffers, saved with the weights).

:class:`LearnedStability` and :class:`LearnedRegrasp` implement the Protocols of :mod:`gws.skills.decisions`
and decide from ``features`` alone (never from the record's ``success``, the simulator's truth).
``policy.stability: {type: learned, checkpoint: DIR}`` and ``policy.regrasp: {type: learned, checkpoint: DIR}``
(:class:`~gws.models.settings.LearnedStabilityOptions`, :class:`~gws.models.settings.LearnedRegraspOptions`)
select them; their builders load the checkpoint when the tree is built and refuse, in one
:class:`~gws.models.checkpoint.CheckpointError` line, a missing one, one of another kind, and one trained on
other features than ``policy.encoder`` gives (the digest of the features checkpoint's weights is in the
meta, :func:`~gws.models.checkpoint.weights_digest`). Training: :mod:`gws.models.decision_training`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from gws.models.checkpoint import (
    DEFAULT,
    META,
    SHIPPED,
    WEIGHTS,
    CheckpointError,
    load_checkpoint,
    resolve_checkpoint,
    weights_digest,
)
from gws.models.settings import LearnedRegraspOptions, LearnedStabilityOptions
from gws.planners.grasp_sampler import REGRASP_BINS, REGRASP_LIMITS, bins_adjustment
from gws.skills.interaction import GraspRecord

__all__ = ["REGRASP_KIND", "STABILITY_KIND", "LearnedRegrasp", "LearnedRegraspOptions", "LearnedStability",
           "LearnedStabilityOptions", "RegraspNet", "StabilityNet", "applied_bin_loss", "best_bins",
           "build_learned_regrasp", "build_learned_stability", "load_decision_net"]

STABILITY_KIND = "stability_net"
REGRASP_KIND = "regrasp_net"
DIMENSIONS = len(REGRASP_LIMITS)
"""dx, dy, dz, dtheta."""
STD_FLOOR = 1e-6
"""A feature that does not vary over the training split is divided by this instead of its zero spread."""
MODEL_PREFIX = "model."


def mlp(inputs: int, hidden: Sequence[int], outputs: int, dropout: float = 0.0) -> nn.Sequential:
    """Linear layers of ``hidden`` units with ReLU (and dropout) between, then a linear map to ``outputs``."""
    layers: list[nn.Module] = []
    width = int(inputs)
    for units in hidden:
        layers += [nn.Linear(width, int(units)), nn.ReLU()]
        if dropout > 0:
            layers.append(nn.Dropout(float(dropout)))
        width = int(units)
    layers.append(nn.Linear(width, int(outputs)))
    return nn.Sequential(*layers)


class _OnFeatures(nn.Module):
    """An MLP on H, standardised by ``mean`` / ``std`` (buffers) first."""

    mean: torch.Tensor
    std: torch.Tensor

    def __init__(self, features: int, hidden: Sequence[int], outputs: int, dropout: float) -> None:
        super().__init__()
        self.features, self.hidden, self.dropout = int(features), [int(u) for u in hidden], float(dropout)
        self.net = mlp(self.features, self.hidden, outputs, self.dropout)
        self.register_buffer("mean", torch.zeros(self.features))
        self.register_buffer("std", torch.ones(self.features))

    def set_standardisation(self, features: np.ndarray) -> None:
        """``mean`` and ``std`` from the training features (N, D)."""
        x = np.asarray(features, np.float64)
        self.mean.copy_(torch.as_tensor(x.mean(axis=0), dtype=torch.float32))
        self.std.copy_(torch.as_tensor(np.maximum(x.std(axis=0), STD_FLOOR), dtype=torch.float32))

    def _logits(self, h: torch.Tensor) -> torch.Tensor:
        return self.net((h - self.mean) / self.std)

    def architecture(self) -> dict[str, Any]:
        """What the weights depend on (a checkpoint's ``architecture``)."""
        return {"features": self.features, "hidden": list(self.hidden), "dropout": self.dropout}


class StabilityNet(_OnFeatures):
    """M_stability: H (N, D) -> the logit (N,) of "the grasp holds"; :meth:`probability` its sigmoid."""

    def __init__(self, features: int = 32, hidden: Sequence[int] = (512, 512, 256, 128, 64),
                 dropout: float = 0.0) -> None:
        super().__init__(features, hidden, 1, dropout)

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        return self._logits(h).squeeze(-1)

    def probability(self, h: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self(h))


class RegraspNet(_OnFeatures):
    """pi_regrasp: H (N, D) -> logits (N, 4, bins): per dimension (dx, dy, dz, dtheta) and bin, the logit of
    "the re-grasp with this bin on this dimension succeeds"."""

    def __init__(self, features: int = 32, hidden: Sequence[int] = (256, 128), dropout: float = 0.0,
                 bins: int = REGRASP_BINS) -> None:
        super().__init__(features, hidden, DIMENSIONS * int(bins), dropout)
        self.bins = int(bins)

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        return self._logits(h).view(-1, DIMENSIONS, self.bins)

    def architecture(self) -> dict[str, Any]:
        return {**super().architecture(), "dimensions": DIMENSIONS, "bins": self.bins,
                "limits": [float(v) for v in REGRASP_LIMITS]}


def applied_bin_loss(logits: torch.Tensor, bins: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """The paper's re-grasp loss: ``logits`` (N, 4, B), ``bins`` (N, 4) the bin of the adjustment applied on each
    dimension, ``labels`` (N,) the re-grasp's success (0/1). For each sample and dimension only the applied
    bin is scored, the binary cross-entropy of its sigmoid against the label; summed over the 4 dimensions,
    averaged over the batch (the paper sums over the batch too: the mean keeps the learning rate apart from
    the batch size). Every other logit gets no gradient."""
    picked = logits.gather(2, bins.to(torch.long).unsqueeze(-1)).squeeze(-1)  # (N, 4)
    target = labels.to(picked.dtype).unsqueeze(1).expand_as(picked)
    return F.binary_cross_entropy_with_logits(picked, target, reduction="none").sum(dim=1).mean()


def best_bins(logits: torch.Tensor | np.ndarray) -> np.ndarray:
    """Per sample and dimension the bin of the highest predicted success (the first of equals): (..., 4)."""
    return np.asarray(torch.as_tensor(logits).argmax(dim=-1).numpy(), np.int64)


# --- checkpoints ---------------------------------------------------------------------------------------------
def net_from_meta(kind: str, meta: dict[str, Any]) -> StabilityNet | RegraspNet:
    """An untrained net of the architecture a checkpoint's metadata names."""
    arch = meta["architecture"]
    hidden, dropout = [int(u) for u in arch["hidden"]], float(arch["dropout"])  # dropout: the layers' numbering
    if kind == STABILITY_KIND:
        return StabilityNet(int(arch["features"]), hidden, dropout)
    return RegraspNet(int(arch["features"]), hidden, dropout, bins=int(arch["bins"]))


def load_decision_net(path: str | Path, kind: str) -> tuple[StabilityNet | RegraspNet, dict[str, Any]]:
    """The net (in eval mode) and metadata of a ``gws-train stability`` / ``regrasp`` checkpoint; one-line
    CheckpointError when the folder is missing, of another kind, or its weights do not fit."""
    path = Path(path)
    state, meta = load_checkpoint(path, expect={"kind": kind})
    try:
        net = net_from_meta(kind, meta)
    except (KeyError, TypeError, ValueError) as e:
        raise CheckpointError(f"{path / META}: architecture unreadable ({e!r}): expected what gws-train "
                              f"{'stability' if kind == STABILITY_KIND else 'regrasp'} writes") from None
    if kind == REGRASP_KIND:
        limits = meta["architecture"].get("limits")
        if limits is None or not np.allclose(limits, REGRASP_LIMITS):
            raise CheckpointError(f"{path / META}: architecture.limits is {limits!r}: expected the re-grasp ranges "
                                  f"{REGRASP_LIMITS.tolist()} (gws.planners.grasp_sampler.REGRASP_LIMITS)")
    weights = {k[len(MODEL_PREFIX):]: v for k, v in state.items() if k.startswith(MODEL_PREFIX)}
    for name, want in net.state_dict().items():
        got = weights.get(name)
        if got is None or tuple(got.shape) != tuple(want.shape):
            have = "is missing" if got is None else f"has shape {tuple(got.shape)}"
            raise CheckpointError(f"{path / WEIGHTS}: tensor {MODEL_PREFIX}{name} {have}: expected shape "
                                  f"{tuple(want.shape)} (architecture {meta['architecture']})")
    extra = sorted(set(weights) - set(net.state_dict()))
    if extra:
        raise CheckpointError(f"{path / WEIGHTS}: unexpected tensors {', '.join(extra[:3])}: expected those of "
                              f"the architecture {meta['architecture']}")
    net.load_state_dict(weights, strict=True)
    return net.eval(), meta


def _label(path: Path) -> str:
    return "shipped" if path.resolve().parent == SHIPPED.resolve() else path.name or str(path)


def _as_features(owner: str, features: np.ndarray | None, size: int) -> torch.Tensor:
    if features is None:
        raise ValueError(f"{owner}: no haptic features (policy.encoder is none): expected H, {size} values, "
                         "from policy.encoder: {type: autoencoder, checkpoint: <the features it was trained on>}")
    x = np.asarray(features, np.float32).reshape(-1)
    if x.shape[0] != size or not np.isfinite(x).all():
        raise ValueError(f"{owner}: features of shape {np.shape(features)}: expected {size} finite values (H)")
    return torch.from_numpy(x).unsqueeze(0)


class LearnedStability:
    """M_stability as the tree's Stability? estimator: p = sigmoid(net(H)) of the grasp's features.

    ``threshold`` is the p_threshold chosen on the checkpoint's held-out episodes (its ``threshold`` meta);
    ``after_lift`` is False: it decides from the pre-lift window, before the object is lifted."""

    after_lift = False

    def __init__(self, net: StabilityNet, threshold: float, meta: dict[str, Any] | None = None,
                 source: str | Path = "") -> None:
        self.net = net.eval()
        self.threshold = float(threshold)
        self.meta = meta or {}
        self.source = str(source)
        self.name = f"M_stability ({_label(Path(self.source)) if self.source else 'in memory'}, " \
                    f"p > {self.threshold:.2f})"
        self.last_probability: float | None = None

    def probability(self, features: np.ndarray | None, record: GraspRecord) -> float:
        """The probability that the grasp holds, from ``features`` alone (``record`` is not read)."""
        x = _as_features(self.name, features, self.net.features)
        with torch.inference_mode():
            p = float(self.net.probability(x)[0])
        self.last_probability = p
        return p


class LearnedRegrasp:
    """pi_regrasp as the tree's Adjust policy: per dimension the bin of the highest predicted success, at its
    centre. The bins cut the range the policy was trained on (:data:`REGRASP_LIMITS`, the paper's); ``limits``
    applies the same bins over another range (``policy.regrasp.step_xy``, ``step_z``, ``step_yaw_deg``): the
    chosen bin's centre scaled, chosen on the validation objects (docs/protocol.md#the-re-grasp-step-range).
    ``last_bins`` (4,) and ``last_probabilities`` (4, bins) hold the last decision, for the trace."""

    def __init__(self, net: RegraspNet, meta: dict[str, Any] | None = None, source: str | Path = "",
                 limits: Sequence[float] | None = None) -> None:
        self.net = net.eval()
        self.limits = REGRASP_LIMITS.copy() if limits is None else np.asarray(limits, np.float64)
        if self.limits.shape != REGRASP_LIMITS.shape or not np.all(self.limits > 0):
            raise ValueError("step limits must be 4 positive half-ranges (dx, dy, dz, dtheta), "
                             f"got {self.limits.tolist()}")
        self.meta = meta or {}
        self.source = str(source)
        self.name = f"pi_regrasp ({_label(Path(self.source)) if self.source else 'in memory'}, " \
                    f"{DIMENSIONS} x {net.bins} bins)"
        self.last_bins: np.ndarray | None = None
        self.last_probabilities: np.ndarray | None = None

    def adjustment(self, features: np.ndarray | None, record: GraspRecord,
                   rng: np.random.Generator) -> np.ndarray:
        """(dx, dy, dz, dtheta): the centres of the arg-max bins (deterministic: ``rng`` is not drawn from)."""
        x = _as_features(self.name, features, self.net.features)
        with torch.inference_mode():
            p = torch.sigmoid(self.net(x))[0].numpy().astype(np.float64)
        bins = p.argmax(axis=-1).astype(np.int64)
        self.last_bins, self.last_probabilities = bins, p
        return bins_adjustment(bins, self.limits, self.net.bins)


# --- builders (policy.stability / policy.regrasp: {type: learned}) -------------------------------------------
def _load_for_config(section: str, value: str, kind: str, config: Any) -> tuple[Any, dict[str, Any], Path]:
    """The net of ``policy.<section>.checkpoint = value``, checked against ``config.policy.encoder``."""
    if not value:
        raise CheckpointError(f"policy.{section}.checkpoint is empty: expected the folder gws-train {section} "
                              "wrote, or default")
    path = resolve_checkpoint(value, section)
    try:
        net, meta = load_decision_net(path, kind)
    except CheckpointError as e:
        raise CheckpointError(f"policy.{section}.checkpoint: {e}") from None
    trained_on = meta.get("features", {})
    # the shipped decisions were trained on the shipped features (their digest says so; their source is where
    # they were trained)
    wanted = DEFAULT if _label(path) == "shipped" else trained_on.get("source", "?")
    encoder: Any = getattr(getattr(config, "policy", None), "encoder", None)
    if getattr(encoder, "type", None) != "autoencoder":
        raise CheckpointError(f"{path / META}: decides on the haptic features H, but policy.encoder is "
                              f"{{type: {getattr(encoder, 'type', None)}}}: expected policy.encoder: {{type: "
                              f"autoencoder, checkpoint: {wanted}}} (the features it was trained on)")
    features_path = resolve_checkpoint(encoder.checkpoint, "features")
    try:
        state, _ = load_checkpoint(features_path)
    except CheckpointError as e:
        raise CheckpointError(f"policy.encoder.checkpoint: {e}") from None
    ours, theirs = weights_digest(state), trained_on.get("digest")
    if ours != theirs:
        raise CheckpointError(f"{path / META}: trained on the features of {wanted} (weights digest {theirs}), but "
                              f"policy.encoder.checkpoint = {encoder.checkpoint!r} ({features_path}) holds weights "
                              f"{ours}: expected the features checkpoint it was trained on")
    torch.set_num_threads(1)  # one decision at a time: one thread is fastest (bench/bench_decide.py)
    return net, meta, path


def build_learned_stability(options: LearnedStabilityOptions, config: Any) -> LearnedStability:
    """``policy.stability: {type: learned}``: the checkpoint's M_stability with its held-out threshold."""
    net, meta, path = _load_for_config("stability", options.checkpoint, STABILITY_KIND, config)
    try:
        threshold = float(meta["threshold"]["value"])
    except (KeyError, TypeError, ValueError):
        raise CheckpointError(f"{path / META}: threshold.value is missing: expected the p_threshold gws-train "
                              "stability chose on the held-out episodes") from None
    return LearnedStability(net, threshold, meta, path)  # type: ignore[arg-type]


def build_learned_regrasp(options: LearnedRegraspOptions, config: Any) -> LearnedRegrasp:
    """``policy.regrasp: {type: learned}``: the checkpoint's pi_regrasp."""
    net, meta, path = _load_for_config("regrasp", options.checkpoint, REGRASP_KIND, config)
    return LearnedRegrasp(net, meta, path, limits=options.step_limits())  # type: ignore[arg-type]
