"""The runner (gws.app.runner): ``gws-sim grasps`` and ``gws-sim localize`` give the same results for the
same seed on one worker and on two (tests/test_ray.py: and on a Ray cluster)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from gws.app.runner import Runner, RunnerError, probe, run_units
from gws.app.sim_cli import main

GRASPS = ["grasps", "--objects", "test", "--only", "mug,metal-bar", "-n", "2", "--seed", "3"]
LOCALIZE = ["localize", "--objects", "test", "--episodes", "2", "--start", "1", "--seed", "3"]


def run_grasps(args: list[str], runner: list[str], tmp_path: Path) -> list[dict[str, Any]]:
    """The per-object results of ``gws-sim`` + ``args`` on ``runner``, less the wall times."""
    report = tmp_path / f"grasps{len(list(tmp_path.iterdir()))}.json"
    assert main([*args, *runner, "--report", str(report)]) == 0
    rows = json.loads(report.read_text())["per_object"]
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows]


@pytest.mark.slow
def test_grasps_are_the_same_on_one_and_two_workers(tmp_path: Path) -> None:
    one = run_grasps(GRASPS, ["--jobs", "1"], tmp_path)
    assert [r["name"] for r in one] == ["mug", "metal-bar"] and all(r["grasps"] == 2 for r in one)
    assert run_grasps(GRASPS, ["--jobs", "2"], tmp_path) == one


@pytest.mark.slow
def test_localization_is_the_same_on_one_and_two_workers(tmp_path: Path) -> None:
    def episodes(runner: list[str]) -> list[dict[str, Any]]:
        report = tmp_path / f"localize{runner[-1]}.json"
        assert main([*LOCALIZE, *runner, "--report", str(report)]) == 0
        return json.loads(report.read_text())["episodes"]

    one = episodes(["--jobs", "1"])
    assert [e["episode"] for e in one] == [1, 2]
    assert episodes(["--jobs", "2"]) == one


def _square(x: int) -> int:
    return x * x


def test_results_come_in_the_units_order_whatever_the_workers() -> None:
    seen: list[int] = []
    assert run_units(_square, [(i,) for i in range(5)], Runner(jobs=2), on_result=lambda i, r: seen.append(i)) == [
        0, 1, 4, 9, 16]
    assert sorted(seen) == list(range(5))
    assert run_units(_square, [(3,)], Runner(jobs=1)) == [9]


@pytest.mark.parametrize(("address", "said"), [("127.0.0.1:1", "no Ray head answers at 127.0.0.1:1"),
                                               ("nosuchhost.invalid:6379", "unknown host nosuchhost.invalid"),
                                               ("6379", "expected HOST:PORT")])
def test_a_wrong_ray_address_is_one_line(address: str, said: str) -> None:
    with pytest.raises(RunnerError, match=said) as info:
        probe(address, timeout_s=2.0)
    assert "\n" not in str(info.value) and str(info.value).startswith(f"--ray {address}: ")
