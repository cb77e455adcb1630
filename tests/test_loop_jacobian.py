"""The carried BDF of a closed loop refreshes a stale Jacobian (native/bdf.c,
BDF_CARRY_REFRESH_ITER; issue 27): the built-in PI started at the trimmed input kept the
Jacobian of the run's start through the whole run and, once the valve saturated, needed
3.2 evaluations per period where the same motion started at zero input needs 1.8."""

import numpy as np
import pytest

import redyn
from redyn.control import PIController, simulate_closed_loop

REF = {"lift": "1.30213126 - 0.02*(1-cos(pi*t/2))",
       "horizontal": "1.48235376 + 0.03*(1-cos(pi*t/1.5))"}


@pytest.fixture(scope="module")
def runs():
    model = redyn.load_model("forging_manipulator")
    ctrl = PIController(kp=1000.0, ki=500.0)
    accurate = simulate_closed_loop(model, ctrl, 1e-3, REF, duration=12.0, rtol=1e-10)
    return simulate_closed_loop(model, ctrl, 1e-3, REF, duration=12.0), accurate


def test_evaluations_per_period_on_the_saturating_motion(runs):
    r, _ = runs
    # (the valve near saturation: 9.6 V of 10; it saturated before the PI held its integral
    # while the reference moves, control/controllers.py HOLD_SPEED)
    assert np.max(np.abs(r.u[:, 0])) > 9.0
    assert r.stats["nfev"] / 12000 < 2.4          # 3.21 before the refresh
    assert r.stats["njev"] >= 2                   # (the Jacobian was refreshed)


def test_the_refreshed_run_is_as_accurate(runs):
    r, accurate = runs
    # the same loop at rtol 1e-10: the tracking error within 20 µm (9.5 µm; 74 µm with the
    # stale Jacobian: the saturation kinks amplify the plant's error through the loop)
    assert np.max(np.abs(r.error - accurate.error)) < 2e-5
