"""The scan's push detector on white, 15 Hz-filtered and emulated-DAQ noise (``python bench/bench_push_detector.py``).

Each sweep is a rest reading of ``REST_SAMPLES`` samples (the rest at the hover and the guarded descent,
as the scan takes it) and ``SWEEP_S`` of sweeping at 100 Hz, three fingers at a time. The detector is
:class:`gws.skills.push_detector.PushDetector` with the ``scan:`` settings of ``config.yaml`` (whitened,
its alarm set from the rest reading's noise); the baseline is the same CUSUM with the white-noise tuning
(``push_drift`` / ``push_alarm``, no whitening, the detector before issue 14). Per noise kind it prints:

* false touches per finger per 10 minutes of contact-free sweeping (the first alarm of each finger in each
  sweep; the target is at most 1);
* the delay to a steady 0.2 N push along the push axis from the sweep's start: the median (target: within
  0.5 s) and the share of sweeps felt within 0.5 s.

Noise kinds:

* ``white``: ``sensors.noise_std`` (0.2 N) white Gaussian noise, as the simulator adds;
* ``filtered``: the same 0.2 N std through the DAQ's 15 Hz first-order low-pass (1 kHz inside the DAQ, read
  every 10th sample): exactly an AR(1) sequence at 100 Hz with lag-1 correlation exp(-2 pi 15 / 1000)^10 =
  0.39, and the push read through the same filter;
* ``daq``: the emulated DAQ path of ``config.emulated.yaml``: white noise (``noise_std`` 0.9 N) at 1 kHz into
  three OptoForce DAQ emulators on ptys (their 15 Hz filter, counts, frames), read by the real OptoForce
  driver at 100 Hz. Simulated time (the clock advances as the emulators are fed), so it runs faster than
  real time: about 20x on the 2-core machine.

``--minutes`` is the sweeping per finger per noise kind (synthetic kinds; ``--daq-minutes`` for the DAQ
path, which is slower).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from gws.app.config import load_config
from gws.description.hand import PUSH_AXES
from gws.hal.emulators.optoforce_pty import DaqEmulator, PtyDaq
from gws.hal.optoforce.device import make_sensors
from gws.hal.optoforce.frames import COUNTER_HZ, FILTER_HZ
from gws.hal.optoforce.options import SensorSettings
from gws.skills.push_detector import PushDetector, push_cusum

RATE_HZ = 100.0
SWEEP_S = 4.0
"""A scan line of about 0.28 m at 0.07 m/s."""
SWEEP = int(SWEEP_S * RATE_HZ)
REST_SAMPLES = 280
"""0.2 s at the hover plus the 2.6 s guarded descent from 0.15 to 0.02 m at 0.05 m/s."""
PUSH = 0.2
"""N, the steady push whose delay is measured."""
PUSH_SWEEPS = 1000
DELAY_TARGET_S = 0.5
FALSE_TARGET = 1.0
"""False touches per finger per 10 minutes of sweeping, at most."""
ROOT = Path(__file__).resolve().parent.parent


def filter_rho(cutoff_hz: float, decimation: int = 10) -> float:
    """Lag-1 correlation, at the read rate, of white noise through the DAQ's first-order low-pass at 1 kHz."""
    return math.exp(-2.0 * math.pi * cutoff_hz / COUNTER_HZ) ** decimation


def ar1(n: int, t: int, rho: float, std: float, rng: np.random.Generator) -> np.ndarray:
    """(n, t, 3) stationary AR(1) noise of ``std`` and lag-1 correlation ``rho`` (white for rho = 0)."""
    e = rng.normal(0.0, std * math.sqrt(1.0 - rho * rho), (n, t, 3))
    e[:, 0] = rng.normal(0.0, std, (n, 3))
    if rho:
        for k in range(1, t):
            e[:, k] += rho * e[:, k - 1]
    return e


def synthetic(n: int, std: float, rho: float, push: float, rng: np.random.Generator) -> np.ndarray:
    """(n, REST_SAMPLES + SWEEP, 3) push-axis force of ``n`` sweeps: the push from the sweep's start, read
    through the filter that makes ``rho`` (first order: a step's reading is 1 - rho^(k + 1) of it)."""
    f = ar1(n, REST_SAMPLES + SWEEP, rho, std, rng)
    f[:, REST_SAMPLES:] += push * (1.0 - rho ** np.arange(1, SWEEP + 1))[None, :, None]
    return f


class _FedClock:
    """The driver's clock in simulated time: ``sleep`` feeds the emulators the 1 kHz samples of that time."""

    def __init__(self, daqs: list[PtyDaq], noise_std: float, bias: np.ndarray, rng: np.random.Generator) -> None:
        self.daqs, self.noise_std, self.bias, self.rng = daqs, noise_std, bias, rng
        self.t, self.done = 0.0, 0
        self.push = np.zeros((3, 3))

    def now(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += max(dt, 0.0)
        due = int(round(self.t * COUNTER_HZ)) - self.done
        if due <= 0:
            for d in self.daqs:
                d.pump()
            return
        self.done += due
        forces = self.bias + self.push + self.noise_std * self.rng.standard_normal((due, 3, 3))
        for i, d in enumerate(self.daqs):
            d.pump()
            d.emit(d.emulator.sample_many(forces[:, i:i + 1, :]))


def daq_stream(sweeps: int, pushed: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, str]:
    """Push-axis force of ``sweeps`` free then ``pushed`` pushed sweeps (each (REST_SAMPLES + SWEEP, 3)) read
    through the emulated DAQ path of ``config.emulated.yaml``, and a description of that path."""
    opts = load_config(ROOT / "config.emulated.yaml").sensors
    settings = SensorSettings.from_options(opts)
    sens = np.asarray(settings.sensitivity, dtype=np.float64)
    daqs = [PtyDaq(DaqEmulator(1, sens[i:i + 1], serial=f"SIM0000{i + 1}")) for i in range(3)]
    axes = np.asarray(PUSH_AXES, dtype=np.float64)
    clock = _FedClock(daqs, opts.noise_std, rng.normal(0.0, opts.bias_std, (3, 3)), rng)
    sensors = make_sensors([d.port for d in daqs], settings, clock)
    length = REST_SAMPLES + SWEEP
    out: list[np.ndarray] = []
    try:
        sensors.connect()
        sensors.read()
        sensors.tare()
        for s in range(sweeps + pushed):
            got: list[np.ndarray] = []
            while len(got) < length:
                clock.push = PUSH * axes if s >= sweeps and len(got) >= REST_SAMPLES else 0.0 * axes
                near = REST_SAMPLES - 10 <= len(got) < REST_SAMPLES + 5  # one sample at a time round the onset
                clock.sleep(0.01 if near else 0.05)
                got += [smp.values.reshape(3, 4)[:, 1:] for smp in sensors.read()]
            out.append(np.einsum("nfk,fk->nf", np.stack(got[:length]), axes))
            # the rest of the chunk is dropped; the next sweep's rest reading starts after it
    finally:
        sensors.disconnect()
        for d in daqs:
            d.close()
    f = np.stack(out)
    path = (f"config.emulated.yaml: {opts.noise_std} N white at 1 kHz, DAQ filter {opts.filter} "
            f"({FILTER_HZ[opts.filter]:g} Hz), speed {opts.speed} ({sensors.rate_hz:g} Hz), real OptoForce driver")
    return f[:sweeps], f[sweeps:], path


def first_alarm(f: np.ndarray, cfg: object, adaptive: bool) -> tuple[np.ndarray, np.ndarray]:
    """Sample index (from the sweep's start) of each finger's first alarm per sweep (n, 3), -1 = never; and
    the alarms (n, 3). The rest reading is the mean of the rest samples, as the scan takes it."""
    rest, sweep = f[:, :REST_SAMPLES], f[:, REST_SAMPLES:]
    rel = sweep - rest.mean(axis=1, keepdims=True)
    hit = np.full(rel.shape[::2], -1)
    if adaptive:
        det = PushDetector(rest, drift=cfg.push_drift, alarm=cfg.push_alarm,  # type: ignore[attr-defined]
                           false_touch_s=cfg.push_false_touch_s, rate_hz=RATE_HZ)  # type: ignore[attr-defined]
        for k in range(rel.shape[1]):
            hit[(hit < 0) & det.step(rel[:, k])] = k
        return hit, det.alarm
    total = np.zeros(hit.shape)
    for k in range(rel.shape[1]):
        total = push_cusum(total, rel[:, k], cfg.push_drift)  # type: ignore[attr-defined]
        hit[(hit < 0) & (total > cfg.push_alarm)] = k  # type: ignore[attr-defined]
    return hit, np.full(hit.shape, cfg.push_alarm)  # type: ignore[attr-defined]


def report(name: str, free: np.ndarray, pushed: np.ndarray, cfg: object) -> bool:
    """Prints one noise kind's figures; whether the detector met both targets."""
    minutes = len(free) * SWEEP_S / 60.0
    d = free - free.mean(axis=1, keepdims=True)
    lag = (d[:, 1:] * d[:, :-1]).sum() / (d * d).sum()
    print(f"{name}: std {d.std():.3f} N, lag-1 correlation {lag:.2f}; {minutes:,.0f} min of sweeping per "
          f"finger, {len(pushed)} sweeps with a steady {PUSH} N push")
    ok = True
    for label, adaptive in (("whitened CUSUM, alarm from the rest noise", True),
                            ("baseline: fixed CUSUM (white-noise tuning)", False)):
        hit, alarm = first_alarm(free, cfg, adaptive)
        false = (hit >= 0).sum(axis=0)
        per10 = false / minutes * 10.0
        k, _ = first_alarm(pushed, cfg, adaptive)
        k = k.ravel()
        felt = k >= 0
        delay = np.median(np.where(felt, k, 10**9)) / RATE_HZ
        within = 100.0 * (felt & (k / RATE_HZ <= DELAY_TARGET_S)).mean()
        met = per10.max() <= FALSE_TARGET and delay <= DELAY_TARGET_S
        ok &= met or not adaptive
        print(f"  {label}: {per10.mean():.2f} false touches per finger per 10 min "
              f"(A/B/C {'/'.join(f'{v:.2f}' for v in per10)}; {false.sum()} in all), alarm median "
              f"{np.median(alarm):.2f} N; {PUSH} N push felt after a median {delay:.2f} s, within "
              f"{DELAY_TARGET_S} s in {within:.0f} % of sweeps" + (f"  [target {'met' if met else 'MISSED'}]"
                                                                 if adaptive else ""))
    return ok


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=1000.0,
                    help="minutes of sweeping per finger for the white and filtered noise (default 1000)")
    ap.add_argument("--daq-minutes", type=float, default=30.0,
                    help="the same for the emulated DAQ path (default 30, about 2 min with the pushes; 0 skips it)")
    ap.add_argument("--daq-pushes", type=int, default=100, help="pushed sweeps on the DAQ path (default 100)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--false-touch-s", type=float, help="scan.push_false_touch_s to try (default: the config's)")
    args = ap.parse_args()
    cfg = load_config()
    if args.false_touch_s is not None:
        cfg = cfg.with_overrides(scan={"push_false_touch_s": args.false_touch_s})
    s, sigma = cfg.scan, cfg.sensors.noise_std
    rng = np.random.default_rng(args.seed)
    n = max(1, int(args.minutes * 60.0 / SWEEP_S))
    rho = filter_rho(15.0)
    print(f"push detector: drift {s.push_drift} N, alarm at least {s.push_alarm} N, set for one false touch per "
          f"{s.push_false_touch_s:g} s per finger; {RATE_HZ:.0f} Hz, sweeps of {SWEEP_S:.0f} s, rest reading "
          f"from {REST_SAMPLES} samples")
    ok = True
    for name, r in ((f"white ({sigma} N)", 0.0), (f"filtered ({sigma} N, 15 Hz first-order)", rho)):
        ok &= report(name, synthetic(n, sigma, r, 0.0, rng), synthetic(PUSH_SWEEPS, sigma, r, PUSH, rng), s)
    if args.daq_minutes > 0:
        t0 = time.perf_counter()
        free, pushed, path = daq_stream(max(1, int(args.daq_minutes * 60.0 / SWEEP_S)), args.daq_pushes, rng)
        ok &= report(f"daq ({path}; {time.perf_counter() - t0:.0f} s)", free, pushed, s)
    print(f"targets (at most {FALSE_TARGET:g} false touch per finger per 10 min, {PUSH} N felt within "
          f"{DELAY_TARGET_S} s): {'met on every noise kind' if ok else 'MISSED'}")


if __name__ == "__main__":
    main()
