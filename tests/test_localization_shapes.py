"""Touch localization on the shapes the disk could not hold (issue 16): the hand's footprint over a blocked
descent, a wall-side object's extent bounded by the wall, an object pushed along a line it was not felt
on, and the scan planner's predictions from the belief's own shapes within the hand's reach."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gws.app.wiring import probe_geometry, scan_sensors
from gws.behaviors.scan import clip_line
from gws.planners.measurement.disk import DiskModel, Sensor
from gws.planners.measurement.ellipse import EllipseModel
from gws.planners.measurement.geometry import footprint_overlap
from gws.planners.particle_filter import ParticleFilter
from gws.planners.scan import ScanPlanner, ScanSettings
from gws.planners.touch_observations import ScanResult

CENTER = (0.70, 0.0)
SIZE = (0.40, 0.30)
LO, HI = (0.5, -0.15), (0.9, 0.15)
HAND = scan_sensors()


def _inside_ellipse(px: np.ndarray, py: np.ndarray, cx: float, cy: float, a: float, b: float, yaw: float):
    dx, dy = px - cx, py - cy
    c, s = math.cos(yaw), math.sin(yaw)
    return ((dx * c + dy * s) / a) ** 2 + ((dy * c - dx * s) / b) ** 2 <= 1.0


def test_footprint_overlap_agrees_with_a_dense_sampling_of_the_footprint() -> None:
    rng = np.random.default_rng(3)
    rear, half = 0.15, 0.055
    # the footprint's own points: a dense grid over the rectangle behind the tip
    back, side = np.meshgrid(np.linspace(-rear, 0.0, 151), np.linspace(-half, half, 111))
    agree = 0
    for _ in range(400):
        cx, cy = rng.uniform(0.45, 0.95), rng.uniform(-0.2, 0.2)
        a = rng.uniform(0.01, 0.07)
        b = a * rng.uniform(0.2, 1.0)
        yaw = rng.uniform(-math.pi, math.pi)
        sx, sy = rng.uniform(0.55, 0.85), rng.uniform(-0.1, 0.1)
        th = rng.uniform(-math.pi, math.pi)
        ux, uy = math.cos(th), math.sin(th)
        px, py = sx + back * ux - side * uy, sy + back * uy + side * ux
        want = bool(_inside_ellipse(px, py, cx, cy, a, b, yaw).any())
        got = bool(footprint_overlap(np.float32(cx), np.float32(cy), np.float32(a), np.float32(b), np.float32(yaw),
                                     (sx, sy), (ux, uy), rear, half))
        # the grid is 1 mm fine: an ellipse that only grazes a corner may fall between its points
        if got != want:
            grown = footprint_overlap(np.float32(cx), np.float32(cy), np.float32(a), np.float32(b),
                                      np.float32(yaw), (sx, sy), (ux, uy), rear - 0.002, half - 0.002)
            assert got and not want and not grown, (cx, cy, a, b, yaw, sx, sy, th)
        agree += got == want
    assert agree >= 390


def test_a_blocked_descent_puts_the_belief_under_the_hand() -> None:
    model = EllipseModel(sensors=HAND, footprint=(0.15, 0.055))
    pf = ParticleFilter(CENTER, SIZE, 5000, model=model, rng=1)
    start, end = (0.75, 0.02), (0.55, 0.02)  # a line in -x: the hand trails towards +x

    def share_under() -> float:
        xy = pf.particles
        a, b, yaw = pf.shapes
        return float(footprint_overlap(xy[:, 0], xy[:, 1], a, b, yaw, start, (-1.0, 0.0), 0.15, 0.055,
                                       grow=HAND[0].radius).mean())

    prior = share_under()
    pf.update(ScanResult(start, end, blocked=True))
    # the others weigh miss_weight (0.1): p / (p + 0.1 (1 - p)) of the mass is left under the hand
    want = prior / (prior + 0.1 * (1 - prior))
    assert 0.25 < prior < 0.45 and share_under() == pytest.approx(want, abs=0.05)
    assert 0.74 < pf.estimate[0] < 0.85 and abs(pf.estimate[1] - 0.02) < 0.03


def test_a_blocked_descent_is_ignored_by_the_occupancy_model() -> None:
    pf = ParticleFilter(CENTER, SIZE, 500, rng=1)
    before = pf.particles.copy()
    pf.weigh(ScanResult((0.7, 0.0), (0.6, 0.0), blocked=True))
    assert np.allclose(pf.weights, 1 / 500) and np.array_equal(before, pf.particles)


def _contact_scan(model: DiskModel, x: float, y: float, r: float, start: tuple[float, float],
                  direction: tuple[float, float]) -> ScanResult:
    """The probe tip's line from ``start`` along ``direction`` until it touches the disk (x, y, r)."""
    rho = model.sensors[0].radius
    ux, uy = direction
    along = (x - start[0]) * ux + (y - start[1]) * uy
    off = (y - start[1]) * ux - (x - start[0]) * uy
    t = along - math.sqrt((r + rho) ** 2 - off * off)
    end = (start[0] + 0.4 * ux, start[1] + 0.4 * uy)
    return ScanResult(start, end, (start[0] + t * ux, start[1] + t * uy), finger=0)


def test_a_wall_side_object_is_bounded_by_the_wall() -> None:
    """A 3 cm disk against the -x wall, reachable from +x only: the contacts fix its near side, the wall
    its far side, so radius and centre are found without a line from behind it."""
    model = DiskModel(sensors=(Sensor(radius=0.008),), radius_range=(0.01, 0.07))
    x, y, r = LO[0] + 0.031, 0.02, 0.03
    pf = ParticleFilter(CENTER, SIZE, 5000, motion_sigma=0.002, model=model, rng=2)
    for dy in (-0.02, 0.0, 0.01, 0.02, -0.01, 0.0):
        pf.update(_contact_scan(model, x, y, r, (0.85, y + dy), (-1.0, 0.0)))
    radii = pf.radii
    assert np.percentile(radii, 90) < 0.042  # a bigger disk would stand through the wall
    assert math.hypot(pf.estimate[0] - x, pf.estimate[1] - y) < 0.01


@pytest.mark.parametrize("push_weight", [0.0, 0.1])
def test_an_object_pushed_along_a_line_it_was_not_felt_on_is_followed(push_weight: float) -> None:
    """A light disk, found by three contacts, is then pushed unfelt by the probe along a free line to its
    end; with pushes in the motion model the belief goes with it, without them it stays behind."""
    model = DiskModel(sensors=(Sensor(radius=0.008),), radius_range=(0.02, 0.04), push_weight=push_weight)
    x, y, r = 0.66, 0.0, 0.03
    pf = ParticleFilter(CENTER, SIZE, 5000, motion_sigma=0.002, model=model, rng=4)
    for start, u in (((0.55, -0.005), (1.0, 0.0)), ((0.85, 0.004), (-1.0, 0.0)), ((0.66, -0.14), (0.0, 1.0))):
        pf.update(_contact_scan(model, x, y, r, start, u))
    assert math.hypot(pf.estimate[0] - x, pf.estimate[1] - y) < 0.015
    # the free line: from x = 0.55 to 0.80 through the object, which ends ahead of the tip at the end
    pf.update(ScanResult((0.55, 0.0), (0.80, 0.0)))
    pushed = (0.80 + r + 0.008, 0.0)
    err_pushed = math.hypot(pf.estimate[0] - pushed[0], pf.estimate[1] - pushed[1])
    err_stayed = math.hypot(pf.estimate[0] - x, pf.estimate[1] - y)
    if push_weight > 0:
        assert err_pushed < 0.015
    else:
        assert err_stayed < 0.03 and err_pushed > 0.1


@pytest.mark.parametrize("ellipse", [False, True])
def test_the_planner_predicts_what_the_likelihood_weighs(ellipse: bool) -> None:
    """For every particle and line, the predicted first touch (sensor and travel), booked as that line's
    outcome, is a perfect match for that particle; a line predicted free, booked free, costs it nothing."""
    rng = np.random.default_rng(5)
    n = 300
    xy = rng.uniform(LO, HI, (n, 2)).astype(np.float32)
    a = rng.uniform(0.01, 0.07, n).astype(np.float32)
    if ellipse:
        model: DiskModel = EllipseModel(sensors=HAND)
        k = rng.uniform(0.2, 1.0, n).astype(np.float32)
        yaw = rng.uniform(-math.pi / 2, math.pi / 2, n).astype(np.float32)
        shape: tuple[np.ndarray, ...] = (a, k, yaw)
    else:
        model = DiskModel(sensors=HAND)
        shape = (a,)
    starts = np.array([[0.55, 0.0], [0.85, 0.05], [0.7, -0.14]], np.float32)
    ends = np.array([[0.88, 0.0], [0.52, -0.03], [0.7, 0.14]], np.float32)
    sensor, travel = model.predicted_touches(xy, shape, starts, ends)
    assert (sensor >= 0).any() and (sensor < 0).any()
    pf = ParticleFilter(CENTER, SIZE, n, motion_sigma=0.0, model=model, rng=0)
    seen = 0
    for c in range(starts.shape[0]):
        s, e = tuple(map(float, starts[c])), tuple(map(float, ends[c]))
        u = (e[0] - s[0], e[1] - s[1])
        u = (u[0] / math.hypot(*u), u[1] / math.hypot(*u))
        for i in rng.choice(n, 40, replace=False):
            pf.set_belief(xy[i:i + 1], state=tuple(v[i:i + 1] for v in shape))
            g = int(sensor[i, c])
            if g < 0:
                scan = ScanResult(s, e)
            else:
                t = float(travel[i, c])
                f = model.sensors[g]  # where sensor g is at that travel: back behind the tip, side to the left
                px = s[0] + (t - f.back) * u[0] - f.side * u[1]
                py = s[1] + (t - f.back) * u[1] + f.side * u[0]
                scan = ScanResult(s, e, (px, py), finger=g)
            factor = float(pf.likelihood(scan)[0])
            inside = (LO[0] + 0.07 < xy[i, 0] < HI[0] - 0.07) and (LO[1] + 0.07 < xy[i, 1] < HI[1] - 0.07)
            if inside:  # away from the walls, where the wall rule has no say
                assert factor == pytest.approx(1.0, abs=1e-3), (i, c, g)
                seen += 1
    assert seen > 20


def test_the_extra_lines_are_all_within_the_hands_reach() -> None:
    probe = probe_geometry()
    cfg = ScanSettings(pattern="info_gain", allow_repeats=True)

    def reach(line):
        return clip_line(line, LO, HI, probe)

    free = ScanPlanner(cfg, CENTER, SIZE, rng=0)
    unreachable = sum(reach(free.candidate(i)) is None for i in range(free.starts.shape[0]))
    assert unreachable > 10  # without it, the planner proposes lines the hand cannot sweep
    planner = ScanPlanner(cfg, CENTER, SIZE, rng=0, reach=reach)
    for i in range(planner.starts.shape[0]):
        line = planner.candidate(i)
        clipped = reach(line)
        assert clipped is not None
        assert np.allclose(clipped.start, line.start, atol=1e-5) and np.allclose(clipped.end, line.end, atol=1e-5)
    # a planner whose box the hand cannot sweep at all says so
    with pytest.raises(ValueError, match="reach"):
        ScanPlanner(cfg, CENTER, SIZE, rng=0, reach=lambda line: None)


def test_the_planner_chooses_by_the_beliefs_own_shapes() -> None:
    """A 12 x 2.4 cm bar at a known centre, its yaw either along x or along y (half the particles each): to
    a disk of the prior radius every line says nothing new, but with the particles' own shapes the best line
    passes where only one of the two orientations reaches, and it is worth about a bit (ln 2 nats)."""
    model = EllipseModel(sensors=(Sensor(radius=0.008),))
    n = 2000
    pf = ParticleFilter(CENTER, SIZE, n, model=model, rng=6)
    yaw = np.where(np.arange(n) % 2 == 0, 0.0, math.pi / 2).astype(np.float32)
    pf.set_belief(np.tile(np.array([0.70, 0.0], np.float32), (n, 1)),
                  state=(np.full(n, 0.06, np.float32), np.full(n, 0.2, np.float32), yaw))
    planner = ScanPlanner(ScanSettings(pattern="info_gain", candidate_offsets=41), CENTER, SIZE, rng=0)
    assert planner.gains(pf.particles, pf.weights).max() < 1e-6  # a disk: the outcome is the same for all
    gains = planner.gains(pf.particles, pf.weights, pf.predicted_touches)
    assert gains.max() == pytest.approx(math.log(2), abs=0.05)
    best = planner.best_line(pf.particles, pf.weights, pf.predicted_touches)
    (sx, sy), (ex, ey) = best.start, best.end
    # the line's distance from the centre: beyond the bar's half-width, within its half-length
    off = abs((0.70 - sx) * (ey - sy) - (0.0 - sy) * (ex - sx)) / math.hypot(ex - sx, ey - sy)
    assert 0.012 + 0.008 < off < 0.06 + 0.008


def test_the_initial_grasp_follows_an_elongated_footprint() -> None:
    from gws.planners.grasp_sampler import RandomGraspPolicy

    policy = RandomGraspPolicy(0.72, align_aspect=1.5, align_sigma=0.1)
    bar, round_ = (0.06, 0.015, 0.4), (0.04, 0.035, 0.4)
    rng = np.random.default_rng(0)
    along = np.array([policy(0.7, 0.0, rng=rng, footprint=bar)[0].theta for _ in range(300)])
    assert np.abs(along - 0.4).max() < 0.45 and abs(float(np.mean(along)) - 0.4) < 0.03
    # a round footprint, no footprint, or alignment off: the paper's uniform yaw, the same draws
    for fp, aspect in ((round_, 1.5), (None, 1.5), (bar, 0.0)):
        p = RandomGraspPolicy(0.72, align_aspect=aspect)
        a, b = np.random.default_rng(1), np.random.default_rng(1)
        got = [p(0.7, 0.0, rng=a, footprint=fp) for _ in range(200)]
        want = [RandomGraspPolicy(0.72)(0.7, 0.0, rng=b) for _ in range(200)]
        assert got == want
        thetas = np.array([g[0].theta for g in got])
        assert thetas.min() < -2.5 and thetas.max() > 2.5
    with pytest.raises(ValueError, match="align_aspect"):
        RandomGraspPolicy(0.72, align_aspect=0.5)


def test_localize_gives_the_footprint_of_the_ellipse_belief() -> None:
    import py_trees

    from gws.behaviors.scan import Localize

    py_trees.blackboard.Blackboard.clear()
    pf = ParticleFilter(CENTER, SIZE, 1000, model=EllipseModel(sensors=HAND), rng=0)
    pf.set_belief(pf.particles, state=(np.full(1000, 0.06, np.float32), np.full(1000, 0.25, np.float32),
                                       np.full(1000, 0.3, np.float32)))
    writer = py_trees.blackboard.Client(name="test", namespace="gws")
    writer.register_key("belief", access=py_trees.common.Access.WRITE)
    writer.register_key("footprint", access=py_trees.common.Access.READ)
    writer.belief = pf
    loc = Localize()
    loc.tick_once()
    a, b, yaw = writer.footprint
    assert a == pytest.approx(0.06) and b == pytest.approx(0.015) and yaw == pytest.approx(0.3, abs=1e-5)
    writer.belief = ParticleFilter(CENTER, SIZE, 100, model=DiskModel(sensors=HAND), rng=0)
    loc.tick_once()
    assert writer.footprint is None
