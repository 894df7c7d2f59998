"""The scan's push detector: a one-sided CUSUM per finger on the force along its push axis, whitened and
with its alarm set from the noise measured at rest, so that its false-touch rate holds on coloured noise.

Why: the CUSUM's false-touch rate depends on the noise's *long-run* spread, not on its per-sample std. A
DAQ low-pass (the OptoForce's 15 Hz filter read at 100 Hz) correlates consecutive samples (lag-1 ``rho``
about 0.39): with the same 0.2 N std the sums wander 1.5x as far, and the settings tuned on white noise
(drift 0.1 N, alarm 2 N: one false touch per 760-910 s per finger) book one per 15-18 s.

What it does, from what the robot observes only (the samples of the rest reading, before the sweep):

1. **measure** (:func:`rest_noise`): per finger the std of the force along its push axis, and the lag-1
   correlation pooled over the three fingers (one DAQ filter setting; pooling makes the estimate of
   ``rho`` three times steadier);
2. **whiten** (AR(1) prewhitening): ``w = (x - rho x_prev) / (1 - rho)``, white for AR(1) noise (first-order
   filtered noise sampled at any rate is AR(1)) with std ``std sqrt((1 + rho) / (1 - rho))``, the noise's
   long-run std, while a steady push keeps its value;
3. **set the alarm** (:func:`alarm_for`): the smallest alarm whose expected interval between false touches
   (Siegmund's approximation of the CUSUM's run length on white Gaussian noise) is ``false_touch_s`` under
   that long-run std, and at least the configured ``push_alarm`` (the alarm with no noise, so a noiseless
   simulation keeps its tuned delay);
4. **detect**: ``S = max(0, S + w - drift)`` per finger, a touch when ``S > alarm``.

The rest reading's own error (its mean is taken over a few hundred correlated samples) shifts the drift a
little per line; ``false_touch_s`` is set above the target (one per 10 minutes) to leave that margin.
A steady push ``p`` is felt after about ``alarm / (p - drift)`` samples (:func:`delay_samples`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FALSE_TOUCH_TARGET_S = 600.0
"""The scan's target: at most one false push touch per 10 minutes of sweeping per finger ..."""
PUSH_N, DELAY_TARGET_S = 0.2, 0.5
"""... with a steady 0.2 N push (a light object sliding ahead) still felt within 0.5 s."""
SIEGMUND_OFFSET = 1.166
"""Siegmund's correction of the alarm for the CUSUM's overshoot (Gaussian increments)."""
MAX_RHO = 0.95
"""The lag-1 correlation is clipped to [0, MAX_RHO]: a negative estimate is noise (no DAQ filter makes it),
and near 1 the whitening divides by nothing."""


def push_cusum(total: np.ndarray, push: np.ndarray, drift: float) -> np.ndarray:
    """One step of the CUSUM per finger: S = max(0, S + push - drift), ``push`` the (whitened) force along
    each finger's push axis less its rest reading (N)."""
    return np.maximum(0.0, total + push - drift)


@dataclass(frozen=True)
class RestNoise:
    """The noise along the push axes at rest: ``std`` (3,) N per finger, ``rho`` the pooled lag-1
    correlation, ``samples`` how many samples per finger it was measured on."""

    std: np.ndarray
    rho: float | np.ndarray
    samples: int

    @property
    def long_run_std(self) -> np.ndarray:
        """(3,) N: the std of the whitened force, the noise's long-run std (AR(1))."""
        rho = np.asarray(self.rho, dtype=np.float64)[..., None]
        return self.std * np.sqrt((1.0 + rho) / (1.0 - rho))


def rest_noise(push: np.ndarray) -> RestNoise:
    """The noise of ``push`` (n, 3), the force along each finger's push axis at rest (nothing touching);
    a batch (..., n, 3) gives ``std`` (..., 3) and ``rho`` (...) arrays."""
    x = np.asarray(push, dtype=np.float64)
    n = x.shape[-2]
    if n < 3:
        return RestNoise(np.zeros(x.shape[:-2] + (3,)), 0.0, n)
    d = x - x.mean(axis=-2, keepdims=True)
    var = (d * d).sum(axis=(-2, -1))
    cov = (d[..., 1:, :] * d[..., :-1, :]).sum(axis=(-2, -1))
    rho = np.clip(np.divide(cov, var, out=np.zeros_like(var), where=var > 0), 0.0, MAX_RHO)
    return RestNoise(d.std(axis=-2), float(rho) if rho.ndim == 0 else rho, n)


def false_touch_samples(drift: float, alarm: np.ndarray | float, std: np.ndarray | float) -> np.ndarray:
    """Expected samples between false touches of the CUSUM (drift, alarm) on white Gaussian noise of ``std``
    (Siegmund's approximation; inf without noise)."""
    std = np.asarray(std, dtype=np.float64)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        k, b = drift / std, np.asarray(alarm) / std + SIEGMUND_OFFSET
        x = 2.0 * k * b
        arl = np.where(k < 1e-6, b * b, (np.expm1(x) - x) / (2.0 * k * k))
    return np.where(std > 0, arl, np.inf)


def delay_samples(push: float, drift: float, alarm: np.ndarray | float, std: np.ndarray | float) -> np.ndarray:
    """Expected samples until a steady ``push`` (N, above ``drift``) is felt (Siegmund; alarm / (push - drift)
    without noise)."""
    mu, std = push - drift, np.asarray(std, dtype=np.float64)
    if mu <= 0:
        return np.full(np.shape(std), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        m, b = mu / std, np.asarray(alarm) / std + SIEGMUND_OFFSET
        d = (np.exp(-2.0 * m * b) + 2.0 * m * b - 1.0) / (2.0 * m * m)
    return np.where(std > 0, d, np.asarray(alarm) / mu)


_NODES, _WEIGHTS = np.polynomial.hermite_e.hermegauss(9)
_WEIGHTS = _WEIGHTS / _WEIGHTS.sum()


def false_touch_rate(drift: float, alarm: np.ndarray | float, std: np.ndarray | float,
                     rest_samples: int = 0) -> np.ndarray:
    """False touches per sample of the CUSUM (drift, alarm) on white Gaussian noise of ``std``, averaged
    over the error of a rest reading that is the mean of ``rest_samples`` samples of that noise (its std
    ``std / sqrt(rest_samples)`` adds to or takes from the drift); 0 without noise."""
    std = np.asarray(std, dtype=np.float64)
    if rest_samples <= 0:
        return 1.0 / false_touch_samples(drift, alarm, std)
    se = std / math.sqrt(rest_samples)
    return sum(w / false_touch_samples(drift + z * se, alarm, std) for z, w in zip(_NODES, _WEIGHTS, strict=True))


def alarm_for(drift: float, std: np.ndarray | float, samples: float, rest_samples: int = 0) -> np.ndarray:
    """The smallest alarm (N) with :func:`false_touch_rate` <= 1 / ``samples`` (0 without noise), by bisection."""
    std = np.asarray(std, dtype=np.float64)
    lo, hi = np.zeros_like(std), np.maximum(std, 1e-12)
    while (short := false_touch_rate(drift, hi, std, rest_samples) * samples > 1).any():
        hi = np.where(short, 2.0 * hi, hi)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        short = false_touch_rate(drift, mid, std, rest_samples) * samples > 1
        lo, hi = np.where(short, mid, lo), np.where(short, hi, mid)
    return np.where(std > 0, hi, 0.0)


class PushDetector:
    """The push detector of one sweep (module docstring), made from the rest reading's samples ``rest``
    (n, 3) of the force along each finger's push axis. Feed it, one sample at a time, that force less the
    rest reading: :meth:`update` (3,), or :meth:`step` for a batch of sweeps (rest (..., n, 3), samples
    (..., 3)). ``false_touch_s`` is at the sample rate ``rate_hz``."""

    def __init__(self, rest: np.ndarray, *, drift: float, alarm: float, false_touch_s: float,
                 rate_hz: float) -> None:
        self.noise = rest_noise(rest)
        self.drift = drift
        self.rho = np.asarray(self.noise.rho, dtype=np.float64)[..., None]
        self.alarm = np.maximum(alarm, alarm_for(drift, self.noise.long_run_std, false_touch_s * rate_hz,
                                                      self.noise.samples))
        self.total = np.zeros_like(self.alarm)
        self.prev: np.ndarray | None = None

    def step(self, push: np.ndarray) -> np.ndarray:
        """One sample (..., 3); whether each finger's sum is past its alarm now."""
        push = np.asarray(push, dtype=np.float64)
        w = push if self.prev is None else (push - self.rho * self.prev) / (1.0 - self.rho)
        self.prev = push
        self.total = push_cusum(self.total, w, self.drift)
        return self.total > self.alarm

    def update(self, push: np.ndarray) -> int | None:
        """One sample (3,); the finger whose sum passed its alarm (the largest excess), else None."""
        if not self.step(push).any():
            return None
        return int(np.argmax(self.total - self.alarm))


@dataclass(frozen=True)
class Fit:
    """How the push detector's settings fit the noise of one finger (:func:`fit`): its ``alarm`` (N), the
    expected seconds of sweeping per false touch and the expected delay (s) to a steady ``PUSH_N`` push."""

    alarm: float
    false_touch_s: float
    delay_s: float

    @property
    def ok(self) -> bool:
        return self.false_touch_s >= FALSE_TOUCH_TARGET_S and self.delay_s <= DELAY_TARGET_S


def fit(noise: RestNoise, *, drift: float, alarm: float, false_touch_s: float, rate_hz: float,
        rest_samples: int) -> list[Fit]:
    """Per finger, what :class:`PushDetector` would do under ``noise`` (one finger's noise, not a batch), with
    a rest reading of ``rest_samples`` samples (the scan's rest and descent)."""
    lr = noise.long_run_std
    alarms = np.maximum(alarm, alarm_for(drift, lr, false_touch_s * rate_hz, rest_samples))
    rates = false_touch_rate(drift, alarms, lr, rest_samples) * rate_hz
    delays = delay_samples(PUSH_N, drift, alarms, lr) / rate_hz
    return [Fit(float(a), float(1.0 / r) if r > 0 else math.inf, float(d))
            for a, r, d in zip(alarms, rates, delays, strict=True)]
