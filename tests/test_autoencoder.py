"""The conditional auto-encoder: shapes, gradients, lengths, normalisation, that it can overfit a tiny
batch, and that its decoder really reads the controls."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from gws.models.autoencoder import (
    ConditionalAutoencoder,
    ErrorAccumulator,
    masked_loss,
    normalisation,
    reconstruction_error,
)


@pytest.fixture(autouse=True)
def _deterministic():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    yield
    torch.set_num_threads(threads)


def _batch(n: int = 5, steps: int = 20, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    haptics = torch.randn(n, steps, 12, generator=g) * 3 + 1
    controls = torch.zeros(n, steps, 6)
    controls[:, :, 1] = 1.0
    controls[:, :, 3:] = torch.rand(n, steps, 3, generator=g)
    lengths = torch.tensor([steps, steps - 3, 7, 1, steps][:n])
    return haptics, controls, lengths


def test_shapes_and_every_parameter_gets_a_gradient() -> None:
    m = ConditionalAutoencoder(hidden=16, latent=5, layers=2)
    h, c, n = _batch()
    recon, z = m(h, c, n)
    assert recon.shape == (5, 20, 12) and z.shape == (5, 5)
    loss = masked_loss(m, h, c, n)
    loss.backward()
    for name, p in m.named_parameters():
        assert p.grad is not None and torch.isfinite(p.grad).all(), name
        assert p.grad.abs().sum() > 0, name


def test_h_reads_only_the_valid_steps_and_the_loss_ignores_the_padding() -> None:
    m = ConditionalAutoencoder(hidden=16, latent=4)
    h, c, n = _batch()
    noisy = h.clone()
    for i, k in enumerate(n.tolist()):
        noisy[i, k:] = 100.0  # garbage after each window's end
    with torch.no_grad():
        torch.testing.assert_close(m.encode(h, c, n), m.encode(noisy, c, n), rtol=0, atol=0)
        assert masked_loss(m, h, c, n) == masked_loss(m, noisy, c, n)
        # a window of one valid step is the encoder's output after that step
        one = m.encode(h[3:4, :1], c[3:4, :1], torch.tensor([1]))
        torch.testing.assert_close(m.encode(h[3:4], c[3:4], n[3:4]), one)


def test_the_normalisation_is_per_channel_over_valid_steps_and_reconstructions_are_in_newtons() -> None:
    h, c, n = _batch()
    mean, std = normalisation(h.numpy(), n.numpy())
    valid = np.concatenate([h[i, :k].numpy() for i, k in enumerate(n.tolist())])
    np.testing.assert_allclose(mean, valid.mean(axis=0), rtol=1e-5)
    np.testing.assert_allclose(std, valid.std(axis=0), rtol=1e-5)
    m = ConditionalAutoencoder(hidden=8, latent=3)
    m.set_normalisation(mean, std)
    with torch.no_grad():
        recon, _ = m(h, c, n)
        torch.testing.assert_close(m.reconstruct(h, c, n), recon * torch.from_numpy(std) + torch.from_numpy(mean))
    # the RMS in newtons over valid steps and channels, by hand
    acc = ErrorAccumulator()
    zero = torch.zeros_like(h)
    acc.add(zero, h, n)
    err = acc.result()
    assert err.rms_n == pytest.approx(float(np.sqrt((valid**2).mean())), rel=1e-6)
    assert err.l2_n == pytest.approx(float(np.linalg.norm(valid, axis=1).mean()), rel=1e-6)
    assert err.steps == int(n.sum())


def _train(m: ConditionalAutoencoder, h: torch.Tensor, c: torch.Tensor, n: torch.Tensor, steps: int,
           lr: float = 1e-2, batch: int | None = None) -> list[float]:
    opt = torch.optim.Adam(m.parameters(), lr=lr)
    losses = []
    g = torch.Generator().manual_seed(1)
    for _ in range(steps):
        idx = torch.randperm(len(n), generator=g)[:batch] if batch else torch.arange(len(n))
        loss = masked_loss(m, h[idx], c[idx], n[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    return losses


def test_it_overfits_a_tiny_batch() -> None:
    t = torch.linspace(0, 1, 30)
    h = torch.stack([torch.stack([torch.sin(2 * np.pi * (k + 1) * t + ch) * (k + 1) for ch in range(12)], dim=1)
                     for k in range(6)])  # six distinct smooth 12-channel windows
    c = torch.zeros(6, 30, 6)
    c[:, :, 0] = 1.0
    n = torch.full((6,), 30)
    m = ConditionalAutoencoder(hidden=32, latent=8)
    m.set_normalisation(*normalisation(h.numpy(), n.numpy()))
    losses = _train(m, h, c, n, 300)
    assert losses[-1] < losses[0] / 50, (losses[0], losses[-1])  # measured: 300-850x


def test_the_decoder_reads_the_controls() -> None:
    """Haptics made from the controls: each window's finger-A trace is a random walk, and the force on
    every channel is a fixed multiple of it. A 1-D latent cannot carry a 24-step random walk, so the
    reconstruction has to come from the controls fed to the decoder: with the controls shuffled across the
    batch the error must grow several-fold."""
    g = torch.Generator().manual_seed(5)
    n_win, steps = 64, 24
    walk = torch.cumsum(torch.randn(n_win, steps, generator=g) * 0.1, dim=1).clamp(-1, 1) * 0.5 + 0.5
    c = torch.zeros(n_win, steps, 6)
    c[:, :, 1] = 1.0
    c[:, :, 3] = walk
    gains = torch.linspace(-5, 5, 12)
    h = walk.unsqueeze(-1) * gains + 0.05 * torch.randn(n_win, steps, 12, generator=g)
    n = torch.full((n_win,), steps)
    m = ConditionalAutoencoder(hidden=32, latent=1)
    m.set_normalisation(*normalisation(h.numpy(), n.numpy()))
    _train(m, h, c, n, 400, lr=1e-2, batch=32)
    right = reconstruction_error(m, h.numpy(), c.numpy(), n.numpy()).rms_n
    shuffled = c[torch.randperm(n_win, generator=g)]
    wrong = reconstruction_error(m, h.numpy(), shuffled.numpy(), n.numpy()).rms_n
    spread = float(h.std())
    assert right < 0.25 * spread, (right, spread)
    assert wrong > 3 * right, (right, wrong)
