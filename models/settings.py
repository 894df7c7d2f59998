"""The learned models' configuration, free of torch (so that loading config.yaml does not import it): the
``features:`` section (:class:`AutoencoderConfig`), the ``decisions:`` section (:class:`DecisionsConfig`: the
training of M_stability and pi_regrasp), and the ``policy:`` options of the learned types:
``policy.encoder: {type: autoencoder}`` (:class:`AutoencoderEncoderOptions`, built by
:func:`gws.models.encoder.build_autoencoder_encoder`), ``policy.stability: {type: learned}`` and
``policy.regrasp: {type: learned}`` (:class:`LearnedStabilityOptions`, :class:`LearnedRegraspOptions`, built by
:mod:`gws.models.decisions`). A checkpoint value ``default`` names the weights shipped in the package
(``gws/models/weights/``, :func:`gws.models.checkpoint.resolve_checkpoint`)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar

from gws.config import spec
from gws.models.window import N_CONTROLS, N_HAPTICS, PRE_LIFT, WindowSpec
from gws.planners.grasp_sampler import REGRASP_LIMITS


@dataclass(frozen=True)
class AutoencoderConfig:
    """The conditional auto-encoder and its training (the ``features:`` section of config.yaml)."""

    window: WindowSpec = PRE_LIFT
    """The window the features are computed over (:data:`~gws.models.window.PRE_LIFT`: approach to lift)."""
    hidden: int = spec(64, lo=4, hi=1024, doc="LSTM units of M_ENC and M_DEC")
    latent: int = spec(32, lo=1, hi=512, doc="size of H")
    layers: int = spec(1, lo=1, hi=4, doc="stacked LSTM layers of M_ENC and of M_DEC")
    epochs: int = spec(50, lo=1, hi=10_000, doc="passes over the training split")
    batch: int = spec(64, lo=1, hi=4096, doc="windows per gradient step")
    lr: float = spec(2e-3, lo=1e-7, hi=1.0, doc="Adam learning rate (the paper's 1e-5 suits its scale, not ours)")
    grad_clip: float = spec(1.0, lo=0.0, hi=1000.0, doc="clip of the gradient norm (0: none)")
    seed: int = spec(0, lo=0, hi=2**31 - 1, doc="initial weights and batch order")
    held_out: float = spec(0.1, lo=0.0, hi=0.9, doc="fraction of the episodes held out (the paper: 10 %)")
    threads: int = spec(1, lo=1, hi=256, doc="torch CPU threads (fixed, so that training is deterministic)")

    def architecture(self) -> dict[str, Any]:
        """What a checkpoint's weights depend on: the window, the channels and the sizes."""
        return {"window": asdict(self.window), "haptic_channels": N_HAPTICS, "control_channels": N_CONTROLS,
                "hidden": int(self.hidden), "latent": int(self.latent), "layers": int(self.layers)}

    def identity(self) -> dict[str, Any]:
        """What must match for a training run to continue another: everything but the number of epochs and
        the threads."""
        d = asdict(self)
        d.pop("epochs")
        d.pop("threads")
        return d


@dataclass(frozen=True)
class AutoencoderEncoderOptions:
    """``policy.encoder: {type: autoencoder, checkpoint: DIR}``: H from the encoder of a ``gws-train features``
    checkpoint. The checkpoint must fit the configuration: its window and sizes those of ``features:``, its
    sample rate that of ``sensors:``; it is loaded (and checked) when the tree is built, before the robot
    moves."""

    BACKEND: ClassVar[str] = "gws.models.encoder:build_autoencoder_encoder"
    checkpoint: str = spec(doc="the checkpoint folder gws-train features --out wrote")
    type: str = "autoencoder"


@dataclass(frozen=True)
class DecisionNetConfig:
    """One decision net on H and its training (``decisions.stability`` or ``decisions.regrasp``)."""

    hidden: list[int] = spec([512, 512, 256, 128, 64], lo=1, hi=4096, doc="units of the hidden layers (ReLU)")
    dropout: float = spec(0.3, lo=0.0, hi=0.9, doc="dropout after every hidden layer while training")
    epochs: int = spec(30, lo=1, hi=10_000, doc="passes over the training split")
    batch: int = spec(128, lo=1, hi=4096, doc="samples per gradient step")
    lr: float = spec(1e-3, lo=1e-8, hi=1.0, doc="Adam learning rate")
    weight_decay: float = spec(1e-3, lo=0.0, hi=1.0, doc="Adam's L2 penalty on the weights")
    seed: int = spec(0, lo=0, hi=2**31 - 1, doc="initial weights, batch order, held-out split")
    held_out: float = spec(0.1, lo=0.0, hi=0.9, doc="fraction of the episodes held out (the paper: 10 %)")
    threads: int = spec(1, lo=1, hi=256, doc="torch CPU threads (fixed, so that training is deterministic)")

    def identity(self) -> dict[str, Any]:
        """What must match for a training run to continue another: everything but the epochs and threads."""
        d = asdict(self)
        d.pop("epochs")
        d.pop("threads")
        return d


def _regrasp_defaults() -> DecisionNetConfig:
    return DecisionNetConfig(hidden=[128, 64], dropout=0.5, batch=64)


@dataclass(frozen=True)
class DecisionsConfig:
    """The ``decisions:`` section: the training of M_stability (``stability``) and pi_regrasp (``regrasp``)
    by ``gws-train stability`` / ``gws-train regrasp``, on the features H of a ``gws-train features``
    checkpoint."""

    stability: DecisionNetConfig = field(default_factory=DecisionNetConfig)
    regrasp: DecisionNetConfig = field(default_factory=_regrasp_defaults)


@dataclass(frozen=True)
class LearnedStabilityOptions:
    """``policy.stability: {type: learned, checkpoint: DIR}``: M_stability(H) of a ``gws-train stability``
    checkpoint (``default``: the shipped one). The grasp is deemed stable above the threshold chosen on the
    checkpoint's held-out episodes. It needs ``policy.encoder: {type: autoencoder}`` with the features
    checkpoint it was trained on; both are checked when the tree is built."""

    BACKEND: ClassVar[str] = "gws.models.decisions:build_learned_stability"
    checkpoint: str = spec(doc="the checkpoint folder gws-train stability --out wrote, or default")
    type: str = "learned"


@dataclass(frozen=True)
class LearnedRegraspOptions:
    """``policy.regrasp: {type: learned, checkpoint: DIR}``: pi_regrasp(H) of a ``gws-train regrasp``
    checkpoint (``default``: the shipped one): per dimension the bin with the highest predicted success,
    at its centre. Needs the encoder it was trained on, as :class:`LearnedStabilityOptions`."""

    BACKEND: ClassVar[str] = "gws.models.decisions:build_learned_regrasp"
    checkpoint: str = spec(doc="the checkpoint folder gws-train regrasp --out wrote, or default")
    type: str = "learned"
    step_xy: float = spec(float(REGRASP_LIMITS[0]), lo=0.005, hi=0.1,
                          doc="m: the step range of dx and dy, the chosen bin's centre scaled from the trained range "
                              "to +-this (the paper's 2.5 cm, the range the policy was trained on; docs/protocol.md)")
    step_z: float = spec(0.1, lo=0.005, hi=0.1,
                         doc="m: the step range of dz, as step_xy (the paper's 2.5 cm; 10 cm chosen on the validation "
                             "objects)")
    step_yaw_deg: float = spec(90.0, lo=5.0, hi=180.0,
                               doc="degrees: the step range of dtheta, as step_xy (the paper's 45; 90 chosen on the "
                                   "validation objects)")

    def step_limits(self) -> tuple[float, float, float, float]:
        """The half-ranges (dx, dy, dz in m, dtheta in rad) the chosen bins are applied over."""
        return (float(self.step_xy), float(self.step_xy), float(self.step_z), math.radians(float(self.step_yaw_deg)))


STEP_KEYS: tuple[str, ...] = ("step_xy", "step_z", "step_yaw_deg")
"""The learned re-grasp's step-range keys (``policy.regrasp: {type: learned}`` and ``{type: belief}``)."""

PAPER_STEP: dict[str, float] = {"step_xy": float(REGRASP_LIMITS[0]), "step_z": float(REGRASP_LIMITS[2]),
                                "step_yaw_deg": math.degrees(float(REGRASP_LIMITS[3]))}
"""The paper's re-grasp ranges (:data:`gws.planners.grasp_sampler.REGRASP_LIMITS`, the range pi_regrasp is
trained on) as step-range keys: what a collection that records the applied step keeps."""


def step_options(options: Any) -> dict[str, float]:
    """The step-range keys (:data:`STEP_KEYS`) of ``options``, as keyword arguments; empty for a policy without
    them (``{type: random}``)."""
    return {k: getattr(options, k) for k in STEP_KEYS if hasattr(options, k)}
