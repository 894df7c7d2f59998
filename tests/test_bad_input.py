"""Bad input through the user-facing commands, table-driven (issue 14, deliverable 2).

Every case builds its input in a fresh folder, calls the command's ``main(argv)`` in-process and checks
what a user sees: the documented bad-input exit code, exactly one error line on stderr that names the file
and the key, field or value at fault, no traceback anywhere, and nothing half-written (the folder, the
command's output paths included, is byte for byte what it was before). :data:`N_CASES` is the count the
README cites."""

from __future__ import annotations

import hashlib
import importlib
import pickle
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
import pytest

from gws.data.records import EpisodeEntry, InteractionEntry, write_episodes

COMMANDS = {
    "gws-run": "gws.app.run:main",
    "gws-sim": "gws.app.sim_cli:main",
    "gws-collect": "gws.app.collect:main",
    "gws-data": "gws.app.data_cli:main",
    "gws-train": "gws.app.train:main",
    "gws-eval": "gws.app.eval:main",
}
"""The console scripts of pyproject.toml's [project.scripts] that read files (gws-check is another's)."""

MARKER = "PWNED"
"""The file a pickle payload would create in the case's folder if anything unpickled it."""


# --- inputs ----------------------------------------------------------------------------------------------------
def _write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _interaction(j: int) -> InteractionEntry:
    rng = np.random.default_rng(j)
    n = 200
    return InteractionEntry(kind="initial" if j == 0 else "regrasp", pose=(0.7, 0.0, 0.8, 0.3), mode="pinch",
                            mode_index=0, t=np.arange(n) / 100.0,
                            haptics=rng.normal(size=(n, 12)).astype(np.float32),
                            controls=rng.uniform(0, 255, size=(n, 4)).astype(np.float32), success=bool(j),
                            events={"approach": 0.0, "close": 0.3, "lift": 1.6, "hold": 1.9},
                            adjustment=None if j == 0 else (0.01, 0.0, 0.0, 0.2), rate_hz=100.0)


def good_record(path: Path) -> Path:
    """A valid one-episode record file (two interactions) at ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    ep = EpisodeEntry(id="set1-000-box-000", seed=1, outcome="collected", success=True,
                      interactions=[_interaction(0), _interaction(1)], object_name="box", object_material="wood",
                      collection="set1")
    return write_episodes(path, [ep])


def truncated_record(tmp: Path) -> Path:
    f = good_record(tmp / "data" / "shard-000.h5")
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    return f.parent


def wrong_schema_record(tmp: Path) -> Path:
    f = good_record(tmp / "data" / "shard-000.h5")
    with h5py.File(f, "a") as h:
        h.attrs["schema_version"] = 99
    return f.parent


def record_missing(what: str) -> Callable[[Path], Path]:
    """A record whose first interaction lacks the dataset (``haptics``) or attribute (``@events``) ``what``."""

    def make(tmp: Path) -> Path:
        f = good_record(tmp / "data" / "shard-000.h5")
        with h5py.File(f, "a") as h:
            ig = h["episodes/set1-000-box-000/interactions/00"]
            if what.startswith("@"):
                del ig.attrs[what[1:]]
            else:
                del ig[what]
        return f.parent

    return make


def junk_folder(tmp: Path) -> Path:
    d = tmp / "data"
    _write(d / "shard-000.h5", "this is no HDF5 file at all\n" * 10)
    (d / "notes.bin").write_bytes(bytes(range(256)))
    return d


def empty_folder(tmp: Path) -> Path:
    d = tmp / "data"
    d.mkdir()
    return d


class _Payload:
    """Unpickled, this creates the file :attr:`path`: the code a pickle can run."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self) -> tuple:
        return (open, (self.path, "w"))


def pickle_payload(path: Path, marker: Path, *, torch_style: bool = True) -> Path:
    """A file at ``path`` whose unpickling creates ``marker``: ``torch.save``'s zip (torch-style) or a plain
    pickle."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if torch_style:
        import torch

        torch.save({"encoder.weight": _Payload(marker)}, path)
    else:
        path.write_bytes(pickle.dumps({"encoder.weight": _Payload(marker)}, protocol=2))
    return path


def shipped_features_copy(tmp: Path, change: Callable[[dict], None] | None = None) -> Path:
    """The shipped features checkpoint, saved again under ``tmp/ckpt`` with ``change`` applied to its tensors."""
    from gws.models.checkpoint import SHIPPED, load_checkpoint, save_checkpoint

    state, meta = load_checkpoint(SHIPPED / "features")
    if change is not None:
        change(state)
    return save_checkpoint(tmp / "ckpt", state, meta)


def _wrong_shape(state: dict) -> None:
    name = next(k for k, v in state.items() if v.ndim == 2)
    state[name] = state[name][:, :-1].clone()


def ckpt_wrong_shapes(tmp: Path) -> Path:
    return shipped_features_copy(tmp, _wrong_shape)


def ckpt_missing_tensor(tmp: Path) -> Path:
    return shipped_features_copy(tmp, lambda s: s.pop(sorted(s)[-1]))


def ckpt_corrupted(tmp: Path) -> Path:
    d = shipped_features_copy(tmp)
    w = d / "weights.safetensors"
    data = bytearray(w.read_bytes())
    w.write_bytes(bytes(data[: len(data) // 3]))  # a copy cut short
    return d


def ckpt_garbage_meta(tmp: Path) -> Path:
    d = shipped_features_copy(tmp)
    (d / "meta.json").write_text("{not json")
    return d


def ckpt_pickle_as_safetensors(tmp: Path) -> Path:
    d = tmp / "ckpt"
    pickle_payload(d / "weights.safetensors", tmp / MARKER)
    _write(d / "meta.json", '{"format": "gws-checkpoint", "format_version": 1, "kind": "autoencoder"}')
    return d


def ckpt_plain_pickle_as_safetensors(tmp: Path) -> Path:
    d = tmp / "ckpt"
    pickle_payload(d / "weights.safetensors", tmp / MARKER, torch_style=False)
    _write(d / "meta.json", '{"format": "gws-checkpoint", "format_version": 1, "kind": "autoencoder"}')
    return d


def ckpt_pickle_only(tmp: Path) -> Path:
    d = tmp / "ckpt"
    pickle_payload(d / "model.pt", tmp / MARKER)
    return d


GOOD_SET = """name: good
objects:
  - name: box
    primitive: {shape: box, size: [0.05, 0.06, 0.08]}
    material: wood
    mass: 0.2
"""


def object_set(text: str) -> Callable[[Path], Path]:
    return lambda tmp: _write(tmp / "objects.yaml", text)


def config(text: str) -> Callable[[Path], Path]:
    return lambda tmp: _write(tmp / "bad.yaml", text)


# --- the table ---------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Case:
    """A bad input: ``make(tmp)`` builds it and returns its path P; the command runs with ``argv`` (``{P}`` is
    P, ``{tmp}`` the folder); the one error line holds every string of ``words`` (``{P}``, ``{tmp}`` too)."""

    id: str
    command: str
    make: Callable[[Path], Path]
    argv: tuple[str, ...]
    words: tuple[str, ...]
    code: int = 2


COLLECT = ("--out", "{tmp}/out", "--plain")
TRAIN_FEATURES = ("features", "--data", "{P}", "--out", "{tmp}/out", "--plain")
STABILITY = ("stability", "--data", "{tmp}/data", "--features", "{P}", "--out", "{tmp}/out", "--plain")
EVAL = ("perception", "--data", "{tmp}/data", "--test-data", "{tmp}/data", "--features", "{P}",
        "--out", "{tmp}/out/report.md", "--plain")
SIM_GRASPS = ("grasps", "--objects", "{P}", "-n", "1", "--report", "{tmp}/out/report.json")
RUN_SIM = ("--sim", "--episodes", "1", "--record-dir", "{tmp}/runs")

CASES: tuple[Case, ...] = (
    # configuration files: syntax, unknown section / key / type, wrong type, range, cross-field rules, missing
    Case("config-yaml-syntax", "gws-collect", config("sim: {seed: [1, 2\nrun: {}\n"),
         ("--config", "{P}", *COLLECT), ("{P}", "is not valid YAML at line")),
    Case("config-unknown-section", "gws-collect", config("simulation: {seed: 1}\n"),
         ("--config", "{P}", *COLLECT), ("{P}", "simulation", "unknown section")),
    Case("config-unknown-key", "gws-collect", config("localization:\n  n_particle: 100\n"),
         ("--config", "{P}", *COLLECT), ("{P}", "localization.n_particle = 100", "unknown key", "n_particles")),
    Case("config-unknown-device-type", "gws-collect", config("gripper: {type: robotiq_usb}\n"),
         ("--config", "{P}", *COLLECT), ("{P}", "gripper.type = 'robotiq_usb'", "not a known device type",
                                         "robotiq_tcp")),
    Case("config-wrong-type", "gws-collect", config("sim:\n  seed: ten\n"),
         ("--config", "{P}", *COLLECT), ("{P}", "sim.seed = 'ten'", "wrong type", "an integer")),
    Case("config-wrong-shape", "gws-collect", config("workspace: {center: [0.7]}\n"),
         ("--config", "{P}", *COLLECT), ("{P}", "workspace.center = [0.7]", "wrong shape", "2 numbers")),
    Case("config-out-of-range", "gws-collect", config("safety:\n  max_grip_force: 300\n"),
         ("--config", "{P}", *COLLECT), ("{P}", "safety.max_grip_force = 300", "out of range", "[0, 255]")),
    Case("config-not-finite", "gws-collect", config("safety: {max_speed: .nan}\n"),
         ("--config", "{P}", *COLLECT), ("{P}", "safety.max_speed = nan", "wrong type")),
    Case("config-radius-min-above-max", "gws-collect",
         config("localization: {radius_min: 0.1, radius_max: 0.05}\n"), ("--config", "{P}", *COLLECT),
         ("{P}", "localization.radius_min = 0.1", "above localization.radius_max", "0.05")),
    Case("config-palm-band-inverted", "gws-run",
         config("safety: {min_palm_height: 0.3, max_palm_height: 0.2}\n"), ("--config", "{P}", *RUN_SIM),
         ("{P}", "safety.min_palm_height = 0.3", "above safety.max_palm_height")),
    Case("config-missing-file", "gws-collect", lambda tmp: tmp / "nope.yaml", ("--config", "{P}", *COLLECT),
         ("{P}", "does not exist")),
    Case("config-not-a-mapping", "gws-sim", config("- just\n- a list\n"),
         ("localize", "--config", "{P}", "--episodes", "1", "--report", "{tmp}/out/report.json"),
         ("{P}", "is not a mapping")),
    Case("config-features-wrong-type", "gws-train", config("features: {epochs: many}\n"),
         ("features", "--config", "{P}", "--data", "{tmp}/data", "--out", "{tmp}/out", "--plain"),
         ("{P}", "features.epochs = 'many'", "wrong type")),
    Case("config-policy-unknown-type", "gws-run", config("policy: {stability: coin_flip}\n"),
         ("--config", "{P}", *RUN_SIM), ("{P}", "policy.stability.type = 'coin_flip'", "not a known policy type")),
    # object sets: syntax, unknown key, out-of-range mass, missing URDF, bad primitive
    Case("objects-yaml-syntax", "gws-sim", object_set("name: s\nobjects: [{name: a\n"), SIM_GRASPS,
         ("{P}", "is not valid YAML")),
    Case("objects-unknown-key", "gws-sim", object_set(GOOD_SET + "    colour: [1, 0, 0, 1]\n"), SIM_GRASPS,
         ("{P}", "box", "colour", "unknown key")),
    Case("objects-mass-out-of-range", "gws-sim", object_set(GOOD_SET.replace("mass: 0.2", "mass: 5.0")), SIM_GRASPS,
         ("{P}", "box", "mass", "5.0", "[0.05, 1.0]")),
    Case("objects-missing-urdf", "gws-sim",
         object_set(GOOD_SET.replace("primitive: {shape: box, size: [0.05, 0.06, 0.08]}", "urdf: meshes/nope.urdf")),
         SIM_GRASPS, ("{P}", "box", "urdf", "nope.urdf", "does not exist")),
    Case("objects-bad-primitive", "gws-sim", object_set(GOOD_SET.replace("shape: box", "shape: cone")), SIM_GRASPS,
         ("{P}", "box", "primitive.shape", "cone", "box, cylinder, sphere")),
    Case("objects-primitive-too-big", "gws-run",
         object_set(GOOD_SET.replace("[0.05, 0.06, 0.08]", "[0.3, 0.3, 0.08]")), ("--objects", "{P}", *RUN_SIM),
         ("{P}", "box", "hand opening")),
    Case("objects-urdf-mass-out-of-range", "gws-sim",
         object_set(GOOD_SET.replace("primitive: {shape: box, size: [0.05, 0.06, 0.08]}",
                                     "urdf: pybullet_data:cube_small.urdf\n    scale: 2.5")
                    .replace("    mass: 0.2\n", "")),
         SIM_GRASPS, ("{P}", "box", "mass")),
    Case("objects-urdf-too-big-once-spawned", "gws-sim",
         object_set(GOOD_SET + "  - name: big-duck\n    urdf: pybullet_data:duck_vhacd.urdf\n    scale: 3.0\n"
                    "    material: wood\n"), SIM_GRASPS, ("{P}", "big-duck", "once spawned", "hand opening")),
    Case("objects-broken-urdf", "gws-sim",
         lambda tmp: (_write(tmp / "junk.urdf", '<robot name="x"><link name="a"><broken\n'),
                      _write(tmp / "objects.yaml", GOOD_SET.replace("primitive: {shape: box, size: [0.05, 0.06, 0.08]}",
                                                                    "urdf: junk.urdf")))[1],
         ("localize", "--objects", "{P}", "--episodes", "1", "--report", "{tmp}/out/report.json"),
         ("{P}", "box", "junk.urdf", "failed to load", "a URDF pybullet can load")),
    # datasets: truncated HDF5, wrong schema version, missing fields, junk, empty or missing folder
    Case("data-truncated-hdf5", "gws-train", truncated_record, TRAIN_FEATURES,
         ("{P}/shard-000.h5", "not a readable HDF5 file")),
    Case("data-wrong-schema-version", "gws-train", wrong_schema_record, TRAIN_FEATURES,
         ("{P}/shard-000.h5", "schema_version is 99", "version 1")),
    Case("data-missing-haptics", "gws-train", record_missing("haptics"), TRAIN_FEATURES,
         ("{P}/shard-000.h5", "interaction 00", "haptics", "missing")),
    Case("data-missing-events", "gws-train", record_missing("@events"), TRAIN_FEATURES,
         ("{P}/shard-000.h5", "interaction 00", "events", "missing")),
    Case("data-junk-folder", "gws-train", junk_folder, TRAIN_FEATURES,
         ("{P}/shard-000.h5", "not a readable HDF5 file")),
    Case("data-empty-folder", "gws-train", empty_folder, TRAIN_FEATURES, ("{P}", "holds no *.h5 record files")),
    Case("data-missing-folder", "gws-train", lambda tmp: tmp / "nowhere", TRAIN_FEATURES,
         ("{P}", "no such dataset file or folder")),
    Case("data-info-empty-folder", "gws-data", empty_folder, ("info", "{P}", "--json", "{tmp}/out/info.json"),
         ("{P}", "holds no *.h5 record files"), code=1),
    Case("data-plot-truncated-hdf5", "gws-data", truncated_record,
         ("plot", "{P}", "--episode", "set1-000-box-000", "--out", "{tmp}/out/ep.png"),
         ("{P}/shard-000.h5", "not a readable HDF5 file"), code=1),
    Case("data-plot-missing-haptics", "gws-data", record_missing("haptics"),
         ("plot", "{P}", "--episode", "set1-000-box-000", "--out", "{tmp}/out/ep.png"),
         ("{P}/shard-000.h5", "haptics", "missing"), code=1),
    # checkpoints: wrong shapes, missing, corrupted, and pickles that must never run
    Case("ckpt-wrong-shapes", "gws-train", ckpt_wrong_shapes, STABILITY,
         ("{P}/weights.safetensors", "has shape", "expected")),
    Case("ckpt-missing-tensor", "gws-train", ckpt_missing_tensor, STABILITY,
         ("{P}/weights.safetensors", "is missing", "expected shape")),
    Case("ckpt-missing-folder", "gws-train", lambda tmp: tmp / "nockpt", STABILITY,
         ("{P}", "no such checkpoint folder")),
    Case("ckpt-corrupted-weights", "gws-train", ckpt_corrupted, STABILITY,
         ("{P}/weights.safetensors", "not a safetensors file")),
    Case("ckpt-garbage-meta", "gws-train", ckpt_garbage_meta, STABILITY, ("{P}/meta.json", "unreadable", "JSON")),
    Case("ckpt-torch-pickle-payload", "gws-train", ckpt_pickle_as_safetensors, STABILITY,
         ("{P}/weights.safetensors", "not a safetensors file", "never unpickled")),
    Case("ckpt-plain-pickle-payload", "gws-train", ckpt_plain_pickle_as_safetensors, STABILITY,
         ("{P}/weights.safetensors", "not a safetensors file", "never unpickled")),
    Case("ckpt-pickle-only", "gws-train", ckpt_pickle_only, STABILITY,
         ("{P}/weights.safetensors", "missing", "model.pt", "never loaded")),
    Case("ckpt-eval-pickle-payload", "gws-eval", ckpt_pickle_as_safetensors, EVAL,
         ("{P}/weights.safetensors", "never unpickled")),
    Case("ckpt-eval-wrong-shapes", "gws-eval", ckpt_wrong_shapes, EVAL, ("{P}/weights.safetensors", "has shape")),
    Case("ckpt-run-pickle-payload", "gws-run",
         lambda tmp: _write(tmp / "bad.yaml", "policy: {encoder: {type: autoencoder, checkpoint: "
                                              f"{ckpt_pickle_as_safetensors(tmp)}}}}}\n"),
         ("--config", "{P}", *RUN_SIM), ("{tmp}/ckpt/weights.safetensors", "never unpickled")),
)
N_CASES = len(CASES)
"""The bad inputs tried, every one clean (the README's "N bad inputs, all clean")."""


# --- the test ----------------------------------------------------------------------------------------------------
def _listing(root: Path) -> dict[str, str]:
    """Every path under ``root`` with its content digest (folders as "dir")."""
    return {str(p.relative_to(root)): "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*"))}


def _run(command: str, argv: list[str]) -> int:
    module, name = COMMANDS[command].split(":")
    main = getattr(importlib.import_module(module), name)
    try:
        return int(main(argv))
    except SystemExit as e:  # argparse's own errors
        return int(e.code or 0)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input_is_refused_cleanly(case: Case, tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    tmp = tmp_path / "case"
    tmp.mkdir()
    monkeypatch.chdir(tmp)  # whatever a command writes by default lands where the listing sees it
    monkeypatch.setenv("COLUMNS", "80")  # a narrow terminal: the one line must not be wrapped
    if case.command == "gws-train" and case.argv[0] == "stability":
        good_record(tmp / "data" / "shard-000.h5")  # the data are fine: the checkpoint is at fault
    if case.command == "gws-eval":
        good_record(tmp / "data" / "shard-000.h5")
    path = case.make(tmp)
    subst = {"{P}": str(path), "{tmp}": str(tmp)}

    def fill(s: str) -> str:
        for k, v in subst.items():
            s = s.replace(k, v)
        return s

    before = _listing(tmp)
    capsys.readouterr()
    code = _run(case.command, [fill(a) for a in case.argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err, out + err
    assert code == case.code, f"exit {code}, expected {case.code}\nstdout: {out}\nstderr: {err}"
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one error line on stderr, got {len(lines)}:\n{err}"
    line = lines[0]
    assert line.startswith(f"{case.command}: "), line
    for word in case.words:
        assert fill(word) in line, f"{fill(word)!r} not in {line!r}"
    assert not (tmp / MARKER).exists(), "a pickle payload ran"
    assert _listing(tmp) == before, "the command wrote or changed files"


def test_the_pickle_payload_is_live(tmp_path: Path) -> None:
    """The payload of the pickle cases really runs code when unpickled (so their clean refusal means something);
    torch's own safe loader refuses it too."""
    import torch

    marker = tmp_path / "ran"
    f = pickle_payload(tmp_path / "p.pkl", marker, torch_style=False)
    pickle.loads(f.read_bytes())  # noqa: S301 (the point: plain pickle runs the payload)
    assert marker.exists()
    marker.unlink()
    t = pickle_payload(tmp_path / "p.pt", marker)
    with pytest.raises(pickle.UnpicklingError):
        torch.load(t, weights_only=True)
    assert not marker.exists()


def test_the_case_count_is_exposed() -> None:
    assert N_CASES == len({c.id for c in CASES}) >= 40
    assert {c.command for c in CASES} == set(COMMANDS)
