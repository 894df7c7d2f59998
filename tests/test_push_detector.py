"""The push detector on synthetic noise (fixed seeds): white, and 15 Hz-filtered (AR(1) at 100 Hz), both
0.2 N std. Over long stretches of contact-free sweeping the false touches stay within the target (one per
10 minutes per finger) and a steady 0.2 N push is felt within 0.5 s (median); the white-noise tuning without
the whitening is shown to miss the target on filtered noise, so these tests can fail."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gws.planners.scan import ScanSettings
from gws.skills.push_detector import (
    DELAY_TARGET_S,
    FALSE_TOUCH_TARGET_S,
    PushDetector,
    alarm_for,
    false_touch_samples,
    fit,
    push_cusum,
    rest_noise,
)

RATE, REST, SWEEP = 100.0, 280, 400
"""100 Hz; the scan's rest reading (rest and descent) and a 4 s sweep."""
RHO_15HZ = math.exp(-2 * math.pi * 15 / 1000) ** 10
"""The DAQ's 15 Hz first-order filter at 1 kHz, read at 100 Hz."""
CFG = ScanSettings()


def sweeps(n: int, rho: float, push: float = 0.0, seed: int = 0) -> np.ndarray:
    """(n, REST + SWEEP, 3) AR(1) noise of 0.2 N std, a push from the sweep's start read through the filter."""
    rng = np.random.default_rng(seed)
    e = rng.normal(0.0, 0.2 * math.sqrt(1 - rho * rho), (n, REST + SWEEP, 3))
    e[:, 0] = rng.normal(0.0, 0.2, (n, 3))
    for k in range(1, REST + SWEEP):
        e[:, k] += rho * e[:, k - 1]
    e[:, REST:] += push * (1 - rho ** np.arange(1, SWEEP + 1))[None, :, None]
    return e


def first_alarm(f: np.ndarray, whiten: bool = True) -> np.ndarray:
    """(n, 3) sample of each finger's first alarm in the sweep, -1 = none."""
    rest, rel = f[:, :REST], f[:, REST:] - f[:, :REST].mean(axis=1, keepdims=True)
    hit = np.full(rel.shape[::2], -1)
    det = PushDetector(rest, drift=CFG.push_drift, alarm=CFG.push_alarm, false_touch_s=CFG.push_false_touch_s,
                       rate_hz=RATE)
    total = np.zeros(hit.shape)
    for k in range(SWEEP):
        if whiten:
            fired = det.step(rel[:, k])
        else:  # the white-noise tuning, as before
            total = push_cusum(total, rel[:, k], CFG.push_drift)
            fired = total > CFG.push_alarm
        hit[(hit < 0) & fired] = k
    return hit


@pytest.mark.parametrize("rho", [0.0, RHO_15HZ], ids=["white", "filtered"])
def test_false_touches_over_200_minutes_of_three_fingers_are_within_the_target(rho: float) -> None:
    n = 3000  # 3,000 sweeps of 4 s: 200 minutes per finger, 600 in all
    false = (first_alarm(sweeps(n, rho, seed=1)) >= 0).sum()
    allowed = 3 * n * SWEEP / RATE / FALSE_TOUCH_TARGET_S  # 60
    assert false <= allowed, f"{false} false touches in {n} sweeps of three fingers (at most {allowed:.0f})"


def test_without_the_whitening_filtered_noise_books_false_touches_far_beyond_the_target() -> None:
    false = (first_alarm(sweeps(300, RHO_15HZ, seed=2), whiten=False) >= 0).sum(axis=0)
    assert (false > 10 * 300 * SWEEP / RATE / FALSE_TOUCH_TARGET_S).all()  # one per ~15-20 s


@pytest.mark.parametrize("rho", [0.0, RHO_15HZ], ids=["white", "filtered"])
def test_a_steady_push_of_0_2_n_is_felt_within_half_a_second(rho: float) -> None:
    k = first_alarm(sweeps(300, rho, push=0.2, seed=3)).ravel()
    assert (k >= 0).all()
    assert np.median(k) / RATE <= DELAY_TARGET_S
    assert np.median(k) / RATE <= (0.25 if rho == 0 else 0.5)


def test_the_rest_noise_and_the_alarm_it_sets() -> None:
    f = sweeps(200, RHO_15HZ, seed=4)[:, :REST]
    noise = rest_noise(f)
    assert np.median(noise.rho) == pytest.approx(RHO_15HZ, abs=0.03)
    assert np.median(noise.std) == pytest.approx(0.2, rel=0.05)
    assert np.median(noise.long_run_std) == pytest.approx(0.2 * math.sqrt((1 + RHO_15HZ) / (1 - RHO_15HZ)), rel=0.05)
    # the alarm found gives the asked run length; more noise, a higher alarm
    a = alarm_for(0.1, np.array([0.2, 0.3]), 150_000)
    assert false_touch_samples(0.1, a, np.array([0.2, 0.3])) == pytest.approx(150_000, rel=1e-6)
    assert a[1] > 2 * a[0]


def test_without_noise_the_alarm_is_the_configured_one() -> None:
    """A noiseless simulation keeps the tuned delay: 0.25 N against 0.1 N drift passes 2.0 N on sample 14."""
    det = PushDetector(np.zeros((280, 3)), drift=0.1, alarm=2.0, false_touch_s=1500, rate_hz=RATE)
    assert det.alarm.tolist() == [2.0, 2.0, 2.0]
    hits = [det.update(np.array([0.0, 0.25, 0.0])) for _ in range(14)]
    assert hits[:13] == [None] * 13 and hits[13] == 1
    fits = fit(rest_noise(np.zeros((280, 3))), drift=0.1, alarm=2.0, false_touch_s=1500, rate_hz=RATE,
               rest_samples=280)
    assert all(f.ok and f.delay_s == pytest.approx(0.2) for f in fits)
