"""The disk measurement model (beyond the paper): particles are object disks with a radius; contacts are
the object's surface, felt by any of the hand's sensors; sensor resetting after an unexplained contact."""

from __future__ import annotations

import numpy as np
import pytest

from gws.planners.measurement.disk import DiskModel, Sensor, disk_likelihood, disks_touching
from gws.planners.particle_filter import ParticleFilter
from gws.planners.scan import ScanLine, ScanPlanner, ScanSettings, localize
from gws.planners.synthetic_scan import Disk, Rectangle, simulate_scan
from gws.planners.touch_observations import ScanResult

CENTER = (0.70, 0.0)
SIZE = (0.40, 0.30)
PROBE_R = 0.008
HAND = (Sensor(0.0, 0.0, PROBE_R), Sensor(0.116, -0.033, 0.01), Sensor(0.116, 0.033, 0.01))


def test_a_disk_touched_where_it_is_predicted_keeps_full_weight_and_others_lose() -> None:
    model = DiskModel(sensors=(Sensor(radius=PROBE_R),))
    scan = ScanResult((0.5, 0.0), (0.9, 0.0), (0.66, 0.0))
    #   consistent: r 3 cm, centre 3.8 cm past the contact | too far ahead | beside the line (never touched)
    xy = np.array([[0.698, 0.0], [0.75, 0.0], [0.70, 0.06]], np.float32)
    r = np.array([0.03, 0.03, 0.03], np.float32)
    f = disk_likelihood(xy, r, scan, model)
    assert f[0] == pytest.approx(1.0, abs=1e-3)
    assert f[1] == pytest.approx(model.stray_weight)  # touched 5 cm later than felt: not this disk
    assert f[2] == pytest.approx(model.stray_weight)
    # the same disk grown to 5 cm would be touched 2 cm before the stop: 3.3 sigma off, the floor
    assert disk_likelihood(xy[:1], np.array([0.05], np.float32), scan, model)[0] == pytest.approx(
        model.stray_weight)


def test_a_free_scan_down_weights_disks_it_would_have_touched_including_beside_it() -> None:
    model = DiskModel(sensors=(Sensor(radius=PROBE_R),))
    scan = ScanResult((0.5, 0.0), (0.9, 0.0), None)
    xy = np.array([[0.7, 0.03], [0.7, 0.03], [0.7, 0.1], [0.45, 0.0]], np.float32)
    r = np.array([0.03, 0.01, 0.03, 0.03], np.float32)
    f = disk_likelihood(xy, r, scan, model)
    # a 3 cm disk 3 cm off the line is touched; a 1 cm one is not; far beside or behind the start: untouched
    assert f.tolist() == pytest.approx([model.miss_weight, 1.0, 1.0, 1.0])


def test_a_touch_felt_by_a_trailing_sensor_places_the_disk_beside_and_ahead_of_that_sensor() -> None:
    model = DiskModel(sensors=HAND)
    # finger C (left, 11.6 cm behind the tip) stopped at x = 0.70, y = 0.033: its own contact point
    scan = ScanResult((0.5, 0.0), (0.9, 0.0), (0.70, 0.033), finger=2)
    xy, r = disks_touching(scan, model, 2000, np.random.default_rng(0))
    f = disk_likelihood(xy, r, scan, model)
    grown = r + HAND[2].radius
    dist = np.hypot(xy[:, 0] - 0.70, xy[:, 1] - 0.033)
    assert np.allclose(dist, grown, atol=1e-4)  # each touches the contact point exactly
    assert np.all(xy[:, 0] >= 0.70 - 1e-6)  # and lies ahead of it
    # the probe tip passed 11.6 cm further along at y = 0 without a touch: disks it crosses lose weight
    crossing = np.abs(xy[:, 1]) < r + PROBE_R
    assert np.all(f[crossing & (xy[:, 0] < 0.80)] <= model.miss_weight + 1e-6)


def test_the_filter_finds_the_radius_from_contacts_on_both_sides() -> None:
    disk = Disk((0.72, 0.01), 0.045)
    pf = ParticleFilter(CENTER, SIZE, 5000, model=DiskModel(sensors=(Sensor(radius=PROBE_R),)), rng=3)
    for k, y in enumerate(np.linspace(-0.12, 0.12, 10)):
        a, b = ((0.51, y), (0.89, y)) if k % 2 == 0 else ((0.89, y), (0.51, y))
        pf.update(simulate_scan(ScanLine(a, b), disk, PROBE_R))
    assert np.hypot(pf.estimate[0] - 0.72, pf.estimate[1] - 0.01) < 0.01
    assert pf.radii is not None and abs(float(np.mean(pf.radii)) - 0.045) < 0.01


def test_an_object_moved_unfelt_is_found_again_by_sensor_resetting() -> None:
    """The belief is sure of one place (the object was there); the object is now 12 cm away and a scan
    touches it there: with resetting the estimate follows the touch, without it the belief stays put."""
    def run(inject: float) -> ParticleFilter:
        model = DiskModel(sensors=(Sensor(radius=PROBE_R),), inject=inject)
        pf = ParticleFilter(CENTER, SIZE, 4000, model=model, rng=1)
        pf.set_belief(np.random.default_rng(2).normal((0.62, -0.05), 0.004, (4000, 2)))
        for y in (-0.02, 0.0, 0.02):  # contacts on the left face of a 3 cm disk at (0.75, 0.0)
            x = 0.75 - np.sqrt((0.03 + PROBE_R) ** 2 - y * y)
            pf.update(ScanResult((0.52, y), (0.88, y), (x, y)))
        return pf

    moved, stuck = run(0.3), run(0.0)
    assert moved.injected >= 1 and stuck.injected == 0
    assert np.hypot(moved.estimate[0] - 0.75, moved.estimate[1]) < 0.015
    assert np.hypot(stuck.estimate[0] - 0.75, stuck.estimate[1]) > 0.08


def objects(n: int, seed: int = 7) -> list[Disk | Rectangle]:
    """Disks and rotated rectangles of 1.5-6 cm half-size: wider than the occupancy model's fixed offset."""
    rs = np.random.default_rng(seed)
    out: list[Disk | Rectangle] = []
    for k in range(n):
        r = rs.uniform(0.015, 0.06)
        pos = (CENTER[0] + rs.uniform(-SIZE[0] / 2 + r + 0.01, SIZE[0] / 2 - r - 0.01),
               CENTER[1] + rs.uniform(-SIZE[1] / 2 + r + 0.01, SIZE[1] / 2 - r - 0.01))
        out.append(Disk(pos, r) if k % 2 == 0 else Rectangle(pos, (2 * r, 1.4 * r), rs.uniform(0, np.pi)))
    return out


def test_objects_of_many_sizes_are_localized_and_disks_sized() -> None:
    """24 disks and rectangles of 1.5-6 cm, 8 fixed-pattern scans with a single probe: the centre within
    1.5 cm on average (the occupancy model's tuned offset does about as well here; the disk
    model's gain is on the simulated hand, docs/localization.md#measured), and each disk's radius within 1.5 cm."""
    errs, radius_errs = [], []
    for k, obj in enumerate(objects(24)):
        planner = ScanPlanner(ScanSettings(n_scans=8, probe_radius=PROBE_R, margin=0.015), CENTER, SIZE, rng=k)
        pf = ParticleFilter(CENTER, SIZE, 5000, model=DiskModel(sensors=(Sensor(radius=PROBE_R),)), rng=k)
        localize(planner, pf, lambda line, o=obj: simulate_scan(line, o, PROBE_R))
        errs.append(float(np.hypot(pf.estimate[0] - obj.center[0], pf.estimate[1] - obj.center[1])))
        if isinstance(obj, Disk):
            assert pf.radii is not None
            radius_errs.append(abs(float(np.mean(pf.radii)) - obj.radius))
    print(f"\n24 objects of 1.5-6 cm, 8 scans: mean error {100 * np.mean(errs):.2f} cm, "
          f"radius error {100 * np.median(radius_errs):.2f} cm (median)")
    assert np.mean(errs) < 0.015
    assert np.median(radius_errs) < 0.01 and max(radius_errs) < 0.015


def test_disk_model_rejects_bad_settings_and_a_finger_it_does_not_have() -> None:
    with pytest.raises(ValueError, match="radius_range"):
        DiskModel(radius_range=(0.05, 0.01))
    with pytest.raises(ValueError, match="inject"):
        DiskModel(inject=1.0)
    with pytest.raises(ValueError, match="finger 3"):
        disk_likelihood(np.zeros((1, 2), np.float32), np.ones(1, np.float32) * 0.02,
                        ScanResult((0, 0), (1, 0), (0.5, 0), finger=3), DiskModel(sensors=HAND))


def test_a_disk_through_a_box_wall_is_down_weighted() -> None:
    model = DiskModel(sensors=(Sensor(radius=PROBE_R),), radius_range=(0.04, 0.04))
    pf = ParticleFilter(CENTER, SIZE, 3, model=model, rng=0)
    # 4 cm disks: clear of the walls, 2 cm through the -x wall (x = 0.50), 4 mm into it (within tolerance)
    pf.set_belief(np.array([[0.70, 0.0], [0.52, 0.0], [0.536, 0.0]]))
    f = pf.likelihood(ScanResult((0.6, 0.14), (0.8, 0.14), None))  # a free line that meets none of them
    assert f.tolist() == pytest.approx([1.0, model.miss_weight, 1.0])
