"""The README's results figures against the committed reports they come from.

Each row checked here is read from README.md and compared with the JSON report committed under docs/ that
`gws-eval` wrote; a README figure that drifts from its report (or a report re-made without the README) fails.
The perception rows are parsed from the README; the dataset, localization, grasping and pipeline tables are
made by docs/readme_tables.py from their reports, and every line it makes must be in the README as it is.
"""

from __future__ import annotations

import importlib.util
import json
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _readme_row(start: str) -> list[str]:
    """The cells of the README table row whose first cell starts with ``start``."""
    for line in (ROOT / "README.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and cells[0].startswith(start):
            return cells
    raise AssertionError(f"README.md has no table row starting {start!r}")


def _numbers(cell: str) -> list[float]:
    return [float(x) for x in re.findall(r"\d+(?:\.\d+)?", cell)]


@pytest.fixture(scope="module")
def perception() -> dict:
    return json.loads((ROOT / "docs" / "perception" / "report.json").read_text())


def test_the_readme_perception_table_is_the_committed_report(perception: dict) -> None:
    stability, material = perception["stability"], perception["material"]["windows"]["with_lift"]
    rows = {
        "stability, pre-lift window, auto-encoder + deep net": [stability["autoencoder"]["deep"]],
        "stability, pre-lift window, hand-crafted + deep net": [stability["hand_crafted"]["deep"]],
        "stability, pre-lift window, auto-encoder + deep net, without the three test objects":
            [stability["autoencoder"]["deep_no_twins"]],
        "material (7 classes, mean class accuracy, chance 14.3 %), the paper's window with the lift, auto-encoder":
            [material["autoencoder"]["held_out_objects"]["deep"], material["autoencoder"]["deep"]],
        "the same, sparse coding + deep net":
            [material["sparse_coding"]["held_out_objects"]["deep"], material["sparse_coding"]["deep"]],
    }
    for start, expected in rows.items():
        ours = _numbers(_readme_row(start)[-1])
        assert ours == [round(v, 1) for v in expected], (start, ours, expected)
    # the grasps left once the twins are out, and the twins themselves, are the report's
    first = _readme_row("stability, pre-lift window, auto-encoder + deep net, without the three")[0]
    assert f"({stability['no_twins']['n']} grasps)" in first and len(stability["no_twins"]["left_out"]) == 3
    # the majority rate the stability row names is the report's too
    majority = _numbers(_readme_row("stability, pre-lift window, auto-encoder + deep net")[0])
    assert round(perception["stability"]["majority_rate"], 1) in majority


def test_the_readme_dataset_digest_is_the_model_cards(perception: dict) -> None:
    """The dataset the README names is the one the shipped weights and the perception report were made from."""
    digest = _readme_row("its content digest")[1].strip("`")
    meta = json.loads((ROOT / "models" / "weights" / "features" / "meta.json").read_text())
    assert meta["dataset"]["digest"] == digest
    assert digest in (ROOT / "models" / "weights" / "MODEL_CARD.md").read_text()


@pytest.fixture(scope="module")
def tables():  # noqa: ANN201
    spec = importlib.util.spec_from_file_location("readme_tables", ROOT / "docs" / "readme_tables.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["readme_tables"] = module
    spec.loader.exec_module(module)
    yield module
    del sys.modules["readme_tables"]


@pytest.mark.parametrize("name", ["dataset", "localization", "grasping", "paired", "pipeline"])
def test_the_readme_table_is_made_from_its_committed_report(tables, name: str) -> None:  # noqa: ANN001
    readme = set((ROOT / "README.md").read_text().splitlines())
    missing = [line for line in tables.TABLES[name]() if line not in readme]
    assert not missing, f"README.md lacks these lines of `python docs/readme_tables.py {name}`: {missing}"


def test_the_grasping_report_is_the_test_objects_under_the_shipped_weights() -> None:
    """The tables' report ran on the test objects with the shipped checkpoints and the default settings."""
    report = json.loads((ROOT / "docs" / "grasping" / "grasping.json").read_text())
    s = report["settings"]
    assert s["objects"] == "test" and not s["allow_overlap"]
    assert s["checkpoints"] == {"features": "default", "stability": "default", "regrasp": "default"}
    assert s["near_twins"] == ["glass-bauble", "glass-jar", "soft-ball"]
    assert s["episodes"] == 1040


def test_the_readme_fine_tuning_figures_are_the_committed_stand_in_report() -> None:
    """The real-robot steps' stand-in figures (shipped as is, fine-tuned on 500, trained on all from scratch)
    are docs/finetune/finetune.json's, which `python docs/finetune/experiment.py` writes."""
    report = json.loads((ROOT / "docs" / "finetune" / "finetune.json").read_text())
    step = (ROOT / "README.md").read_text().split("\n6. **Teach it your sensors**", 1)[1].split("\n## ", 1)[0]
    text = " ".join(step.split())
    at500 = next(r for r in report["c_finetuned"] if r["n"] == 500)
    want = {"shipped": 100 * report["a_shipped"]["test"]["accuracy"], "fine-tuned": 100 * at500["finetuned"]["mean"],
            "scratch": 100 * report["b_all"]["test"]["accuracy"]}
    got = [float(x) for x in re.findall(r"(\d+\.\d) %", text)]
    assert got == [round(want["shipped"], 1), round(want["fine-tuned"], 1), round(want["scratch"], 1)], (got, want)
    assert f"{report['b_all']['train']:,}" in text and "500" in text
