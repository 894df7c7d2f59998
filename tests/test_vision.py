"""The vision-style initial grasp: segmentation of a real rendered depth image, and the policy's grasp."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gws.app.config import load_config
from gws.hal.types import GripperMode
from gws.planners.vision import ObjectView, VisionGraspPolicy, footprint_mode, segment_object


@pytest.fixture(scope="module")
def session():
    from gws.app.wiring import SimSession

    s = SimSession(load_config(), gui=False, seed=0, objects="train")
    s.start()
    yield s
    s.close()


def _view(session, name: str, seed: int):
    idx = [o.name for o in session.object_set.objects].index(name)
    truth = session.begin_episode(idx, np.random.default_rng(seed))
    ws = session.cfg.workspace
    return truth, segment_object(session.robot.camera.capture(), ws.table_height, tuple(ws.center), tuple(ws.size))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_an_elongated_block_is_found_with_its_axis(session, seed: int) -> None:
    truth, view = _view(session, "jenga-block", seed)  # 12 x 4 x 2.4 cm lying flat
    assert view is not None
    assert math.dist(view.centroid, truth.xy) < 0.015
    diff = (view.axis - truth.pose[3]) % math.pi  # the block's long side is its x axis
    assert min(diff, math.pi - diff) < 0.15
    assert 0.09 < view.major < 0.14 and 0.02 < view.minor < 0.06
    assert 0.015 < view.height < 0.035


def test_an_empty_box_shows_nothing(session) -> None:
    session.world.remove_object()
    ws = session.cfg.workspace
    assert segment_object(session.robot.camera.capture(), ws.table_height, tuple(ws.center), tuple(ws.size)) is None


def test_the_grasp_closes_across_the_minor_axis_without_noise() -> None:
    view = ObjectView((0.7, 0.05), 0.4, 0.12, 0.04, 0.03, 200)
    pol = VisionGraspPolicy(0.72, xy_sigma=0.0, theta_sigma=0.0, z_sigma=0.0, explore=0.0)
    pose, mode = pol(view, np.random.default_rng(0))
    assert (pose.x, pose.y, pose.theta) == pytest.approx((0.7, 0.05, 0.4))
    assert pose.z == pytest.approx(0.72 + 0.117 + 0.018)
    assert mode is GripperMode.BASIC
    turned, _ = pol(view, np.random.default_rng(0), turned=True)
    assert turned.theta == pytest.approx(0.4 + math.pi / 2)
    tall = ObjectView((0.7, 0.05), 0.4, 0.12, 0.04, 0.20, 200)
    assert pol(tall, np.random.default_rng(0))[0].z == pytest.approx(0.72 + 0.205)


def test_noise_and_exploration_are_as_configured() -> None:
    view = ObjectView((0.7, 0.0), 0.0, 0.05, 0.05, 0.03, 200)
    pol = VisionGraspPolicy(0.72, xy_sigma=0.01, theta_sigma=0.3, z_sigma=0.0, explore=1.0)
    rng = np.random.default_rng(4)
    draws = [pol(view, rng) for _ in range(600)]
    xs = np.array([p.x for p, _ in draws])
    thetas = np.array([p.theta for p, _ in draws])
    assert abs(xs.std() - 0.01) < 0.0015 and abs(thetas.std() - 0.3) < 0.04
    modes = {m for _, m in draws}
    assert modes == {GripperMode.PINCH, GripperMode.BASIC, GripperMode.WIDE}
    with pytest.raises(ValueError, match="explore"):
        VisionGraspPolicy(0.72, explore=1.5)


def test_footprint_modes() -> None:
    assert footprint_mode(ObjectView((0, 0), 0, 0.10, 0.02, 0.02, 50)) is GripperMode.PINCH
    assert footprint_mode(ObjectView((0, 0), 0, 0.11, 0.10, 0.05, 50)) is GripperMode.WIDE
    assert footprint_mode(ObjectView((0, 0), 0, 0.12, 0.05, 0.05, 50)) is GripperMode.BASIC
