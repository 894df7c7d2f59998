"""The grasping tables a collected dataset can give, without simulating: ``gws-eval grasping --data DIR``.

A collection on a lab's own robot (``gws-collect --config config.robot.yaml``), or in simulation, records every
grasp with the lift test's label. Of the grasping tables it can give the rates of the grasps it made under the
paper's protocol: the initial grasps (vision, or touch localization and the random grasp: the "one grasp" rows)
and the random re-grasps after a put-down, overall, per object group (``set: A|B`` of the object file), per
material and per object, each with its Wilson 95 % interval. The closed loop's rows (learned stability and
re-grasps deciding) need the loop to run, which a dataset does not hold: those come from ``gws-eval grasping``
in simulation or from ``gws-run`` on the robot. Interactions let go before the lift have no label and are
counted apart.
"""

from __future__ import annotations

import time
from collections import defaultdict
from pathlib import Path
from typing import Any

from gws.app.stats import wilson
from gws.config.atomic import write_json, write_text
from gws.data.dataset import summarize
from gws.data.records import RecordError

KIND_NAMES = {"initial": "initial grasps (the one-grasp rows)", "regrasp": "random re-grasps after a put-down"}
"""What each interaction kind of a dataset is, in the tables."""


class DatasetError(ValueError):
    """A dataset folder with no record files, or a record that does not read (one line naming the file)."""


def cell(outcomes: list[bool]) -> dict[str, Any]:
    """Interactions, successes, rate and its Wilson 95 % interval (``rate`` None for no interaction)."""
    n, k = len(outcomes), int(sum(outcomes))
    low, high = wilson(k, n)
    return {"interactions": n, "successes": k, "rate": k / n if n else None, "ci95": [low, high]}


def dataset_grasping(path: str | Path) -> dict[str, Any]:
    """The report of ``path``: per kind of interaction, the rate overall, by group, by material and by object.

    Raises:
        DatasetError: the folder holds no record files, or one of them does not read.
    """
    t0 = time.perf_counter()
    path = Path(path)
    try:
        s = summarize(path)  # the one pass over the records gws-data info makes
    except RecordError as e:
        raise DatasetError(f"{e}: expected a folder gws-collect wrote") from None
    if s.damaged:
        raise DatasetError(f"{path}: {s.damaged[0]}: expected records gws-collect wrote (gws-data info names every "
                           "damaged file)")
    kinds: dict[str, Any] = {}
    for kind in sorted({r.kind for r in s.labelled}, key=lambda k: (k != "initial", k)):
        mine = [r for r in s.labelled if r.kind == kind]
        by: dict[str, dict[str, list[bool]]] = {"group": defaultdict(list), "material": defaultdict(list),
                                               "object": defaultdict(list)}
        for r in mine:
            by["group"][r.group or "-"].append(r.success)
            by["material"][r.material].append(r.success)
            by["object"][r.object].append(r.success)
        kinds[kind] = {"what": KIND_NAMES.get(kind, kind), "all": cell([r.success for r in mine]),
                       **{f"by_{k}": {name: cell(v) for name, v in sorted(d.items())} for k, d in by.items()}}
    return {"dataset": str(path), "files": s.files, "episodes": s.episodes, "interactions": s.interactions,
            "labelled": len(s.labelled), "unlabelled": s.unlabelled, "cut_short": s.cut_short, "kinds": kinds,
            "wall_s": time.perf_counter() - t0}


def _pct(c: dict[str, Any]) -> str:
    if c["rate"] is None:
        return "-"
    return f"{100 * c['rate']:.1f} % [{100 * c['ci95'][0]:.0f}, {100 * c['ci95'][1]:.0f}] ({c['successes']}/" \
           f"{c['interactions']})"


def markdown(report: dict[str, Any]) -> str:
    """The report as Markdown: per kind, a table overall and by group, then by material and by object."""
    lines = [f"# Grasping rates of the dataset {report['dataset']}", "",
             f"{report['episodes']} episodes, {report['labelled']} labelled grasp interactions"
             + (f", {report['unlabelled']} let go before the lift (no label)" if report["unlabelled"] else "")
             + (f", {report['cut_short']} episodes cut short" if report["cut_short"] else "")
             + ". Rates with their Wilson 95 % intervals; no simulation (`gws-eval grasping --data`).", ""]
    for k in report["kinds"].values():
        lines += [f"## {k['what']}", "", "| | rate [95 %] (held / grasps) |", "|---|---|",
                  f"| all | {_pct(k['all'])} |"]
        lines += [f"| set {g} | {_pct(c)} |" for g, c in k["by_group"].items() if g != "-"]
        for what in ("material", "object"):
            lines += ["", f"| {what} | rate [95 %] (held / grasps) |", "|---|---|"]
            lines += [f"| {name} | {_pct(c)} |" for name, c in k[f"by_{what}"].items()]
        lines.append("")
    return "\n".join(lines)


def write_dataset_report(report: dict[str, Any], out: str | Path | None, json_path: str | Path | None) -> None:
    """The Markdown to ``out`` and the JSON to ``json_path`` (each atomically; None: not written)."""
    if json_path:
        write_json(json_path, report)
    if out:
        write_text(out, markdown(report) + "\n")
