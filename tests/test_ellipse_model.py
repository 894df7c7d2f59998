"""The ellipse measurement model (issue 16): particles are object ellipses (centre, semi-axes, yaw); the disk
is its special case; a bar is found with its yaw and extent from synthetic scans."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gws.planners.measurement.disk import DiskModel, Sensor, disk_likelihood
from gws.planners.measurement.ellipse import EllipseModel, ellipse_likelihood, ellipses_touching
from gws.planners.particle_filter import ParticleFilter
from gws.planners.scan import ScanLine
from gws.planners.synthetic_scan import Rectangle, simulate_scan
from gws.planners.touch_observations import ScanResult

CENTER = (0.70, 0.0)
SIZE = (0.40, 0.30)
PROBE_R = 0.008
HAND = (Sensor(0.0, 0.0, PROBE_R), Sensor(0.116, -0.033, 0.01), Sensor(0.116, 0.033, 0.01))


def _scans(rng: np.random.Generator, n: int) -> list[ScanResult]:
    """Lines across the box in any direction, half of them with a contact somewhere along them."""
    out = []
    for i in range(n):
        a = rng.uniform((0.5, -0.15), (0.9, 0.15))
        b = rng.uniform((0.5, -0.15), (0.9, 0.15))
        t = rng.uniform(0.2, 0.8)
        contact = tuple(a + t * (b - a)) if i % 2 else None
        out.append(ScanResult(tuple(a), tuple(b), contact, finger=int(rng.integers(0, 3)) if contact else 0))
    return out


def test_a_round_ellipse_weighs_every_particle_as_the_disk_does() -> None:
    rng = np.random.default_rng(0)
    xy = rng.uniform((0.5, -0.15), (0.9, 0.15), (3000, 2)).astype(np.float32)
    r = rng.uniform(0.01, 0.07, 3000).astype(np.float32)
    yaw = rng.uniform(-math.pi, math.pi, 3000).astype(np.float32)  # a circle's yaw changes nothing
    disk, ellipse = DiskModel(sensors=HAND), EllipseModel(sensors=HAND)
    for scan in _scans(rng, 20):
        want = disk_likelihood(xy, r, scan, disk)
        got = ellipse_likelihood(xy, r, np.ones_like(r), yaw, scan, ellipse)
        assert got == pytest.approx(want, abs=2e-4)
        assert (got < 0.999).any()  # the scans do discriminate


def test_a_bar_touched_where_predicted_keeps_its_weight_and_its_turned_twin_loses() -> None:
    model = EllipseModel(sensors=(Sensor(radius=PROBE_R),))
    # a 12 x 3 cm bar (a 6 cm, b 1.5 cm) at the box centre, long axis along y; a scan along x at y = 0.04
    # meets its grown outline where |x - 0.70| = (b + rho) sqrt(1 - (0.04 / (a + rho))^2)
    a, b = 0.06, 0.015
    half = (b + PROBE_R) * math.sqrt(1 - (0.04 / (a + PROBE_R)) ** 2)
    scan = ScanResult((0.5, 0.04), (0.9, 0.04), (0.70 - half, 0.04))
    xy = np.array([[0.70, 0.0], [0.70, 0.0]], np.float32)
    f = ellipse_likelihood(xy, np.full(2, a, np.float32), np.full(2, b / a, np.float32),
                           np.array([math.pi / 2, 0.0], np.float32), scan, model)
    assert f[0] == pytest.approx(1.0, abs=1e-3)
    assert f[1] == pytest.approx(model.stray_weight)  # lying along x it would be met 4.6 cm earlier, or never


def test_ellipses_drawn_from_a_contact_touch_it_exactly() -> None:
    model = EllipseModel(sensors=HAND)
    scan = ScanResult((0.5, 0.0), (0.9, 0.0), (0.70, 0.033), finger=2)
    xy, a, k, yaw = ellipses_touching(scan, model, 2000, np.random.default_rng(1))
    assert a.min() >= 0.01 and a.max() <= 0.07 and k.min() >= 0.2 and k.max() <= 1.0
    scan_c = ScanResult(scan.start, scan.end, scan.contact, finger=0)  # finger C as the model's only sensor
    f = ellipse_likelihood(xy, a, k, yaw, scan_c, EllipseModel(sensors=(HAND[2],)))
    assert f.min() > 0.99  # C meets each one exactly where it stopped


def _bar_scans(pf: ParticleFilter, bar: Rectangle) -> ParticleFilter:
    """Lines across the box along x (9) and along y (7), each there and back: 32 scans."""
    lines = []
    for y in np.linspace(-0.12, 0.12, 9):
        lines += [((0.51, y), (0.89, y)), ((0.89, y), (0.51, y))]
    for x in np.linspace(0.60, 0.80, 7):
        lines += [((x, -0.14), (x, 0.14)), ((x, 0.14), (x, -0.14))]
    for a, b in lines:
        pf.update(simulate_scan(ScanLine(a, b), bar, PROBE_R))
    return pf


@pytest.mark.parametrize("theta", [0.0, math.radians(30), math.radians(-60)])
def test_the_filter_finds_a_bar_with_its_yaw_and_extent(theta: float) -> None:
    """A 12 x 3 cm bar: 0.8-1.1 cm from its centre, yaw within 3 degrees, a 4.9-6.1 cm, b 1.7-2.1 cm here."""
    bar = Rectangle((0.71, -0.01), (0.12, 0.03), theta)
    pf = _bar_scans(ParticleFilter(CENTER, SIZE, 5000, model=EllipseModel(sensors=(Sensor(radius=PROBE_R),)),
                                   rng=2), bar)
    assert np.hypot(pf.estimate[0] - 0.71, pf.estimate[1] + 0.01) < 0.015
    shape = pf.shape_estimate()
    assert shape is not None
    a, b, yaw = shape
    assert 0.045 < a < 0.07 and b < 0.025  # half-length 6 cm, half-width 1.5 cm
    turn = abs((yaw - theta + math.pi / 2) % math.pi - math.pi / 2)  # the long axis, modulo a half turn
    assert turn < math.radians(10), (math.degrees(yaw), math.degrees(theta))


def test_a_disk_cannot_be_the_same_bar() -> None:
    """Why the ellipse: the disk model, on the same scans of the bar lying along x, is 3.7 cm off here."""
    bar = Rectangle((0.71, -0.01), (0.12, 0.03), 0.0)
    pf = _bar_scans(ParticleFilter(CENTER, SIZE, 5000, model=DiskModel(sensors=(Sensor(radius=PROBE_R),)), rng=2),
                    bar)
    assert np.hypot(pf.estimate[0] - 0.71, pf.estimate[1] + 0.01) > 0.025


def test_a_disk_model_filter_has_no_shapes_and_the_ellipse_filter_resamples_them_together() -> None:
    assert ParticleFilter(CENTER, SIZE, 100, model=DiskModel(), rng=0).shapes is None
    pf = ParticleFilter(CENTER, SIZE, 500, model=EllipseModel(sensors=(Sensor(radius=PROBE_R),)), rng=0)
    pf.update(ScanResult((0.5, 0.0), (0.9, 0.0), (0.68, 0.0)))
    a, b, yaw = pf.shapes
    assert a.shape == b.shape == yaw.shape == (500,) and np.all(b <= a + 1e-7)


def test_the_config_builds_an_ellipse_filter_with_the_hand_sensors(tmp_path) -> None:  # noqa: ANN001
    from gws.app.config import load_config
    from gws.app.wiring import filter_factory, scan_sensors

    path = tmp_path / "ellipse.yaml"
    path.write_text("localization: {model: ellipse, aspect_min: 0.3, yaw_sigma: 0.1}\n")
    pf = filter_factory(load_config(path))(np.random.default_rng(0))
    assert isinstance(pf.model, EllipseModel) and pf.model.sensors == scan_sensors()
    assert pf.model.aspect_range == (0.3, 1.0) and pf.model.yaw_sigma == 0.1
    a, b, _ = pf.shapes
    assert np.all(b >= 0.3 * a - 1e-7)
