"""Scan planning: the fixed pattern's geometry, candidate lines, the geometry helper, the predictive model
and the info-gain choice of the next line."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gws.planners.particle_filter import ParticleFilter
from gws.planners.scan import (
    ScanLine,
    ScanPlanner,
    ScanSettings,
    candidate_lines,
    expected_information_gain,
    fixed_pattern,
    predicted_first_contact,
)
from gws.planners.synthetic_scan import Disk, Rectangle, first_contact, simulate_scan

CENTER = (0.70, 0.0)
SIZE = (0.40, 0.30)
LO = (CENTER[0] - SIZE[0] / 2, CENTER[1] - SIZE[1] / 2)
HI = (CENTER[0] + SIZE[0] / 2, CENTER[1] + SIZE[1] / 2)


def inside(p: tuple[float, float], margin: float) -> bool:
    eps = 1e-6
    return all(LO[k] + margin - eps <= p[k] <= HI[k] - margin + eps for k in range(2))


def line_distance(line: ScanLine, p: tuple[float, float]) -> float:
    a, b, q = np.array(line.start), np.array(line.end), np.array(p)
    t = np.clip((q - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
    return float(np.linalg.norm(a + t * (b - a) - q))


# --------------------------------------------------------------------------- fixed pattern
@pytest.mark.parametrize("axis", ["x", "y"])
@pytest.mark.parametrize("n", [1, 5, 8])
def test_fixed_pattern_geometry(axis: str, n: int) -> None:
    lines = fixed_pattern(CENTER, SIZE, n, axis=axis, margin=0.02, z=0.73)  # type: ignore[arg-type]
    assert len(lines) == n
    k = 0 if axis == "x" else 1  # along
    j = 1 - k
    for i, line in enumerate(lines):
        assert inside(line.start, 0.02) and inside(line.end, 0.02) and line.z == 0.73
        assert line.start[j] == pytest.approx(line.end[j])  # runs along the axis
        assert line.length == pytest.approx(SIZE[k] - 0.04)  # across the whole box
        assert math.copysign(1, line.end[k] - line.start[k]) == (1 if i % 2 == 0 else -1)  # alternates
    offsets = np.array([ln.start[j] for ln in lines])
    assert np.all(np.diff(offsets) > 0)
    if n > 1:
        np.testing.assert_allclose(np.diff(offsets), (SIZE[j] - 0.04) / n)  # evenly spaced strips
    assert offsets.mean() == pytest.approx(CENTER[j])


def test_fixed_pattern_without_alternation_keeps_one_direction() -> None:
    lines = fixed_pattern(CENTER, SIZE, 4, axis="y", alternate=False)
    assert all(ln.direction == pytest.approx((0.0, 1.0)) for ln in lines)


def test_planner_fixed_gives_n_scans_lines_then_none() -> None:
    planner = ScanPlanner(ScanSettings(n_scans=3), CENTER, SIZE, floor_z=0.72)
    got = [planner.next_line() for _ in range(4)]
    assert got[3] is None and all(isinstance(g, ScanLine) for g in got[:3])
    assert got[:3] == planner.fixed_lines() and got[0] is not None and got[0].z == pytest.approx(0.74)
    planner.reset()
    assert planner.next_line() == got[0]


def test_config_errors_name_the_key() -> None:
    with pytest.raises(ValueError, match="scan.pattern"):
        ScanSettings(pattern="spiral")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="scan.n_scans"):
        ScanSettings(n_scans=0)


def test_settings_made_in_code_meet_the_schema_with_its_errors(tmp_path) -> None:  # noqa: ANN001
    """One check, the schema's: settings made in code (the probe's keys included) fail as config.yaml would,
    and the one rule a spec cannot state (an angle at least) names the file when it comes from one."""
    from gws.app.config import ConfigError, load_config
    from gws.skills.probe import ProbeSettings

    assert isinstance(ScanSettings(), ProbeSettings)
    with pytest.raises(ConfigError, match=r"scan\.n_scans = 0 is out of range: expected an integer in \[1, 200\]"):
        ScanSettings(n_scans=0)
    with pytest.raises(ConfigError, match=r"scan\.speed = 0\.0 is out of range: expected a number in \[0\.005, 1\.0\]"):
        ProbeSettings(speed=0.0)
    with pytest.raises(ConfigError, match=r"scan\.candidate_angles_deg = \[\] is empty"):
        ScanSettings(candidate_angles_deg=[])
    mine = tmp_path / "mine.yaml"
    mine.write_text("scan:\n  candidate_angles_deg: []\n")
    with pytest.raises(ConfigError, match=r"mine\.yaml: scan\.candidate_angles_deg = \[\] is empty"):
        load_config(mine)


# --------------------------------------------------------------------------- candidates
def test_candidate_lines_lie_in_the_box_in_both_senses() -> None:
    angles = (0.0, 45.0, 90.0, 135.0)
    starts, ends = candidate_lines(CENTER, SIZE, angles_deg=angles, n_offsets=7, margin=0.01)
    assert starts.dtype == np.float32 and starts.shape == ends.shape and starts.shape[0] > 40
    for s, e in zip(starts, ends, strict=True):
        assert inside((float(s[0]), float(s[1])), 0.01) and inside((float(e[0]), float(e[1])), 0.01)
    d = ends - starts
    ang = {round(math.degrees(math.atan2(float(v[1]), float(v[0]))) % 360) for v in d}
    assert ang == {0, 45, 90, 135, 180, 225, 270, 315}


# --------------------------------------------------------------------------- geometry helper
def test_first_contact_with_a_disk_is_exact() -> None:
    disk = Disk((0.5, 0.0), 0.03)
    assert first_contact((0.3, 0.0), (0.7, 0.0), disk) == pytest.approx((0.47, 0.0))
    assert first_contact((0.3, 0.0), (0.7, 0.0), disk, probe_radius=0.01) == pytest.approx((0.46, 0.0))
    # grazing off-centre: x where the line y = 0.02 meets the circle of radius 0.04
    c = first_contact((0.3, 0.02), (0.7, 0.02), disk, probe_radius=0.01)
    assert c == pytest.approx((0.5 - math.sqrt(0.04**2 - 0.02**2), 0.02))
    assert first_contact((0.3, 0.05), (0.7, 0.05), disk, probe_radius=0.01) is None  # misses
    assert first_contact((0.3, 0.0), (0.45, 0.0), disk) is None  # stops short
    assert first_contact((0.5, 0.0), (0.7, 0.0), disk) == pytest.approx((0.5, 0.0))  # starts inside


def test_first_contact_with_rectangles_and_rounded_corners() -> None:
    rect = Rectangle((0.5, 0.0), (0.06, 0.04))
    assert first_contact((0.3, 0.01), (0.7, 0.01), rect, 0.008) == pytest.approx((0.462, 0.01))
    assert first_contact((0.5, 0.2), (0.5, -0.2), rect, 0.008) == pytest.approx((0.5, 0.028))
    # past the corner in y (0.02 < y < 0.028): the probe meets the rounded corner
    y = 0.025
    c = first_contact((0.3, y), (0.7, y), rect, 0.008)
    assert c == pytest.approx((0.47 - math.sqrt(0.008**2 - (y - 0.02) ** 2), y))
    # rotated by 90 degrees: the 6 cm side now lies along y
    rot = Rectangle((0.5, 0.0), (0.06, 0.04), math.pi / 2)
    assert first_contact((0.3, 0.0), (0.7, 0.0), rot) == pytest.approx((0.48, 0.0), abs=1e-9)
    # rotated by 45 degrees: a corner of the square points along -x
    sq = Rectangle((0.5, 0.0), (0.04, 0.04), math.pi / 4)
    assert first_contact((0.3, 0.0), (0.7, 0.0), sq) == pytest.approx((0.5 - 0.02 * math.sqrt(2), 0.0))


def test_simulate_scan_builds_the_result() -> None:
    line = ScanLine((0.3, 0.0), (0.7, 0.0), 0.74)
    hit = simulate_scan(line, Disk((0.5, 0.0), 0.03), 0.0)
    assert hit.hit and hit.contact == pytest.approx((0.47, 0.0)) and hit.start == line.start
    miss = simulate_scan(line, Disk((0.5, 0.1), 0.03), 0.0)
    assert not miss.hit and miss.free_end == line.end
    rng = np.random.default_rng(0)
    noisy = simulate_scan(line, Disk((0.5, 0.0), 0.03), 0.0, contact_noise=0.002, rng=rng)
    assert noisy.contact is not None and noisy.contact[1] == 0.0 and noisy.contact[0] != pytest.approx(0.47)


def test_predicted_first_contact_matches_the_geometry_helper() -> None:
    rng = np.random.default_rng(0)
    particles = (np.array(LO) + rng.random((300, 2)) * np.array(SIZE)).astype(np.float32)
    starts, ends = candidate_lines(CENTER, SIZE, n_offsets=5)
    t = predicted_first_contact(particles, starts, ends, 0.038)
    assert t.shape == (300, starts.shape[0]) and t.dtype == np.float32
    for i in range(0, 300, 37):
        for c in range(0, starts.shape[0], 7):
            s, e = starts[c].astype(float), ends[c].astype(float)
            ref = first_contact(s, e, Disk((float(particles[i, 0]), float(particles[i, 1])), 0.038))
            if ref is None:
                assert np.isinf(t[i, c])
            else:
                assert t[i, c] == pytest.approx(float(np.hypot(*(np.array(ref) - s))), abs=1e-5)


# --------------------------------------------------------------------------- information gain
def blob(center: tuple[float, float], n: int = 3000, std: float = 0.01, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (np.array(center) + std * rng.standard_normal((n, 2))).astype(np.float32)


def test_info_gain_picks_a_line_through_the_belief_mass() -> None:
    planner = ScanPlanner(ScanSettings(pattern="info_gain"), CENTER, SIZE, rng=0)
    for c in [(0.58, 0.08), (0.82, -0.09), (0.70, 0.0)]:
        line = planner.best_line(blob(c))
        # the line passes within an object radius of the blob: its outcome is uncertain
        assert line_distance(line, c) < planner.config.object_radius + planner.config.probe_radius
        gains = planner.last_gains
        assert gains is not None
        # lines far from the blob (empty space) are worth nothing: the outcome is surely "free"
        far = [i for i in range(len(gains)) if line_distance(planner.candidate(i), c) > 0.08]
        assert far and np.max(gains[far]) < 1e-9 < gains.max()


def test_info_gain_is_the_outcome_entropy() -> None:
    starts = np.array([[0.0, 0.0]], np.float32)
    ends = np.array([[1.0, 0.0]], np.float32)
    # half the mass on the line at x = 0.5 (a hit), half far off (free): one bit
    particles = np.array([[0.5, 0.0], [0.5, 0.5]], np.float32)
    g = expected_information_gain(particles, None, starts, ends, radius=0.05, bin_size=0.02)
    assert g[0] == pytest.approx(math.log(2))
    g = expected_information_gain(particles, np.array([1.0, 0.0], np.float32), starts, ends, radius=0.05)
    assert g[0] == pytest.approx(0.0)


def test_info_gain_planner_needs_particles_and_does_not_repeat_lines() -> None:
    planner = ScanPlanner(ScanSettings(pattern="info_gain", n_scans=5), CENTER, SIZE, rng=0)
    with pytest.raises(ValueError, match="particles"):
        planner.next_line()
    pf = ParticleFilter(CENTER, SIZE, 3000, rng=0)
    lines = [planner.next_line(pf.particles, pf.weights) for _ in range(5)]
    assert len({(ln.start, ln.end) for ln in lines if ln is not None}) == 5
    assert planner.next_line(pf.particles) is None
