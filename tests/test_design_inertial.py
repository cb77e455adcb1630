"""Designing for inertial parameters (issue 24, point 4): a short plan for the excavator's
payload mass with two frictions predicts finite standard errors, and a synthetic rig run
of that plan, identified, achieves them (estimates within 2σ of the truth, achieved σ
within a factor 1.5 of the predicted)."""

from __future__ import annotations

import numpy as np
import pytest

import redyn
from redyn.plant.inputs import TableInput

pytestmark = pytest.mark.usefixtures("shared_cache")   # tests/conftest.py

FIT = ["payload.mass", "boom.coulomb_friction", "arm.coulomb_friction"]
NOMINAL = {"payload.mass": 900.0}                    # the design's (and the fit's) start
HOLD = 8e6                                           # Pa, rod pressure holding the payload


@pytest.fixture(scope="module")
def excavator():
    return redyn.load_model("excavator")


@pytest.fixture(scope="module")
def plan(excavator):
    return redyn.design_experiment(excavator, 2.0, 0.01, fit=FIT, parameters=NOMINAL,
                                   sets=0, initial_rod_pressure=HOLD)


def test_a_plan_for_the_payload_mass_predicts_finite_errors(plan):
    assert plan.names == tuple(FIT) and plan.limits_ok, plan.violations
    assert np.all(np.isfinite(plan.std_errors)) and np.all(plan.std_errors > 0)
    assert plan.units[0] == "kg" and plan.std_errors[0] < 0.01 * NOMINAL["payload.mass"]
    assert np.all(np.abs(plan.u) <= 10.0 + 1e-9)


def test_synth_and_identify_of_the_plan_achieve_its_errors(excavator, plan):
    inputs = {a: TableInput(plan.t, plan.u[:, j], "the plan")
              for j, a in enumerate(excavator.actuator_names)}
    system = redyn.HydraulicSystem(excavator)
    nominal = dict(zip(system.parameter_names, system.parameter_vector(NOMINAL)))
    truth = {"payload.mass": 1000.0, "boom.coulomb_friction": 1.2 * nominal[FIT[1]],
             "arm.coulomb_friction": 0.85 * nominal[FIT[2]]}
    meas, _ = redyn.synthesize(excavator, seed=1, spool=None, inputs=inputs,
                               sample_period=0.01, duration=plan.excitation.duration,
                               parameters=truth, initial_rod_pressure=HOLD)
    fit = redyn.identify(excavator, meas, fit=FIT, starts=1, parameters=NOMINAL)
    assert fit.chi2_per_dof < 1.5, fit.chi2_per_dof
    err = (fit.values - np.array([truth[n] for n in FIT])) / plan.std_errors
    assert np.all(np.abs(err) < 2.0), dict(zip(FIT, err))
    ratio = fit.std_errors / plan.std_errors
    assert np.all((ratio > 1 / 1.5) & (ratio < 1.5)), dict(zip(FIT, ratio))
