"""Touch-localization particle filter: measurement model, resampling, dtype, seeds, and localization of
known objects from synthetic scans (scans made by the geometry helper of gws.planners.scan)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gws.planners.measurement.occupancy import MeasurementModel, measurement_likelihood
from gws.planners.particle_filter import ParticleFilter
from gws.planners.particles import reflect_into_box, systematic_resample
from gws.planners.scan import ScanPlanner, ScanSettings, localize
from gws.planners.synthetic_scan import Disk, Rectangle, simulate_scan
from gws.planners.touch_observations import ScanResult

CENTER = (0.70, 0.0)
SIZE = (0.40, 0.30)
PROBE_R = 0.008


def error(pf: ParticleFilter, pos: tuple[float, float]) -> float:
    return float(np.hypot(pf.estimate[0] - pos[0], pf.estimate[1] - pos[1]))


def run_localization(
    footprint: Disk | Rectangle, pattern: str, seed: int, n_scans: int = 8
) -> ParticleFilter:
    # the planner's standalone margin these cases were written for (the app's is 0.005 plus the hand)
    cfg = ScanSettings(pattern=pattern, n_scans=n_scans, probe_radius=PROBE_R, margin=0.015)
    planner = ScanPlanner(cfg, CENTER, SIZE, rng=seed)
    pf = ParticleFilter(CENTER, SIZE, 5000, rng=seed)
    localize(planner, pf, lambda line: simulate_scan(line, footprint, PROBE_R))
    return pf


# --------------------------------------------------------------------------- measurement model
def test_free_scan_down_weights_its_whole_path_only() -> None:
    scan = ScanResult((0.0, 0.0), (0.2, 0.0), None)
    pts = np.array([[0.0, 0.0], [0.1, 0.02], [0.2, 0.0], [0.21, 0.0], [0.1, 0.03], [0.1, -0.1]], np.float32)
    f = measurement_likelihood(pts, scan, MeasurementModel.paper())
    np.testing.assert_allclose(f, [0.1, 0.1, 0.1, 0.1, 1.0, 1.0])
    assert f.dtype == np.float32


def test_contact_scan_weights_free_band_contact_and_shadow() -> None:
    scan = ScanResult((0.0, 0.0), (0.3, 0.0), (0.1, 0.0))
    pts = np.array(
        [
            [0.02, 0.01],  # on the swept part
            [0.1, 0.0],  # at the contact
            [0.115, 0.01],  # near the contact, past it
            [0.2, 0.0],  # on the line, behind the contact: never swept
            [0.05, 0.1],  # far off the line
        ],
        np.float32,
    )
    f = measurement_likelihood(pts, scan, MeasurementModel.paper())
    np.testing.assert_allclose(f, [0.1, 3.0, 3.0, 1.0, 1.0])


def test_contact_offset_moves_the_up_weighted_disc_along_the_scan() -> None:
    scan = ScanResult((0.3, 0.0), (0.0, 0.0), (0.2, 0.0))  # moving towards -x
    model = MeasurementModel(contact_offset=0.03, contact_radius=0.02, contact_weight=30.0)
    f = measurement_likelihood(np.array([[0.17, 0.0], [0.23, 0.0], [0.205, 0.0]], np.float32), scan, model)
    assert f[0] == pytest.approx(30.0)  # object centre 3 cm past the contact
    assert f[1] == pytest.approx(0.1)  # on the swept path
    assert f[2] == pytest.approx(0.1)  # just before the stop: swept, and outside the shifted disc


def test_weigh_keeps_untouched_particles_in_proportion() -> None:
    pf = ParticleFilter(CENTER, SIZE, 4, motion_sigma=0.0, model=MeasurementModel.paper(), rng=0)
    pf.set_belief(np.array([[0.55, 0.0], [0.60, 0.0], [0.80, 0.10], [0.85, -0.10]], np.float32))
    pf.weigh(ScanResult((0.50, 0.0), (0.90, 0.0), (0.60, 0.0)))
    w = pf.weights
    assert w.sum() == pytest.approx(1.0, rel=1e-6)
    assert w[0] / w[2] == pytest.approx(0.1)  # down-weighted
    assert w[1] / w[2] == pytest.approx(3.0)  # up-weighted
    assert w[3] / w[2] == pytest.approx(1.0)  # both untouched: unchanged relative to each other


# --------------------------------------------------------------------------- resampling
def test_degenerate_weights_resample_to_copies_of_one_particle() -> None:
    w = np.zeros(1000, np.float32)
    w[417] = 1.0
    idx = systematic_resample(w, np.random.default_rng(3))
    assert idx.shape == (1000,) and np.all(idx == 417)


@pytest.mark.parametrize("seed", range(5))
def test_systematic_counts_are_within_one_of_n_times_weight(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 50_000 if seed == 0 else 997
    w = rng.random(n, dtype=np.float32) ** 3
    idx = systematic_resample(w, rng)
    counts = np.bincount(idx, minlength=n)
    expected = n * w.astype(np.float64) / w.sum(dtype=np.float64)
    assert counts.sum() == n
    assert np.all(counts >= np.floor(expected) - 1e-9) and np.all(counts <= np.ceil(expected) + 1e-9)
    assert np.all(np.diff(idx) >= 0)  # systematic: indices come out sorted


def test_uniform_weights_resample_to_each_particle_once_and_n_out() -> None:
    idx = systematic_resample(np.full(100, 0.01, np.float32), np.random.default_rng(0))
    np.testing.assert_array_equal(idx, np.arange(100))
    sub = systematic_resample(np.full(100, 0.01, np.float32), np.random.default_rng(0), n_out=10)
    assert sub.shape == (10,) and len(set(sub.tolist())) == 10


def test_resample_rejects_zero_weights() -> None:
    with pytest.raises(ValueError):
        systematic_resample(np.zeros(10), np.random.default_rng(0))


# --------------------------------------------------------------------------- state, dtype, seeds
def test_initial_particles_are_uniform_over_the_box() -> None:
    pf = ParticleFilter(CENTER, SIZE, 20_000, rng=1)
    p = pf.particles
    assert p.shape == (20_000, 2)
    assert np.all(p >= np.array(pf.box_lo, np.float32)) and np.all(p <= np.array(pf.box_hi, np.float32))
    assert pf.estimate == pytest.approx(CENTER, abs=0.005)
    assert pf.std == pytest.approx((0.40 / np.sqrt(12), 0.30 / np.sqrt(12)), rel=0.03)


def test_float32_is_kept_through_updates() -> None:
    pf = ParticleFilter(CENTER, SIZE, 1000, rng=0)
    for scan in (ScanResult((0.6, -0.1), (0.6, 0.1), (0.6, 0.0)), ScanResult((0.8, -0.1), (0.8, 0.1))):
        pf.update(scan)
        assert pf.particles.dtype == np.float32 and pf.weights.dtype == np.float32
    snap = pf.snapshot()
    assert snap.particles.dtype == np.float32 and snap.n_scans == 2


def test_same_seed_same_belief_other_seed_other_belief() -> None:
    scans = [ScanResult((0.55, -0.13), (0.55, 0.13), (0.55, 0.02)), ScanResult((0.85, 0.13), (0.85, -0.13))]

    def belief(seed: int) -> np.ndarray:
        pf = ParticleFilter(CENTER, SIZE, 2000, rng=seed)
        for s in scans:
            pf.update(s)
        return pf.particles.copy()

    np.testing.assert_array_equal(belief(7), belief(7))
    assert not np.array_equal(belief(7), belief(8))


def test_motion_model_keeps_particles_in_the_box() -> None:
    pf = ParticleFilter(CENTER, SIZE, 5000, motion_sigma=0.2, rng=0)
    for _ in range(5):
        pf.predict()
    lo, hi = np.array(pf.box_lo, np.float32), np.array(pf.box_hi, np.float32)
    assert np.all(pf.particles >= lo) and np.all(pf.particles <= hi)
    x = np.array([[0.49, 0.16], [0.95, -0.2], [0.7, 0.0]], np.float32)
    expected = [[0.51, 0.14], [0.85, -0.1], [0.7, 0.0]]
    np.testing.assert_allclose(reflect_into_box(x, lo, hi), expected, atol=1e-6)


def test_snapshot_is_a_copy_and_records_the_belief() -> None:
    pf = ParticleFilter(CENTER, SIZE, 500, rng=0)
    snap = pf.snapshot()
    pf.update(ScanResult((0.6, -0.1), (0.6, 0.1), (0.6, 0.0)))
    assert not np.array_equal(snap.particles, pf.particles)
    d = pf.snapshot().as_dict()
    assert set(d) == {"particles", "weights", "estimate", "std", "spread", "ess", "n_scans"}
    assert d["spread"] == pytest.approx(np.hypot(*d["std"]))


def test_scan_result_validates_points() -> None:
    with pytest.raises(ValueError, match="contact"):
        ScanResult((0.0, 0.0), (1.0, 0.0), (float("nan"), 0.0))
    assert ScanResult((0, 0), (0.3, 0.4), (0.03, 0.04)).swept_length == pytest.approx(0.05)


# --------------------------------------------------------------------------- localization
@pytest.mark.parametrize(
    "footprint",
    [Disk((0.64, 0.05), 0.03), Rectangle((0.78, -0.06), (0.06, 0.06), 0.0)],
    ids=["disk", "square"],
)
def test_fixed_pattern_localizes_a_known_object(footprint: Disk | Rectangle) -> None:
    runs = [run_localization(footprint, "fixed", seed=s) for s in range(3)]
    assert np.median([error(pf, footprint.center) for pf in runs]) < 0.015
    assert runs[0].spread < 0.04 and runs[0].n_scans == 8  # from about 0.14 m uniform


def test_info_gain_localizes_a_known_object() -> None:
    footprint = Disk((0.62, -0.07), 0.035)
    runs = [run_localization(footprint, "info_gain", seed=s) for s in range(3)]
    assert np.median([error(pf, footprint.center) for pf in runs]) < 0.015
    assert runs[0].spread < 0.03


def random_objects(n: int, seed: int = 123) -> list[Disk | Rectangle]:
    """Disks and rotated rectangles of 2-4.5 cm half-size anywhere they fit in the box."""
    rs = np.random.default_rng(seed)
    out: list[Disk | Rectangle] = []
    for k in range(n):
        r = rs.uniform(0.02, 0.045)
        pos = (
            CENTER[0] + rs.uniform(-SIZE[0] / 2 + r + 0.01, SIZE[0] / 2 - r - 0.01),
            CENTER[1] + rs.uniform(-SIZE[1] / 2 + r + 0.01, SIZE[1] / 2 - r - 0.01),
        )
        out.append(Disk(pos, r) if k % 2 == 0 else Rectangle(pos, (2 * r, 1.4 * r), rs.uniform(0, np.pi)))
    return out


@pytest.mark.parametrize(("pattern", "bound"), [("fixed", 0.02), ("info_gain", 0.02)])
def test_mean_error_over_many_objects_and_seeds(pattern: str, bound: float) -> None:
    objs = random_objects(24)
    errs = np.array([error(run_localization(o, pattern, seed=k), o.center) for k, o in enumerate(objs)])
    print(f"\n{pattern}: 8 scans, {len(errs)} objects: mean {100 * errs.mean():.2f} cm, "
          f"median {100 * np.median(errs):.2f} cm, max {100 * errs.max():.2f} cm")
    assert errs.mean() < bound


def test_the_scan_after_a_touch_uses_the_touched_motion_noise() -> None:
    """touched_sigma widens the motion model only for the update that follows a scan with a contact."""

    def spread_after(touched_sigma: float | None, first_hit: bool) -> float:
        pf = ParticleFilter((0.7, 0.0), (0.4, 0.3), 4000, motion_sigma=0.0, touched_sigma=touched_sigma, rng=3)
        pf.set_belief(np.tile(np.array([[0.7, 0.0]], np.float32), (4000, 1)))
        contact = (0.65, 0.0) if first_hit else None
        pf.update(ScanResult((0.55, 0.1), (0.6, 0.1), contact))  # far from the particles: weights unchanged
        before = pf.particles.std(axis=0).mean()
        pf.update(ScanResult((0.55, 0.12), (0.6, 0.12), None))
        return float(pf.particles.std(axis=0).mean() - before)

    assert spread_after(0.02, first_hit=True) == pytest.approx(0.02, rel=0.1)
    assert spread_after(0.02, first_hit=False) == pytest.approx(0.0, abs=1e-6)
    assert spread_after(None, first_hit=True) == pytest.approx(0.0, abs=1e-6)


def test_the_mode_estimate_picks_the_heavier_mode_where_the_mean_falls_between() -> None:
    pf = ParticleFilter((0.7, 0.0), (0.4, 0.3), 5000, rng=0)
    rng = np.random.default_rng(0)
    heavy = rng.normal([0.60, 0.05], 0.01, (3000, 2))
    light = rng.normal([0.80, -0.08], 0.01, (2000, 2))
    pf.set_belief(np.vstack([heavy, light]).astype(np.float32))
    mx, my = pf.mode_estimate()
    assert math.hypot(mx - 0.60, my - 0.05) < 0.003
    ex, ey = pf.estimate
    assert math.hypot(ex - 0.68, ey + 0.002) < 0.005  # the mean lies between the two


def test_the_push_after_a_touch_moves_the_belief_along_that_scan() -> None:
    """push_distance: after a touched scan every particle moves U(0, d) along the scan's direction."""

    def shift(push: float, first_hit: bool) -> np.ndarray:
        pf = ParticleFilter((0.7, 0.0), (0.4, 0.3), 4000, motion_sigma=0.0, push_distance=push, rng=3)
        pf.set_belief(np.tile(np.array([[0.7, 0.0]], np.float32), (4000, 1)))
        contact = (0.68, 0.0) if first_hit else None
        pf.update(ScanResult((0.55, 0.1), (0.55, -0.1), contact))  # a line along -y, away from the particles
        before = pf.particles.mean(axis=0)
        pf.update(ScanResult((0.85, 0.12), (0.85, -0.12), None))  # free, far away: weights unchanged
        return pf.particles.mean(axis=0) - before

    np.testing.assert_allclose(shift(0.02, True), (0.0, -0.01), atol=5e-4)  # mean of U(0, 2 cm) along -y
    np.testing.assert_allclose(shift(0.02, False), (0.0, 0.0), atol=1e-7)
    np.testing.assert_allclose(shift(0.0, True), (0.0, 0.0), atol=1e-7)
    with pytest.raises(ValueError, match="push_distance"):
        ParticleFilter((0.7, 0.0), (0.4, 0.3), 10, push_distance=-0.01)
