"""The two haptic feature baselines of the paper's perception tables (docs/method.md#haptic-features).

Both take the arrays of :func:`gws.models.window.stack` (or of ``HapticDataset``): ``haptics`` (N, L, 12) N,
per finger A, B, C the magnitude F and Fx, Fy, Fz; ``controls`` (N, L, 6) the mode one-hot (pinch, normal,
wide) and the finger A, B, C positions / 255; ``lengths`` (N,) the valid samples. ``fit`` learns what the
features need from unlabelled data (labels are never used), ``transform`` returns (N, D) float32.

- :class:`SparseCodingFeatures`, after Roberge et al. 2016 (a 1-D variant of ST-HMP): the magnitude
  spectrogram of each force series, a dictionary learned on the spectrogram frames, the sparse code of every
  frame, pooled over time and concatenated over the channels.
- :class:`HandCraftedFeatures`, after Spiers et al. 2016: the raw signals (12 forces and the 3 finger
  positions) at three events found in the signals themselves: just before contact, when the closing stalls
  on the object, and at equilibrium.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

FORCE_MAGNITUDES = (0, 4, 8)
"""The channels of the three fingertips' force magnitudes F (A, B, C) in the 12-D haptics."""
POSITIONS = slice(3, 6)
"""The finger A, B, C positions / 255 in the 6-D controls."""
MODES = slice(0, 3)
"""The mode one-hot in the controls."""


def _check(haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    h = np.asarray(haptics, np.float32)
    c = np.asarray(controls, np.float32)
    n = np.asarray(lengths, np.int64).reshape(-1)
    if h.ndim != 3 or h.shape[2] != 12:
        raise ValueError(f"haptics of shape {h.shape}: expected (N, L, 12)")
    if c.shape != (*h.shape[:2], 6):
        raise ValueError(f"controls of shape {c.shape}: expected {(*h.shape[:2], 6)} beside haptics {h.shape}")
    if n.shape != (h.shape[0],):
        raise ValueError(f"lengths of shape {n.shape}: expected ({h.shape[0]},)")
    if h.shape[0] and (n.min() < 1 or n.max() > h.shape[1]):
        raise ValueError(f"lengths in [{n.min()}, {n.max()}]: expected in [1, {h.shape[1]}]")
    return h, c, n


# --- sparse coding on spectrograms ----------------------------------------------------------------------
@dataclass
class SparseCodingFeatures:
    """Spectrogram + dictionary learning + sparse coding + pooling (Roberge et al. 2016).

    Each of the ``channels`` is cut into frames of ``nperseg`` samples, ``step`` apart (a Hann window, no
    detrending, so the 0 Hz bin keeps the force level); a frame is its magnitude spectrum, ``log1p`` of it with
    ``log``. One dictionary of ``atoms`` atoms is learned on frames of all channels (at most ``max_frames``
    of them, drawn with ``seed``; scikit-learn's MiniBatchDictionaryLearning with ``alpha``), each frame
    is coded with ``nonzero`` atoms (orthogonal matching pursuit), and per channel the codes are pooled over
    the frames inside the valid length: the maximum of |code| and the mean of the code. D = channels x
    atoms x 2."""

    atoms: int = 32
    nperseg: int = 16
    step: int = 8
    nonzero: int = 3
    alpha: float = 0.1
    log: bool = True
    channels: tuple[int, ...] = tuple(range(12))
    max_frames: int = 20_000
    iterations: int = 300
    seed: int = 0

    def __post_init__(self) -> None:
        if not 1 <= self.step <= self.nperseg:
            raise ValueError(f"step={self.step}: expected in [1, nperseg={self.nperseg}]")
        if not 1 <= self.nonzero <= self.atoms:
            raise ValueError(f"nonzero={self.nonzero}: expected in [1, atoms={self.atoms}]")
        self.dictionary_: np.ndarray | None = None

    @property
    def bins(self) -> int:
        """Frequency bins of a frame (0 Hz up to the Nyquist frequency)."""
        return self.nperseg // 2 + 1

    def frequencies(self, rate_hz: float) -> np.ndarray:
        """The frequency (Hz) of each bin for samples at ``rate_hz``."""
        return np.fft.rfftfreq(self.nperseg, d=1.0 / rate_hz)

    def frame_count(self, lengths: np.ndarray) -> np.ndarray:
        """Frames inside each valid length (at least one: a shorter series gives its zero-padded frame)."""
        n = np.asarray(lengths, np.int64)
        return np.maximum(1, (n - self.nperseg) // self.step + 1)

    def spectrogram(self, haptics: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """(N, C, T, F) magnitude spectra (log1p with ``log``) of the frames of each channel, T frames over the
        padded length; the frames past a series' length hold samples of the padding."""
        from scipy.signal import spectrogram

        h = np.asarray(haptics, np.float32)[:, :, list(self.channels)]
        pad = max(0, self.nperseg - h.shape[1])
        if pad:
            h = np.pad(h, ((0, 0), (0, pad), (0, 0)))
        valid = np.arange(h.shape[1])[None, :] < np.asarray(lengths)[:, None]
        h = h * valid[:, :, None]
        _, _, s = spectrogram(h, nperseg=self.nperseg, noverlap=self.nperseg - self.step, window="hann",
                              detrend=False, scaling="spectrum", mode="magnitude", axis=1)
        # scipy puts the two new axes last: (N, F, C, T) -> (N, C, T, F)
        s = np.transpose(s, (0, 2, 3, 1)).astype(np.float32)
        return np.log1p(s) if self.log else s

    def _frames(self, haptics: np.ndarray, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The frames (M, F) and, per frame, its (interaction, channel) row index into N x C."""
        s = self.spectrogram(haptics, lengths)
        n, c, t, _ = s.shape
        keep = np.arange(t)[None, :] < self.frame_count(lengths)[:, None]  # (N, T)
        mask = np.broadcast_to(keep[:, None, :], (n, c, t))
        rows = np.broadcast_to(np.arange(n * c).reshape(n, c, 1), (n, c, t))
        return s[mask], rows[mask]

    def fit(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray) -> SparseCodingFeatures:
        from sklearn.decomposition import MiniBatchDictionaryLearning

        h, _, n = _check(haptics, controls, lengths)
        frames, _ = self._frames(h, n)
        rng = np.random.default_rng(self.seed)
        if frames.shape[0] > self.max_frames:
            frames = frames[rng.choice(frames.shape[0], self.max_frames, replace=False)]
        if frames.shape[0] < self.atoms:
            raise ValueError(f"{frames.shape[0]} spectrogram frames to learn {self.atoms} atoms from: too few")
        learner = MiniBatchDictionaryLearning(n_components=self.atoms, alpha=self.alpha, batch_size=256,
                                              max_iter=self.iterations, random_state=self.seed,
                                              transform_algorithm="omp")
        learner.fit(frames)
        self.dictionary_ = learner.components_.astype(np.float32)
        return self

    def codes(self, haptics: np.ndarray, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The sparse code (M, atoms) of every valid frame and its (interaction, channel) row."""
        from sklearn.decomposition import sparse_encode

        if self.dictionary_ is None:
            raise RuntimeError("SparseCodingFeatures: fit() before transform()")
        frames, rows = self._frames(haptics, lengths)
        with warnings.catch_warnings():  # a frame that fewer atoms already reproduce exactly: its code is fine
            warnings.filterwarnings("ignore", message="Orthogonal matching pursuit ended prematurely")
            codes = sparse_encode(frames, self.dictionary_, algorithm="omp", n_nonzero_coefs=self.nonzero)
        return codes.astype(np.float32), rows

    def transform(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        h, _, n = _check(haptics, controls, lengths)
        codes, rows = self.codes(h, n)
        cells = h.shape[0] * len(self.channels)
        peak = np.zeros((cells, self.atoms), np.float32)
        np.maximum.at(peak, rows, np.abs(codes))
        total = np.zeros((cells, self.atoms), np.float32)
        np.add.at(total, rows, codes)
        count = np.bincount(rows, minlength=cells).astype(np.float32)[:, None]
        mean = total / np.maximum(count, 1.0)
        out = np.concatenate([peak, mean], axis=1).reshape(h.shape[0], -1)
        return out.astype(np.float32)

    def fit_transform(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        return self.fit(haptics, controls, lengths).transform(haptics, controls, lengths)


# --- hand-crafted features at three events ---------------------------------------------------------------
@dataclass(frozen=True)
class Events:
    """Sample indices of the three events per interaction (N,), and whether contact / a stall was found."""

    contact: np.ndarray
    before: np.ndarray
    stall: np.ndarray
    equilibrium_from: np.ndarray
    touched: np.ndarray
    stalled: np.ndarray


@dataclass(frozen=True)
class HandCraftedFeatures:
    """The raw signals at three events (Spiers et al. 2016), each found from the signals and controls.

    - contact: the first sample where a fingertip's force magnitude exceeds its noise threshold: the median
      of the first ``noise_samples`` samples (the approach, before anything can touch) plus
      ``noise_k`` times their standard deviation, and at least ``min_rise`` N above that median. *Before
      contact* is the sample ``before`` samples earlier (the first sample when no contact is found: then
      the features repeat the free signals).
    - stall: closing begins at the first sample where a finger position has moved more than ``move_eps``
      from its first value; the closing stalls at the first sample after that from which no finger moves
      by more than ``stall_eps`` (summed over the three) over the next ``stall_samples`` samples: the
      fingers stopped on the object (or at their end). The last valid sample when they never stall.
    - equilibrium: the mean over the last ``equilibrium_samples`` valid samples.

    Per event the 12 forces and the 3 finger positions; then the mode one-hot: D = 3 x 15 + 3 = 48, plus
    the contact and stall times (fractions of the padded length) with ``times``. ``fit`` learns nothing."""

    noise_samples: int = 10
    noise_k: float = 5.0
    min_rise: float = 0.5
    before: int = 1
    move_eps: float = 1.5 / 255
    stall_eps: float = 1.5 / 255
    stall_samples: int = 3
    equilibrium_samples: int = 5
    times: bool = False

    @property
    def dim(self) -> int:
        return 3 * 15 + 3 + (2 if self.times else 0)

    def events(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray) -> Events:
        h, c, n = _check(haptics, controls, lengths)
        count, steps = h.shape[:2]
        idx = np.arange(steps)[None, :]
        valid = idx < n[:, None]
        # contact: a fingertip force magnitude above the noise of the window's first samples
        force = h[:, :, list(FORCE_MAGNITUDES)]  # (N, L, 3)
        k0 = np.clip(np.minimum(self.noise_samples, n), 1, None)
        head = idx[:, :, None] < k0[:, None, None]
        head_f = np.where(head, force, np.nan)
        base = np.nanmedian(head_f, axis=1)  # (N, 3)
        spread = np.nanstd(head_f, axis=1)
        threshold = base + np.maximum(self.noise_k * spread, self.min_rise)
        above = (force > threshold[:, None, :]).any(axis=2) & valid & (idx >= k0[:, None])
        touched = above.any(axis=1)
        contact = np.where(touched, above.argmax(axis=1), 0)
        before = np.where(touched, np.maximum(contact - self.before, 0), 0)
        # stall: the fingers moved, then stopped moving
        pos = c[:, :, POSITIONS]  # (N, L, 3)
        moved = (np.abs(pos - pos[:, :1, :]) > self.move_eps).any(axis=2) & valid
        began = moved.any(axis=1)
        onset = np.where(began, moved.argmax(axis=1), 0)
        w = self.stall_samples
        step = np.abs(np.diff(pos, axis=1)).sum(axis=2)  # (N, L-1): movement from sample i to i+1
        step = np.concatenate([step, np.zeros((count, 1), np.float32)], axis=1)
        step[idx >= n[:, None] - 1] = 0.0  # no movement into the padding
        csum = np.concatenate([np.zeros((count, 1), np.float64), np.cumsum(step, axis=1, dtype=np.float64)], axis=1)
        ahead = csum[:, np.minimum(idx[0] + w, steps)] - csum[:, idx[0]]  # movement over the next w samples
        still = (ahead <= self.stall_eps) & (idx > onset[:, None]) & (idx + w <= n[:, None] - 1)
        stalled = began & still.any(axis=1)
        stall = np.where(stalled, still.argmax(axis=1), n - 1)
        eq_from = np.maximum(n - self.equilibrium_samples, 0)
        return Events(contact=contact, before=before, stall=stall, equilibrium_from=eq_from, touched=touched,
                      stalled=stalled)

    def fit(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray) -> HandCraftedFeatures:
        _check(haptics, controls, lengths)
        return self

    def transform(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        h, c, n = _check(haptics, controls, lengths)
        ev = self.events(h, c, n)
        signals = np.concatenate([h, c[:, :, POSITIONS]], axis=2)  # (N, L, 15)
        rows = np.arange(h.shape[0])
        idx = np.arange(h.shape[1])[None, :]
        eq_mask = (idx >= ev.equilibrium_from[:, None]) & (idx < n[:, None])
        eq = (signals * eq_mask[:, :, None]).sum(axis=1) / eq_mask.sum(axis=1, keepdims=True)
        parts = [signals[rows, ev.before], signals[rows, ev.stall], eq, c[:, 0, MODES]]
        if self.times:
            parts.append(np.stack([ev.contact, ev.stall], axis=1) / float(h.shape[1]))
        return np.concatenate(parts, axis=1).astype(np.float32)

    def fit_transform(self, haptics: np.ndarray, controls: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        return self.transform(haptics, controls, lengths)
