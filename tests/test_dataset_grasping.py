"""``gws-eval grasping --data DIR``: a collected dataset's grasping rates, without simulating."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gws.app.dataset_grasping import DatasetError, dataset_grasping
from gws.app.eval import main
from gws.app.stats import wilson
from gws.data.records import EpisodeEntry, InteractionEntry, write_episodes


def _interaction(kind: str, success: bool, lifted: bool = True) -> InteractionEntry:
    rng = np.random.default_rng(0)
    return InteractionEntry(kind=kind, pose=(0.7, 0.0, 0.8, 0.3), mode="normal", mode_index=1,
                            t=np.arange(50) / 100.0, haptics=rng.normal(size=(50, 12)).astype(np.float32),
                            controls=rng.uniform(0, 255, size=(50, 4)).astype(np.float32), success=success,
                            lifted=lifted, events={"approach": 0.0, "close": 0.1})


def _episode(eid: str, obj: str, group: str, material: str, outcomes: list[tuple[str, bool, bool]]) -> EpisodeEntry:
    return EpisodeEntry(id=eid, seed=1, outcome="success", success=any(o[1] for o in outcomes),
                        interactions=[_interaction(*o) for o in outcomes], object_name=obj, object_material=material,
                        object_set="own", object_group=group, collection="set1")


@pytest.fixture
def dataset(tmp_path: Path) -> Path:
    """Two objects in two files: duck (A, plastic) 3 initial grasps of which 1 held, 3 re-grasps of which 2;
    cube (B, wood) 2 initial, both held, 2 re-grasps, none held, and one re-grasp let go before the lift."""
    write_episodes(tmp_path / "a.h5", [
        _episode("0001", "duck", "A", "hard_plastic", [("initial", True, True), ("regrasp", True, True)]),
        _episode("0002", "duck", "A", "hard_plastic", [("initial", False, True), ("regrasp", True, True)]),
        _episode("0003", "duck", "A", "hard_plastic", [("initial", False, True), ("regrasp", False, True)])])
    write_episodes(tmp_path / "b.h5", [
        _episode("0004", "cube", "B", "wood", [("initial", True, True), ("regrasp", False, True)]),
        _episode("0005", "cube", "B", "wood", [("initial", True, True), ("regrasp", False, True),
                                               ("regrasp", True, False)])])
    return tmp_path


def test_the_rates_are_the_labels_counted_by_kind_group_material_and_object(dataset: Path) -> None:
    r = dataset_grasping(dataset)
    assert (r["episodes"], r["interactions"], r["labelled"], r["unlabelled"]) == (5, 11, 10, 1)
    first, again = r["kinds"]["initial"], r["kinds"]["regrasp"]
    assert list(r["kinds"]) == ["initial", "regrasp"]
    assert (first["all"]["successes"], first["all"]["interactions"]) == (3, 5)
    assert first["all"]["ci95"] == pytest.approx(list(wilson(3, 5)))
    assert first["by_group"]["A"]["rate"] == pytest.approx(1 / 3) and first["by_group"]["B"]["rate"] == 1.0
    assert (again["all"]["successes"], again["all"]["interactions"]) == (2, 5)  # the unlabelled one is not in it
    assert again["by_object"]["duck"]["rate"] == pytest.approx(2 / 3) and again["by_material"]["wood"]["rate"] == 0.0


def test_the_command_writes_both_reports_and_refuses_a_folder_without_records(dataset: Path, tmp_path: Path,
                                                                             capsys: pytest.CaptureFixture) -> None:
    out, js = tmp_path / "R.md", tmp_path / "r.json"
    assert main(["grasping", "--data", str(dataset), "--out", str(out), "--report", str(js)]) == 0
    back = json.loads(js.read_text())
    assert back["kinds"]["initial"]["all"]["successes"] == 3
    text = out.read_text()
    assert "| all | 60.0 % [" in text and "(3/5) |" in text and "| set A | 33.3 % [" in text
    assert "1 let go before the lift" in text
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["grasping", "--data", str(empty)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(empty) in err[0] and "no *.h5 record files" in err[0]
    with pytest.raises(DatasetError, match="no \\*.h5 record files"):
        dataset_grasping(empty)


def test_a_damaged_record_is_one_error_naming_it(dataset: Path) -> None:
    (dataset / "c.h5").write_bytes(b"not an HDF5 file")
    with pytest.raises(DatasetError, match=r"c\.h5"):
        dataset_grasping(dataset)
