"""The live 3-D view (rerun): a saved episode read back with rerun's own reader, the replay of its run record,
the missing extra and a damaged record, no network; and what a new user sees first (no pybullet banner, the
stages' own feedback in the tree)."""

from __future__ import annotations

import collections
import importlib.util
import json
import os
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from gws.app import data_cli
from gws.app.display import TreeView, feedback, node_label
from gws.app.run import main
from gws.behaviors.safety import StageTimeout, timeout_fired
from gws.config.quiet import quiet_c_output
from gws.data.records import read_episodes

needs_rerun = pytest.mark.skipif(importlib.util.find_spec("rerun") is None,
                                 reason="the optional extra viz (rerun-sdk) is not installed")


def entities(path: Path) -> dict[str, Any]:
    """Per entity path of the .rrd: the rows logged on a timeline, whether it has static data, and the
    last temporal record batch (rerun's own reader, rerun.chunk.RrdReader)."""
    out: dict[str, Any] = collections.defaultdict(lambda: {"rows": 0, "static": False, "batches": [],
                                                           "timelines": set()})
    import rerun as rr

    for chunk in rr.chunk.RrdReader(path).stream():
        e = out[chunk.entity_path]
        if chunk.is_static:
            e["static"] = True
            continue
        e["rows"] += chunk.num_rows
        e["timelines"].update(chunk.timeline_names)
        e["batches"].append(chunk.to_record_batch())
    return dict(out)


def column(e: dict[str, Any], suffix: str) -> list[Any]:
    """Every value of the component column whose name ends with ``suffix`` (e.g. ``Points3D:positions``)."""
    values: list[Any] = []
    for b in e["batches"]:
        names = [n for n in b.schema.names if n.endswith(suffix)]
        if names:
            values += b.column(names[0]).to_pylist()
    return values


class NoOutsideNetwork:
    """socket connect / connect_ex / sendto refused for any address but loopback (and Unix sockets); the
    refused addresses are kept."""

    def __init__(self) -> None:
        self.refused: list[Any] = []

    def check(self, address: Any) -> None:
        if isinstance(address, tuple) and address and address[0] not in ("127.0.0.1", "::1", "localhost"):
            self.refused.append(address)
            raise OSError(f"test: no outside network ({address})")

    def install(self, mp: pytest.MonkeyPatch) -> None:
        sock_cls = socket.socket
        real_connect, real_connect_ex, real_sendto = sock_cls.connect, sock_cls.connect_ex, sock_cls.sendto

        def connect(sock: socket.socket, address: Any) -> Any:
            self.check(address)
            return real_connect(sock, address)

        def connect_ex(sock: socket.socket, address: Any) -> Any:
            self.check(address)
            return real_connect_ex(sock, address)

        def sendto(sock: socket.socket, data: bytes, *args: Any) -> Any:
            self.check(args[-1])
            return real_sendto(sock, data, *args)

        mp.setattr(socket.socket, "connect", connect)
        mp.setattr(socket.socket, "connect_ex", connect_ex)
        mp.setattr(socket.socket, "sendto", sendto)


def open_inet_sockets() -> list[str]:
    """The remote addresses of this process' open TCP sockets that are not loopback (from /proc)."""
    inodes = set()
    for fd in Path("/proc/self/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    remote = []
    for table in ("/proc/self/net/tcp", "/proc/self/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            cols = line.split()
            addr, inode = cols[2], cols[9]
            host = addr.split(":")[0]
            loopback = host in ("0100007F", "00000000") or host.endswith("0100007F") or set(host) == {"0"} \
                or host == "00000000000000000000000001000000"
            if inode in inodes and not loopback:
                remote.append(addr)
    return remote


@pytest.fixture(scope="module")
def saved(box_set: Path, short_run: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """One short simulated episode with ``--view rerun --save``, run with every outside connection refused."""
    tmp = tmp_path_factory.mktemp("view")
    rrd, report = tmp / "episode.rrd", tmp / "report.json"
    guard = NoOutsideNetwork()
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("FORCE_RERUN_ANALYTICS", "1")  # the view removes it before rerun is imported
        guard.install(mp)
        code = main(["--sim", "--plain", "--config", str(short_run), "--objects", str(box_set), "--seed", "2",
                     "--record-dir", str(tmp / "runs"), "--report", str(report), "--view", "rerun", "--save", str(rrd)])
        forced = os.environ.get("FORCE_RERUN_ANALYTICS")
    rep = json.loads(report.read_text())
    return {"code": code, "rrd": rrd, "report": rep, "refused": guard.refused, "sockets": open_inet_sockets(),
            "forced": forced, "run_dir": Path(rep["run_dir"]), "tmp": tmp}


@needs_rerun
def test_a_saved_episode_holds_every_entity_with_the_records_counts(saved: dict[str, Any]) -> None:
    """The box, the truth, the belief (1,000 particles coloured by weight after each scan), every probe with
    its contact, every grasp tried, the 12 channels at every tick, the hand's forces and the tree's text."""
    assert saved["code"] == 0
    ent = entities(saved["rrd"])
    record = next(read_episodes(saved["run_dir"] / "episodes.h5"))
    episode = saved["report"]["episodes"][0]
    assert ent["/world/box"]["static"] and ent["/world/table"]["static"]
    # probes: one entity per scan, a contact point where the record has one
    scans = record["probes"]["start"].shape[0]
    contacts = int((~np.isnan(record["probes"]["contact"][:, 0])).sum())
    probes = sorted(p for p in ent if p.startswith("/world/probes/") and p.count("/") == 3)
    assert probes == [f"/world/probes/{k:02d}" for k in range(scans)] and scans >= 1
    assert sum(p.endswith("/contact") for p in ent) == contacts >= 1
    labels = [lab for p in probes for lab in column(ent[p], "LineStrips3D:labels")]
    assert sum("contact" in str(lab) for lab in labels) == contacts
    # grasps: one per trial, labelled with the trace line (mode, p, the outcome)
    grasps = sorted(p for p in ent if p.startswith("/world/grasps/"))
    assert grasps == [f"/world/grasps/{j:02d}" for j in range(record["n_trials"])]
    last = column(ent[grasps[-1]], "LineStrips3D:labels")[-1]
    assert "trial" in str(last) and "p=" in str(last) and ("held" in str(last) or "dropped" in str(last))
    # the belief: the prior and after each scan at least, 1,000 particles each, coloured by weight
    particles = ent["/world/belief/particles"]
    assert particles["rows"] >= scans + 1
    positions = column(particles, "Points3D:positions")
    assert all(len(p) == 1000 for p in positions)
    colors = column(particles, "Points3D:colors")
    assert all(len(c) == 1000 for c in colors)  # one colour per particle (its weight: weight_colors)
    assert ent["/world/belief/estimate"]["rows"] >= 1 and ent["/world/belief/footprint"]["rows"] >= 1
    # the haptics: three fingers, four series each, one row per tick of the episode
    ticks = episode["sim_time_s"] * 100.0
    for f in "ABC":
        h = ent[f"/haptics/{f}"]
        assert h["static"]  # the series' names
        assert abs(h["rows"] - ticks) <= 3, (h["rows"], ticks)
        assert all(len(v) == 4 for v in column(h, "Scalars:scalars")[:50])
        assert "time" in h["timelines"]
    assert ent["/world/hand/forces"]["rows"] >= 1
    # the truth is its own entity, labelled as the simulator's
    truth = ent["/world/truth/object"]
    assert truth["rows"] >= 1 and "simulator truth" in str(column(truth, "Points3D:labels")[0])
    # the tree's status as text: the stages' own feedback, never py_trees' timeout message
    texts = [str(t) for t in column(ent["/tree"], "TextDocument:text")]
    assert len(texts) >= 2 and "Episode" in texts[-1] and "Scan" in texts[-1]
    assert not any("child finished before timeout" in t or "time still ticking" in t for t in texts)
    assert "scans" in texts[-1] and "contacts" in texts[-1]  # Scan's own feedback under its timeout


@needs_rerun
def test_the_replay_of_the_run_record_has_the_same_entities(saved: dict[str, Any], capsys) -> None:
    out = saved["tmp"] / "replay.rrd"
    assert data_cli.main(["replay", str(saved["run_dir"]), "--save", str(out)]) == 0
    assert "1 episodes" in capsys.readouterr().out and not out.with_name(out.name + ".part").exists()
    live, replayed = entities(saved["rrd"]), entities(out)
    for prefix in ("/world/probes/", "/world/grasps/", "/haptics/", "/world/box", "/world/truth/object",
                   "/world/belief/particles", "/world/belief/estimate", "/world/belief/footprint"):
        assert {p for p in live if p.startswith(prefix)} == {p for p in replayed if p.startswith(prefix)}, prefix
    record = next(read_episodes(saved["run_dir"] / "episodes.h5"))
    samples = sum(len(it["t"]) for it in record["interactions"])
    assert sum(replayed[f"/haptics/{f}"]["rows"] for f in "ABC") == 3 * samples
    assert replayed["/world/belief/particles"]["rows"] == record["probes"]["start"].shape[0]


@needs_rerun
def test_a_saved_run_makes_no_outside_connection_and_keeps_analytics_off(saved: dict[str, Any]) -> None:
    """With --save, nothing reached for the network (every non-loopback connect was refused and none was
    tried, and no TCP socket to outside is left open), and rerun's forcing switch was removed."""
    assert saved["code"] == 0 and saved["refused"] == [] and saved["sockets"] == []
    assert saved["forced"] is None


@needs_rerun
def test_particles_are_coloured_by_weight() -> None:
    from gws.app.view import weight_colors

    c = weight_colors(np.array([0.1, 0.2, 0.7]))
    assert c.shape == (3, 3) and c.dtype == np.uint8
    assert tuple(c[0]) == (40, 60, 190) and tuple(c[2]) == (250, 220, 40)  # lowest blue, highest yellow
    assert 40 < c[1][0] < 250
    assert (weight_colors(np.full(4, 0.25)) == (40, 60, 190)).all()  # uniform (just resampled): all alike


@needs_rerun
def test_a_spawned_viewer_reads_rerun_analytics_switch_off_and_the_environment_is_restored(tmp_path: Path,
                                                                                           monkeypatch) -> None:
    """The viewer inherits the environment at spawn: there XDG_CONFIG_HOME holds rerun's analytics.json
    (what ``rerun analytics disable`` writes) with analytics off; this process keeps its own setting."""
    from gws.app.view import _viewer_env, analytics_disabled

    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "user"))  # a user who never turned them off
    with _viewer_env():
        private = Path(os.environ["XDG_CONFIG_HOME"])
        assert private != tmp_path / "user"
        config = json.loads((private / "rerun" / "analytics.json").read_text())
        assert config["analytics_enabled"] is False and config["config_file_path"].startswith(str(private))
    assert os.environ["XDG_CONFIG_HOME"] == str(tmp_path / "user")
    (tmp_path / "user" / "rerun").mkdir(parents=True)  # a user who did: their own config is left as it is
    (tmp_path / "user" / "rerun" / "analytics.json").write_text('{"analytics_enabled": false}')
    assert analytics_disabled(tmp_path / "user" / "rerun" / "analytics.json")
    with _viewer_env():
        assert os.environ["XDG_CONFIG_HOME"] == str(tmp_path / "user")


@needs_rerun
def test_without_a_display_the_viewer_is_refused_in_one_line(monkeypatch) -> None:
    from gws.app.view import ViewError, open_recording

    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ViewError, match="--save FILE.rrd"):
        open_recording(None)


def test_view_without_rerun_is_one_line_naming_the_extra_and_exit_2(tmp_path: Path, box_set: Path,
                                                                     short_run: Path, monkeypatch, capsys) -> None:
    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun fails as when the extra is not installed
    out = tmp_path / "x.rrd"
    code = main(["--sim", "--plain", "--config", str(short_run), "--objects", str(box_set), "--no-record",
                 "--view", "rerun", "--save", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "pip install 'gws[viz]'" in err, err
    assert not out.exists()
    assert data_cli.main(["replay", str(tmp_path), "--save", str(out)]) in (1, 2)  # no record: named, or no rerun


def test_save_without_view_is_refused(capsys) -> None:
    with pytest.raises(SystemExit) as e:
        main(["--sim", "--save", "x.rrd"])
    assert e.value.code == 2 and "--save needs --view rerun" in capsys.readouterr().err


@needs_rerun
def test_a_damaged_run_record_is_one_line_naming_the_file_and_nothing_is_written(tmp_path: Path, saved,
                                                                                 capsys) -> None:
    import h5py

    junk = tmp_path / "junk" / "episodes.h5"
    junk.parent.mkdir()
    junk.write_bytes(b"not hdf5 at all")
    cut = tmp_path / "cut" / "episodes.h5"  # a real record with an interaction's haptics removed
    cut.parent.mkdir()
    cut.write_bytes((saved["run_dir"] / "episodes.h5").read_bytes())
    with h5py.File(cut, "a") as f:
        eid = next(iter(f["episodes"]))
        del f["episodes"][eid]["interactions"]["00"]["haptics"]
    for record in (junk, cut):
        out = tmp_path / f"{record.parent.name}.rrd"
        code = data_cli.main(["replay", str(record.parent), "--save", str(out)])
        err = capsys.readouterr().err.strip()
        assert code == 1 and len(err.splitlines()) == 1 and str(record) in err, err
        assert not out.exists() and not out.with_name(out.name + ".part").exists()


# --- what a new user sees first -------------------------------------------------------------------------------
def test_simulated_commands_print_no_pybullet_banner_nor_argv() -> None:
    """A fresh process that imports the simulator, connects a world and checks an object set (three
    connects): neither pybullet's build banner nor ``argv[0]=`` on stdout or stderr, and its own output
    kept."""
    code = ("from gws.sim_backend.world import SimWorld\n"
            "from gws.sim_backend.object_set import load_object_set\n"
            "from gws.sim_backend.spawn import check_object_set\n"
            "w = SimWorld(); check_object_set(load_object_set('test')); print('world ready', flush=True)\n"
            "import sys; print('to stderr', file=sys.stderr)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    both = r.stdout + r.stderr
    assert "pybullet build time" not in both and "argv[0]=" not in both, both
    assert "world ready" in r.stdout and "to stderr" in r.stderr


def test_quiet_c_output_drops_only_the_noise_and_keeps_everything_on_error(capfd) -> None:
    with quiet_c_output():
        os.write(1, b"argv[0]=\nkept on stdout\n")
        os.write(2, b"pybullet build time: Jan 29 2025\nkept on stderr\n")
    out, err = capfd.readouterr()
    assert out == "kept on stdout\n" and err == "kept on stderr\n"
    with pytest.raises(RuntimeError), quiet_c_output():
        os.write(2, b"pybullet build time: x\nwhat went wrong\n")
        raise RuntimeError("connect failed")
    _, err = capfd.readouterr()
    assert "what went wrong" in err and "pybullet build time" in err  # on an error, nothing is dropped


class Stage(py_trees.behaviour.Behaviour):
    def update(self) -> Status:
        self.feedback_message = "3 scans, 2 contacts, spread 0.8 cm"
        return Status.SUCCESS


def test_a_timed_node_shows_its_stages_feedback_not_py_trees_timeout_message(capsys) -> None:
    node = StageTimeout(Stage("Scan"), 300.0)
    node.tick_once()
    assert node.status is Status.SUCCESS and node.feedback_message == "child finished before timeout triggered"
    assert feedback(node) == "3 scans, 2 contacts, spread 0.8 cm"
    line = node_label(node).plain
    assert "Scan ≤ 300 s" in line and "3 scans, 2 contacts" in line and "child finished" not in line
    with TreeView(node, dict, live=False, stream=sys.stdout) as view:
        view.update()
    out = capsys.readouterr().out
    assert "Scan ≤ 300 s: INVALID -> SUCCESS (3 scans, 2 contacts, spread 0.8 cm)" in out, out


class Hang(py_trees.behaviour.Behaviour):
    def update(self) -> Status:
        self.feedback_message = "still scanning"
        return Status.RUNNING


class Fails(py_trees.behaviour.Behaviour):
    def update(self) -> Status:
        self.feedback_message = "timed out"  # the child's own words, not py_trees' Timeout firing
        return Status.FAILURE


def test_a_timeout_that_fired_is_told_by_the_statuses_not_by_py_trees_message_text() -> None:
    fired = StageTimeout(Hang("Scan"), 0.0)
    fired.tick_once()
    assert fired.status is Status.FAILURE and timeout_fired(fired)
    assert feedback(fired) == fired.feedback_message  # the timeout's own line, not the stopped child's
    failed = StageTimeout(Fails("Scan"), 300.0)
    failed.tick_once()
    assert failed.status is Status.FAILURE and not timeout_fired(failed)
    assert feedback(failed) == "timed out"  # the child's feedback, shown as any stage's


@needs_rerun
@pytest.mark.parametrize("name", ["missing-folder/x.rrd", "x.txt"])
def test_a_bad_save_path_is_one_line_and_exit_2(tmp_path: Path, name: str, capsys) -> None:
    code = main(["--sim", "--plain", "--no-record", "--view", "rerun", "--save", str(tmp_path / name)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and str(tmp_path / name) in err, err
    assert list(tmp_path.iterdir()) == []
