"""Identification of an underactuated machine (issue 22): the luffing boom with its
pendulum load, fitted in joint space to the cylinder lengths the record measures.
Checked: the rest configuration against the hanging pendulum by hand, the exact
Jacobian of the residuals (forward sensitivities through d = d(q)) against central
differences, and the recovery of a perturbed parameter."""

from __future__ import annotations

import math

import numpy as np
import pytest

import redyn
from redyn.identification.joint_space import rest_configuration
from redyn.identification.sensitivities import Problem


@pytest.fixture(scope="module")
def boom():
    return redyn.load_model("luffing_boom")


@pytest.fixture(scope="module")
def record(boom):
    truth = {"lift.coulomb_friction": 1.3 * 1500.0}
    m, _ = redyn.synthesize(boom, seed=3, spool=None, duration=1.5, sample_period=0.01,
                            parameters=truth)
    return m, truth


def test_rest_configuration_hangs_the_load_straight_down(boom):
    d0 = boom.kinematics(np.radians([25.0, -90.0]))[0] + 0.004
    q, f = rest_configuration(boom, d0, np.radians([20.0, -80.0]))
    assert q[1] == pytest.approx(-math.pi / 2, abs=1e-9)       # the pendulum hangs
    d, J, _ = boom.kinematics(q)
    assert np.allclose(d, d0, atol=1e-12)
    G = boom.joint_space(q, np.zeros(2))[2]
    assert f[0] == pytest.approx(G[0] / J[0, 0], rel=1e-9)


def test_exact_jacobian_equals_central_differences(boom, record):
    prob = Problem(boom, record[0], ["lift.coulomb_friction", "lift.viscous_friction"],
                   rtol=1e-9)
    assert prob.joint and prob.channels[0] == "d_lift"
    x = np.array([1.2, 0.9, 0.3, -0.5])            # parameters / scale, nuisance / scale
    r, J = prob.evaluate(x)
    assert np.all(np.isfinite(J))
    for j in range(len(x)):
        h = 1e-5
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        fd = (prob.residuals(xp) - prob.residuals(xm)) / (2 * h)
        assert np.abs(fd - J[:, j]).max() < 1e-3 * np.abs(J[:, j]).max() + 1e-6, j


def test_identify_recovers_the_friction_of_the_rig(boom, record):
    m, truth = record
    fit = redyn.identify(boom, m, fit=["lift.coulomb_friction"], starts=1,
                         max_evaluations=20)      # was: "has no actuator-space form"
    k = "lift.coulomb_friction"
    got, se = fit.parameters[k], fit.std_errors[0]
    assert abs(got - truth[k]) < 3 * se + 0.02 * truth[k], (got, truth[k], se)
    assert fit.chi2_per_dof < 2.0
