"""Benchmark of how well the simulated fingertips tell the materials apart (``python bench/bench_material.py``).

The material separation figure: one box of one size and one mass for each of the seven material classes,
``-n`` poses each (default 8; a seeded uniform position and yaw inside the box, as ``gws-sim grasps`` places
objects), one grasp per pose through the real grasp interaction (:func:`gws.skills.interaction.run_grasp`,
the ``grasp:`` section's approach, close, lift and hold) in the normal mode, the palm over the box centre at
the initial policy's nominal height for the box (no random offset), the yaw fixed (so the box's yaw varies
the contact geometry). From the recorded 12-D haptics of every grasp it computes, on the summed pad force
F = A_F + B_F + C_F:

* ``peak``: the largest F between the ``close`` and ``lift`` events (N);
* ``rise``: the time the first force rise takes, from the first sample at ``RISE_FROM`` (2 N, above the
  summed noise floor of about 1 N) to the first at ``RISE_TO`` (10 N) (s; the issue's 1-10 N measure);
* ``rise_samples``: the same in 100 Hz samples (how many samples the force rise spans);
* ``rise_peak``: the time from 10 % to 90 % of the peak (s): the whole build-up, the wrapping phalanges
  included;
* ``settled``: the mean F over the last 0.2 s before the lift (N);
* ``relax``: settled / peak (a contact that creeps, or an impact overshoot, shows here);
* ``hold``: the mean F over the hold (N);
* ``lift_gain``: hold - settled (N): the squeeze change once the object hangs in the fingers;
* ``shear``: the mean tangential force sqrt(Fx^2 + Fy^2) summed over the fingers during the hold (N): the
  weight and the slip carried by friction.

It prints per feature the separation ratio: the spread (std) of the seven per-material means divided by the
mean within-material std; below 1 the pose dominates the material. Per material pair it prints |mean
difference| / pooled std on the feature that separates that pair best. As the in-run baseline it repeats the
whole measurement with the seven boxes all of ONE material (``--baseline-material``, default wood): the
ratios then measure pose-only spread (with n poses the expected ratio of pure noise is about 1/sqrt(n)).

The default run (7 x 8 grasps, twice) takes about 1-2 minutes on one core. Only a box defined here is
grasped, never a shipped test object.
"""

from __future__ import annotations

import argparse
import itertools
import logging
import tempfile
import time
from pathlib import Path

import numpy as np

from gws.app.config import load_config
from gws.app.sim_cli import GraspBench
from gws.hal.types import TACTILE_CHANNELS, GraspPose, GripperMode
from gws.sim_backend.materials import MATERIAL_NAMES, attach_creep
from gws.sim_backend.object_set import load_object_set

BOX_SIZE = (0.06, 0.06, 0.08)
"""m: a box the hand closes on in every mode, well inside the opening."""
BOX_MASS = 0.2
"""kg: one mass for every class, so the mass does not separate them (friction and stiffness must)."""
FEATURES = ("peak", "rise", "rise_samples", "rise_peak", "settled", "relax", "hold", "lift_gain", "shear")
SETTLE_S = 0.2
RISE_FROM, RISE_TO = 2.0, 10.0
MAX_DRAWS = 20
_F = [TACTILE_CHANNELS.index(f"{f}_F") for f in "ABC"]
_FX = [TACTILE_CHANNELS.index(f"{f}_Fx") for f in "ABC"]
_FY = [TACTILE_CHANNELS.index(f"{f}_Fy") for f in "ABC"]


def box_set(materials: list[str], folder: Path) -> list:
    """An object set of one box per entry of ``materials`` (names box-0.., the same size and mass)."""
    lines = ["name: material-bench", "objects:"]
    size = ", ".join(f"{s:g}" for s in BOX_SIZE)
    for i, m in enumerate(materials):
        lines.append(f"  - {{name: box-{i}-{m}, primitive: {{shape: box, size: [{size}]}}, material: {m}, "
                     f"mass: {BOX_MASS:g}}}")
    path = folder / "material-bench.yaml"
    path.write_text("\n".join(lines) + "\n")
    return list(load_object_set(path).objects)


def features(record) -> dict[str, float]:
    """The features of one grasp record (see the module docstring)."""
    t, h, ev = record.t, record.haptics.astype(np.float64), record.events
    total = h[:, _F].sum(axis=1)
    close = (t >= ev["close"]) & (t < ev["lift"])
    tc, fc = t[close], total[close]
    peak = float(fc.max()) if fc.size else 0.0
    rise = rise_peak = float("nan")
    if peak > 1.0:
        i10 = int(np.argmax(fc >= 0.1 * peak))
        i90 = int(np.argmax(fc >= 0.9 * peak))
        rise_peak = float(tc[i90] - tc[i10])
    if peak >= RISE_TO:
        rise = float(tc[int(np.argmax(fc >= RISE_TO))] - tc[int(np.argmax(fc >= RISE_FROM))])
    settled_mask = (t >= ev["lift"] - SETTLE_S) & (t < ev["lift"])
    settled = float(total[settled_mask].mean())
    hold_mask = (t >= ev["hold"]) & (t < ev["end"])
    hold = float(total[hold_mask].mean())
    shear = float(np.hypot(h[:, _FX], h[:, _FY])[hold_mask].sum(axis=1).mean())
    return {"peak": peak, "rise": rise, "rise_samples": rise * 100.0, "rise_peak": rise_peak, "settled": settled,
            "relax": settled / peak if peak > 1.0 else float("nan"), "hold": hold,
            "lift_gain": hold - settled, "shear": shear}


def measure(materials: list[str], n: int, seed: int, configs: tuple[str, ...] = ()) -> np.ndarray:
    """Features (len(materials), n, len(FEATURES)) of n grasps on each box."""
    logging.getLogger("gws").setLevel(logging.WARNING)
    cfg = load_config(list(configs))
    out = np.full((len(materials), n, len(FEATURES)), np.nan)
    with tempfile.TemporaryDirectory() as tmp:
        specs = box_set(materials, Path(tmp))
        bench = GraspBench(cfg, seed=seed)
        attach_creep(bench.world)  # (once per world; a no-op where the simulated robot attached it already)
        z = float(bench.policy.nominal_z(BOX_SIZE[2]))
        try:
            for i, spec in enumerate(specs):
                rng = np.random.default_rng([seed, i])
                for k in range(n):
                    for _ in range(MAX_DRAWS):  # a pose the arm refuses (fingers into a wall): place again
                        bench.place(spec, rng)
                        pos = bench.world.object_pose()[0]
                        record = bench.grasp(GraspPose(float(pos[0]), float(pos[1]), z, 0.0), GripperMode.BASIC)
                        if record.reachable:
                            break
                    if record.reachable:
                        f = features(record)
                        out[i, k] = [f[name] for name in FEATURES]
        finally:
            bench.close()
    return out


def ratios(x: np.ndarray) -> np.ndarray:
    """Per feature: std of the per-group means / mean within-group std (x: groups, n, features)."""
    means = np.nanmean(x, axis=1)
    within = np.nanmean(np.nanstd(x, axis=1, ddof=1), axis=0)
    return np.nanstd(means, axis=0, ddof=1) / np.where(within > 0, within, np.nan)


def pair_separation(x: np.ndarray) -> list[tuple[int, int, str, float]]:
    """Per pair of groups: the feature with the largest |mean difference| / pooled std, and that value."""
    out = []
    for a, b in itertools.combinations(range(x.shape[0]), 2):
        best, best_f = -1.0, ""
        for j, name in enumerate(FEATURES):
            xa, xb = x[a, :, j], x[b, :, j]
            xa, xb = xa[np.isfinite(xa)], xb[np.isfinite(xb)]
            if len(xa) < 2 or len(xb) < 2:
                continue
            pooled = np.sqrt((np.var(xa, ddof=1) + np.var(xb, ddof=1)) / 2.0)
            d = abs(xa.mean() - xb.mean()) / pooled if pooled > 0 else (np.inf if xa.mean() != xb.mean() else 0.0)
            if d > best:
                best, best_f = float(d), name
        out.append((a, b, best_f, best))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-n", type=int, default=8, help="poses (grasps) per box")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--baseline-material", default="wood", choices=MATERIAL_NAMES,
                    help="the material of all seven boxes of the pose-only baseline")
    ap.add_argument("--no-baseline", action="store_true", help="skip the pose-only baseline run")
    ap.add_argument("--config", action="append", default=[], metavar="FILE",
                    help="a YAML file laid over the default config (again for several, in order)")
    args = ap.parse_args()
    configs = tuple(args.config)
    t0 = time.perf_counter()
    mats = list(MATERIAL_NAMES)
    x = measure(mats, args.n, args.seed, configs)
    t1 = time.perf_counter()
    print(f"\nper-material means ({args.n} poses each, {t1 - t0:.0f} s)")
    print(f"{'material':<16}" + "".join(f"{f:>13}" for f in FEATURES))
    means, stds = np.nanmean(x, axis=1), np.nanstd(x, axis=1, ddof=1)
    for i, m in enumerate(mats):
        print(f"{m:<16}" + "".join(f"{means[i, j]:>7.3g}±{stds[i, j]:<5.2g}" for j in range(len(FEATURES))))
    r = ratios(x)
    base = None
    if not args.no_baseline:
        xb = measure([args.baseline_material] * len(mats), args.n, args.seed + 1000, configs)
        base = ratios(xb)
    print("\nseparation ratio per feature (std of the material means / mean within-material std; "
          "below 1: the pose dominates)")
    head = f"{'feature':<14} {'materials':>10}"
    if base is not None:
        head += f" {'pose only (' + args.baseline_material + ')':>20}"
    print(head)
    for j, f in enumerate(FEATURES):
        line = f"{f:<14} {r[j]:>10.2f}"
        if base is not None:
            line += f" {base[j]:>20.2f}"
        print(line)
    print("\nper material pair: |mean difference| / pooled std on the pair's best feature")
    for a, b, f, d in pair_separation(x):
        print(f"  {mats[a]:<16} {mats[b]:<16} {d:>7.2f}  ({f})")
    seps = [d for *_, d in pair_separation(x)]
    print(f"\npairs separated by more than 2 pooled std: {sum(d > 2 for d in seps)} of {len(seps)}; "
          f"median separation {np.median(seps):.2f}")
    print(f"wall time {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
