"""``gws-data``: look into a dataset (a ``gws-collect`` folder, or any ``gws-run`` record).

``gws-data info PATH`` prints counts, success rates per set, kind, material and mode, sizes and schema
versions, and the simulator's truth the labeller recorded: the grasps whose fingers never touched the
object before the lift (count and share) and the largest force any guarded move put on the table or walls
(or that the dataset did not record them). ``--json FILE`` writes them, ``--digest`` adds the content
digest that two equal collections share. ``gws-data plot PATH --episode ID`` draws each interaction of
the episode: the three fingers' force magnitudes over time with the events marked (the paper's Figure 5)
and the frames at the four events, as a PNG. ``gws-data replay RUN_DIR`` shows a ``gws-run`` record
(``RUN_DIR/episodes.h5``) as the live 3-D view of ``gws-run --view rerun`` (the optional extra ``viz``);
``--save FILE.rrd`` writes it to a file instead of spawning a viewer (docs/view.md).

Exit codes: 0 fine, 1 a damaged file (named) or an unknown episode, 2 bad arguments.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rich.console import Console
from rich.table import Table

from gws.app.console import make_console
from gws.config.atomic import write_json
from gws.data.dataset import STALL_POSITION, content_digest, dataset_files, summarize
from gws.data.records import RecordError, open_record, read_episodes


def print_summary(console: Console, path: str | Path, *, digest: bool = False,
                  json_out: str | None = None) -> int:
    """The summary of ``path`` as tables; 1 when a file is damaged (each one is named), else 0."""
    s = summarize(path)
    d = s.as_dict()
    gib = s.bytes / 2**20
    for problem in s.damaged:  # first: a damaged file is the news
        console.print(f"[red]damaged[/red] {problem}", highlight=False)
    if s.interactions == 0:
        console.print(f"{s.path}: {s.files} files, {gib:.1f} MiB: no readable grasp interactions"
                      + (f" ({len(s.damaged)} damaged)" if s.damaged else ""), highlight=False)
        if json_out:
            write_json(json_out, d)
        return 1 if s.damaged else 0
    console.print(f"{s.path}: {s.files} files, {gib:.1f} MiB, schema {', '.join(map(str, d['schema_versions']))}; "
                  f"{s.episodes} episodes, {s.interactions} interactions of {len(s.objects)} objects, "
                  f"{s.samples} tactile samples, {s.frames} frames; success {100 * s.success.rate:.1f} %"
                  + (f"; {s.cut_short} episodes cut short (see their fault attribute)" if s.cut_short else "")
                  + (f"; {s.unlabelled} interactions let go before the lift (no label, not in the rates)"
                     if s.unlabelled else ""),
                  highlight=False)
    console.print(f"grasps whose fingers all stayed below {STALL_POSITION}/255 until the lift (stalled open, as on "
                  f"the box floor): {s.stalled_open} of {s.interactions}", highlight=False, soft_wrap=True)
    console.print(truth_lines(d["truth"]), highlight=False, markup=False, soft_wrap=True)
    for title, key in (("set", "by_set"), ("kind", "by_kind"), ("material", "by_material"), ("mode", "by_mode")):
        table = Table(title=f"success by {title}", title_justify="left")
        for col in (title, "interactions", "successes", "success rate"):
            table.add_column(col, justify="left" if col == title else "right")
        for name, r in d[key].items():
            table.add_row(name, str(r["interactions"]), str(r["successes"]), f"{100 * r['success_rate']:.1f} %")
        console.print(table)
    if digest:
        d["content_digest"] = content_digest(path)
        console.print(f"content digest {d['content_digest']}")
    if json_out:
        write_json(json_out, d)
    if s.damaged:
        console.print(f"[red]{len(s.damaged)} damaged file(s)[/red], listed above", highlight=False)
    return 1 if s.damaged else 0


def truth_lines(truth: dict) -> str:
    """The summary's simulator-truth figures as two lines (``not recorded`` for a dataset without them)."""
    t, f = truth["never_touched_before_lift"], truth["peak_static_force"]
    if t is None:
        touched = "fingers never touching the object before the lift: not recorded in this dataset"
    else:
        touched = (f"fingers never touching the object before the lift: {t['never_touched']} of {t['interactions']} "
                   f"interactions ({100 * t['never_touched_share']:.1f} %)"
                   + (f"; {t['unknown']} not recorded" if t["unknown"] else ""))
    if f is None:
        force = "largest force of a guarded move on the table or walls: not recorded in this dataset"
    else:
        force = (f"largest force of a guarded move on the table or walls: {f['peak_n']:.1f} N over "
                 f"{f['interactions']} interactions" + (f"; {f['unknown']} not recorded" if f["unknown"] else ""))
    return f"{touched}\n{force}"


def plot_episode(path: str | Path, episode: str, out: str | Path, interaction: int | None = None) -> Path:
    from gws.app.plots import plot_interactions

    for f in dataset_files(path):
        with open_record(f) as h:
            if episode not in h["episodes"]:  # the group names are the episode ids: nothing is read here
                continue
        # only this file is read, up to the episode (gws.data.records has no reader of one episode)
        ep = next(e for e in read_episodes(f) if e["id"] == episode)
        its = ep["interactions"] if interaction is None else ep["interactions"][interaction:interaction + 1]
        if not its:
            raise RecordError(f"{f}: episode {episode} has no interaction {interaction}")
        title = f"{episode}: {ep['object_name']} ({ep['object_material']})"
        return plot_interactions(out, its, title)
    raise RecordError(f"{path}: no episode {episode!r} (gws-data info lists the files; ids are "
                      "<shard>-<index>, e.g. set1-000-lego-brick-000-003)")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="gws-data", description=__doc__.split("\n\n")[0].replace("``", ""))
    sub = ap.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="counts, success rates, sizes")
    info.add_argument("path")
    info.add_argument("--json", metavar="FILE", help="also write the summary as JSON")
    info.add_argument("--digest", action="store_true", help="print the content digest (slow on big datasets)")
    plot = sub.add_parser("plot", help="forces over time and frames of one episode (PNG)")
    plot.add_argument("path")
    plot.add_argument("--episode", required=True, help="episode id")
    plot.add_argument("--interaction", type=int, help="only this interaction (0 = the initial grasp)")
    plot.add_argument("--out", help="PNG file (default: <episode>.png)")
    replay = sub.add_parser("replay", help="a gws-run record as the live 3-D view (rerun, the extra viz)")
    replay.add_argument("run_dir", help="a gws-run folder (its episodes.h5) or a record file")
    replay.add_argument("--save", metavar="FILE.rrd", help="write the recording to this file instead of a viewer")
    args = ap.parse_args(argv)
    console, err = make_console(), make_console(stderr=True)
    try:
        if args.command == "info":
            return print_summary(console, args.path, digest=args.digest, json_out=args.json)
        if args.command == "replay":
            from gws.app.view import ViewError, replay_run

            try:
                record, counts = replay_run(args.run_dir, args.save)
            except ViewError as e:
                err.print(f"gws-data: {e}", markup=False, highlight=False, soft_wrap=True)
                return 2
            where = args.save or "the rerun viewer"
            console.print(f"{record}: {counts['episodes']} episodes, {counts['scans']} scans, {counts['grasps']} "
                          f"grasps, {counts['samples']} tactile samples -> {where}", highlight=False, markup=False,
                          soft_wrap=True)
            return 0
        out = plot_episode(args.path, args.episode, args.out or f"{args.episode}.png", args.interaction)
        console.print(f"wrote {out}")
        return 0
    except RecordError as e:
        err.print(f"gws-data: {e}", markup=False, highlight=False)
        return 1


if __name__ == "__main__":
    sys.exit(main())
