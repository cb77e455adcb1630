"""Inertial parameters in identification (issue 24): the exact Jacobian with respect to
masses (the rest state at the start depends on them too) against central differences,
a payload fitted with the friction, and the identified masses written back."""

from __future__ import annotations

import numpy as np
import pytest

import redyn
from redyn.errors import InputError
from redyn.identification.identify import Problem, identify
from redyn.identification.model_update import write_model
from redyn.identification.synth import perturbed_parameters, synthesize

FRICTION = [f"{a}.coulomb_friction" for a in ("boom", "arm", "bucket")]


@pytest.fixture(scope="module")
def excavator():
    return redyn.load_model("excavator")


@pytest.fixture(scope="module")
def record(excavator):
    truth = {**perturbed_parameters(excavator, 1, 0.3, names=FRICTION), "payload.mass": 900.0}
    m, true = synthesize(excavator, seed=1, duration=2.0, spool=None, parameters=truth,
                         initial_rod_pressure=8e6)
    return m, true


def test_jacobian_in_masses_is_the_exact_sensitivity(excavator, record):
    names = ["payload.mass", "links.arm.mass", "links.bucket.com_x", "boom.coulomb_friction"]
    prob = Problem(excavator, record[0], names, rtol=1e-10)
    x = np.concatenate([[0.9, 1.05, 1.1, 1.0], np.zeros(prob.n_nuisance)])
    x[0] = 0.6                    # payload.mass scaled by its typical 1 t: 600 kg
    r, J = prob.evaluate(x)
    for k in range(len(names)):
        h = 1e-2
        xp, xm = x.copy(), x.copy()
        xp[k] += h
        xm[k] -= h
        fd = (prob.residuals(xp) - prob.residuals(xm)) / (2 * h)
        assert np.linalg.norm(fd - J[:, k]) < 2e-3 * np.linalg.norm(J[:, k]), names[k]


def test_a_payload_identified_with_the_friction(excavator, record, tmp_path):
    m, true = record
    fit = identify(excavator, m, fit=["payload.mass", *FRICTION], starts=1)
    i = fit.names.index("payload.mass")
    assert abs(fit.values[i] - 900.0) <= 0.03 * 900.0, fit.values
    assert fit.std_errors[i] > 0 and fit.units[i] in ("kg", "")
    path = write_model(fit, tmp_path / "identified.toml", excavator)
    back = redyn.load_model(path)
    assert back.mechanism.payload.mass == pytest.approx(fit.parameters["payload.mass"], rel=1e-6)
    from redyn.identification.model_update import updated_model_text
    moved = updated_model_text(path.read_text(), {"payload.com_x": 0.5})   # [0.5, 0.350]
    assert "com = [0.5, 0.350]" in moved
    with pytest.raises(InputError, match="cannot find"):
        updated_model_text("[model]\n", {"payload.com_x": 0.5})


def test_3d_inertial_parameters_of_a_slewing_machine_have_exact_sensitivities():
    """The carriage's moment about the slew axis, the boom's lateral com and a tensor entry
    as fitted parameters of a swing record: the exact Jacobian (the plant's sensitivities)
    against central differences."""
    model = redyn.load_model("slewing_excavator")
    m, _ = synthesize(model, seed=1, duration=4.0, spool=None, initial_rod_pressure=8e6,
                      parameters={"links.carriage.inertia": 40000.0})
    names = ["links.carriage.inertia", "links.boom.com_z", "links.boom.inertia_xx"]
    prob = Problem(model, m, names, rtol=1e-10)
    x = np.concatenate([[0.9, 1.05, 1.1], np.zeros(prob.n_nuisance)])
    _, J = prob.evaluate(x)
    for k in range(len(names)):
        # h = 3e-2: at 1e-2 the differences carry the integrator's noise (1-2.5e-3, growing
        # as h shrinks, with the exact J unchanged to 7 digits); here truncation and noise
        # stay below 1e-3
        h = 3e-2
        xp, xm = x.copy(), x.copy()
        xp[k] += h
        xm[k] -= h
        fd = (prob.residuals(xp) - prob.residuals(xm)) / (2 * h)
        assert np.linalg.norm(J[:, k]) > 0, names[k]
        assert np.linalg.norm(fd - J[:, k]) < 2e-3 * np.linalg.norm(J[:, k]), names[k]
