"""The target and speed limits every Arm backend shares (hal/limits.py)."""

from __future__ import annotations

import math

import pytest

from gws.app.config import load_config
from gws.hal.errors import MotionError
from gws.hal.limits import box_bounds, check_target, checked_speed


def test_targets_in_the_box_and_band_pass_and_others_are_named() -> None:
    cfg = load_config()
    ws, safety = cfg.workspace, cfg.safety
    x0, x1, y0, y1 = box_bounds(ws)
    assert (x0, x1, y0, y1) == pytest.approx((0.5, 0.9, -0.15, 0.15))
    z = ws.table_height + 0.1
    check_target(0.7, 0.0, z, workspace=ws, safety=safety, device="arm")
    check_target(x0 - 0.001, y1 + 0.001, z, workspace=ws, safety=safety, device="arm")  # a nudged palm
    with pytest.raises(MotionError, match=r"outside the box \[0.500, 0.900\]"):
        check_target(x0 - 0.003, 0.0, z, workspace=ws, safety=safety, device="arm")
    with pytest.raises(MotionError, match="palm height"):
        check_target(0.7, 0.0, ws.table_height + safety.max_palm_height + 0.01, workspace=ws, safety=safety,
                     device="arm")
    with pytest.raises(MotionError, match="not finite"):
        check_target(math.nan, 0.0, z, workspace=ws, safety=safety, device="arm")


def test_speeds_are_capped_and_must_be_positive() -> None:
    safety = load_config().safety
    assert checked_speed(None, 0.1, safety, "arm") == pytest.approx(0.1)
    assert checked_speed(99.0, 0.1, safety, "arm") == pytest.approx(safety.max_speed)
    for bad in (0.0, -1.0, math.inf):
        with pytest.raises(MotionError, match="positive"):
            checked_speed(bad, 0.1, safety, "arm")


def test_finite_samples_passes_good_samples_and_faults_on_nan_or_inf() -> None:
    import numpy as np

    from gws.hal.errors import DeviceFault
    from gws.hal.limits import finite_samples
    from gws.hal.types import TactileSample

    good = [TactileSample(0.01 * i, np.zeros(12, np.float32)) for i in range(3)]
    assert finite_samples(good) is good and finite_samples([]) == []
    for bad_value in (np.nan, np.inf, -np.inf):
        values = np.zeros(12, np.float32)
        values[7] = bad_value
        with pytest.raises(DeviceFault, match="sensors: a fingertip sample at t = 0.020 s is not finite"):
            finite_samples([*good[:2], TactileSample(0.02, values)])


def test_the_stall_watch_faults_after_its_limit_without_samples() -> None:
    import numpy as np

    from gws.hal.errors import DeviceTimeout
    from gws.hal.limits import StallWatch
    from gws.hal.types import TactileSample

    w = StallWatch(10.0, limit_s=0.5)
    one = [TactileSample(10.0, np.zeros(12, np.float32))]
    assert w.feed([], 10.4) == [] and w.feed(one, 10.45) == one  # a gap under the limit, then samples again
    assert w.feed([], 10.9) == []  # 0.45 s since the last sample
    with pytest.raises(DeviceTimeout, match="sensors: no fingertip sample for 0.51 s"):
        w.feed([], 10.96)
