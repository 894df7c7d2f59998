"""The README's results tables, made from the JSON reports committed under docs/.

    python docs/readme_tables.py            # prints every table
    python docs/readme_tables.py grasping   # one of: dataset, localization, grasping, paired, pipeline
    python docs/readme_tables.py --write    # rewrites each table in README.md between its markers,
                                            # <!-- table: NAME --> and <!-- /table -->

tests/test_readme_figures.py checks that every line made here is in README.md, so a README figure that
drifts from its report, or a report re-made without the README, fails the tests. The reports:

* docs/dataset/info.json: ``gws-data info DIR --digest --json docs/dataset/info.json`` on the default dataset;
* docs/localization/test.json: ``gws-sim localize --objects test --episodes 80 --seed 1 --jobs 2 --report ...``;
* docs/grasping/grasping.json: ``gws-eval grasping --touch-episodes 5 --vision-episodes 5 --jobs 2 --report ...``;
* docs/pipeline/learned.json and baselines.json: ``gws-run --sim --objects test --episodes 40 --seed 1
  --report ...`` (the baselines with ``--config config.baselines.yaml``).
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np

DOCS = Path(__file__).resolve().parent


def _load(*parts: str) -> dict[str, Any]:
    return json.loads(DOCS.joinpath(*parts).read_text())


def _ci(cell: dict[str, Any]) -> str:
    lo, hi = cell["ci95"]
    return f"{cell['rate']:.1f} [{lo:.0f}, {hi:.0f}]"


def dataset() -> list[str]:
    d = _load("dataset", "info.json")
    t = d["truth"]
    touched, force = t["never_touched_before_lift"], t["peak_static_force"]
    return [
        f"| the dataset on the defaults: interactions, tactile samples, RGB-D frames | {d['interactions']:,}, "
        f"{d['samples'] / 1e6:.2f} M, {d['frames']:,} | `gws-collect --out DIR`, then `gws-data info DIR --digest` |",
        "| its content digest (seed 0; bit for bit on one platform: bits differ across CPUs, "
        "[docs/dataset.md](docs/dataset.md#reproducibility-the-content-digest)) | "
        f"`{d['content_digest']}` | the same |",
        f"| grasps whose fingers all stayed below 5/255 until the lift (stalled open, as on the box floor) | "
        f"{d['stalled_open']:,} of {d['interactions']:,} | `gws-data info DIR` |",
        f"| what the simulator's truth says of it: grasps whose fingers never touched the object before the lift; "
        f"the largest force a guarded move put on the table or the walls (the approach's limit is 60 N) | "
        f"{touched['never_touched']:,} "
        f"({100 * touched['never_touched_share']:.1f} %); {force['peak_n']:.1f} N | the same |",
    ]


def localization() -> list[str]:
    d = _load("localization", "test.json")
    s = d["summary"]
    rows = ["| touch localization alone, 20 test objects, 80 episodes: mean / median / 90th percentile error | "
            f"{100 * s['mean_error_m']:.2f} / {100 * s['median_error_m']:.2f} / {100 * s['p90_error_m']:.2f} cm | "
            f"`{d['command']}` |"]
    twins = _twins()
    errs = np.array([e["error_m"] for e in d["episodes"] if e["object"] not in twins])
    rows.append(f"| the same without the test objects that have a near-twin in training ({len(errs)} episodes) | "
                f"{100 * errs.mean():.2f} / {100 * np.median(errs):.2f} / {100 * np.percentile(errs, 90):.2f} cm | "
                "the same |")
    return rows


def _twins() -> set[str]:
    """The test objects with a near-twin in the training set (docs/protocol.md)."""
    from gws.sim_backend.object_identity import twinned
    from gws.sim_backend.object_set import load_object_set

    return twinned(load_object_set("test"))


ROWS = (("oracle", "random_grasp", "oracle location, random grasp only"),
        ("oracle", "random_regrasp", "oracle, + random re-grasps (≤ 4), learned stability stops"),
        ("oracle", "random_regrasp_lift_test", "oracle, + random re-grasps (≤ 4), observable lift test stops"),
        ("oracle", "learned_regrasp", "oracle, + learned re-grasp (≤ 4)"),
        ("touch", "random_grasp", "touch localization + random grasp"),
        ("touch", "learned_regrasp", "touch localization + learned re-grasp (≤ 4)"),
        ("vision", "vision_grasp", "vision grasp"),
        ("vision", "vision_learned_regrasp", "vision grasp + learned re-grasp (≤ 4)"))


def grasping() -> list[str]:
    d = _load("grasping", "grasping.json")
    paper = d["paper"]
    rows = ["| condition | ours, A+B | paper, A+B | ours, Set B | paper, Set B | ours, without near-twins |",
            "|---|---|---:|---|---:|---|"]
    for section, condition, label in ROWS:
        cells = d[section][condition]
        p = paper.get(section, {}).get(condition, {})
        rows.append(f"| {label} | {_ci(cells['all'])} | {p.get('all', '-')} | {_ci(cells['B'])} | "
                    f"{p.get('B', '-')} | {_ci(cells['no_twins'])} |")
    return rows


PAIR_LABELS = {"learned_regrasp vs random_regrasp": "learned re-grasp vs random re-grasps (learned stability stops)",
               "learned_regrasp vs random_regrasp_lift_test": "learned re-grasp vs random re-grasps (lift test stops)",
               "learned_regrasp vs random_grasp": "learned re-grasp vs the one random grasp",
               "vision_learned_regrasp vs vision_grasp": "vision + learned re-grasp vs the vision grasp"}


def paired() -> list[str]:
    d = _load("grasping", "grasping.json")
    rows = ["| section: learned vs baseline | difference, points [95 % object bootstrap] | discordant (learned only / "
            "baseline only) | McNemar p | the same without near-twins |", "|---|---|---|---|---|"]
    for section in ("oracle", "touch", "vision"):
        for name, entry in d["paired"].get(section, {}).items():
            if name not in PAIR_LABELS:  # beyond the paper (gws-eval grasping --beyond): not in the README
                continue
            c, t = entry["all"], entry["no_twins"]
            rows.append(f"| {section}: {PAIR_LABELS[name]} | {c['difference']:+.1f} [{c['ci95'][0]:+.1f}, "
                        f"{c['ci95'][1]:+.1f}] | {c['learned_only']} / {c['baseline_only']} | "
                        f"{_p(c['mcnemar_p'])} | {t['difference']:+.1f} [{t['ci95'][0]:+.1f}, {t['ci95'][1]:+.1f}] |")
    return rows


def _p(p: float) -> str:
    return f"{p:.1g}" if p < 0.001 else f"{p:.3f}"


def pipeline() -> list[str]:
    rows = []
    for name, label in (("learned", "the pipeline on the defaults (the shipped learned models)"),
                        ("baselines", "the baselines' pipeline (observable lift test, random re-grasps)")):
        d = _load("pipeline", f"{name}.json")
        t = d["totals"]
        by = " / ".join(f"{100 * r:.0f}" for r in t["success_rate_by_group"].values())
        rows.append(f"| {label}, {t['episodes']} test episodes: success, Set A / B; mean localization error; mean "
                    f"grasps | {100 * t['success_rate']:.1f} %, {by} %; {100 * t['mean_localization_error_m']:.2f} cm; "
                    f"{t['mean_trials']:.2f} | `{d['command']}` |")
    return rows


TABLES = {"dataset": dataset, "localization": localization, "grasping": grasping, "paired": paired,
          "pipeline": pipeline}


def write_readme(path: Path) -> list[str]:
    """Replaces every marked table of ``path`` with the one made now; returns the names replaced."""
    lines = path.read_text().splitlines()
    out, done, i = [], [], 0
    while i < len(lines):
        line = lines[i]
        out.append(line)
        m = re.fullmatch(r"<!-- table: (\w+) -->", line.strip())
        if m:
            name = m.group(1)
            if name not in TABLES:
                raise SystemExit(f"readme_tables.py: {path}: line {i + 1}: unknown table {name!r}")
            end = next((j for j in range(i + 1, len(lines)) if lines[j].strip() == "<!-- /table -->"), None)
            if end is None:
                raise SystemExit(f"readme_tables.py: {path}: line {i + 1}: table {name!r} has no <!-- /table -->")
            out += TABLES[name]()
            out.append(lines[end])
            done.append(name)
            i = end
        i += 1
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text("\n".join(out) + "\n")
    tmp.replace(path)
    return done


def main(argv: list[str]) -> int:
    if argv == ["--write"]:
        print("rewrote", ", ".join(write_readme(DOCS.parent / "README.md")))
        return 0
    names = argv or list(TABLES)
    unknown = [n for n in names if n not in TABLES]
    if unknown:
        raise SystemExit(f"readme_tables.py: unknown table(s) {unknown}: expected some of {list(TABLES)}")
    for n in names:
        print(f"<!-- {n} -->")
        print("\n".join(TABLES[n]()))
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
