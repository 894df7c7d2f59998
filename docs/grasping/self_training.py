"""A re-grasp policy that learns from its own loop: rounds of collect (with the current policy), add, retrain.

Round r = 1..R: gws-collect on the TRAINING objects with pi_regrasp of round r-1 (round 0: the shipped
models/weights/regrasp) as the re-grasp policy (``collect.regrasp: learned``, exploration
``collect.regrasp_explore``), initial grasps at random around the true position (``collect.initial: random``,
the loop's regime with the oracle location), every grasp lifted and labelled; gws-train regrasp on the base
dataset (the shipped training data) plus every round's data so far; gws-eval grasping on the VALIDATION
objects (oracle section, learned_regrasp with the round's policy; round 0 also random_regrasp). The episodes
are the same scenes in every round (the oracle's canonical yaws, the same seeds), so each round is paired
against round 0 per object: the difference with a bootstrap over objects (gws.app.stats.paired_bootstrap on
per-object counts, which is all a replicate reads). Writes OUT/rounds.json and OUT/REPORT.md (atomically);
every step whose output exists is skipped, so a stopped run resumes. Never runs on the test objects.

    python docs/grasping/self_training.py --rounds 2 --grasps 5 --regrasps 2 --work /tmp/selfloop \
        --out docs/grasping/self_training
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from gws.app.stats import paired_bootstrap
from gws.config.atomic import write_json, write_text

SECTION, LEARNED, RANDOM = "oracle", "learned_regrasp", "random_regrasp"


def run(cmd: list[str], log: Path) -> float:
    """Runs ``cmd`` (its output to ``log``); the seconds it took; exits naming the log on failure."""
    t = time.perf_counter()
    with open(log, "w") as f:
        rc = subprocess.call(["nice", *cmd], stdout=f, stderr=subprocess.STDOUT)
    if rc != 0:
        sys.exit(f"self_training: {' '.join(cmd)} failed (exit {rc}): see {log}")
    return time.perf_counter() - t


def manifest_interactions(folder: Path) -> int:
    return int(json.loads((folder / "manifest.json").read_text())["interactions"])


def regrasp_samples(ckpt: Path) -> dict[str, Any]:
    d = json.loads((ckpt / "meta.json").read_text())["dataset"]
    return {k: d.get(k) for k in ("interactions", "regrasps", "train", "held_out")}


def per_object(report: dict[str, Any], condition: str) -> dict[str, tuple[int, int]]:
    """object -> (successes, episodes) of ``condition`` in an eval report."""
    cells = report["per_object"][SECTION][condition]
    return {name: (int(c["successes"]), int(c["n"])) for name, c in cells.items()}


def paired_vs(a: dict[str, tuple[int, int]], b: dict[str, tuple[int, int]], n_boot: int = 10_000) -> dict[str, Any]:
    """a - b (points) over the objects both ran the same episodes of, with the bootstrap-over-objects 95 %
    interval: a replicate's difference is sum over drawn objects of (k_a - k_b) / sum of n, so 0/1 outcomes
    rebuilt from the per-object counts give the episode-level bootstrap exactly."""
    names = sorted(n for n in a if n in b and a[n][1] == b[n][1])
    xa, xb, groups = [], [], []
    for n in names:
        (ka, m), (kb, _) = a[n], b[n]
        xa += [1] * ka + [0] * (m - ka)
        xb += [1] * kb + [0] * (m - kb)
        groups += [n] * m
    boot = paired_bootstrap(np.array(xa), np.array(xb), groups, n_boot=n_boot, rng=np.random.default_rng(0))
    return {"n": len(xa), "objects": len(names), "rate": 100 * float(np.mean(xa)),
            "round0_rate": 100 * float(np.mean(xb)),
            "difference": 100 * boot.difference, "ci95": [100 * v for v in boot.interval]}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--grasps", type=int, default=5, help="random initial grasps per training object per round")
    ap.add_argument("--regrasps", type=int, default=2, help="learned re-grasps after each (all lifted)")
    ap.add_argument("--explore", type=float, default=0.2, help="collect.regrasp_explore")
    ap.add_argument("--lift-all", choices=("true", "false"), default="true",
                    help="collect.lift_all: false lets go of an episode's grasps before its last before the lift, as "
                         "the loop does (only the last re-grasp is labelled)")
    ap.add_argument("--base", type=Path, default=Path("/tmp/ds_stop"), help="the shipped training dataset")
    ap.add_argument("--orientations", type=int, default=4, help="gws-eval --orientations (validation objects)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--work", type=Path, default=Path("/tmp/selfloop"), help="datasets, checkpoints, eval reports")
    ap.add_argument("--out", type=Path, default=Path(__file__).with_suffix(""), help="rounds.json, REPORT.md")
    args = ap.parse_args(argv)
    py, work = sys.executable, args.work.resolve()
    manifest = json.loads((args.base / "manifest.json").read_text())
    rounds: list[dict[str, Any]] = []

    def evaluate(r: int, ckpt: str, conditions: str) -> tuple[dict[str, Any], float | None]:
        folder = work / f"r{r}"
        folder.mkdir(parents=True, exist_ok=True)
        report = folder / "eval.json"
        took = None  # an existing report is read, not run again
        if not report.exists():
            took = run([py, "-m", "gws.app.eval", "grasping", "--objects", "validation", "--sections", SECTION,
                        "--conditions", conditions, "--orientations", str(args.orientations), "--regrasp", ckpt,
                        "--jobs", str(args.jobs), "--plain", "--report", str(report),
                        "--out", str(folder / "eval.md")], folder / "eval.log")
        return json.loads(report.read_text()), took

    r0, t0 = evaluate(0, "default", f"{LEARNED},{RANDOM}")
    base0 = per_object(r0, LEARNED)
    rounds.append({"round": 0, "policy": "models/weights/regrasp (shipped)", "collected_interactions": 0,
                   "training": {"datasets": [str(args.base)], "base_interactions": manifest["interactions"]},
                   "validation": {LEARNED: r0[SECTION][LEARNED]["all"], RANDOM: r0[SECTION][RANDOM]["all"]},
                   "paired_learned_vs_random": r0["paired"][SECTION].get(f"{LEARNED} vs {RANDOM}", {}).get("all"),
                   "eval_s": None if t0 is None else round(t0, 1)})
    datasets = [args.base]
    previous = "default"
    for r in range(1, args.rounds + 1):
        folder = work / f"r{r}"
        folder.mkdir(parents=True, exist_ok=True)
        data, ckpt = folder / "data", folder / "regrasp"
        sets = ["collect.initial=random", f"collect.lift_all={args.lift_all}", "collect.regrasp=learned",
                f"collect.regrasp_checkpoint={previous}", f"collect.regrasp_explore={args.explore}",
                f"collect.set1.grasps=[{args.grasps},{args.grasps}]",
                f"collect.set1.regrasps=[{args.regrasps},{args.regrasps}]",
                "collect.set2.grasps=[0,0]", "collect.set2.regrasps=[0,0]"]
        times_file = folder / "times.json"  # each step's seconds when it ran (a resumed run skips it)
        times = json.loads(times_file.read_text()) if times_file.exists() else {}
        if "collect_s" not in times:
            times["collect_s"] = round(run([py, "-m", "gws.app.collect", "--out", str(data), "--seed", str(r),
                                            "--workers", str(args.jobs), "--plain",
                                            *(x for s in sets for x in ("--set", s))], folder / "collect.log"), 1)
            write_json(times_file, times)
        datasets.append(data)
        if not (ckpt / "meta.json").exists():
            times["train_s"] = round(run([py, "-m", "gws.app.train", "regrasp",
                                          *(x for d in datasets for x in ("--data", str(d))), "--features", "default",
                                          "--out", str(ckpt), "--plain"], folder / "train.log"), 1)
            write_json(times_file, times)
        rep, t_eval = evaluate(r, str(ckpt), LEARNED)
        if t_eval is not None:
            times["eval_s"] = round(t_eval, 1)
            write_json(times_file, times)
        rounds.append({"round": r, "policy": str(ckpt), "collected_with": previous, "explore": args.explore,
                       "lift_all": args.lift_all == "true",
                       "collected_interactions": manifest_interactions(data),
                       "training": {"datasets": [str(d) for d in datasets], **regrasp_samples(ckpt)},
                       "validation": {LEARNED: rep[SECTION][LEARNED]["all"]},
                       "paired_vs_round0": paired_vs(per_object(rep, LEARNED), base0),
                       "paired_vs_random": paired_vs(per_object(rep, LEARNED), per_object(r0, RANDOM)),
                       **{k: times.get(k) for k in ("collect_s", "train_s", "eval_s")}})
        previous = str(ckpt)
        write_out(args, rounds)
    write_out(args, rounds)


def _s(seconds: float | None) -> str:
    return "-" if seconds is None else f"{seconds:.0f}"


def write_out(args: argparse.Namespace, rounds: list[dict[str, Any]]) -> None:
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(args.out / "rounds.json", {"command": " ".join(sys.argv), "rounds": rounds})
    lines = ["# Self-training rounds of pi_regrasp (validation objects, oracle location)", "",
             f"Written by `python docs/grasping/self_training.py {' '.join(sys.argv[1:])}`: per round, "
             f"{args.grasps} random initial grasps per training object, each followed by {args.regrasps} re-grasps "
             f"from the previous round's policy (exploration {args.explore}), "
             + ("every grasp lifted and labelled; " if args.lift_all == "true" else
                "the grasps before an episode's last let go before the lift as the loop does, the last labelled; ")
             +
             "pi_regrasp retrained on the shipped training data plus every round's data; evaluated on the "
             f"validation objects ({args.orientations} canonical yaws each). Paired: the same scenes in every round.",
             "", "| round | collected | re-grasp pairs (train / held out) | learned_regrasp % [95 %] | "
             "vs round 0, points [95 %] | collect / train / eval s |", "|---|---|---|---|---|---|"]
    for r in rounds:
        v = r["validation"][LEARNED]
        p = r.get("paired_vs_round0")
        t = r.get("training", {})
        vs = f"{p['difference']:+.1f} [{p['ci95'][0]:+.1f}, {p['ci95'][1]:+.1f}]" if p else "(baseline)"
        pairs = f"{t.get('train', '?')} / {t.get('held_out', '?')}" if r["round"] else "shipped"
        lines.append(f"| {r['round']} | {r['collected_interactions']} | {pairs} | {v['rate']:.1f} "
                     f"[{v['ci95'][0]:.1f}, {v['ci95'][1]:.1f}] ({v['successes']}/{v['n']}) | {vs} | "
                     f"{' / '.join(_s(r.get(k)) for k in ('collect_s', 'train_s', 'eval_s'))} |")
    if RANDOM in rounds[0]["validation"]:
        v = rounds[0]["validation"][RANDOM]
        lines += ["", f"random_regrasp (the paper's baseline, same scenes): {v['rate']:.1f} % "
                      f"[{v['ci95'][0]:.1f}, {v['ci95'][1]:.1f}] ({v['successes']}/{v['n']})."]
    write_text(args.out / "REPORT.md", "\n".join(lines) + "\n")


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    main()
