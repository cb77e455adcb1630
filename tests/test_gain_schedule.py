"""The self-tuned PI's gain by the direction of the reference's motion (issue 22): an
asymmetric cylinder's loop allows several times the gain extending (the forging
manipulator's lift: critical 289 V/m retracting at 16 mm/s, ~790 extending at 31 mm/s),
so kp_extending / kp_retracting are each capped on that direction's own motions, kp
(at rest) on the rest point and every motion."""

from __future__ import annotations

import numpy as np
import pytest

import redyn
from redyn.control import PIController
from redyn.control.controllers import HOLD_SPEED
from redyn.control.demo import DEMANDING
from redyn.control.linearize import linearize
from redyn.control.trim import trim
from redyn.control.tuning import GAIN_MARGIN, tune
from redyn.plant import reuse

# The demonstration's fastest speeds by hand: lift 0.02 (π/2), horizontal 0.03 (π/1.5) m/s.
FASTEST = np.array([0.02 * np.pi / 2, 0.03 * np.pi / 1.5])


@pytest.fixture(scope="module")
def system(forging):
    return reuse.plant(forging, None, None).system


@pytest.fixture(scope="module")
def tuned(forging, system):
    p = system.parameter_vector()
    r = redyn.simulate(forging, controller="pi", control_period=1e-3, reference=DEMANDING,
                       duration=0.01)
    return tune(system, r.z[0], r.u[0], p, 1e-3, velocity_range=(-FASTEST, FASTEST)), r


def test_direction_gains_are_stable_in_their_own_motion(forging, system, tuned):
    """Linearized in steady motion at the fastest speed each way (trimmed: independent of
    the tuning's checks), the loop with the moving cylinder at its direction's gain and the
    other at its rest gain decays, also with that gain raised by most of the margin; the
    lift's extending gain is well above its retracting one (the point of the schedule)."""
    t, r = tuned
    assert t.kp_extending[0] > 2 * t.kp_retracting[0]
    assert np.all(t.kp_extending >= t.kp) and np.all(t.kp_retracting >= t.kp)
    p, names, m = system.parameter_vector(), system.state_names(), forging.n_act
    Cd = np.zeros((m, system.n_z))
    for i, a in enumerate(forging.actuator_names):
        Cd[i, names.index(f"d_{a}")] = 1.0
    for i in range(m):
        for sign, gains in ((1, t.kp_extending), (-1, t.kp_retracting)):
            ddot = np.zeros(m)
            ddot[i] = sign * FASTEST[i]
            op = trim(system, r.d[0], ddot, p)
            lin = linearize(system, op.z, op.u, p)
            for factor in (1.0, 0.9 * GAIN_MARGIN):
                k = t.kp.copy()
                k[i] = gains[i] * factor
                ev = np.linalg.eigvals(lin.A - lin.B @ np.diag(k) @ Cd)
                assert ev.real.max() < 1e-3, (forging.actuator_names[i], sign, factor)


def test_law_applies_the_gain_of_the_direction(forging):
    """Given gains by direction, the compiled PI applies kp_extending while ḋ_ref > 0,
    kp_retracting while ḋ_ref < 0, kp at rest: u = k e at every sample (ki = 0, no
    deadband jump, the valve inside its range)."""
    ctrl = PIController(kp=100.0, ki=0.0, kp_extending=[300.0, 250.0],
                        kp_retracting=[50.0, 60.0], deadband_compensation=False)
    ref = {"lift": "1.30213126 + 0.01*sin(pi*t)", "horizontal": "1.48235376"}
    r = redyn.simulate(forging, controller=ctrl, control_period=1e-3, reference=ref,
                       duration=2.0, output_period=1e-3)
    t = r.t[:-1]
    v = 0.01 * np.pi * np.cos(np.pi * t)
    e, u = r.error[:-1, 0], r.u[:-1, 0]
    for mask, k in ((v > 2 * HOLD_SPEED, 300.0), (v < -2 * HOLD_SPEED, 50.0)):
        ok = mask & (np.abs(u) < 9.0)
        assert ok.sum() > 300
        np.testing.assert_allclose(u[ok], k * e[ok], rtol=1e-6, atol=1e-9)
    held = np.abs(r.u[:-1, 1] - 100.0 * r.error[:-1, 1])
    assert held.max() < 1e-6                  # the horizontal cylinder rests: kp


def test_schedule_tracks_the_demonstration_closer(forging):
    """The demonstration (12 s): with the schedule the PI's RMS errors are below the
    unscheduled tuning's (14.25 / 11.62 mm, docs/tuning-in-motion.md) — the extending
    halves are tracked with the larger gain — and no valve sits at its limit."""
    r = redyn.simulate(forging, controller="pi", control_period=1e-3, reference=DEMANDING,
                       duration=12.0)
    track = r.tracking()
    assert track["lift"]["rms"] < 13.5e-3 and track["horizontal"]["rms"] < 10.5e-3, track
    assert np.all(np.abs(r.u[:-1]) < 10.0)
