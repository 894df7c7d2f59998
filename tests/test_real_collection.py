"""gws-collect on the devices, end to end through the device emulators (the real drivers: the Robotiq 3F over
Modbus TCP, the OptoForce DAQs on ptys) with the simulator as the physical world and a scripted operator
(app/emulated_collection.py): a collection of 2 objects x 2 episodes x 2 grasps completes, reads back with
the dataset loader and gws-data info, its lift-test labels agree with the simulator's truth, it resumes after
a kill to the plan's episodes in the plan's order, a folder of another plan or robot is refused in one line,
and a stopped gripper emulator ends in the tree's safe stop with what was collected kept. The real path's
modules import nothing of the simulator."""

from __future__ import annotations

import ast
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from gws.app.collect import main as collect_main
from gws.app.config import load_config
from gws.app.data_cli import main as data_main
from gws.app.operator import ObjectToPlace, OperatorQuit, ScriptedOperator, TerminalOperator
from gws.app.real_collection import PutAway, RealCollector, opened, read_objects
from gws.data.dataset import HapticDataset
from gws.data.records import read_episodes
from gws.hal.robot import deciding_now
from gws.hal.types import GraspPose, GripperMode
from gws.skills.interaction import GraspRecord
from gws.skills.lift_check import LiftCheck

ROOT = Path(__file__).resolve().parent.parent
SMALL = """
collect:
  set1: {only: [lego-brick, jenga-block], grasps: [2, 2], regrasps: [1, 1]}
  set2: {grasps: [0, 0]}
  shard_episodes: 2
"""
EPISODES = ["set1-000-lego-brick-000-000", "set1-000-lego-brick-000-001",
            "set1-001-jenga-block-000-000", "set1-001-jenga-block-000-001"]


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cfg") / "small.yaml"
    path.write_text(SMALL)
    return path


def config_files(small: Path) -> list[Path]:
    return [ROOT / "config.emulated.yaml", small]


def emulated(small: Path, out: Path, **operator: object):  # noqa: ANN201
    from gws.app.emulated_collection import EmulatedWorld

    cfg = load_config(config_files(small))
    world = EmulatedWorld(cfg, 0)
    op = world.operator(**operator)
    lines: list[str] = []
    collector = RealCollector(cfg, world.session, op, out, 0, say=lines.append, on_event=world.on_event)
    return world, op, collector, lines


@pytest.fixture(scope="module")
def collected(small: Path, tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN201
    """An uninterrupted emulated collection, with the object's position at every safe point (the labeller's)."""
    out = tmp_path_factory.mktemp("real") / "ds"
    positions: list[np.ndarray] = []
    world, op, collector, lines = emulated(small, out, pauses=[2])
    op.at_safe_point = lambda n: positions.append(np.asarray(world.sim.world.object_pose()[0][:2]))
    with opened(world.session):
        result = collector.run()
        positions.append(np.asarray(world.sim.world.object_pose()[0][:2]))
    return out, result, world, op, positions, lines


@pytest.mark.slow
def test_a_collection_of_two_objects_completes_and_reads_back(collected, capsys) -> None:  # noqa: ANN001
    out, result, world, op, _, lines = collected
    assert result.done and not result.fault, result
    assert (result.episodes, result.interactions) == (4, 8)
    assert lines[0].startswith(f"gws-collect: {out}: 8 interactions in the plan, 0 already collected, 8 to go")
    # each object asked for once, in the plan's order, one line naming it; the pause at the 2nd safe point
    assert op.placed == ["lego-brick", "jenga-block"]
    assert op.paused == [2] and result.paused == 1
    episodes = [ep for path in sorted(out.glob("*.h5")) for ep in read_episodes(path)]
    assert [ep["id"] for ep in episodes] == EPISODES
    assert [ep["object_material"] for ep in episodes] == ["hard_plastic"] * 2 + ["wood"] * 2
    for ep in episodes:
        kinds = [it["kind"] for it in ep["interactions"]]
        assert kinds == ["initial", "regrasp"]
        first, second = ep["interactions"]
        assert set(first["frames"]) == {"scene", "before", "during", "after"}
        assert set(second["frames"]) == {"before", "during", "after"}
        assert first["frames"]["during"]["rgb"].shape == (60, 80, 3)  # 160 x 120 / frame_scale 2
        assert np.isfinite(first["frames"]["during"]["depth"]).any()
        # the adjustment as executed: the re-grasp's pose is the previous pose plus it
        np.testing.assert_allclose(np.asarray(second["pose"][:3]) - np.asarray(first["pose"][:3]),
                                   second["adjustment"][:3], atol=1e-9)
        assert np.isnan(first["adjustment"]).all()
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["robot"].startswith("arm sim_wrist; gripper sim_robotiq (tcp); sensors sim_optoforce")
    data = HapticDataset(out)
    assert len(data) == 8
    np.testing.assert_array_equal(data.previous, [-1, 0, -1, 2, -1, 4, -1, 6])
    np.testing.assert_array_equal(data.success, result.labels)
    capsys.readouterr()
    assert data_main(["info", str(out)]) == 0
    assert "4 episodes, 8 interactions of 2 objects" in capsys.readouterr().out


@pytest.mark.slow
def test_labels_agree_with_the_simulators_truth_as_the_lift_test_does(collected) -> None:  # noqa: ANN001
    """The labels are the observable lift test's; on these 8 grasps they agree with the simulator's truth on
    8 (the lift test's own rate on the training collection: 95 %). A judge that ignored the grasp (always held,
    never held) would agree on 3 or 5 of these."""
    _, result, world, _, _, _ = collected
    assert len(world.truth) == len(result.labels) == 8
    agree = sum(a == b for a, b in zip(result.labels, world.truth, strict=True))
    assert agree >= 7, (result.labels, world.truth)
    assert 0 < sum(result.labels) < 8


@pytest.mark.slow
def test_a_held_object_is_put_away_at_a_random_pose(collected) -> None:  # noqa: ANN001
    """Between the safe points an episode whose last grasp held moved the object (carried and put down
    elsewhere); one whose last grasp did not hold left it about where the grasp let it fall."""
    out, result, _, _, positions, _ = collected
    episodes = [ep for path in sorted(out.glob("*.h5")) for ep in read_episodes(path)]
    moved = [float(np.linalg.norm(b - a)) for a, b in zip(positions[:-1], positions[1:], strict=True)]
    for ep, d in zip(episodes, moved, strict=True):
        if ep["object_name"] == "lego-brick" and ep["id"].endswith("-001"):
            continue  # the next object is placed by the operator before the next safe point
        if ep["interactions"][-1]["success"]:
            assert d > 0.02, (ep["id"], d)


@pytest.mark.slow
def test_it_resumes_after_a_kill_to_the_uninterrupted_plan(collected, small: Path, tmp_path: Path) -> None:  # noqa: ANN001
    uninterrupted = [(ep["id"], [it["kind"] for it in ep["interactions"]])
                     for path in sorted(collected[0].glob("*.h5")) for ep in read_episodes(path)]
    out = tmp_path / "ds"
    cmd = [sys.executable, "-m", "gws.app.collect", "--emulated", "--out", str(out)]
    for f in config_files(small):
        cmd += ["--config", str(f)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    deadline = time.monotonic() + 120
    while not list(out.glob("set1-000-*.h5")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    kept = [ep["id"] for path in sorted(out.glob("*.h5")) for ep in read_episodes(path)]
    assert 1 <= len(kept) < 4, kept  # killed mid-run, the first episode's shard kept
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stdout + again.stderr
    assert f"{2 * len(kept)} already collected, {8 - 2 * len(kept)} to go" in again.stdout
    resumed = [(ep["id"], [it["kind"] for it in ep["interactions"]])
               for path in sorted(out.glob("*.h5")) for ep in read_episodes(path)]
    assert resumed == uninterrupted
    assert not list(out.glob(".*.part"))


@pytest.mark.slow
def test_ctrl_c_is_the_safe_stop_with_exit_130(small: Path, tmp_path: Path) -> None:
    out = tmp_path / "ds"
    cmd = [sys.executable, "-m", "gws.app.collect", "--emulated", "--out", str(out),
           *sum((["--config", str(f)] for f in config_files(small)), [])]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list(out.glob("set1-000-*.h5")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(0.5)  # inside the next episode's tree
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "interrupted" in lines[0], err
    assert [ep["id"] for path in sorted(out.glob("*.h5")) for ep in read_episodes(path)][:1] == EPISODES[:1]


@pytest.mark.slow
def test_a_folder_of_another_plan_or_robot_is_refused_in_one_line(collected, small: Path, tmp_path: Path,  # noqa: ANN001
                                                                   capsys) -> None:
    out = tmp_path / "ds"
    shutil.copytree(collected[0], out)
    before = sorted((p.name, p.stat().st_mtime_ns) for p in out.iterdir())
    args = ["--emulated", "--out", str(out), *sum((["--config", str(f)] for f in config_files(small)), [])]
    capsys.readouterr()
    assert collect_main([*args, "--seed", "1"]) == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "holds a dataset of another plan" in err, err
    manifest = json.loads((out / "manifest.json").read_text())
    manifest["robot"] = "arm fetch_rosbridge (fetch1, 9090); gripper robotiq_tcp (192.168.1.11, 502)"
    (out / "manifest.json").write_text(json.dumps(manifest))
    assert collect_main(args) == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "collected on another robot (arm fetch_rosbridge" in err, err
    assert sorted((p.name, p.stat().st_mtime_ns) for p in out.iterdir() if p.name != "manifest.json") == \
        [b for b in before if b[0] != "manifest.json"]


@pytest.mark.slow
def test_a_stopped_gripper_emulator_is_the_safe_stop_with_the_collection_kept(small: Path, tmp_path: Path) -> None:
    out = tmp_path / "ds"
    world, op, collector, _ = emulated(small, out)
    op.at_safe_point = lambda n: world.gripper_emulation.server.stop() if n == 2 else None
    with opened(world.session):
        result = collector.run()
        arm_moving = world.sim.robot.arm.is_moving()
    assert result.fault.startswith("InitialGrasp: gripper:"), result.fault
    assert not arm_moving
    assert (result.episodes, result.interactions) == (1, 2)
    episodes = [ep["id"] for path in sorted(out.glob("*.h5")) for ep in read_episodes(path)]
    assert episodes == EPISODES[:1]


@pytest.mark.slow
def test_the_cli_reports_a_safe_stop_in_one_line_with_exit_1(small: Path, tmp_path: Path, monkeypatch,  # noqa: ANN001
                                                               capsys) -> None:
    from gws.app import emulated_collection

    real = emulated_collection.EmulatedWorld.operator

    def stopping(self, **kwargs):  # noqa: ANN001, ANN202
        return real(self, at_safe_point=lambda n: self.gripper_emulation.server.stop(), **kwargs)

    monkeypatch.setattr(emulated_collection.EmulatedWorld, "operator", stopping)
    code = collect_main(["--emulated", "--out", str(tmp_path / "ds"),
                         *sum((["--config", str(f)] for f in config_files(small)), [])])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1
    assert len(err) == 1 and err[0].startswith("gws-collect: safe stop: InitialGrasp: gripper:"), err


# --- fast: the operator, the object file, PutAway's decision, the imports ---------------------------------------
@pytest.mark.parametrize("keys", ["\n", "x\n"])
def test_the_terminal_operator_places_on_enter(keys: str) -> None:
    said: list[str] = []
    obj = ObjectToPlace("mug", "ceramic", 2, 7)
    with TerminalOperator(io.StringIO(keys + "p" + "r"), say=said.append) as op:
        op.place(obj)
        assert said == ["put mug (ceramic; object 3 of 7) in the box, alone, then press Enter (p pauses, q stops)"]
        for _ in range(100):  # the reader thread takes the keys as they come
            if op.keys.qsize() >= 1:
                break
            time.sleep(0.01)
        assert op.pause_requested() is True
        op.wait_resume()  # the 'r'
        with pytest.raises(OperatorQuit, match="input ended"):
            op.pause_requested()


def test_the_terminal_operator_pauses_only_on_p() -> None:
    r, w = os.pipe()  # a terminal that stays open
    os.write(w, b"\nxy")
    with os.fdopen(r) as stream, TerminalOperator(stream, say=lambda line: None) as op:
        op.place(ObjectToPlace("mug", "ceramic", 0, 1))
        time.sleep(0.05)
        assert op.pause_requested() is False
        os.write(w, b"p")
        time.sleep(0.05)
        assert op.pause_requested() is True
        os.close(w)


def test_the_terminal_operator_stops_on_q() -> None:
    with TerminalOperator(io.StringIO("q"), say=lambda line: None) as op, pytest.raises(OperatorQuit):
        op.place(ObjectToPlace("mug", "ceramic", 0, 1))


@pytest.mark.slow
def test_an_operator_quit_ends_the_collection_before_the_robot_moves_on(small: Path, tmp_path: Path) -> None:
    world, op, collector, _ = emulated(small, tmp_path / "ds", quit_at=1)
    with opened(world.session):
        result = collector.run()
    assert result.stopped and not result.fault and result.episodes == 0


def test_a_bad_object_file_is_one_line_naming_entry_and_key(tmp_path: Path) -> None:
    from gws.data.plan import CollectError

    path = tmp_path / "objects.yaml"
    path.write_text("objects:\n  - {name: mug, material: ceramic}\n  - {name: cup, material: porcelain}\n")
    with pytest.raises(CollectError, match=r"objects\[1\]\.material = 'porcelain' \(cup\): expected one of metal"):
        read_objects(str(path))
    path.write_text("objects:\n  - {name: mug, material: ceramic}\n  - {name: mug, material: glass}\n")
    with pytest.raises(CollectError, match=r"objects\[1\]\.name = 'mug': named twice"):
        read_objects(str(path))
    assert [o.name for o in read_objects("validation")][:1] and read_objects("train.yaml")[0].material


def _record(positions: tuple[float, float, float], lifted: bool = True) -> GraspRecord:
    n = 40
    t = np.arange(n) / 100.0
    haptics = np.zeros((n, 12), np.float32)
    controls = np.tile(np.array([1.0, *positions], np.float32), (n, 1))
    events = {"approach": 0.0, "close": 0.05, "during": 0.1, "lift": 0.1}
    if lifted:
        events.update(hold=0.15, end=0.39)
    return GraspRecord(GraspPose(0.7, 0.0, 0.8, 0.0), GripperMode.BASIC, t, haptics, controls, events, True)


def test_put_away_decides_from_the_observed_record_inside_the_boundary() -> None:
    """Held (one finger stopped short) or not (all closed on nothing) by the lift test on the record,
    inside ``deciding``; the label (``success``, True in both records) is never what decides."""
    seen: list[str | None] = []

    class Spy(LiftCheck):
        def held_in_record(self, record: GraspRecord) -> bool:
            seen.append(deciding_now())
            assert record.success is None  # the observed record: no label
            return super().held_in_record(record)

    node = PutAway(None, lambda p: p, (0.7, 0.0), (0.3, 0.3), "place", Spy())  # type: ignore[arg-type]
    assert node.held(_record((120.0, 255.0, 255.0)).observed()) is True
    assert node.held(_record((255.0, 255.0, 255.0)).observed()) is False
    assert node.held(_record((120.0, 120.0, 120.0), lifted=False).observed()) is False
    node.rng = np.random.default_rng(0)
    draws = np.array([[p.x, p.y, p.theta] for p in (node.draw(GraspPose(0.7, 0.0, 0.8, 0.5)) for _ in range(200))])
    assert (np.abs(draws[:, 0] - 0.7) <= 0.15).all() and (np.abs(draws[:, 1]) <= 0.15).all()
    assert draws[:, 0].std() > 0.05 and (np.abs(draws[:, 2] - 0.5) <= np.pi / 2 + 1e-9).all()


REAL_PATH = ("app/real_collection.py", "app/operator.py", "app/collect.py")
FORBIDDEN = ("pybullet", "gws.sim_backend", "gws.app.collection", "gws.app.episodes", "gws.app.emulated_collection")


@pytest.mark.parametrize("module", REAL_PATH)
def test_the_real_paths_modules_import_nothing_of_the_simulator(module: str) -> None:
    """Module-level imports (as tests/test_layers.py's NO_SIMULATOR check): the simulator, and the simulated
    collection and episode runner that build it, are imported on the simulated paths only (inside functions)."""
    tree = ast.parse((ROOT / module).read_text())
    top = [n for n in tree.body if isinstance(n, ast.Import | ast.ImportFrom)]
    names = [a.name for n in top if isinstance(n, ast.Import) for a in n.names]
    names += [n.module or "" for n in top if isinstance(n, ast.ImportFrom)]
    bad = [n for n in names if n.startswith(FORBIDDEN)]
    assert not bad, f"{module} imports {bad}"


SCHEMA_ONLY = {"gws.sim_backend", "gws.sim_backend.options"}
"""What loading a configuration may load of the simulator: the simulated device types' option classes."""


@pytest.mark.parametrize("module", ["gws.app.real_collection", "gws.app.operator", "gws.app.collect", "gws.app.check",
                                    "gws.app.run"])
def test_the_real_path_loads_nothing_of_the_simulator_nor_pybullet(module: str) -> None:
    """At run time, on the robot's config: the real path (the collection, gws-check, gws-run) and the config
    schema load no pybullet and nothing of
    gws.sim_backend but the option classes (the schema knows the simulated types too); none of the simulated
    collection. pybullet comes in only with a Fetch, whose motion planner checks collisions with it."""
    simulated = ["gws.app.collection", "gws.app.emulated_collection"]
    simulated += [] if module == "gws.app.run" else ["gws.app.episodes"]  # gws-run's episodes run on the robot too
    code = textwrap.dedent(f"""
        import sys
        import {module}
        import gws.app.data_cli
        from gws.app.config import load_config
        load_config([{str(ROOT / "config.robot.yaml")!r}])
        loaded = {{m for m in sys.modules if m.startswith(("pybullet", "gws.sim_backend"))}}
        extra = sorted(loaded - {SCHEMA_ONLY!r})
        assert not extra, extra
        assert "gws.sim_backend.options" in loaded
        for m in {simulated!r}:
            assert m not in sys.modules, m
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr


def test_the_simulated_device_options_are_the_backends_own() -> None:
    """The backends configure themselves with the classes the schema checks (one class each, not copies)."""
    from gws.app.config import SHIPPED_DEVICE_TYPES
    from gws.sim_backend import camera, fetch_arm, gripper, tactile, wrist

    sim = sorted((section, name) for section, types in SHIPPED_DEVICE_TYPES.items() for name, cls in types.items()
                 if cls.__module__ == "gws.sim_backend.options")
    assert sim == [("arm", "sim_fetch"), ("arm", "sim_wrist"), ("camera", "sim"), ("gripper", "sim"),
                   ("gripper", "sim_robotiq"), ("sensors", "sim"), ("sensors", "sim_optoforce")]
    assert gripper.SimGripperConfig is SHIPPED_DEVICE_TYPES["gripper"]["sim"]
    assert tactile.SimSensorsConfig is SHIPPED_DEVICE_TYPES["sensors"]["sim"]
    assert camera.SimCameraConfig is SHIPPED_DEVICE_TYPES["camera"]["sim"]
    assert wrist.SimWristArmConfig is SHIPPED_DEVICE_TYPES["arm"]["sim_wrist"]
    assert fetch_arm.SimFetchArmConfig is SHIPPED_DEVICE_TYPES["arm"]["sim_fetch"]


def test_scripted_operator_counts_safe_points() -> None:
    calls: list[int] = []
    op = ScriptedOperator(lambda obj: None, pauses=[2], at_safe_point=calls.append)
    assert [op.pause_requested() for _ in range(3)] == [False, True, False]
    assert calls == [1, 2, 3]


class _Camera:
    """A camera stand-in whose frame has no valid depth (the lenses covered)."""

    name = "camera"

    def __init__(self) -> None:
        self.captures = 0

    def connect(self) -> None: ...
    def activate(self) -> None: ...
    def disconnect(self) -> None: ...

    def capture(self):  # noqa: ANN201
        from gws.hal.types import CameraFrame

        self.captures += 1
        return CameraFrame(rgb=np.zeros((4, 4, 3), np.uint8), depth=np.full((4, 4), np.nan, np.float32),
                           intrinsics=np.eye(3), camera_to_world=np.eye(4), t=0.0)


def test_a_camera_without_depth_is_one_line_before_anything_moves(small: Path, tmp_path: Path) -> None:
    from gws.app.wiring import Session
    from gws.data.plan import CollectError
    from gws.hal.fake import fake_robot

    robot = fake_robot()
    robot.camera = _Camera()
    cfg = load_config([ROOT / "config.emulated.yaml", small])
    collector = RealCollector(cfg, Session(robot), ScriptedOperator(), tmp_path / "ds", 0, say=lambda line: None)
    with pytest.raises(CollectError, match=r"^camera: the frame holds no valid depth") as e:
        collector.run()
    assert "\n" not in str(e.value)
    assert robot.camera.captures == 1
    assert not robot.gripper.is_active and not robot.arm.is_active  # nothing activated: nothing moved


@pytest.mark.slow
def test_the_bench_splits_an_interactions_time(bench_script, tmp_path: Path) -> None:  # noqa: ANN001
    """bench/bench_real_collect.py on one episode: the devices' share and gws's own add up to less than the
    wall time, the drivers' part lies inside gws's own, the robot time is the grasp's, and py_trees is restored."""
    tick = __import__("py_trees").trees.BehaviourTree.tick
    bench = bench_script("bench_real_collect")
    r = bench.measure(["lego-brick"], 1, 0, tmp_path)
    assert r["interactions"] == 2 and not r["fault"]
    assert 0 < r["devices_s"] < r["wall_s"] and 0 < r["drivers_s"] < r["own_s"] < r["wall_s"] - r["devices_s"] + 1e-9
    assert 4.0 < r["robot_s"] / 2 < 12.0  # approach, close 2.5 s, lift 1 s, hold, put down, put away
    assert r["localization_s"] == 0.0
    assert __import__("py_trees").trees.BehaviourTree.tick is tick
