"""The two feature baselines on synthetic signals of known structure: a sinusoid's spectrogram peak in its
frequency bin, sparse codes that tell two frequencies apart, and contact and stall times found from the
signals within a sample."""

from __future__ import annotations

import numpy as np
import pytest

from gws.models.baselines import HandCraftedFeatures, SparseCodingFeatures

RATE = 50.0
L = 90


def _controls(n: int, steps: int = L) -> np.ndarray:
    c = np.zeros((n, steps, 6), np.float32)
    c[:, :, 1] = 1.0  # normal mode
    return c


def _sines(freqs: np.ndarray, rng: np.random.Generator, steps: int = L) -> np.ndarray:
    """(N, steps, 12): per interaction one frequency on every channel, random phase and amplitude, noise."""
    t = np.arange(steps) / RATE
    phase = rng.uniform(0, 2 * np.pi, (len(freqs), 1, 12))
    amp = rng.uniform(1.0, 2.0, (len(freqs), 1, 12))
    x = amp * np.sin(2 * np.pi * freqs[:, None, None] * t[None, :, None] + phase)
    return (x + rng.normal(0, 0.05, x.shape)).astype(np.float32)


def test_a_sinusoid_peaks_in_its_frequency_bin() -> None:
    sc = SparseCodingFeatures(nperseg=20, step=10)
    freqs = sc.frequencies(RATE)
    assert freqs[1] == pytest.approx(2.5) and len(freqs) == sc.bins == 11
    t = np.arange(L) / RATE
    h = np.zeros((1, L, 12), np.float32)
    for ch, f in enumerate((10.0, 5.0, 20.0)):  # bins 4, 2, 8
        h[0, :, ch] = np.sin(2 * np.pi * f * t)
    s = sc.spectrogram(h, np.array([L]))
    assert s.shape == (1, 12, (L - 20) // 10 + 1, 11)
    assert [int(s[0, ch].mean(axis=0).argmax()) for ch in range(3)] == [4, 2, 8]


def test_sparse_codes_separate_two_frequencies_and_are_seeded() -> None:
    rng = np.random.default_rng(0)
    y = np.arange(60) % 2
    h = _sines(np.where(y == 0, 4.0, 16.0), rng)
    c, n = _controls(60), np.full(60, L)
    small = {"atoms": 8, "nperseg": 16, "step": 8, "iterations": 5, "max_frames": 2000}
    sc = SparseCodingFeatures(**small, seed=3)
    x = sc.fit_transform(h, c, n)
    assert x.shape == (60, 12 * 8 * 2) and x.dtype == np.float32
    # nearest class mean, means from the first half, tested on the second: the codes carry the frequency
    tr, te = np.arange(30), np.arange(30, 60)
    means = np.stack([x[tr][y[tr] == k].mean(axis=0) for k in (0, 1)])
    pred = np.argmin(((x[te][:, None, :] - means[None]) ** 2).sum(axis=2), axis=1)
    assert np.mean(pred == y[te]) == 1.0
    again = SparseCodingFeatures(**small, seed=3).fit_transform(h, c, n)
    np.testing.assert_array_equal(x, again)
    other = SparseCodingFeatures(**small, seed=4).fit(h, c, n)
    assert not np.allclose(other.dictionary_, sc.dictionary_)


def test_sparse_codes_read_only_the_valid_samples() -> None:
    rng = np.random.default_rng(1)
    h = _sines(np.array([4.0, 16.0, 8.0, 12.0]), rng)
    n = np.array([90, 60, 41, 10])  # 10 < nperseg: one zero-padded frame
    for i, k in enumerate(n):
        h[i, k:] = 0.0
    sc = SparseCodingFeatures(atoms=6, nperseg=16, step=8, seed=0).fit(h, _controls(4), n)
    x = sc.transform(h, _controls(4), n)
    # more padding, or garbage past the length, changes nothing
    longer = np.concatenate([h, np.zeros((4, 30, 12), np.float32)], axis=1)
    np.testing.assert_allclose(sc.transform(longer, _controls(4, L + 30), n), x, atol=1e-6)
    junk = h.copy()
    for i, k in enumerate(n):
        junk[i, k:] = 50.0
    np.testing.assert_allclose(sc.transform(junk, _controls(4), n), x, atol=1e-6)
    assert list(sc.frame_count(n)) == [10, 6, 4, 1]


def _grasps(rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                                            np.ndarray]:
    """Noisy forces that rise at a known contact, finger positions that ramp and stop at a known stall."""
    h = rng.normal(0.25, 0.08, (count, L, 12)).astype(np.float32)
    c = _controls(count)
    contact = rng.integers(20, 40, count)
    stall = contact + rng.integers(4, 20, count)
    onset = contact - rng.integers(3, 8, count)
    n = rng.integers(70, L + 1, count)
    for i in range(count):
        finger = int(rng.integers(0, 3))
        h[i, contact[i]:, 4 * finger] += np.linspace(1.5, 8.0, L - contact[i])
        ramp = np.clip((np.arange(L) - onset[i]) / (stall[i] - onset[i]), 0.0, 1.0)
        c[i, :, 3:6] = (ramp[:, None] * rng.uniform(0.2, 0.9, 3)).astype(np.float32)
        h[i, n[i]:] = 0.0
        c[i, n[i]:] = 0.0
    return h, c, n, contact, stall


def test_contact_and_stall_are_found_from_the_signals_within_a_sample() -> None:
    rng = np.random.default_rng(2)
    h, c, n, contact, stall = _grasps(rng, 40)
    hc = HandCraftedFeatures()
    ev = hc.events(h, c, n)
    assert ev.touched.all() and ev.stalled.all()
    assert np.abs(ev.contact - contact).max() <= 1
    assert np.abs(ev.stall - stall).max() <= 1
    assert (ev.before == ev.contact - 1).all()


def test_hand_crafted_features_are_the_raw_signals_at_the_events() -> None:
    rng = np.random.default_rng(3)
    h, c, n, _, _ = _grasps(rng, 6)
    hc = HandCraftedFeatures()
    x = hc.fit(h, c, n).transform(h, c, n)
    assert x.shape == (6, hc.dim) == (6, 48) and x.dtype == np.float32
    ev = hc.events(h, c, n)
    for i in range(6):
        sig = np.concatenate([h[i], c[i, :, 3:6]], axis=1)
        np.testing.assert_allclose(x[i, :15], sig[ev.before[i]])
        np.testing.assert_allclose(x[i, 15:30], sig[ev.stall[i]])
        np.testing.assert_allclose(x[i, 30:45], sig[n[i] - 5:n[i]].mean(axis=0), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(x[i, 45:48], [0, 1, 0])
    assert HandCraftedFeatures(times=True).transform(h, c, n).shape == (6, 50)


def test_no_contact_and_no_motion_are_said_not_guessed() -> None:
    rng = np.random.default_rng(4)
    h = rng.normal(0.25, 0.08, (2, L, 12)).astype(np.float32)  # noise only
    c = _controls(2)  # fingers never move
    ev = HandCraftedFeatures().events(h, c, np.array([L, 50]))
    assert not ev.touched.any() and not ev.stalled.any()
    assert list(ev.stall) == [L - 1, 49]


def test_bad_shapes_are_one_clear_error() -> None:
    sc = SparseCodingFeatures()
    with pytest.raises(ValueError, match=r"haptics of shape \(2, 10, 11\): expected \(N, L, 12\)"):
        sc.fit(np.zeros((2, 10, 11)), np.zeros((2, 10, 6)), np.array([10, 10]))
    with pytest.raises(ValueError, match="lengths in"):
        HandCraftedFeatures().transform(np.zeros((2, 10, 12)), np.zeros((2, 10, 6)), np.array([0, 10]))
    with pytest.raises(RuntimeError, match="fit"):
        sc.transform(np.zeros((1, 20, 12)), np.zeros((1, 20, 6)), np.array([20]))
