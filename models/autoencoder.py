"""The conditional LSTM auto-encoder of the paper (docs/method.md#haptic-features; SPEC section 2).

M_ENC, an LSTM over the 12-D haptics concatenated with the 6 controls (mode one-hot, finger positions / 255),
gives the latent H by a linear map of its last valid hidden state (the top layer's output at step
``length - 1``: an LSTM is causal, so the padding after it changes nothing). M_DEC, a second LSTM, is fed
[H, controls_t] at every step t and reconstructs the haptics through a linear map. The loss is the mean
squared error over the valid steps (padding masked out) of the per-channel normalised haptics; labels are
never used. The normalisation (mean and standard deviation per channel over the training split's valid
steps) is a buffer of the model, saved with its weights, so reconstructions are given back in newtons.

Sizes and sequence length (issue 12 asks to choose, measure and justify; ``python bench/bench_encode.py
--data DIR --compare-steps --threads 1`` re-measures). The pre-lift window was 1.8 s = 180 samples at 100 Hz
when this was measured (2.8 s = 280 samples since the close runs at the 3F's real speed, 140 steps at 50 Hz);
the choice was between those 180 steps and 90 (block mean of 2, 50 Hz). Measured on the default dataset
(7,554 windows, 6,784 trained on), hidden 64, latent 32, batch 64, one thread, this 2-core machine with a
collection running beside it: one epoch costs 6.9 s at 90 steps and 18.2 s at 180 (2.6x: the cost grows faster than the
sequence length). What the halving drops is little and mostly not signal: 5 % of the
haptics' power lies above 25 Hz, the simulated pads' chatter under the 30 Hz low-pass
(``sensors.lowpass_hz``) and the 0.2 N noise, and the 50 Hz block means differ from the 100 Hz samples
by 1.4 N RMS, about the RMS of the samples around their 3-step moving mean (1.3-1.5 N): no auto-encoder
reconstructs that chatter from a small latent anyway. So 90 steps, and the 2.6x goes into epochs: 50 of
them take about 6 min, plus 75 s of loading (the dataset's content digest is 60 s of it), inside the
15-minute budget. Hidden 128 cost 2-3x per epoch and gave no better held-out error on a 1,074-window
subset after 40 epochs (5.33 N against 5.31 N); 2 torch threads were 15x *slower* than one while the
other core was busy (OpenMP threads waiting on each other), hence ``threads: 1``. Thirty epochs on the
default dataset reached 4.5 N train / 4.9 N held-out RMS (see :class:`ReconstructionError`), still falling;
the largest errors are the 1-2-step force spikes of first contact, which the reconstruction smooths.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from gws.models.settings import AutoencoderConfig
from gws.models.window import N_CONTROLS, N_HAPTICS

__all__ = ["AutoencoderConfig", "ConditionalAutoencoder", "ErrorAccumulator", "ReconstructionError",
           "loss_terms", "masked_loss", "normalisation", "reconstruction_error", "valid_mask"]

STD_FLOOR_N = 0.05
"""A channel whose spread over the training data is below this (N) is scaled by this instead (a pad axis
that never moves would otherwise blow its noise up)."""


class ConditionalAutoencoder(nn.Module):
    """M_ENC and M_DEC. Inputs: ``haptics`` (N, L, 12) N, ``controls`` (N, L, 6), ``lengths`` (N,) valid
    steps (at least 1 is used). ``mean`` / ``std`` (12,) normalise the haptics (buffers, saved with the
    weights)."""

    mean: torch.Tensor
    std: torch.Tensor

    def __init__(self, hidden: int = 64, latent: int = 32, layers: int = 1) -> None:
        super().__init__()
        self.hidden, self.latent, self.layers = int(hidden), int(latent), int(layers)
        self.encoder = nn.LSTM(N_HAPTICS + N_CONTROLS, self.hidden, self.layers, batch_first=True)
        self.to_latent = nn.Linear(self.hidden, self.latent)
        self.decoder = nn.LSTM(self.latent + N_CONTROLS, self.hidden, self.layers, batch_first=True)
        self.to_haptics = nn.Linear(self.hidden, N_HAPTICS)
        self.register_buffer("mean", torch.zeros(N_HAPTICS))
        self.register_buffer("std", torch.ones(N_HAPTICS))

    @classmethod
    def from_config(cls, cfg: AutoencoderConfig) -> ConditionalAutoencoder:
        return cls(cfg.hidden, cfg.latent, cfg.layers)

    def set_normalisation(self, mean: np.ndarray, std: np.ndarray) -> None:
        self.mean.copy_(torch.as_tensor(np.asarray(mean, np.float32)))
        self.std.copy_(torch.as_tensor(np.maximum(np.asarray(std, np.float32), STD_FLOOR_N)))

    def normalise(self, haptics: torch.Tensor) -> torch.Tensor:
        return (haptics - self.mean) / self.std

    def encode(self, haptics: torch.Tensor, controls: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """H (N, latent) of each window: the top layer's output at its last valid step, mapped linearly."""
        x = torch.cat([self.normalise(haptics), controls], dim=-1)
        out, _ = self.encoder(x)
        last = (lengths.to(torch.long).clamp(1, x.shape[1]) - 1).view(-1, 1, 1).expand(-1, 1, self.hidden)
        return self.to_latent(out.gather(1, last).squeeze(1))

    def decode(self, h: torch.Tensor, controls: torch.Tensor) -> torch.Tensor:
        """The normalised reconstruction (N, L, 12) from H and the controls of every step."""
        z = h.unsqueeze(1).expand(-1, controls.shape[1], -1)
        out, _ = self.decoder(torch.cat([z, controls], dim=-1))
        return self.to_haptics(out)

    def forward(self, haptics: torch.Tensor, controls: torch.Tensor,
                lengths: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(normalised reconstruction (N, L, 12), H (N, latent))."""
        h = self.encode(haptics, controls, lengths)
        return self.decode(h, controls), h

    def reconstruct(self, haptics: torch.Tensor, controls: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """The reconstruction in newtons (N, L, 12)."""
        recon, _ = self(haptics, controls, lengths)
        return recon * self.std + self.mean


def valid_mask(lengths: torch.Tensor, steps: int) -> torch.Tensor:
    """(N, L) float: 1 on the valid steps of each window."""
    return (torch.arange(steps).unsqueeze(0) < lengths.to(torch.long).unsqueeze(1)).to(torch.float32)


def loss_terms(model: ConditionalAutoencoder, haptics: torch.Tensor, controls: torch.Tensor,
               lengths: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(the training loss, the normalised reconstruction, the number of valid entries the loss averages):
    the mean squared error of the normalised haptics over the valid steps and channels."""
    recon, _ = model(haptics, controls, lengths)
    mask = valid_mask(lengths, haptics.shape[1]).unsqueeze(-1)
    count = (mask.sum() * N_HAPTICS).clamp_min(1.0)
    return ((recon - model.normalise(haptics)) ** 2 * mask).sum() / count, recon, count


def masked_loss(model: ConditionalAutoencoder, haptics: torch.Tensor, controls: torch.Tensor,
                lengths: torch.Tensor) -> torch.Tensor:
    """The training loss alone (:func:`loss_terms`)."""
    return loss_terms(model, haptics, controls, lengths)[0]


@dataclass
class ReconstructionError:
    """Reconstruction error in newtons over the valid steps of some windows.

    ``rms_n``: the root of the mean squared error over every valid (step, channel) entry, i.e. the
    root of the 12 channels' mean squared errors averaged; ``l2_n``: the mean over valid steps of the
    Euclidean norm of the 12-D error (the paper's "L2 norm", 0.81 train / 1.1 held-out, is read as this);
    ``per_channel_rms_n`` the RMS of each channel; ``steps`` the valid steps counted."""

    rms_n: float
    l2_n: float
    per_channel_rms_n: list[float]
    steps: int

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


class ErrorAccumulator:
    """Sums of squared errors (N) over batches, for :class:`ReconstructionError`."""

    def __init__(self) -> None:
        self.sq = np.zeros(N_HAPTICS, np.float64)
        self.norm = 0.0
        self.steps = 0

    def add(self, recon_n: torch.Tensor, haptics: torch.Tensor, lengths: torch.Tensor) -> None:
        mask = valid_mask(lengths, haptics.shape[1]).to(torch.bool)
        err = (recon_n - haptics)[mask].to(torch.float64)  # (valid steps, 12)
        self.sq += (err**2).sum(dim=0).numpy()
        self.norm += float(err.norm(dim=1).sum())
        self.steps += int(err.shape[0])

    def result(self) -> ReconstructionError:
        n = max(self.steps, 1)
        return ReconstructionError(rms_n=float(np.sqrt(self.sq.sum() / (n * N_HAPTICS))), l2_n=self.norm / n,
                                   per_channel_rms_n=[float(v) for v in np.sqrt(self.sq / n)], steps=self.steps)


def normalisation(haptics: np.ndarray, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-channel mean and standard deviation (12,) of the valid steps of ``haptics`` (N, L, 12)."""
    mask = np.arange(haptics.shape[1])[None, :] < np.asarray(lengths)[:, None]
    valid = np.asarray(haptics, np.float64)[mask]
    if valid.size == 0:
        return np.zeros(N_HAPTICS, np.float32), np.ones(N_HAPTICS, np.float32)
    return valid.mean(axis=0).astype(np.float32), valid.std(axis=0).astype(np.float32)


@torch.no_grad()
def reconstruction_error(model: ConditionalAutoencoder, haptics: np.ndarray, controls: np.ndarray,
                         lengths: np.ndarray, batch: int = 256) -> ReconstructionError:
    """The model's reconstruction error over the windows given (numpy in)."""
    model.eval()
    acc = ErrorAccumulator()
    for i in range(0, len(lengths), batch):
        h = torch.from_numpy(np.ascontiguousarray(haptics[i:i + batch]))
        c = torch.from_numpy(np.ascontiguousarray(controls[i:i + batch]))
        n = torch.from_numpy(np.asarray(lengths[i:i + batch], np.int64))
        acc.add(model.reconstruct(h, c, n), h, n)
    return acc.result()
