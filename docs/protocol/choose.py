"""Re-makes the evaluation's choices on the validation objects, one after another, each on the ones before.

    python docs/protocol/choose.py                 # every choice; a candidate whose report exists is not re-run
    python docs/protocol/choose.py --only align_aspect --force    # one choice again
    python docs/protocol/choose.py --summary       # the table from the committed reports, nothing run

Each choice has candidates (a YAML overlay of config.yaml each), one command that measures a candidate on
the validation objects (``--objects validation``; never the test objects), and a rule, written before the
runs, that picks the winner from the reports. A candidate's overlay, its report (JSON) and the command are
written to docs/protocol/validation/CHOICE/; the summary, with each winner, to
docs/protocol/validation/choices.json. Later choices run on the earlier winners' overlays, so the order is
the order of the dependencies: the palm height range of the random initial grasp first (every grasping
condition uses it), then the localization model (the touch section uses it), then the footprint-following
yaw (on the touch section), then the stability threshold (on the oracle section), then the learned re-grasp's
step range, its dz first, then its dx, dy, then its dtheta (on the oracle section). The winners are the
defaults of config.yaml; tests/test_protocol.py checks that they agree with choices.json.

The rules:

* ``initial_dz`` (``policy.initial.dz_high``): the random initial grasp's palm height range is a protocol
  setting, not a strategy: the paper samples the initial grasp from the rest of the parameter space, and
  its random-grasp-only rate (24.4 %, oracle location, Sets A and B) is the difficulty the tables are
  compared at. Rule: the candidate whose oracle random-grasp-only rate on the validation objects is
  nearest 24.4 %.
* ``localization`` (``localization.model``): the lower mean localization error over the same 80 scenes
  (same seed: scene i is the same object at the same pose under both).
* ``align_aspect`` (``policy.initial.align_aspect``): the higher touch + random grasp success; a tie keeps
  the paper's uniform yaw (0).
* ``p_threshold`` (``policy.p_threshold``): the higher oracle learned re-grasp success; a tie keeps the
  estimator's own threshold (null), chosen on held-out training episodes.
* ``regrasp_step_z`` (``policy.regrasp.step_z``), then ``regrasp_step_xy`` (``policy.regrasp.step_xy``), then
  ``regrasp_step_yaw`` (``policy.regrasp.step_yaw_deg``, the paper's 45 degrees against 90, added after the
  first two had run):
  the range the learned re-grasp's chosen bin is applied over (its centre scaled from the trained +-2.5 cm).
  Rule: the higher oracle learned re-grasp success; a tie keeps the paper's range. dz's first candidates
  were 2.5, 4 and 6 cm; 6 cm won at the edge, and 8 and 10 cm (the schema's largest) were added after.
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent  # the repository: the commands run there, with paths relative to it
OUT = HERE / "validation"
PAPER_RANDOM_GRASP = 24.4  # %, oracle location, random grasp only, Sets A and B (SPEC.md, the paper's Table)

GRASPING = ["gws-eval", "grasping", "--objects", "validation", "--jobs", "2", "--plain"]
ORACLE = [*GRASPING, "--sections", "oracle", "--orientations", "8"]
TOUCH = [*GRASPING, "--sections", "touch", "--touch-episodes", "5"]
LOCALIZE = ["gws-sim", "localize", "--objects", "validation", "--episodes", "80", "--seed", "1", "--jobs", "2"]


@dataclass(frozen=True)
class Candidate:
    name: str
    overlay: dict[str, Any]
    command: list[str]


@dataclass(frozen=True)
class Choice:
    name: str
    key: str
    candidates: tuple[Candidate, ...]
    score: Callable[[dict[str, Any]], float]  # of a candidate's report: higher is better
    default: str  # the candidate a tie keeps
    rule: str
    paired: tuple[str, str] | None = None  # (section, condition) compared episode by episode with the default's


def _rate(report: dict[str, Any], section: str, condition: str) -> float:
    return float(report[section][condition]["all"]["rate"])


def _localization_error(report: dict[str, Any]) -> float:
    return float(report["summary"]["mean_error_m"])


def _learned(**step: float) -> dict[str, Any]:
    """The shipped pi_regrasp (``policy.regrasp: {type: learned}``) with the step range ``step``."""
    return {"type": "learned", "checkpoint": "default", **step}


CHOICES: tuple[Choice, ...] = (
    Choice("initial_dz", "policy.initial.dz_high", tuple(
        Candidate(f"dz_high_{round(1000 * hi)}mm", {"policy": {"initial": {"type": "random", "dz_high": hi}}},
                  [*ORACLE, "--conditions", "random_grasp"])
        for hi in (0.025, 0.045, 0.085, 0.125)),
        score=lambda r: -abs(_rate(r, "oracle", "random_grasp") - PAPER_RANDOM_GRASP), default="dz_high_85mm",
        rule=f"oracle random grasp only nearest the paper's {PAPER_RANDOM_GRASP} %"),
    Choice("localization", "localization.model", (
        Candidate("ellipse", {"localization": {"model": "ellipse"}}, LOCALIZE),
        Candidate("disk", {"localization": {"model": "disk", "push_weight": 0.0}}, LOCALIZE)),
        score=lambda r: -_localization_error(r), default="ellipse", rule="lower mean localization error"),
    Choice("align_aspect", "policy.initial.align_aspect", tuple(
        Candidate(f"align_{str(a).replace('.', '_')}", {"policy": {"initial": {"type": "random", "align_aspect": a}}},
                  [*TOUCH, "--conditions", "random_grasp"])
        for a in (0.0, 1.5)),
        score=lambda r: _rate(r, "touch", "random_grasp"), default="align_0_0",
        rule="higher touch + random grasp success; a tie keeps 0"),
    Choice("p_threshold", "policy.p_threshold", (
        Candidate("p_own", {"policy": {"p_threshold": None}}, ORACLE),
        Candidate("p_0_3", {"policy": {"p_threshold": 0.3}}, [*ORACLE, "--conditions", "learned_regrasp"]),
        Candidate("p_0_7", {"policy": {"p_threshold": 0.7}}, [*ORACLE, "--conditions", "learned_regrasp"])),
        score=lambda r: _rate(r, "oracle", "learned_regrasp"), default="p_own",
        rule="higher oracle learned re-grasp success; a tie keeps the estimator's own"),
    Choice("regrasp_step_z", "policy.regrasp.step_z", tuple(
        Candidate(f"step_z_{round(1000 * z)}mm",
                  {"policy": {"regrasp": _learned(step_xy=0.025, step_z=z, step_yaw_deg=45.0)}},
                  [*ORACLE, "--conditions", "learned_regrasp"])
        for z in (0.025, 0.04, 0.06, 0.08, 0.1)),
        score=lambda r: _rate(r, "oracle", "learned_regrasp"), default="step_z_25mm",
        rule="higher oracle learned re-grasp success; a tie keeps the paper's 2.5 cm",
        paired=("oracle", "learned_regrasp")),
    Choice("regrasp_step_xy", "policy.regrasp.step_xy", tuple(
        Candidate(f"step_xy_{round(1000 * xy)}mm", {"policy": {"regrasp": {"step_xy": xy, "step_yaw_deg": 45.0}}},
                  [*ORACLE, "--conditions", "learned_regrasp"])
        for xy in (0.025, 0.04)),
        score=lambda r: _rate(r, "oracle", "learned_regrasp"), default="step_xy_25mm",
        rule="higher oracle learned re-grasp success; a tie keeps the paper's 2.5 cm",
        paired=("oracle", "learned_regrasp")),
    Choice("regrasp_step_yaw", "policy.regrasp.step_yaw_deg", tuple(
        Candidate(f"step_yaw_{yaw}deg", {"policy": {"regrasp": {"step_yaw_deg": float(yaw)}}},
                  [*ORACLE, "--conditions", "learned_regrasp"])
        for yaw in (45, 90)),
        score=lambda r: _rate(r, "oracle", "learned_regrasp"), default="step_yaw_45deg",
        rule="higher oracle learned re-grasp success; a tie keeps the paper's 45 degrees",
        paired=("oracle", "learned_regrasp")),
)


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _value(overlay: dict[str, Any], key: str) -> Any:
    node: Any = overlay
    for part in key.split("."):
        node = node[part]
    return node


def run_choice(choice: Choice, chosen: dict[str, Any], force: bool) -> dict[str, Any]:
    """Runs (or reads) every candidate of ``choice`` on the earlier winners' overlay ``chosen``; returns its
    summary with the winner."""
    folder = OUT / choice.name
    folder.mkdir(parents=True, exist_ok=True)
    rows = []
    reports: dict[str, dict[str, Any]] = {}
    for cand in choice.candidates:
        overlay = _merge(chosen, cand.overlay)
        cfg, report = folder / f"{cand.name}.yaml", folder / f"{cand.name}.json"
        command = [*cand.command, "--config", str(cfg.relative_to(ROOT)), "--report", str(report.relative_to(ROOT))]
        stale = not report.exists() or not cfg.exists() or yaml.safe_load(cfg.read_text()) != overlay
        if force or stale:
            cfg.write_text(yaml.safe_dump(overlay, sort_keys=True))
            print(f"[{choice.name}] {cand.name}: {shlex.join(command)}", flush=True)
            t0 = time.monotonic()
            subprocess.run(command, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
            print(f"[{choice.name}] {cand.name}: {time.monotonic() - t0:.0f} s", flush=True)
        data = reports[cand.name] = json.loads(report.read_text())
        rows.append({"candidate": cand.name, "value": _value(cand.overlay, choice.key), "command": shlex.join(command),
                     "score": choice.score(data), "figure": _figure(choice, data)})
    if choice.paired:
        for row, cand in zip(rows, choice.candidates, strict=True):
            if cand.name != choice.default:
                row["paired_vs_" + choice.default] = paired(reports[cand.name], reports[choice.default],
                                                            *choice.paired)
    best = max(r["score"] for r in rows)
    tied = [r for r in rows if r["score"] == best]
    winner = next((r for r in tied if r["candidate"] == choice.default), tied[0])
    return {"choice": choice.name, "key": choice.key, "rule": choice.rule, "candidates": rows,
            "winner": winner["candidate"], "value": winner["value"],
            "overlay": _merge(chosen, next(c.overlay for c in choice.candidates if c.name == winner["candidate"]))}


def _figure(choice: Choice, data: dict[str, Any]) -> dict[str, Any]:
    """The figures a reader compares the candidates by (rates with their intervals, or errors)."""
    if choice.name == "localization":
        s = data["summary"]
        return {"mean_error_cm": round(100 * s["mean_error_m"], 2),
                "median_error_cm": round(100 * s["median_error_m"], 2),
                "p90_error_cm": round(100 * s["p90_error_m"], 2), "episodes": len(data["episodes"])}
    out = {}
    for section in ("oracle", "touch"):
        for condition, sets in data.get(section, {}).items():
            cell = sets["all"]
            out[f"{section}/{condition}"] = {"rate": round(cell["rate"], 1), "n": cell["n"],
                                             "ci95": [round(x, 1) for x in cell["ci95"]]}
    return out


def paired(report: dict[str, Any], base: dict[str, Any], section: str, condition: str) -> dict[str, Any]:
    """A candidate's episodes against the default candidate's, the same scenes (the same seed) episode by
    episode: the difference of success (points) with a 95 % interval from a bootstrap over objects, the
    discordant episodes and the exact McNemar p."""
    from gws.app.stats import paired_comparison

    def outcomes(r: dict[str, Any]) -> dict[int, dict[str, Any]]:
        return {e["episode"]: e for e in r["episodes"] if e["section"] == section and e["condition"] == condition}

    a, b = outcomes(report), outcomes(base)
    if sorted(a) != sorted(b) or any(a[e]["object"] != b[e]["object"] for e in a):
        raise SystemExit(f"choose.py: the {section}/{condition} episodes of the two reports are not the same scenes")
    eps = sorted(a)
    c = paired_comparison([a[e]["success"] for e in eps], [b[e]["success"] for e in eps],
                          [a[e]["object"] for e in eps])
    return {"difference_points": round(c["difference"], 1), "ci95_points": [round(v, 1) for v in c["ci95"]],
            "discordant": [c["learned_only"], c["baseline_only"]], "mcnemar_p": float(f"{c['mcnemar_p']:.2g}"),
            "episodes": len(eps)}


def localization_paired(folder: Path) -> dict[str, Any]:
    """The per-episode error difference disk - ellipse with a 95 % interval from a bootstrap over objects."""
    a = {r["episode"]: r for r in json.loads((folder / "ellipse.json").read_text())["episodes"]}
    b = {r["episode"]: r for r in json.loads((folder / "disk.json").read_text())["episodes"]}
    eps = sorted(set(a) & set(b))
    if any(a[e]["object"] != b[e]["object"] for e in eps):
        raise SystemExit("choose.py: the two localization reports are not the same scenes (objects differ)")
    d = np.array([b[e]["error_m"] - a[e]["error_m"] for e in eps])
    _, groups = np.unique([a[e]["object"] for e in eps], return_inverse=True)
    rng = np.random.default_rng(0)
    n = groups.max() + 1
    sums, counts = np.bincount(groups, weights=d, minlength=n), np.bincount(groups, minlength=n)
    draws = rng.integers(0, n, size=(10_000, n))
    boot = sums[draws].sum(axis=1) / counts[draws].sum(axis=1)
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return {"disk_minus_ellipse_cm": round(100 * float(d.mean()), 2),
            "ci95_cm": [round(100 * float(lo), 2), round(100 * float(hi), 2)], "episodes": len(eps)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", help="comma-separated choices to (re-)run; the others are read from their reports")
    ap.add_argument("--force", action="store_true", help="re-run the candidates even where a report exists")
    ap.add_argument("--summary", action="store_true", help="only print the committed summary")
    args = ap.parse_args(argv)
    if args.summary:
        print(json.dumps(json.loads((OUT / "choices.json").read_text()), indent=1))
        return 0
    only = set(args.only.split(",")) if args.only else None
    known = {c.name for c in CHOICES}
    if only and only - known:
        raise SystemExit(f"choose.py: --only {args.only}: unknown choice(s) {sorted(only - known)}; "
                         f"expected some of {sorted(known)}")
    chosen: dict[str, Any] = {}
    summary = []
    for choice in CHOICES:
        result = run_choice(choice, chosen, force=args.force and (only is None or choice.name in only))
        if choice.name == "localization":
            result["paired"] = localization_paired(OUT / choice.name)
        summary.append(result)
        chosen = result["overlay"]
        print(f"{choice.name}: {choice.key} = {result['value']!r} ({result['winner']}; {choice.rule})")
        for row in result["candidates"]:
            print(f"  {row['candidate']}: {json.dumps(row['figure'])}")
    tmp = OUT / "choices.json.tmp"
    tmp.write_text(json.dumps({"objects": "validation", "choices": summary, "chosen": chosen}, indent=1) + "\n")
    tmp.replace(OUT / "choices.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
