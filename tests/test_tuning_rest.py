"""The self-tuned PI does not hunt at rest (issue 22/27: the double-rod crane's lift and
jib rang at 9 Hz, 1.6 mm peak to peak, from t = 2 s after a 10 mm step, also with ki = 0).
At standstill the linearization's smoothed Coulomb friction adds F_c/v_s of damping that a
cycle sliding at 45 mm/s does not have; the tuning now also checks the rest point as a
creep at ±SLOWEST_MOTION averaged (``motion_margin.REST``)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import redyn
from redyn.control.motion_margin import SLOWEST_MOTION
from redyn.control.trim import trim
from redyn.plant import reuse

sys.path.insert(0, str(Path(__file__).parent))
from matrix_cells import _first_cylinder, _step_reference, model  # noqa: E402
from test_tuning_motion import _tuned_kp, closed_loop_eigenvalues  # noqa: E402

DURATION = 5.0


@pytest.fixture(scope="module")
def crane():
    return model("double_rod_crane")


@pytest.fixture(scope="module")
def run(crane):
    ref, _ = _step_reference(crane)
    return redyn.simulate(crane, controller="pi", control_period=1e-3, reference=ref,
                          duration=DURATION)


def test_no_hunting_at_rest(crane, run):
    """From 2 s on, long after the step, no cylinder rings: the motion left is the soft
    loop closing the step's last millimetres, smooth (within 0.3 mm of a quadratic in t, 0.12 now;
    the old tuning's 9 Hz cycle is 0.8 mm in amplitude) and monotone (its velocity
    reverses at under 5 % of the samples; the old cycle, about 18 times a second)."""
    late = run.t > 2.0
    t = run.t[late]
    for i in range(crane.n_act):
        d = run.d[late, i]
        residual = d - np.polyval(np.polyfit(t, d, 2), t)
        assert np.abs(residual).max() < 0.3e-3, (crane.actuator_names[i],
                                                   np.abs(residual).max())
        dd = np.diff(d)
        dd = dd[np.abs(dd) > 1e-5]        # (under 1 mm/s: the held jib's 0.06 mm transient)
        reversals = np.count_nonzero(np.diff(np.sign(dd)) != 0)
        assert reversals < 0.05 * len(d), (crane.actuator_names[i], reversals)


def test_loop_is_stable_creeping_through_rest(crane, run):
    """Linearized at the rest lengths in a creep of 4 and 10 mm/s each way (trimmed, at
    10 mm/s faster than the tuning's own creep), the loop closed by the tuned kp has
    every oil-column eigenvalue in the left half plane (the old kp: +3.2..+3.6 1/s)."""
    kp = _tuned_kp(run)
    system = reuse.plant(crane, None, None).system
    p, m = system.parameter_vector(), crane.n_act
    for i in range(m):
        for v in (SLOWEST_MOTION, -SLOWEST_MOTION, 0.01, -0.01):
            ddot = np.zeros(m)
            ddot[i] = v
            op = trim(system, run.d[0], ddot, p)
            ev = closed_loop_eigenvalues(system, op, p, kp)
            oil = ev[np.abs(ev.imag) > 1.0]
            assert oil.real.max() < 0, (crane.actuator_names[i], v, oil.real.max())
