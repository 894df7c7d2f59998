"""The grasping report: REPORT.md from the report :func:`gws.app.grasping_eval.evaluate_grasping` returns
(per section the rates beside the paper's, the paired comparisons, the failure causes, the objects), and
the shorter tables ``gws-eval grasping`` prints."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from gws.app.grasping_eval import GROUPS, NO_TWINS, PAPER, SECTIONS
from gws.config.atomic import write_json, write_text


def _fmt(c: dict[str, Any] | None) -> str:
    if not c or not c.get("n"):
        return "-"
    lo, hi = c["ci95"]
    return f"{c['rate']:.1f} [{lo:.0f}, {hi:.0f}] (n={c['n']})"


def _fmt_pair(c: dict[str, Any]) -> str:
    """learned % | baseline % | difference [lo, hi] | a / b | p: the cells of one paired row."""
    if not c.get("n"):
        return "- | - | - | - | -"
    lo, hi = c["ci95"]
    return (f"{c['learned_rate']:.1f} | {c['baseline_rate']:.1f} | {c['difference']:+.1f} [{lo:+.1f}, {hi:+.1f}] "
            f"(n={c['n']}, {c['objects']} objects) | {c['learned_only']} / {c['baseline_only']} | "
            f"{_fmt_p(c['mcnemar_p'])}")


def _fmt_p(p: float) -> str:
    return f"{p:.2g}" if p < 0.001 else f"{p:.3f}"


def _paper(section: str, condition: str, group: str) -> str:
    v = PAPER.get(section, {}).get(condition, {}).get(group)
    return "-" if v is None else f"{v:.1f}"


LABELS = {
    "random_grasp": "random grasp only",
    "random_regrasp": "+ random re-grasps (<= 4), learned stability stops",
    "random_regrasp_lift_test": "+ random re-grasps (<= 4), observable lift test stops",
    "learned_regrasp": "+ learned re-grasp (<= 4)",
    "vision_grasp": "vision grasp",
    "vision_learned_regrasp": "vision grasp + learned re-grasp (<= 4)",
    "belief_regrasp": "+ belief re-grasp (<= 4), every grasp updates the belief",
    "touch_height_grasp": "height by touch, grasp only",
    "touch_height_learned_regrasp": "height by touch + learned re-grasp (<= 4)",
}
TITLES = {"oracle": "Oracle location, canonical orientations", "touch": "Touch localization",
          "vision": "Vision initial grasp"}


def markdown(report: dict[str, Any], settings: dict[str, Any]) -> str:
    lines = ["# Grasping (gws-eval grasping)", "",
             f"Command: `{settings['command']}`; objects {settings['objects']}, seed {settings['seed']}, "
             f"{settings['episodes']} episodes in {settings['wall_s'] / 60:.1f} min on {settings['jobs']} "
             "worker(s). Success rate percent, [95 % Wilson interval] (n = episodes); the paper's figure "
             "beside each. Under each table the paired comparisons (the same scenes in every condition).", ""]
    for section in SECTIONS:
        if section not in report:
            continue
        lines += [f"## {TITLES[section]}", "", "| condition | A | paper A | B | paper B | A+B | paper A+B | "
                  "A+B without near-twins | mean grasps |", "|---|---|---|---|---|---|---|---|---|"]
        for condition, cells in report[section].items():
            mt = cells["all"].get("mean_trials")
            label = LABELS.get(condition, condition)
            lines.append(f"| {label} | {_fmt(cells['A'])} | {_paper(section, condition, 'A')}"
                         f" | {_fmt(cells['B'])} | {_paper(section, condition, 'B')} | {_fmt(cells['all'])} | "
                         f"{_paper(section, condition, 'all')} | {_fmt(cells.get(NO_TWINS))} | "
                         f"{'-' if mt is None else f'{mt:.2f}'} |")
        located = [(c, cells["all"]) for c, cells in report[section].items()
                   if cells["all"].get("localization_error_last_m") is not None]
        if located:
            lines += ["", "Localization error (estimate vs the object, the simulator's truth), mean over the "
                      "episodes: when the scan ended, and after the last trial's grasp was folded into the belief:", ""]
            for condition, c in located:
                lines.append(f"- {LABELS.get(condition, condition)}: {100 * c['localization_error_scan_m']:.2f} cm "
                             f"after the scan, {100 * c['localization_error_last_m']:.2f} cm after the last trial")
        pairs = report.get("paired", {}).get(section, {})
        if pairs:
            lines += ["", "Paired, episode by episode over the same scenes: learned - baseline in percentage points, "
                      "[95 % interval of a bootstrap over objects (objects resampled with their episodes)]; "
                      "discordant episodes (learned only / baseline only) and the exact McNemar p-value.", "",
                      "| learned | baseline | set | learned % | baseline % | difference [95 % objects] | "
                      "discordant | McNemar p |", "|---|---|---|---|---|---|---|---|"]
            for entry in pairs.values():
                for group in (*GROUPS, NO_TWINS):
                    if group not in entry:
                        continue
                    label = {"all": "A+B", NO_TWINS: "A+B without near-twins"}.get(group, group)
                    lines.append(f"| {LABELS.get(entry['learned'], entry['learned'])} | "
                                 f"{LABELS.get(entry['baseline'], entry['baseline'])} | "
                                 f"{label} | {_fmt_pair(entry[group])} |")
        lines += ["", "Failure causes:", ""]
        for condition, counts in report["failure_causes"][section].items():
            lines.append(f"- {LABELS.get(condition, condition)}: "
                         + ", ".join(f"{k} {v}" for k, v in counts.items()))
        lines += ["", "Per object (success / episodes):", "", "| object | set | "
                  + " | ".join(LABELS.get(c, c) for c in report[section]) + " |",
                  "|---|---|" + "---|" * len(report[section])]
        names = sorted({o for conds in report["per_object"][section].values() for o in conds})
        for name in names:
            row = []
            group = ""
            for condition in report[section]:
                c = report["per_object"][section][condition].get(name)
                group = group or (c or {}).get("group", "")
                row.append("-" if c is None else f"{c['successes']}/{c['n']}")
            lines.append(f"| {name} | {group or '-'} | " + " | ".join(row) + " |")
        lines.append("")
    return "\n".join(lines) + "\n"


def print_tables(console: Console, report: dict[str, Any]) -> None:
    for section in SECTIONS:
        if section not in report:
            continue
        t = Table(title=TITLES[section])
        for col in ("condition", "A", "B", "A+B", "paper (A / B / A+B)"):
            t.add_column(col)
        for condition, cells in report[section].items():
            paper = " / ".join(_paper(section, condition, g) for g in GROUPS)
            t.add_row(LABELS.get(condition, condition), _fmt(cells["A"]), _fmt(cells["B"]), _fmt(cells["all"]),
                      paper)
        console.print(t)
        pairs = report.get("paired", {}).get(section, {})
        if pairs:
            t = Table(title=f"{TITLES[section]}: paired (learned - baseline, points)")
            for col in ("learned vs baseline", "A+B: difference [95 % objects]", "discordant", "McNemar p"):
                t.add_column(col)
            for name, entry in pairs.items():
                c = entry["all"]
                if not c.get("n"):
                    continue
                lo, hi = c["ci95"]
                t.add_row(name, f"{c['difference']:+.1f} [{lo:+.1f}, {hi:+.1f}] (n={c['n']})",
                          f"{c['learned_only']} / {c['baseline_only']}", _fmt_p(c["mcnemar_p"]))
            console.print(t)


def write_report(report: dict[str, Any], out: str | Path | None, json_path: str | Path | None = None) -> None:
    """Writes REPORT.md (``out``) and the JSON (``json_path``), each atomically; None: not that one."""
    if json_path is not None:
        write_json(json_path, report)
    if out is not None:
        write_text(out, markdown(report, report["settings"]))
