"""The README's picture: one recorded episode's belief and grasps (gws.app.plots.plot_episode_overview)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from gws.app.plots import plot_episode_overview


def _episode(grasps: int, beliefs: bool = True) -> dict:
    rng = np.random.default_rng(0)
    t = np.arange(280) / 100.0
    its = [{"kind": "initial" if j == 0 else "regrasp", "mode": "normal", "success": j == grasps - 1,
            "p_stable": 0.1 if j < grasps - 1 else 0.9, "pose": np.array([0.70, 0.01 * j, 0.85, 0.3]),
            "t": t, "haptics": rng.normal(0.3, 0.1, (280, 12)), "events": {"approach": 0.0, "close": 0.3,
                                                                              "lift": 2.8}}
           for j in range(grasps)]
    belief = {"particles": rng.normal([0.7, 0.0], 0.02, (2, 500, 2)), "estimate": np.array([[0.7, 0.0]] * 2),
              "spread": np.array([0.04, 0.02])} if beliefs else {}
    probes = {"start": np.array([[0.55, -0.1], [0.6, 0.1]]), "end": np.array([[0.55, 0.1], [0.6, -0.1]]),
              "contact": np.array([[0.55, 0.02], [np.nan, np.nan]]), "finger": np.array([b"B", b""])}
    return {"id": "0001", "beliefs": belief, "probes": probes, "interactions": its,
            "true_pose": np.array([0.71, 0.0, 0.75, 0.0])}


def test_one_panel_per_grasp_beside_the_belief(tmp_path: Path) -> None:
    widths = {}
    for n in (1, 3):
        out = plot_episode_overview(tmp_path / f"e{n}.png", _episode(n), (0.7, 0.0), (0.4, 0.3), title="t")
        img = mpimg.imread(out)
        assert img.shape[0] == round(3.4 * 110)
        widths[n] = img.shape[1]
    assert widths == {1: round((3.6 + 3.0) * 110), 3: round((3.6 + 9.0) * 110)}


def test_an_episode_without_scans_is_refused_by_name(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="episode 0001: no belief recorded"):
        plot_episode_overview(tmp_path / "x.png", _episode(1, beliefs=False), (0.7, 0.0), (0.4, 0.3))
    assert not (tmp_path / "x.png").exists()
