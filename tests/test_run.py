"""gws-run end to end on the simulated robot (short settings), its safe stop on Ctrl-C, its outputs."""

from __future__ import annotations

import json
import os
import signal
import threading
from pathlib import Path

import numpy as np
import pytest

from gws.app.run import main
from gws.data.records import read_episodes


@pytest.fixture
def short(box_set: Path, short_run: Path) -> tuple[Path, Path]:
    return box_set, short_run


def run(tmp_path: Path, objects: Path, cfg: Path, *extra: str) -> tuple[int, dict]:
    report = tmp_path / "r.json"
    code = main(["--sim", "--plain", "--config", str(cfg), "--objects", str(objects), "--seed", "2",
                 "--record-dir", str(tmp_path / "runs"), "--report", str(report), *extra])
    return code, json.loads(report.read_text())


def test_episodes_run_end_to_end_find_and_lift_an_easy_object_and_are_recorded(tmp_path: Path, short,
                                                                                capsys) -> None:
    """Three episodes of the touch pipeline on the 5 x 6 x 8 cm box at random poses: found within 5 cm and
    lifted in at least one (here: 0.5-1.6 cm, one of three: the short settings allow 2 grasps, and two random
    initial grasps of seed 2 are wide ones that the learned loop judges unstable and does not rescue in one
    step; a pipeline that mislocates or never grasps fails it)."""
    objects, cfg = short
    code, report = run(tmp_path, objects, cfg, "--plots", str(tmp_path / "plots"), "--episodes", "3")
    out = capsys.readouterr().out
    assert code == 0, out
    assert report["totals"]["episodes"] == 3
    for e in report["episodes"]:
        assert e["object"] == "box" and 1 <= e["trials"] <= 2 and e["outcome"] in ("success", "failure")
        assert e["localization_error_m"] is not None and e["localization_error_m"] < 0.05, e
    assert sum(e["success"] for e in report["episodes"]) >= 1, report["episodes"]
    # the 5 x 6 x 8 cm, 0.2 kg box is round: its class's figures are the three episodes'
    assert {e["shape_class"] for e in report["episodes"]} == {"round"}
    by_class = report["totals"]["localization_by_class"]
    errs = [e["localization_error_m"] for e in report["episodes"]]
    assert set(by_class) == {"round"} and by_class["round"]["episodes"] == 3
    assert by_class["round"]["mean_m"] == pytest.approx(sum(errs) / 3)
    assert "localization, round: mean" in out
    ep = report["episodes"][0]
    assert "Scan: INVALID -> RUNNING" in out and "Episode: RUNNING -> SUCCESS" in out
    assert "success rate" in out
    record = list(read_episodes(Path(report["run_dir"]) / "episodes.h5"))[0]
    assert record["n_trials"] == ep["trials"] and record["outcome"] == ep["outcome"]
    scans = record["probes"]["start"].shape[0]
    assert 1 <= scans <= 4 and record["beliefs"]["particles"].shape == (scans, 1000, 2)
    touched = ~np.isnan(record["probes"]["contact"][:, 0])
    fingers = record["probes"]["finger"]
    assert touched.any() and all(f in (b"A", b"B", b"C") for f in fingers[touched])  # who felt each contact
    assert all(f == b"" for f in fingers[~touched])
    first, last = record["interactions"][0], record["interactions"][-1]
    assert first["kind"] == "initial" and first["haptics"].shape[1] == 12
    # each trial's decision, from the loop's trace: the grasp it took and what the stability estimate said
    assert first["decision"]["trial"] == 1 and first["decision"]["grasp"] == pytest.approx(list(first["pose"]))
    assert first["decision"]["p"] == pytest.approx(first["p_stable"])
    assert last["haptics"].shape[0] > 300 and "end" in last["events"]  # the last grasp is lifted
    for it in record["interactions"][:-1]:  # earlier ones were let go before the lift, with no label
        assert it["lifted"] is False or it["lifted"] == 0
        assert 100 < it["haptics"].shape[0] < 250 and "end" not in it["events"]
    assert (Path(report["run_dir"]) / "run.log").read_text().count("episode 0") == 1
    assert (tmp_path / "plots" / "episode_0000_belief.png").stat().st_size > 1000


@pytest.mark.parametrize(("sig", "code_expected", "reason"), [
    (signal.SIGINT, 130, "interrupted (Ctrl-C)"),
    (signal.SIGTERM, 143, "terminated (SIGTERM)"),
])
def test_a_signal_mid_episode_ends_in_the_safe_stop_and_keeps_the_log(tmp_path: Path, short, capsys, monkeypatch,
                                                                       sig: int, code_expected: int,
                                                                       reason: str) -> None:
    import gws.app.episodes as episodes_module

    objects, cfg = short
    real_episode = episodes_module.run_episode
    timers: list[threading.Timer] = []

    def episode_then_signal(*args, **kwargs):  # noqa: ANN002, ANN003
        if not timers:  # 0.5 s into the first episode (an episode takes seconds of wall time)
            timers.append(threading.Timer(0.5, lambda: os.kill(os.getpid(), sig)))
            timers[0].start()
        return real_episode(*args, **kwargs)

    monkeypatch.setattr(episodes_module, "run_episode", episode_then_signal)
    before = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
    try:
        code, report = run(tmp_path, objects, cfg, "--episodes", "20")
    finally:
        for t in timers:
            t.cancel()
    err = capsys.readouterr().err
    assert code == code_expected
    assert report["reason"] == reason
    assert len(report["episodes"]) == 1 and report["episodes"][0]["outcome"] == "safe_stop"
    assert f"gws-run: safe stop: {reason}" in " ".join(err.split())
    log = (Path(report["run_dir"]) / "run.log").read_text()
    assert f"stopped: {reason}" in log
    records = list(read_episodes(Path(report["run_dir"]) / "episodes.h5"))
    assert records[-1]["outcome"] == "safe_stop" and records[-1]["fault"] == reason
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before  # handlers restored


def test_render_tree_prints_the_structure_without_running(capsys) -> None:
    assert main(["--sim", "--render-tree"]) == 0
    out = capsys.readouterr().out
    for name in ("Episode", "No fault?", "Pipeline", "Scan", "Localize", "InitialGrasp", "Re-grasp loop",
                 "Fresh grasp?", "Adjust", "Encode", "Stability?", "LiftAndVerify", "SafeStop", "Up to 4 trials"):
        assert name in out, name


def test_a_bad_config_is_one_line_and_exit_2(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("policy:\n  max_trials: 0\n")
    assert main(["--sim", "--config", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert "policy.max_trials = 0" in err and str(bad) in " ".join(err.split())


def test_without_sim_the_simulated_devices_are_refused(capsys) -> None:
    assert main(["--episodes", "1", "--record-dir", "/tmp/gws-test-runs"]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert "needs real device types" in err and "--sim" in err


def test_dry_needs_an_arm_that_can_run_dry(capsys) -> None:
    assert main(["--sim", "--dry", "--render-tree"]) == 2
    assert "arm.type=sim_wrist cannot" in " ".join(capsys.readouterr().err.split())


def test_the_robot_config_names_only_real_devices_and_no_camera() -> None:
    from gws.app.config import DEFAULT_CONFIG, load_config
    from gws.hal.builders import BuildContext, WallClock, build_nothing, builder_of, is_simulated

    cfg = load_config(DEFAULT_CONFIG.parent / "config.robot.yaml")
    assert [cfg.arm.type, cfg.gripper.type, cfg.sensors.type, cfg.camera.type] == [
        "fetch_rosbridge", "robotiq_tcp", "optoforce", "none"]
    assert not any(is_simulated(getattr(cfg, k).type) for k in ("arm", "gripper", "sensors", "camera"))
    assert builder_of(cfg.camera) is build_nothing
    assert build_nothing(cfg.camera, BuildContext(cfg, WallClock(), np.random.default_rng(0))) is None


@pytest.mark.parametrize(("policy", "fragment"), [
    ("policy: {stability: {type: learned, checkpoint: /nowhere/stability}}\n", "/nowhere/stability"),
    ("policy: {encoder: none}\n", "policy.encoder"),  # the learned stability and policy need the features
])
def test_a_missing_or_mismatched_checkpoint_stops_before_the_robot_moves(tmp_path: Path, short, capsys,
                                                                         policy: str, fragment: str) -> None:
    objects, _ = short
    bad = tmp_path / "bad.yaml"
    bad.write_text(policy)
    code = main(["--sim", "--plain", "--config", str(bad), "--objects", str(objects),
                 "--record-dir", str(tmp_path / "runs")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and fragment in err and len(err.splitlines()) == 1
    assert not (tmp_path / "runs").exists()  # no run started: no robot, no record


def test_no_record_writes_nothing_and_bad_objects_or_record_dirs_stop_first(tmp_path: Path, short,
                                                                             capsys) -> None:
    objects, cfg = short
    runs = tmp_path / "runs"
    report = tmp_path / "r.json"
    code = main(["--sim", "--plain", "--config", str(cfg), "--objects", str(objects), "--seed", "2",
                 "--record-dir", str(runs), "--report", str(report), "--no-record"])
    out = capsys.readouterr().out
    assert code == 0 and not runs.exists() and "run record" not in out
    assert json.loads(report.read_text())["run_dir"] is None
    # an unknown object set: one line, exit 2, nothing left behind
    assert main(["--sim", "--plain", "--objects", "nope", "--record-dir", str(runs)]) == 2
    err = capsys.readouterr().err.strip()
    assert "nope" in err and len(err.splitlines()) == 1 and not runs.exists()
    # a record_dir that cannot be made (a file stands in its way): one line naming it, exit 2
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["--sim", "--plain", "--config", str(cfg), "--objects", str(objects),
                 "--record-dir", str(blocker / "runs")]) == 2
    err = capsys.readouterr().err.strip()
    assert f"run.record_dir {blocker / 'runs'}" in err and len(err.splitlines()) == 1


def test_a_quiet_episode_is_the_same_episode_and_prints_nothing(box_set, short_run, capsys) -> None:  # noqa: ANN001
    """gws-eval's workers run episodes with ``quiet=True``: no tree view, no status log, the same outcome."""
    import io

    from gws.app.config import load_config
    from gws.app.episodes import Interrupt, run_episode
    from gws.app.wiring import SimSession, episode_rng

    cfg = load_config([str(short_run)])
    outcomes = []
    for quiet in (False, True):
        session = SimSession(cfg, gui=False, seed=2, objects=str(box_set))
        session.start()
        log = io.StringIO()
        try:
            summary, entry = run_episode(session, cfg, 0, episode_rng(2, 0), False, Interrupt(), stream=log,
                                         quiet=quiet)
        finally:
            session.close()
        outcomes.append((summary.success, summary.trials, summary.localization_error_m,
                         [tuple(it.pose) for it in entry.interactions]))
        assert ("Scan: INVALID -> RUNNING" in log.getvalue()) is not quiet
    assert outcomes[0] == outcomes[1]
    assert "->" not in capsys.readouterr().out
