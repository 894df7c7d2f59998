"""gws-collect: the plan, determinism across worker counts, resume after a killed worker, damaged shards,
and the torch-ready loader over a real (small) collection."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gws.app.collection import collect
from gws.app.config import ConfigError, load_config
from gws.data.dataset import HapticDataset, content_digest, summarize
from gws.data.plan import CollectError, make_plan
from gws.data.records import RecordError, open_record
from gws.hal.limits import WALL_MARGIN, box_bounds, off_walls, open_footprint
from gws.models.window import WindowSpec


@pytest.fixture(scope="module")
def reference(tiny_reference: Path) -> Path:
    """The tiny protocol collected uninterrupted on two workers (conftest)."""
    return tiny_reference


def test_the_default_plan_is_the_papers_protocol() -> None:
    cfg = load_config()
    plan = make_plan(cfg, seed=0)
    set1 = [s for s in plan if s.collection == "set1"]
    set2 = [s for s in plan if s.collection == "set2"]
    assert len({s.object_name for s in set1}) == 52 and len({s.object_name for s in set2}) == 7
    per_object: dict[tuple[str, str], list] = {}
    for s in plan:
        per_object.setdefault((s.collection, s.object_name), []).extend(s.episodes)
    for (name, _), eps in per_object.items():
        lo, hi = (50, 55) if name == "set1" else (80, 100)
        assert lo <= len(eps) <= hi
        assert all((e.regrasps == 1) if name == "set1" else (2 <= e.regrasps <= 3) for e in eps)
    total = sum(s.interactions for s in plan)
    assert 7_300 <= total <= 8_100  # the paper: 7,800
    assert make_plan(cfg, seed=0) == plan and make_plan(cfg, seed=1) != plan
    seeds = [e.seed for s in plan for e in s.episodes]
    assert len(set(seeds)) == len(seeds)


def test_set2_spans_the_seven_materials() -> None:
    from gws.hal.types import MATERIAL_CLASSES
    from gws.sim_backend.object_set import load_object_set

    cfg = load_config()
    materials = {o.name: o.material for o in load_object_set(cfg.collect.set2.objects).objects}
    assert sorted(materials[n] for n in cfg.collect.set2.only) == sorted(MATERIAL_CLASSES)


def test_an_unknown_object_is_a_config_error_naming_key_file_and_object(tmp_path: Path) -> None:
    path = tmp_path / "c.yaml"
    path.write_text("collect: {set2: {only: [metal-cylinder, no-such-thing]}}\n")
    with pytest.raises(ConfigError, match="no-such-thing") as info:
        make_plan(load_config(path), seed=0)
    assert info.value.file == str(path) and info.value.key == "collect.set2.only"
    assert str(info.value).startswith(f"{path}: collect.set2.only = ") and "\n" not in str(info.value)


def test_a_range_with_lo_above_hi_is_a_config_error_and_exit_code_2(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    from gws.app.collect import main

    monkeypatch.setenv("COLUMNS", "1000")  # rich: no line wrapping of the message

    path = tmp_path / "c.yaml"
    path.write_text("collect: {set1: {grasps: [5, 3]}}\n")
    with pytest.raises(ConfigError) as info:
        make_plan(load_config(path), seed=0)
    err = info.value
    assert err.file == str(path) and err.key == "collect.set1.grasps" and err.value == [5, 3]
    assert str(err).startswith(f"{path}: collect.set1.grasps = [5, 3]") and "lo <= hi" in str(err)
    out = tmp_path / "data"
    assert main(["--out", str(out), "--config", str(path), "--plain"]) == 2
    assert f"gws-collect: {path}: collect.set1.grasps = [5, 3] is not a range" in capsys.readouterr().err
    assert not out.exists()  # refused before anything was written


def test_same_seed_same_dataset_whatever_the_workers(tiny_cfg, reference: Path, tmp_path: Path) -> None:
    collect(tiny_cfg[1], tmp_path, seed=7, workers=1)
    assert content_digest(tmp_path) == content_digest(reference)
    other = tmp_path / "other-seed"
    collect(tiny_cfg[1], other, seed=8, workers=1)
    assert content_digest(other) != content_digest(reference)


def test_the_collection_holds_what_the_protocol_says(tiny_cfg, reference: Path) -> None:
    plan = make_plan(tiny_cfg[1], seed=7)
    s = summarize(reference)
    assert s.interactions == sum(p.interactions for p in plan) and not s.damaged
    assert s.episodes == sum(len(p.episodes) for p in plan)
    assert s.frames == 4 * s.interactions  # scene, before, during, after
    assert set(s.by_set) == {"set1", "set2"} and s.by_kind["initial"].n == s.episodes
    assert 0 < s.success.ok < s.interactions  # some grasps hold, some do not


def test_the_loader_gives_windows_labels_and_links(tiny_cfg, reference: Path) -> None:
    import torch

    data = HapticDataset(reference, window=WindowSpec(end=None, length_s=1.5, downsample=1))
    n = len(data)
    assert data.haptics.shape == (n, 150, 12) and data.controls.shape == (n, 150, 6)
    assert (data.lengths == 150).all()  # 1.8 s interactions, 1.5 s windows
    # a mode one-hot on every valid sample, finger positions in [0, 1]
    np.testing.assert_array_equal(data.controls[:, :, :3].sum(axis=2), 1.0)
    assert data.controls[:, :, 3:].min() >= 0 and data.controls[:, :, 3:].max() <= 1
    initial = data.previous == -1
    assert np.isnan(data.adjustment[initial]).all() and np.isfinite(data.adjustment[~initial]).all()
    for i in np.flatnonzero(~initial):
        p = data.previous[i]
        assert data.episode[p] == data.episode[i] and p < i
        # the re-grasp pose is the previous pose plus its adjustment as executed (pose_limits applied)
        assert np.abs(data.pose[i][:3] - (data.pose[p][:3] + data.adjustment[i][:3])).max() < 1e-4
        x, y, _, theta = (float(v) for v in data.pose[i])
        assert off_walls(x, y, theta, tiny_cfg[1].workspace) == pytest.approx((x, y), abs=1e-5)  # footprint clear
        # within the drawn ranges (+-2.5 cm), unless the walls pushed the pose in: then it lies on their bound
        ex, ey = open_footprint(theta)
        x0, x1, y0, y1 = box_bounds(tiny_cfg[1].workspace)
        on_x = min(abs(x - (x0 + ex + WALL_MARGIN)), abs(x - (x1 - ex - WALL_MARGIN))) < 1e-5
        on_y = min(abs(y - (y0 + ey + WALL_MARGIN)), abs(y - (y1 - ey - WALL_MARGIN))) < 1e-5
        dx, dy, _ = np.abs(data.adjustment[i][:3])
        assert (dx <= 0.025 + 1e-6 or on_x) and (dy <= 0.025 + 1e-6 or on_y), (data.pose[i], data.adjustment[i])
    split = data.split_by_episode(0.4, seed=1)
    assert set(data.episode[split.train]).isdisjoint(data.episode[split.test])
    assert len(split.train) + len(split.test) == n and len(split.test) > 0
    by_obj = data.split_by_object(["plush-roll"])
    assert {data.objects[i] for i in by_obj.test} == {"plush-roll"}
    loader = torch.utils.data.DataLoader(data.torch(split.train), batch_size=4)
    batch = next(iter(loader))
    assert batch["haptics"].shape == (4, 150, 12) and batch["haptics"].dtype == torch.float32
    with pytest.raises(ValueError, match="not in the dataset"):
        data.split_by_object(["ghost"])
    # longer than an interaction: zero-padded, true lengths
    long = HapticDataset(reference, window=WindowSpec(end=None, length_s=3.0, downsample=1))
    assert (long.lengths < 300).all() and (long.lengths > 150).all()
    i = 0
    assert (long.haptics[i, long.lengths[i]:] == 0).all() and (long.controls[i, long.lengths[i]:] == 0).all()
    np.testing.assert_array_equal(long.haptics[:, :150], data.haptics)


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(c) for c in text.split()]


def test_killing_a_worker_loses_only_its_shard_and_a_rerun_completes_the_same_dataset(
        tiny_cfg, reference: Path, tmp_path: Path) -> None:
    out = tmp_path / "ds"
    cmd = [sys.executable, "-m", "gws.app.collect", "--out", str(out), "--config", str(tiny_cfg[0]),
           "--seed", "7", "--workers", "2", "--plain"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not list(out.glob("*.h5")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    workers = [c for c in _children(proc.pid) if "resource_tracker" not in Path(f"/proc/{c}/cmdline").read_text()]
    assert workers and proc.poll() is None, "collection ended before a worker could be killed"
    os.kill(workers[-1], signal.SIGKILL)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1 and "worker died" in err
    plan = make_plan(tiny_cfg[1], seed=7)
    kept = {p.name for p in out.glob("*.h5")}
    assert 1 <= len(kept) < len(plan)
    kept_interactions = sum(s.interactions for s in plan if s.filename in kept)
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    said = " ".join(again.stdout.split())
    # the re-run takes the kept shards as done and collects exactly the rest
    total = sum(s.interactions for s in plan)
    assert f"{kept_interactions} already collected, {total - kept_interactions} to go" in said
    assert f"{len(plan) - len(kept)} of {len(plan)} shards collected now" in said
    assert content_digest(out) == content_digest(reference)


def test_a_damaged_shard_is_named_and_repaired_on_request(tiny_cfg, reference: Path, tmp_path: Path) -> None:
    import shutil

    out = tmp_path / "ds"
    shutil.copytree(reference, out)
    victim = sorted(out.glob("*.h5"))[1]
    data = victim.read_bytes()
    victim.write_bytes(data[: len(data) // 2])
    with pytest.raises(CollectError, match=victim.name):
        collect(tiny_cfg[1], out, seed=7, workers=1)
    assert summarize(out).damaged and summarize(out).damaged[0].startswith(victim.name)
    result = collect(tiny_cfg[1], out, seed=7, workers=1, repair=True)
    assert result.repaired == [victim.name] and result.collected == 1
    assert (out / "damaged" / victim.name).exists()
    assert content_digest(out) == content_digest(reference)


def test_another_plan_in_the_folder_is_refused(tiny_cfg, reference: Path, tmp_path: Path) -> None:
    import shutil

    out = tmp_path / "ds"
    shutil.copytree(reference, out)
    with pytest.raises(CollectError, match="another plan"):
        collect(tiny_cfg[1], out, seed=8, workers=1)
    # the same plan: nothing to do, nothing rewritten
    before = {p.name: p.stat().st_mtime_ns for p in out.glob("*.h5")}
    result = collect(tiny_cfg[1], out, seed=7, workers=1)
    assert result.collected == 0 and {p.name: p.stat().st_mtime_ns for p in out.glob("*.h5")} == before


def test_gws_data_info_and_plot(reference: Path, tmp_path: Path, capsys, monkeypatch) -> None:
    from gws.app import data_cli
    from gws.app.data_cli import main

    assert main(["info", str(reference), "--json", str(tmp_path / "s.json")]) == 0
    out = capsys.readouterr().out
    assert "success by material" in out and "set2" in out
    import json

    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["interactions"] == summarize(reference).interactions
    # the labeller's truth: every collected grasp says whether its fingers touched the object before the lift
    touched = summary["truth"]["never_touched_before_lift"]
    assert touched["interactions"] == summary["interactions"] and touched["unknown"] == 0
    assert 0 <= touched["never_touched"] < touched["interactions"]  # most grasps of a vision policy touch
    assert f"before the lift: {touched['never_touched']} of {touched['interactions']} interactions" in out
    force = summary["truth"]["peak_static_force"]  # known once the simulated arms carry the truth counter
    assert force is None or (force["unknown"] == 0 and force["peak_n"] >= 0.0)
    first = sorted(reference.glob("*.h5"))[0].stem
    png = tmp_path / "ep.png"
    assert main(["plot", str(reference), "--episode", f"{first}-000", "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    assert main(["plot", str(reference), "--episode", "nope"]) == 1
    assert "no episode 'nope'" in capsys.readouterr().err
    # only the file that holds the episode is read (no other file's haptics and frames decompressed)
    read: list[Path] = []
    real = data_cli.read_episodes
    monkeypatch.setattr(data_cli, "read_episodes", lambda f: (read.append(Path(f)), real(f))[1])
    last = sorted(reference.glob("*.h5"))[-1]
    with open_record(last) as h:
        (last_episode,) = h["episodes"]
    assert main(["plot", str(reference), "--episode", last_episode, "--out", str(tmp_path / "last.png")]) == 0
    assert read == [last]
    assert main(["plot", str(reference), "--episode", "nope"]) == 1 and read == [last]
    with pytest.raises(RecordError, match="no such dataset"):
        summarize(tmp_path / "missing")


def test_an_episode_whose_regrasps_are_all_refused_keeps_what_it_has(tiny_cfg, monkeypatch) -> None:
    from gws.app import collection as collect_mod

    monkeypatch.setattr(collect_mod, "MAX_REGRASP_DRAWS", 3)
    shard = next(s for s in make_plan(tiny_cfg[1], seed=7) if s.collection == "set1")
    collector = collect_mod.ShardCollector(tiny_cfg[1], shard)
    real = collector._grasp
    refused = []

    def grasp(pose, mode, kind, adjustment, scene=None, lift=True):  # noqa: ANN001, ANN202
        if kind == "regrasp":  # as the arm does for a pose whose fingers would enter a wall
            refused.append(adjustment)
            return type("Refused", (), {"pose": pose, "mode": mode, "reachable": False})(), None
        return real(pose, mode, kind, adjustment, scene)

    collector._grasp = grasp
    try:
        ep = collector.episode(shard.episodes[0])
    finally:
        collector.close()
    assert [it.kind for it in ep.interactions] == ["initial"] and len(refused) == 3
    assert "none of 3 adjustments was reachable" in ep.fault


def test_the_loop_protocol_lets_go_before_the_lift_and_labels_only_the_last(tmp_path) -> None:  # noqa: ANN001
    """collect.lift_all false, initial random: the initial grasp is let go before the lift (no hold, no
    label), the re-grasp that follows is lifted and labelled, and the dataset links the two."""
    from gws.app.collect import main as collect_main
    from gws.data.dataset import HapticDataset, summarize

    overlay = tmp_path / "tiny.yaml"
    overlay.write_text("collect:\n  set1: {objects: train.yaml, only: [jenga-block], grasps: [2, 2], "
                       "regrasps: [1, 1]}\n  workers: 1\n")
    out = tmp_path / "loop"
    assert collect_main(["--protocol", "loop", "--config", str(overlay), "--out", str(out), "--plain"]) == 0
    d = HapticDataset(out)
    assert len(d) == 4
    assert d.labelled.tolist() == [False, True, False, True]
    assert d.previous.tolist() == [-1, 0, -1, 2]
    assert np.all(np.isfinite(d.adjustment[1::2])) and np.all(np.isnan(d.adjustment[0::2]))
    s = summarize(out)
    assert s.unlabelled == 2 and s.by_kind["regrasp"].n == 2 and "initial" not in s.by_kind


def test_an_out_that_is_a_file_or_a_foreign_folder_is_refused_touching_nothing(tiny_cfg, tmp_path: Path,
                                                                                capsys) -> None:  # noqa: ANN001
    from gws.app.collect import main as collect_main

    afile = tmp_path / "notes.txt"
    afile.write_text("mine")
    with pytest.raises(CollectError, match="is a file"):
        collect(tiny_cfg[1], afile, seed=7, workers=1)
    foreign = tmp_path / "thesis"
    foreign.mkdir()
    (foreign / "draft.tex").write_text("mine")
    (foreign / ".draft.tex.part").write_text("autosave")
    before = sorted(p.name for p in foreign.iterdir())
    with pytest.raises(CollectError, match="not a gws-collect dataset, nothing touched"):
        collect(tiny_cfg[1], foreign, seed=7, workers=1)
    assert sorted(p.name for p in foreign.iterdir()) == before
    assert collect_main(["--out", str(afile), "--plain"]) == 2  # the command: one line, no traceback
    err = capsys.readouterr().err.strip()
    assert "is a file" in err and len(err.splitlines()) == 1 and "Traceback" not in err
