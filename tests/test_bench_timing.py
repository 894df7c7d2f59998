"""The timers the simulator benchmark splits its overhead with (bench/_timing.py), on real grasps: the device
callbacks' time lies inside the loop's time outside physics, the nested sensor model is taken out of the
sensors' callback, nothing is counted while paused, and the devices' own methods come back afterwards."""

from __future__ import annotations

from collections.abc import Callable
from types import ModuleType

from gws.sim_backend.finger_control import FingerController
from gws.sim_backend.tactile import SimTactileSensors
from gws.sim_backend.wrist import SimWristArm


def test_callback_timer_splits_the_loop_outside_physics_by_device(bench_script: Callable[[str], ModuleType]) -> None:
    bench = bench_script("bench_sim")
    timing = bench_script("_timing")
    originals = {(cls, name): cls.__dict__[name] for cls, name in
                 ((FingerController, "_control"), (FingerController, "_control_closing"), (SimWristArm, "_on_step"),
                  (SimWristArm, "_on_sub_step"), (SimTactileSensors, "_on_step"), (SimTactileSensors, "_emit"))}
    cb, api = timing.CallbackTimer(), timing.ApiTimer()
    with api.installed(), cb.installed():
        assert SimTactileSensors.__dict__["_on_step"] is not originals[(SimTactileSensors, "_on_step")]
        rows = bench.measure(("metal-can",), 2, 0, (), (api, cb))
    for (cls, name), fn in originals.items():
        assert cls.__dict__[name] is fn, f"{cls.__name__}.{name} not restored"
    (row,) = rows
    assert row.grasps == 2
    outside_physics = row.wall_s - row.step_s
    parts = cb.exclusive()
    assert set(parts) == set(cb.PARTS)
    assert all(v > 0 for v in parts.values()), parts
    # the sensors' callback contains the sensor model: exclusive = inclusive - nested, both positive
    assert parts["sensors"] == cb.seconds["sensors"] - cb.seconds["sensor model (per sample)"]
    assert 0 < parts["sensors"] < cb.seconds["sensors"]
    # no callback steps the physics: all of them fit in the time outside stepSimulation, with the rest of the
    # loop (the interaction, placements) left over
    assert sum(parts.values()) < outside_physics
    # one count per call: the sensors' callback runs every 240 Hz tick, the sensor model at each 100 Hz sample
    assert 2.2 < cb.calls["sensors"] / cb.calls["sensor model (per sample)"] < 2.6
    # and the pybullet calls made inside the callbacks were counted by the other timer in the same run
    assert api.calls["getContactPoints"] > 0 and api.calls["getJointStates"] > 0


def test_callback_timer_counts_nothing_while_paused(bench_script: Callable[[str], ModuleType]) -> None:
    timing = bench_script("_timing")
    from gws.app.config import load_config
    from gws.app.wiring import SimSession

    cb = timing.CallbackTimer()
    with cb.installed():
        session = SimSession(load_config(), gui=False, seed=3, objects=None)
        session.start()
        try:
            cb.paused = True
            session.robot.clock.sleep(0.2)
            assert sum(cb.seconds.values()) == 0.0
            cb.paused = False
            session.robot.clock.sleep(0.2)
            counted = dict(cb.seconds)
            assert counted["sensors"] > 0 and counted["sensor model (per sample)"] > 0
            assert counted["gripper controller"] > 0 and counted["wrist"] > 0
        finally:
            session.close()
    # the wrapped callbacks compared equal to the devices' bound methods, so closing unregistered them all
    world = session.world
    assert world._pre == [] and world._post == [] and world._sub == []
