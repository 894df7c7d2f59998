"""The shape classes of the localization figures (gws-sim localize: per class mean, median, 90th percentile)."""

from __future__ import annotations

import pytest

from gws.app.sim_cli import class_figures, shape_class
from gws.sim_backend.object_set import ObjectSpec


def _spec(name: str, size: list[float], mass: float) -> ObjectSpec:
    return ObjectSpec(name=name, urdf=None, primitive={"shape": "box", "size": size}, scale=1.0, material="wood",
                      mass=mass)


def test_objects_are_classed_by_mass_then_footprint(box_robot) -> None:  # noqa: ANN001
    robot, _ = box_robot(0)
    try:
        world = robot.extras["world"]
        assert shape_class(world, _spec("bar", [0.12, 0.025, 0.03], 0.3)) == "elongated"
        assert shape_class(world, _spec("bar-turned", [0.025, 0.12, 0.03], 0.3)) == "elongated"
        assert shape_class(world, _spec("block", [0.05, 0.06, 0.08], 0.2)) == "round"
        assert shape_class(world, _spec("light-bar", [0.12, 0.025, 0.03], 0.05)) == "light"
    finally:
        robot.safe_stop()
        robot.close()


def test_class_figures_summarise_each_class_present() -> None:
    rows = [{"shape_class": "round", "error_m": e} for e in (0.01, 0.02, 0.03)]
    rows += [{"shape_class": "light", "error_m": 0.07}]
    out = class_figures(rows)
    assert set(out) == {"round", "light"}
    assert out["round"]["episodes"] == 3 and out["round"]["mean_m"] == pytest.approx(0.02)
    assert out["round"]["median_m"] == pytest.approx(0.02) and out["light"]["p90_m"] == pytest.approx(0.07)
