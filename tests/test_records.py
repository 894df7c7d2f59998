"""The HDF5 episode record: round trip, atomic writes, clear errors."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from gws.data.records import (
    SCHEMA_VERSION,
    EpisodeEntry,
    InteractionEntry,
    RecordError,
    read_episodes,
    write_episodes,
)
from gws.hal.types import GraspPose
from gws.planners.particle_filter import ParticleFilter
from gws.planners.touch_observations import ScanResult


def episode(rng: np.random.Generator, eid: str = "0001") -> EpisodeEntry:
    pf = ParticleFilter((0.7, 0.0), (0.4, 0.3), 500, rng=1)
    pf.update(ScanResult((0.55, -0.1), (0.55, 0.1), (0.55, 0.02)))
    its = [
        InteractionEntry(kind=k, pose=(0.7, 0.01 * j, 0.8, 0.3), mode="pinch", mode_index=0,
                         t=np.arange(330) / 100.0, haptics=rng.normal(size=(330, 12)).astype(np.float32),
                         controls=rng.uniform(0, 255, size=(330, 4)).astype(np.float32), success=bool(j),
                         events={"approach": 0.0, "close": 0.3}, adjustment=None if j == 0 else (0.01, 0, 0, 0.2),
                         p_stable=None if j == 0 else 0.4,
                         frames={"before": {"rgb": np.zeros((12, 16, 3), np.uint8),
                                            "depth": np.ones((12, 16), np.float32)}} if j == 0 else {},
                         object_pose=(0.7, 0.0, 0.75, 0.5 + j))
        for j, k in enumerate(["initial", "regrasp"])
    ]
    probes = [{"start": (0.55, -0.1), "end": (0.55, 0.1), "z": 0.74, "contact": (0.55, 0.02), "finger": "B",
               "path": np.array([[0.55, -0.1], [0.55, 0.02]], np.float32)},
              {"start": (0.6, 0.1), "end": (0.6, -0.1), "z": 0.74, "contact": None,
               "path": np.array([[0.6, 0.1], [0.6, 0.0], [0.6, -0.1]], np.float32)}]
    return EpisodeEntry(id=eid, seed=3, outcome="success", success=True, interactions=its, probes=probes,
                        beliefs=[pf.snapshot(), pf.snapshot()], object_name="duck", object_material="hard_plastic",
                        object_set="test", object_group="B", true_pose=(0.7, 0.0, 0.75, 1.0), estimate=(0.69, 0.01),
                        localization_error=0.014, sim_time_s=30.0, wall_time_s=6.0, collection="set2")


def test_what_is_written_reads_back_equal(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    ep = episode(rng)
    path = write_episodes(tmp_path / "r.h5", [ep, episode(rng, "0002")], config_yaml="sim: {}\n")
    back = list(read_episodes(path))
    assert [e["id"] for e in back] == ["0001", "0002"]
    e = back[0]
    assert e["object_name"] == "duck" and e["outcome"] == "success" and e["n_trials"] == 2
    np.testing.assert_allclose(e["true_pose"], ep.true_pose)
    assert e["localization_error"] == pytest.approx(0.014)
    np.testing.assert_allclose(e["probes"]["contact"][0], (0.55, 0.02))
    assert np.isnan(e["probes"]["contact"][1]).all()
    assert e["probes"]["finger"].tolist() == [b"B", b""]  # the second probe has no finger: a free scan
    idx = e["probes"]["path_index"]
    np.testing.assert_array_equal(e["probes"]["path"][idx[1]:idx[2]], ep.probes[1]["path"])
    np.testing.assert_array_equal(e["beliefs"]["particles"][0], ep.beliefs[0].particles)
    for got, want in zip(e["interactions"], ep.interactions, strict=True):
        np.testing.assert_array_equal(got["haptics"], want.haptics)
        np.testing.assert_array_equal(got["controls"], want.controls)
        np.testing.assert_allclose(got["t"], want.t)
        assert got["success"] == want.success and got["kind"] == want.kind
        assert got["events"] == want.events
    assert np.isnan(e["interactions"][0]["adjustment"]).all() and np.isnan(e["interactions"][0]["p_stable"])
    np.testing.assert_allclose(e["interactions"][1]["adjustment"], (0.01, 0, 0, 0.2))
    assert e["interactions"][0]["frames"]["before"]["rgb"].shape == (12, 16, 3)
    np.testing.assert_allclose(e["interactions"][1]["object_pose"], (0.7, 0.0, 0.75, 1.5))
    assert e["collection"] == "set2"
    with h5py.File(path) as f:
        assert f["episodes/0001/interactions/00/haptics"].compression == "gzip"
        assert f.attrs["config"] == "sim: {}\n"


def test_a_trials_decision_round_trips_as_json_and_is_absent_without_one(tmp_path: Path) -> None:
    import dataclasses

    ep = episode(np.random.default_rng(0))
    decision = {"trial": 2, "p": np.float32(0.25), "grasp": (0.7, np.float64(0.01), 0.9, 0.3),
                "belief_after": {"xy": np.array([0.71, 0.02]), "spread": 0.012}, "choice": "re-centred on the belief",
                "pose": GraspPose(0.7, 0.0, 0.9, 0.0)}
    ep.interactions[1] = dataclasses.replace(ep.interactions[1], decision=decision)
    back = list(read_episodes(write_episodes(tmp_path / "r.h5", [ep])))[0]["interactions"]
    assert "decision" not in back[0]  # nothing decided: no attribute (collected data has none)
    got = back[1]["decision"]
    assert got["trial"] == 2 and got["p"] == pytest.approx(0.25) and got["grasp"] == [0.7, 0.01, 0.9, 0.3]
    assert got["belief_after"] == {"xy": [0.71, 0.02], "spread": 0.012} and got["choice"] == "re-centred on the belief"
    assert got["pose"] == str(GraspPose(0.7, 0.0, 0.9, 0.0))  # anything else as its text


def test_a_failed_write_leaves_no_file(tmp_path: Path) -> None:
    bad = episode(np.random.default_rng(0))
    bad.interactions[0].haptics = np.zeros((5, 7))  # cannot be reshaped to 12 channels
    with pytest.raises(ValueError):
        write_episodes(tmp_path / "r.h5", [bad])
    assert list(tmp_path.iterdir()) == []


def test_schema_version_mismatch_is_a_clear_error(tmp_path: Path) -> None:
    path = write_episodes(tmp_path / "r.h5", [episode(np.random.default_rng(0))])
    with h5py.File(path, "a") as f:
        f.attrs["schema_version"] = SCHEMA_VERSION + 1
    with pytest.raises(RecordError, match=rf"r.h5: schema_version is {SCHEMA_VERSION + 1}"):
        list(read_episodes(path))


def test_missing_and_foreign_files(tmp_path: Path) -> None:
    with pytest.raises(RecordError, match="no such record file"):
        list(read_episodes(tmp_path / "none.h5"))
    (tmp_path / "junk.h5").write_bytes(b"not hdf5")
    with pytest.raises(RecordError, match="junk.h5: not a readable HDF5 file"):
        list(read_episodes(tmp_path / "junk.h5"))
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f.attrs["format"] = "something-else"
    with pytest.raises(RecordError, match="format is 'something-else'"):
        list(read_episodes(tmp_path / "other.h5"))


def test_gws_data_info_on_junk_names_the_damage_first_and_prints_no_empty_tables(tmp_path, capsys) -> None:  # noqa: ANN001
    from gws.app.data_cli import main as data_main

    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "a.h5").write_bytes(b"this is no HDF5 file at all" * 10)
    code = data_main(["info", str(junk)])
    out = capsys.readouterr().out
    assert code == 1
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert lines[0].startswith("damaged a.h5") and "no readable grasp interactions (1 damaged)" in out
    assert "nan" not in out and "success by" not in out


def test_the_truth_fields_round_trip_and_older_files_read_them_as_unknown(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    from gws.app.data_cli import main as data_main
    from gws.data.dataset import summarize

    rng = np.random.default_rng(4)
    ep = episode(rng)
    ep.interactions[0].truth_touched_before_lift = False
    ep.interactions[0].truth_peak_static_force = 41.5
    ep.interactions[1].truth_touched_before_lift = True
    ep.interactions[1].truth_peak_static_force = 0.0
    ep2 = episode(rng, "0002")
    ep2.interactions[0].truth_touched_before_lift = True
    ep2.interactions[0].truth_peak_static_force = 72.25  # ep2's re-grasp: nothing recorded (unknown)
    new = tmp_path / "new"
    new.mkdir()
    write_episodes(new / "r.h5", [ep, ep2])
    its = [it for e in read_episodes(new / "r.h5") for it in e["interactions"]]
    assert [it["truth_touched_before_lift"] for it in its[:3]] == [0.0, 1.0, 1.0]
    assert [it["truth_peak_static_force"] for it in its[:3]] == [41.5, 0.0, 72.25]
    assert np.isnan(its[3]["truth_touched_before_lift"]) and np.isnan(its[3]["truth_peak_static_force"])
    s = summarize(new)
    assert (s.touch_known, s.never_touched, s.static_force_known) == (3, 1, 3)
    assert s.peak_static_force == 72.25
    assert data_main(["info", str(new), "--json", str(tmp_path / "s.json")]) == 0
    out = capsys.readouterr().out
    assert "before the lift: 1 of 3 interactions (33.3 %); 1 not recorded" in out
    assert "on the table or walls: 72.2 N over 3 interactions; 1 not recorded" in out
    # a file written before the fields existed: the attributes removed, as gws wrote it then
    old = tmp_path / "old"
    old.mkdir()
    write_episodes(old / "r.h5", [episode(rng)])
    with h5py.File(old / "r.h5", "r+") as f:
        for g in f["episodes/0001/interactions"].values():
            del g.attrs["truth_touched_before_lift"], g.attrs["truth_peak_static_force"]
    it = next(read_episodes(old / "r.h5"))["interactions"][0]
    assert np.isnan(it["truth_touched_before_lift"]) and np.isnan(it["truth_peak_static_force"])
    s = summarize(old)
    assert s.touch_known == 0 and np.isnan(s.peak_static_force)
    assert s.as_dict()["truth"] == {"never_touched_before_lift": None, "peak_static_force": None}
    assert data_main(["info", str(old)]) == 0
    out = capsys.readouterr().out
    assert "before the lift: not recorded in this dataset" in out
    assert "table or walls: not recorded in this dataset" in out


def test_gws_data_info_counts_the_grasps_whose_fingers_stayed_open_until_the_lift(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    from gws.app.data_cli import main as data_main
    from gws.data.dataset import STALL_POSITION, summarize

    rng = np.random.default_rng(5)
    ep = episode(rng)
    stalled, closed = ep.interactions
    for it in ep.interactions:
        it.events = {"approach": 0.0, "close": 0.3, "lift": 2.8}
    # the first: every finger below the threshold until the lift, closing only after it (a floor stall)
    stalled.controls[:, 1:] = np.where(stalled.t[:, None] <= 2.8, STALL_POSITION - 0.5, 200.0)
    # the second: finger C alone reaches the threshold before the lift (not a stall)
    closed.controls[:, 1:3] = STALL_POSITION - 1
    closed.controls[:, 3] = np.where(closed.t <= 2.8, STALL_POSITION, 0.0)
    write_episodes(tmp_path / "r.h5", [ep])
    s = summarize(tmp_path)
    assert s.stalled_open == 1 and s.as_dict()["stalled_open"] == 1
    assert data_main(["info", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert f"below {STALL_POSITION}/255 until the lift (stalled open, as on the box floor): 1 of 2" in out
