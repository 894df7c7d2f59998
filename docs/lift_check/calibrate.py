"""The observable lift test (gws.skills.lift_check) against the simulator's truth on a collected dataset.

    python docs/lift_check/calibrate.py --data DIR            # the default LiftCheck: agreement, confusion
    python docs/lift_check/calibrate.py --data DIR --search   # and the threshold grid it was chosen from
    python docs/lift_check/calibrate.py --data DIR --closed-position 240 --min-force 2   # another rule

Reads every lifted interaction of the dataset (``gws-collect`` output: training objects only; an
interaction of an object of the test set, sim_backend/object_sets/test.yaml, stops the script) and compares
``LiftCheck.held_in_record`` with the recorded label (the simulator's ``object_lifted``). Prints the
agreement (accuracy) and the confusion counts, false "held" (the rule says held, the object was not lifted)
and false "dropped", overall and per gripper mode.

``--search`` evaluates a grid of thresholds on the calibration episodes (all but a ``--held-out`` fraction,
drawn with ``--seed`` by gws.data.dataset.hold_out_episodes) and prints the best ones with their figures on
the held-out episodes; among equally accurate rules the simplest (fewest fingers, lowest force floors,
shortest window, highest closed position) comes first, and a rule that answers every interaction as a rule
above it does is left out. ``--json FILE`` writes the figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from gws.data.dataset import dataset_files, hold_out_episodes
from gws.data.records import open_record
from gws.hal.types import GRASP_MODES, GraspPose, GripperMode
from gws.sim_backend.object_set import load_object_set
from gws.skills.interaction import GraspRecord
from gws.skills.lift_check import LiftCheck

GRID: dict[str, tuple[float, ...]] = {
    "window_s": (0.5, 0.2, 0.1),
    "closed_position": (200.0, 230.0, 240.0, 250.0, 254.0),
    "min_fingers": (1, 2, 3),
    "finger_force": (0.0, 0.5, 1.0, 2.0),
    "min_force": (0.0, 1.2, 1.5, 2.0, 3.0, 5.0),
}


@dataclasses.dataclass
class Interactions:
    records: list[GraspRecord]
    success: np.ndarray
    mode: np.ndarray
    episode: np.ndarray
    skipped: int


def load(folder: str) -> Interactions:
    """Every lifted interaction of the dataset as a GraspRecord (its label beside it)."""
    test_names = {o.name for o in load_object_set("test.yaml").objects}
    records, success, mode, episode, skipped, n_episodes = [], [], [], [], 0, 0
    for f in dataset_files(folder):
        with open_record(f) as h:
            for eid in h["episodes"]:
                g = h["episodes"][eid]
                n_episodes += 1
                name = str(g.attrs["object_name"])
                if name in test_names or str(g.attrs.get("object_set", "")) == "test":
                    sys.exit(f"{f}: episode {eid} grasps {name}, an object of the test set: calibrate on the "
                             "training collection only")
                for j in sorted(g["interactions"]):
                    ig = g["interactions"][j]
                    events = json.loads(ig.attrs["events"])
                    if "hold" not in events or not bool(ig.attrs.get("lifted", True)):
                        skipped += 1  # never lifted: no label, nothing for a lift test
                        continue
                    m = GripperMode.parse(str(ig.attrs["mode"]))
                    label = bool(ig.attrs["success"])
                    records.append(GraspRecord(pose=GraspPose(*ig.attrs["pose"]), mode=m, t=ig["t"][()],
                                               haptics=ig["haptics"][()], controls=ig["controls"][()],
                                               events=events, success=label))
                    success.append(label)
                    mode.append(GRASP_MODES.index(m))
                    episode.append(n_episodes - 1)
    if not records:
        sys.exit(f"{folder}: no lifted grasp interactions")
    return Interactions(records, np.asarray(success), np.asarray(mode), np.asarray(episode), skipped)


def figures(pred: np.ndarray, truth: np.ndarray) -> dict[str, Any]:
    n = int(truth.size)
    return {"n": n, "accuracy": float((pred == truth).mean()) if n else float("nan"),
            "false_held": int((pred & ~truth).sum()), "false_dropped": int((~pred & truth).sum()),
            "held": int((pred & truth).sum()), "dropped": int((~pred & ~truth).sum())}


def report(pred: np.ndarray, data: Interactions, idx: np.ndarray) -> dict[str, Any]:
    out = {"all": figures(pred[idx], data.success[idx])}
    for k, m in enumerate(GRASP_MODES):
        sel = idx[data.mode[idx] == k]
        out[m.label] = figures(pred[sel], data.success[sel])
    return out


def print_report(title: str, rep: dict[str, Any]) -> None:
    print(f"{title}\n  {'':8s} {'n':>5s} {'accuracy':>8s} {'false held':>10s} {'false dropped':>13s} "
          f"{'truth held':>10s}")
    for key, r in rep.items():
        print(f"  {key:8s} {r['n']:5d} {100 * r['accuracy']:7.2f}% {r['false_held']:10d} {r['false_dropped']:13d} "
              f"{r['held'] + r['false_dropped']:10d}")


def search(data: Interactions, train: np.ndarray, test: np.ndarray, top: int) -> list[dict[str, Any]]:
    """The grid on the calibration episodes, vectorized over the quantities LiftCheck itself computes."""
    rows, seen = [], set()
    for window_s in GRID["window_s"]:
        q = [LiftCheck(window_s=window_s).record_quantities(r) for r in data.records]
        pos = np.stack([p for p, _, _ in q])
        force = np.stack([f for _, f, _ in q])
        moving = np.stack([m for _, _, m in q])
        for closed, n, ff, fmin in itertools.product(GRID["closed_position"], GRID["min_fingers"],
                                                     GRID["finger_force"], GRID["min_force"]):
            pred = (((pos < closed) & ~moving & (force >= ff)).sum(axis=1) >= n) & (force.sum(axis=1) >= fmin)
            rows.append((pred, window_s, closed, n, ff, fmin))
    rows.sort(key=lambda r: (-float((r[0][train] == data.success[train]).mean()), r[3], r[5], r[4], r[1], -r[2]))
    out = []
    for pred, window_s, closed, n, ff, fmin in rows:
        key = pred.tobytes()
        if key in seen:  # the same answers as a simpler rule above
            continue
        seen.add(key)
        check = LiftCheck(window_s=window_s, closed_position=closed, min_fingers=int(n), finger_force=ff,
                          min_force=fmin)
        if not np.array_equal(pred, [check.held_in_record(r) for r in data.records]):
            raise AssertionError(f"the grid's vectorized rule differs from {check}")
        out.append({"check": dataclasses.asdict(check), "calibration": figures(pred[train], data.success[train]),
                    "held_out": figures(pred[test], data.success[test])})
        if len(out) == top:
            break
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, help="the dataset folder (gws-collect --out) or an .h5 file")
    defaults = LiftCheck()
    for f in dataclasses.fields(LiftCheck):
        ap.add_argument(f"--{f.name.replace('_', '-')}", type=type(getattr(defaults, f.name)),
                        default=getattr(defaults, f.name), help=f"LiftCheck.{f.name} (default %(default)s)")
    ap.add_argument("--search", action="store_true", help="print the threshold grid's best rules")
    ap.add_argument("--held-out", type=float, default=0.2, help="fraction of episodes held out by --search")
    ap.add_argument("--seed", type=int, default=0, help="the held-out episodes' draw")
    ap.add_argument("--top", type=int, default=10, help="how many of the grid's rules --search prints")
    ap.add_argument("--json", help="write the figures to this file")
    args = ap.parse_args(argv)
    check = LiftCheck(**{f.name: getattr(args, f.name) for f in dataclasses.fields(LiftCheck)})
    data = load(args.data)
    pred = np.array([check.held_in_record(r) for r in data.records])
    everything = np.arange(len(data.records))
    print(f"{args.data}: {len(data.records)} lifted interactions ({data.skipped} never lifted, skipped), "
          f"{int(data.success.sum())} lifted by the simulator's truth")
    print(f"rule: {check}")
    out: dict[str, Any] = {"data": str(args.data), "check": dataclasses.asdict(check), "skipped": data.skipped,
                           "all": report(pred, data, everything)}
    print_report("agreement with the truth, every interaction:", out["all"])
    if args.search:
        n_eps = np.unique(data.episode).size
        split = hold_out_episodes(data.episode, int(round(args.held_out * n_eps)), args.seed)
        out["held_out_episodes"] = report(pred, data, split.test)
        print_report(f"the same rule on the {args.held_out:.0%} held-out episodes (seed {args.seed}):",
                     out["held_out_episodes"])
        out["grid"] = search(data, split.train, split.test, args.top)
        print(f"grid of {np.prod([len(v) for v in GRID.values()])} rules (those answering alike shown once), "
              f"best on the calibration episodes ({split.train.size} interactions), then on the held-out ones "
              f"({split.test.size}):")
        for r in out["grid"]:
            c = r["check"]
            print(f"  window {c['window_s']:.1f} s, closed >= {c['closed_position']:5.1f}, fingers >= "
                  f"{c['min_fingers']}, finger force >= {c['finger_force']:.1f} N, summed >= {c['min_force']:.1f} N:"
                  f" {100 * r['calibration']['accuracy']:.2f}% / {100 * r['held_out']['accuracy']:.2f}%")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
