"""SimTactileSensors: pad frame and sign, the even sample clock, the noise model, tare, determinism."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from gws.app.config import load_config
from gws.sim_backend.sim_robot import make_sim_robot


def _robot(seed: int = 0, gravity: float | None = None, **sensors):
    cfg = load_config()
    if sensors:
        cfg = cfg.with_overrides(sensors=sensors)
    if gravity is not None:
        cfg = cfg.with_overrides(physics={"gravity": gravity})
    r = make_sim_robot(cfg, seed=seed)
    r.connect()
    return r


@pytest.fixture
def quiet_robot():
    """No gravity, no noise, bias or quantisation: the reading is the contact force itself."""
    r = _robot(gravity=0.0, noise_std=0.0, bias_std=0.0, quantization=0.0)
    yield r
    r.extras["world"].close()


def _press(robot, finger: int, push: float, lateral: tuple[float, float]) -> np.ndarray:
    """Presses a free block onto pad ``finger`` with ``push`` N along -z_pad plus ``lateral`` N along the
    pad's x and y; returns the reading after 0.6 s."""
    w = robot.extras["world"]
    c = w.client
    body = robot.extras["gripper_body"]
    pad = body.pad_links[finger]
    pos, orn = c.getLinkState(body.body_id, pad)[4:6]
    rot = np.array(c.getMatrixFromQuaternion(orn)).reshape(3, 3)
    x_pad, y_pad, z_pad = rot[:, 0], rot[:, 1], rot[:, 2]
    half = [0.01, 0.01, 0.005]
    centre = np.array(pos) + z_pad * (0.003 + half[2] + 2e-4)
    col = c.createCollisionShape(p.GEOM_BOX, halfExtents=half)
    block = c.createMultiBody(0.05, col, -1, centre.tolist(), orn)
    c.changeDynamics(block, -1, lateralFriction=1.0, linearDamping=0.5, angularDamping=0.5)
    force = (-push * z_pad + lateral[0] * x_pad + lateral[1] * y_pad).tolist()

    # pybullet clears external forces after every stepSimulation: push before each physics step, not once
    # per control tick (a pre-step callback would push during the first of the tick's sub-steps only)
    step = c.stepSimulation

    def push_then_step() -> None:
        bpos = c.getBasePositionAndOrientation(block)[0]
        c.applyExternalForce(block, -1, force, bpos, p.WORLD_FRAME)
        step()

    c.stepSimulation = push_then_step
    try:
        robot.clock.sleep(0.6)
    finally:
        c.stepSimulation = step
    values = np.mean([s.values for s in robot.sensors.read()[-10:]], axis=0)
    c.removeBody(block)
    robot.clock.sleep(0.05)
    return values.reshape(3, 4)


def test_press_reads_along_plus_z_with_the_right_magnitude(quiet_robot) -> None:
    for finger in (0, 1):
        v = _press(quiet_robot, finger, 5.0, (0.0, 0.0))
        F, fx, fy, fz = v[finger]
        assert fz == pytest.approx(5.0, rel=0.05)
        assert abs(fx) < 0.25 and abs(fy) < 0.25
        assert F == pytest.approx(5.0, rel=0.05)
        others = [i for i in range(3) if i != finger]
        assert np.abs(v[others]).max() < 1e-6  # the other pads read exactly zero


def test_lateral_push_shows_up_in_x_and_y(quiet_robot) -> None:
    v = _press(quiet_robot, 0, 5.0, (1.5, 0.0))[0]
    # the reported vector is the force the pad exerts: opposite to the push on the block
    assert v[1] == pytest.approx(-1.5, abs=0.2) and abs(v[2]) < 0.2 and v[3] == pytest.approx(5.0, rel=0.05)
    v = _press(quiet_robot, 0, 5.0, (0.0, -1.0))[0]
    assert abs(v[1]) < 0.2 and v[2] == pytest.approx(1.0, abs=0.2) and v[3] == pytest.approx(5.0, rel=0.05)
    assert v[0] == pytest.approx(np.sqrt(26.0), rel=0.05)


def test_samples_fall_on_an_even_100_hz_clock() -> None:
    r = _robot()
    try:
        r.sensors.read()
        r.clock.sleep(1.0)
        t = np.array([s.t for s in r.sensors.read()])
        assert len(t) == 101  # 0.00 .. 1.00 inclusive (connected at t = 0)
        k = np.round(t * 100.0)
        assert np.all(t == k / 100.0)  # exactly k / rate
        assert np.all(np.diff(k) == 1)
        assert r.sensors.read() == []  # drained
        assert r.sensors.latest().t == t[-1]
    finally:
        r.extras["world"].close()


def test_noise_std_matches_the_config_and_tare_zeroes() -> None:
    r = _robot(seed=5, noise_std=0.2, bias_std=0.3)
    try:
        r.clock.sleep(0.1)
        r.sensors.read()
        r.clock.sleep(4.0)
        xyz = np.array([s.values for s in r.sensors.read()]).reshape(-1, 3, 4)[:, :, 1:].reshape(-1, 9)
        assert xyz.std(axis=0) == pytest.approx(np.full(9, 0.2), rel=0.15)
        assert np.abs(xyz.mean(axis=0)).max() > 0.1  # the bias (0.3 N std) is there before tare
        r.sensors.tare()
        r.clock.sleep(2.0)
        xyz = np.array([s.values for s in r.sensors.read()]).reshape(-1, 3, 4)[:, :, 1:].reshape(-1, 9)
        assert np.abs(xyz.mean(axis=0)).max() < 0.25  # 0.2 / sqrt(10) per axis left: 4 sigma
    finally:
        r.extras["world"].close()


def test_readings_are_deterministic_given_the_seed() -> None:
    runs = []
    for seed in (7, 7, 8):
        r = _robot(seed=seed)
        try:
            r.clock.sleep(0.5)
            runs.append(np.array([s.values for s in r.sensors.read()]))
        finally:
            r.extras["world"].close()
    assert np.array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def _row(body_b: int, link_a: int, fn: float, normal=(0.0, 0.0, 1.0), f1: float = 0.0, f2: float = 0.0) -> tuple:
    """One getContactPoints row, in pybullet's layout, with the gripper (body 1) as body A."""
    return (0, 1, body_b, link_a, -1, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), normal, -1e-4, fn,
            f1, (1.0, 0.0, 0.0), f2, (0.0, 1.0, 0.0))


def test_pad_forces_sum_each_pads_rows_of_other_bodies_in_the_pads_world_frame() -> None:
    """Normal force along the normal plus both frictions along their directions, per pad; rows of other links,
    and of the hand against itself, do not count; None when no pad touches anything."""
    from gws.sim_backend.tactile import pad_forces_world

    pads = {10: 0, 20: 1, 30: 2}
    rows = (_row(5, 10, 2.0), _row(5, 20, 1.0, f1=0.5), _row(5, 20, 1.0, normal=(0.0, 1.0, 0.0), f2=0.25),
            _row(5, 99, 7.0), _row(1, 30, 9.0))  # a link without a pad, the hand itself
    assert pad_forces_world(rows, 1, pads) == [[0.0, 0.0, 2.0], [0.5, 1.25, 1.0], [0.0, 0.0, 0.0]]
    assert pad_forces_world(rows, 5, pads) == [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 9.0]]  # body 5's view
    assert pad_forces_world(rows[3:4], 1, pads) is None and pad_forces_world((), 1, pads) is None
