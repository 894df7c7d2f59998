"""Benchmark of the touch-localization particle filter (``python bench/bench_filter.py``).

Times, as the median over many repeats with ``time.perf_counter``:

* one filter update (motion model + measurement model + systematic resampling) at 5,000 and 50,000
  particles, against the targets of docs/benchmarks.md#particle-filter (< 1 ms at 5k, < 5 ms at 50k);
* our systematic resampling alone next to ``filterpy.monte_carlo.systematic_resample`` on the same
  weights (filterpy is a dev dependency; its loop runs in Python);
* the info-gain choice of the next scan line;
* one update with the disk and the ellipse measurement models (the hand's three sensors) at 5,000
  particles, against the ellipse model's target (issue 16: < 2 ms), side by side, and the ellipse model
  with pushes and the hand's footprint (the defaults);
* the info-gain choice by the belief's own shapes (the Scan behaviour's extra lines).
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np
from _timing import median_ms

from gws.planners.measurement.disk import DiskModel, Sensor
from gws.planners.measurement.ellipse import EllipseModel
from gws.planners.particle_filter import ParticleFilter
from gws.planners.particles import systematic_resample
from gws.planners.scan import ScanPlanner, ScanSettings
from gws.planners.touch_observations import ScanResult

CENTER = (0.70, 0.0)
SIZE = (0.40, 0.30)
TARGET_MS = {5_000: 1.0, 50_000: 5.0}
SCANS = [
    ScanResult((0.515, -0.06), (0.885, -0.06), None),
    ScanResult((0.885, 0.03), (0.515, 0.03), (0.66, 0.03)),
]


def weights_after_a_scan(n: int) -> np.ndarray:
    pf = ParticleFilter(CENTER, SIZE, n, rng=0)
    pf.predict()
    pf.weigh(SCANS[1])
    return pf.weights.copy()


def filter_rows(n: int, reps: int) -> list[tuple[str, str, str, str, str, str]]:
    """Timings of one filter size, and of the resampling next to filterpy's."""
    pf = ParticleFilter(CENTER, SIZE, n, rng=0)
    scans = itertools.cycle(SCANS)

    def update() -> None:
        pf.update(next(scans))
        if pf.n_scans >= 8:
            pf.reset()

    def weigh() -> None:
        pf.weigh(SCANS[1])

    t_update = median_ms(update, reps)
    t_predict = median_ms(pf.predict, reps)
    t_weigh = median_ms(weigh, reps)
    t_resample = median_ms(pf.resample, reps)
    w = weights_after_a_scan(n)
    rng = np.random.default_rng(0)

    def ours() -> None:
        systematic_resample(w, rng)

    t_ours = median_ms(ours, reps)
    try:
        from filterpy.monte_carlo import systematic_resample as fp_resample
    except ImportError:
        fp_s, ratio = "n/a", "n/a"
    else:
        w64 = w.astype(np.float64)

        def theirs() -> None:
            fp_resample(w64)

        t_fp = median_ms(theirs, max(5, reps // 10), warmup=1)
        fp_s, ratio = f"{t_fp:.3f}", f"{t_fp / t_ours:.0f}x"
    target = TARGET_MS[n]
    verdict = "PASS" if t_update < target else "FAIL"
    return [
        (f"update (predict+weigh+resample) n={n:,}", f"{t_update:.3f}", "", "", f"< {target:g}", verdict),
        (f"  predict (motion) n={n:,}", f"{t_predict:.3f}", "", "", "", ""),
        (f"  weigh (measurement) n={n:,}", f"{t_weigh:.3f}", "", "", "", ""),
        (f"  resample (indices + gather) n={n:,}", f"{t_resample:.3f}", "", "", "", ""),
        (f"  systematic_resample indices n={n:,}", f"{t_ours:.3f}", fp_s, ratio, "", ""),
    ]


def info_gain_row(n: int, reps: int) -> tuple[str, str, str, str, str, str]:
    """Timing of the info-gain choice of the next line, with the belief after one scan."""
    pf = ParticleFilter(CENTER, SIZE, n, rng=0)
    pf.update(SCANS[0])
    planner = ScanPlanner(ScanSettings(pattern="info_gain"), CENTER, SIZE, rng=0)

    def choose() -> None:
        planner.best_line(pf.particles, pf.weights)

    t = median_ms(choose, reps)
    m = min(n, planner.config.max_eval_particles)
    return (f"info-gain next line ({planner.starts.shape[0]} cand. x {m} part., n={n:,})",
            f"{t:.3f}", "", "", "", "")


HAND = (Sensor(0.0, 0.0, 0.008), Sensor(0.116, -0.033, 0.01), Sensor(0.116, 0.033, 0.01))
"""The probe tip and the two trailing pads, as app/wiring.py gives them to the disk model."""
SHAPE_TARGET_MS = 2.0
FOOTPRINT = (0.15, 0.055)
"""The hand's footprint behind the probe tip (rear, half width), as app/wiring.py gives it."""


def model_rows(n: int, reps: int) -> list[tuple[str, str, str, str, str, str]]:
    """One update with each geometric model (three sensors), and the ellipse's cost over the disk's."""
    times = {}
    models = (("disk", DiskModel(sensors=HAND)), ("ellipse", EllipseModel(sensors=HAND)),
              ("pushes", EllipseModel(sensors=HAND, push_weight=0.1, footprint=FOOTPRINT)))
    for name, model in models:
        pf = ParticleFilter(CENTER, SIZE, n, model=model, rng=0)
        scans = itertools.cycle(SCANS)

        def update(pf: ParticleFilter = pf, scans: itertools.cycle = scans) -> None:
            pf.update(next(scans))
            if pf.n_scans >= 8:
                pf.reset()

        times[name] = median_ms(update, reps)
    d, e, q = times["disk"], times["ellipse"], times["pushes"]
    rows = [(f"update, disk model (3 sensors) n={n:,}", f"{d:.3f}", "", "", "", "")]
    for label, t in ((f"update, ellipse model (3 sensors) n={n:,}, x{e / d:.2f} the disk's", e),
                     (f"the same with pushes and the footprint (the defaults), x{q / d:.2f}", q)):
        rows.append((label, f"{t:.3f}", "", "", f"< {SHAPE_TARGET_MS:g}", "PASS" if t < SHAPE_TARGET_MS else "FAIL"))
    return rows


def shaped_info_gain_row(n: int, reps: int) -> tuple[str, str, str, str, str, str]:
    """The info-gain choice by the belief's own ellipses, three sensors and the blocked outcome (the extra
    lines of the Scan behaviour), with the belief after one scan."""
    pf = ParticleFilter(CENTER, SIZE, n, model=EllipseModel(sensors=HAND, footprint=FOOTPRINT), rng=0)
    pf.update(SCANS[0])
    planner = ScanPlanner(ScanSettings(pattern="info_gain"), CENTER, SIZE, rng=0)

    def choose() -> None:
        planner.best_line(pf.particles, pf.weights, pf.predicted_touches)

    t = median_ms(choose, reps)
    m = min(n, planner.config.max_eval_particles)
    return (f"the same by the ellipses' own shapes and 3 sensors ({m} part.)", f"{t:.3f}", "", "", "", "")


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--repeats", type=int, default=200, help="timed repeats at 5k (50k: a quarter)")
    args = ap.parse_args()
    rows: list[tuple[str, str, str, str, str, str]] = []
    for n in (5_000, 50_000):
        rows += filter_rows(n, args.repeats if n <= 5_000 else max(20, args.repeats // 4))
    for n in (5_000, 50_000):
        rows.append(info_gain_row(n, max(20, args.repeats // 4)))
    rows.append(shaped_info_gain_row(5_000, max(20, args.repeats // 4)))
    rows += model_rows(5_000, args.repeats)
    header = ("step", "ours ms", "filterpy ms", "filterpy/ours", "target ms", "")
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(6)]
    fmt = "  ".join(f"{{:{'<' if i == 0 else '>'}{w}}}" for i, w in enumerate(widths))
    print(fmt.format(*header))
    print("  ".join("-" * w for w in widths))
    for r in rows:
        print(fmt.format(*r))


if __name__ == "__main__":
    main()
