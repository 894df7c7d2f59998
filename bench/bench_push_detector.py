"""Touch detectors of the scan against the simulated sensor noise (``python bench/bench_push_detector.py``).

Draws the noise of ``config.yaml``'s sensor model (white, ``sensors.noise_std`` per axis, after the
tare) for many sweeps of one finger, with the rest reading taken from the rest and descent samples as
the scan does, and measures for the push detector (``skills.probe.push_cusum`` with ``scan.push_drift``
/ ``scan.push_alarm``) and, as the baseline, the mean-force detector (``scan.light_window`` samples above
``scan.light_threshold``):

* the false-touch rate: seconds of contact-free sweeping per false touch (one finger);
* the delay to a steady push of 0.15, 0.2 and 0.3 N along the finger's push axis (median, and the
  share of sweeps where it is felt within the sweep at all).
"""

from __future__ import annotations

import argparse

import numpy as np

from gws.app.config import load_config
from gws.skills.probe import push_cusum

RATE_HZ = 100.0
SWEEP_S = 4.0
"""A scan line of about 0.28 m at 0.07 m/s."""
REST_SAMPLES = 280
"""0.2 s at the hover plus the 2.6 s guarded descent from 0.15 to 0.02 m at 0.05 m/s."""


def sweeps(n: int, push: float, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """(n, T, 3) force samples less the rest reading, the push along +z (the push axis) from t = 0."""
    t = int(SWEEP_S * RATE_HZ)
    rest = rng.normal(0.0, sigma, (n, 3)) / np.sqrt(REST_SAMPLES)  # the rest reading's own noise
    f = rng.normal(0.0, sigma, (n, t, 3)) - rest[:, None, :]
    f[:, :, 2] += push
    return f


def first_cusum(f: np.ndarray, drift: float, alarm: float) -> np.ndarray:
    """Index of the first sample where the push detector fires, per sweep (-1 = never)."""
    total = np.zeros(f.shape[0])
    hit = np.full(f.shape[0], -1)
    for k in range(f.shape[1]):
        total = push_cusum(total, f[:, k, 2], drift)
        new = (hit < 0) & (total > alarm)
        hit[new] = k
    return hit


def first_mean(f: np.ndarray, window: int, threshold: float) -> np.ndarray:
    """Index of the first sample where the mean force over ``window`` samples exceeds ``threshold``."""
    c = np.cumsum(f, axis=1)
    means = (c[:, window - 1:] - np.pad(c, ((0, 0), (1, 0), (0, 0)))[:, : c.shape[1] - window + 1]) / window
    over = np.linalg.norm(means, axis=2) > threshold
    return np.where(over.any(axis=1), over.argmax(axis=1) + window - 1, -1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweeps", type=int, default=20000, help="contact-free sweeps for the false-touch rate")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    cfg = load_config()
    sigma, s = cfg.sensors.noise_std, cfg.scan
    rng = np.random.default_rng(args.seed)
    detectors = {
        f"push CUSUM (drift {s.push_drift} N, alarm {s.push_alarm} N)":
            lambda f: first_cusum(f, s.push_drift, s.push_alarm),
        f"mean force ({s.light_window} samples > {s.light_threshold} N), baseline":
            lambda f: first_mean(f, s.light_window, s.light_threshold),
    }
    print(f"sensor noise {sigma} N per axis, {RATE_HZ:.0f} Hz, sweeps of {SWEEP_S:.0f} s, "
          f"rest reading from {REST_SAMPLES} samples")
    free = sweeps(args.sweeps, 0.0, sigma, rng)
    pushes = {p: sweeps(1000, p, sigma, rng) for p in (0.15, 0.2, 0.3)}
    for name, first in detectors.items():
        false = int((first(free) >= 0).sum())
        swept = args.sweeps * SWEEP_S
        rate = f"one false touch per {swept / false:,.0f} s" if false else f"no false touch in {swept:,.0f} s"
        print(f"{name}: {rate} of sweeping ({false} in {args.sweeps} sweeps)")
        for p, f in pushes.items():
            k = first(f)
            felt = k >= 0
            delay = f"median {np.median(k[felt]) / RATE_HZ:.2f} s" if felt.any() else "never"
            print(f"  steady {p:.2f} N push: felt in {100 * felt.mean():.0f} % of sweeps, {delay}")


if __name__ == "__main__":
    main()
