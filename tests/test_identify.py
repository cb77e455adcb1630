"""Identification (paper section V.B) on the synthetic rig with known parameters.

The rig (redyn.identification.synth) perturbs V01, V02, C_t, F_c and β of both cylinders by up to
±30 % and adds 8 Hz valve spool dynamics, which the paper's model neglects. Measured:
with the spool dynamics in the fitted model (structure right), the parameters flagged
identifiable are within 5 % of the truth; with the paper's ideal valve the fit misses
the data beyond the noise, which is detected and nothing is certified.
"""

import dataclasses
import math

import numpy as np
import pytest

import redyn
from redyn.errors import InputError, OutputExistsError
from redyn.identification.identify import Problem, default_parameters, identify
from redyn.identification.model_update import updated_model_text, write_model
from redyn.identification.parameters import DEFAULT_KINDS
from redyn.identification.report import report_markdown, write_report
from redyn.identification.synth import DEFAULT_SPOOL, synthesize
from redyn.plant.system import SystemOptions

pytestmark = pytest.mark.usefixtures("shared_cache")   # tests/conftest.py


@pytest.fixture(scope="module")
def data(forging, shared_cache):
    """The paper's 12 s experiment on the rig, seed 1, default noise."""
    return synthesize(forging, seed=1)


@pytest.fixture(scope="module")
def paper_fit(forging, data):
    """The default: the paper's model (ideal valve), five parameters per cylinder,
    three seeded starts."""
    return identify(forging, data[0])


@pytest.fixture(scope="module")
def spool_fit(forging, data):
    """The fitted model with the rig's valve spool dynamics."""
    return identify(forging, data[0], starts=1, options=SystemOptions(spool=DEFAULT_SPOOL))


def error(result, truth, name):
    return result.parameters[name] / truth[name] - 1


def test_report_fields_and_speed(paper_fit, forging):
    r = paper_fit
    n = 5 * forging.n_act
    assert r.names == tuple(default_parameters(forging)) and len(r.names) == n
    for arr in (r.values, r.nominal, r.std_errors, r.relative_std_errors, r.lower, r.upper,
                r.determined, r.identifiable):
        assert np.shape(arr) == (n,)
    assert r.correlation.shape == (n, n) and np.allclose(np.diag(r.correlation), 1)
    assert np.allclose(r.correlation, r.correlation.T)
    assert set(r.residual_rms) == {f"{q}_{a}" for a in forging.actuator_names
                                   for q in ("d", "p_cap", "p_rod")}
    assert r.status == "ok" and r.message
    assert r.cost > 0 and r.n_residuals == 6 * 211
    assert len(r.starts) == 3 and r.cost == pytest.approx(min(s["cost"] for s in r.starts))
    assert r.n_evaluations > 0 and r.n_jacobians > 0
    assert r.noise_source == "metadata"
    assert all(0 < v for v in r.values[[i for i, n_ in enumerate(r.names)
                                        if not n_.endswith("leakage")]])
    # the target: five parameters per cylinder on a 12 s record within 30 s
    assert r.wall_seconds - r.compile_seconds < 30.0


def test_identifiable_parameters_are_recovered_within_5_percent(spool_fit, data):
    """With the valve dynamics in the model, what the data determine to ±5 % (2σ) is
    within 5 % of the truth; the rest is flagged with its reason."""
    r, truth = spool_fit, data[1]
    assert r.model_adequate is True
    identified = r.identified_parameters
    # the rod-side dead volume and the Coulomb friction of the lift cylinder at least
    assert {"lift.dead_volume_rod", "lift.coulomb_friction"} <= set(identified)
    for name in identified:
        assert abs(error(r, truth, name)) < 0.05, name
    for name in r.unidentifiable:
        assert any(w.startswith(name + ":") for w in r.warnings), name


def test_standard_errors_are_honest(spool_fit, data):
    """Every determined estimate lies within 3 standard errors of the truth."""
    r, truth = spool_fit, data[1]
    for i, name in enumerate(r.names):
        if r.determined[i]:
            assert abs(r.values[i] - truth[name]) < 3 * r.std_errors[i], name


def test_paper_model_misses_the_rig_and_says_so(paper_fit, data):
    """The ideal valve cannot follow the rig's start-up: χ²/dof well above 1 is detected,
    no parameter is certified, and every parameter carries a warning."""
    r = paper_fit
    assert r.model_adequate is False and r.chi2_per_dof > 1.1
    assert any("misses the data" in w for w in r.warnings)
    assert not r.identifiable.any()
    for name in r.names:
        assert any(w.startswith(name + ":") for w in r.warnings), name
    # all three starts end in the same optimum, still close to the data
    assert max(s["cost"] for s in r.starts) < r.cost * (1 + 1e-4)
    assert r.chi2_per_dof < 2 and r.residual_rms["d_lift"] < 0.6e-3


def test_jacobian_is_the_exact_sensitivity(forging, data):
    """The CVODES forward sensitivities agree with central differences of the residuals
    (tight integration so that the differences are accurate)."""
    prob = Problem(forging, data[0], default_parameters(forging), rtol=1e-10)
    x = np.concatenate([np.linspace(0.8, 1.2, len(prob.names)), np.zeros(prob.n_nuisance)])
    r, J = prob.evaluate(x)
    names = list(prob.names) + list(prob.nuisance_names)
    for k in [names.index(n) for n in ("lift.dead_volume_rod", "lift.coulomb_friction",
                                       "horizontal.leakage", "lift.initial_position_offset",
                                       "horizontal.initial_rod_pressure")]:
        h = 1e-2                 # truncation and integration errors both below 1e-3
        xp, xm = x.copy(), x.copy()
        xp[k] += h
        xm[k] -= h
        fd = (prob.residuals(xp) - prob.residuals(xm)) / (2 * h)
        assert np.linalg.norm(fd - J[:, k]) < 2e-3 * np.linalg.norm(J[:, k]), k


def test_updated_model_file(paper_fit, forging, tmp_path):
    path = write_model(paper_fit, tmp_path / "identified.toml", forging)
    text = path.read_text()
    assert "# V011" in text and "Identified by redyn" in text   # comments kept
    loaded = redyn.load_model(path)
    for name, value in paper_fit.parameters.items():
        act, key = name.split(".")
        assert math.isclose(getattr(loaded.mechanism.actuators[act].hydraulics, key), value,
                            rel_tol=1e-6), name
    # everything else is unchanged
    orig = forging.mechanism.actuators["lift"].hydraulics
    new = loaded.mechanism.actuators["lift"].hydraulics
    assert new.area_cap == orig.area_cap and new.gmax_rod == orig.gmax_rod
    with pytest.raises(OutputExistsError, match="exists"):
        write_model(paper_fit, path, forging)
    with pytest.raises(InputError, match="model file itself"):
        write_model(paper_fit, forging.mechanism.source, forging)


def test_report_files(paper_fit, tmp_path):
    csv, md = write_report(paper_fit, tmp_path)
    lines = csv.read_text().splitlines()
    header = lines[0].split(",")
    for col in ("parameter", "nominal", "identified", "std_error",
                "relative_std_error_percent", "determined", "identifiable", "true"):
        assert col in header
    assert len(lines) == 1 + len(paper_fit.names)
    text = md.read_text()
    assert "## Warnings" in text and "χ²/dof" in text and "lift.leakage" in text
    assert "relative standard error ≤ 50 %" in text
    stricter = dataclasses.replace(paper_fit, max_relative_error=0.2)
    assert "relative standard error ≤ 20 %" in report_markdown(stricter)
    with pytest.raises(OutputExistsError, match="exists"):
        write_report(paper_fit, tmp_path)


def test_model_text_substitution_keeps_layout():
    text = ("[actuators.a]\nleakage = 2.0e-13   # C_t\n[actuators.b]\nleakage = 1e-13\n"
            "[hydraulics]\nbulk_modulus = 8e8 # beta\n")
    out = updated_model_text(text, {"b.leakage": 3e-13, "bulk_modulus": 7e8})
    assert out.splitlines() == ["[actuators.a]", "leakage = 2.0e-13   # C_t", "[actuators.b]",
                                "leakage = 3e-13", "[hydraulics]", "bulk_modulus = 700000000.0 # beta"]
    with pytest.raises(InputError, match="cannot find"):
        updated_model_text(text, {"c.leakage": 1e-13})


def test_bad_arguments(forging, data):
    with pytest.raises(InputError, match="unknown parameter"):
        identify(forging, data[0], ["lift.nonsense"])
    with pytest.raises(InputError, match="starts"):
        identify(forging, data[0], starts=0)
    assert DEFAULT_KINDS == ("dead_volume_cap", "dead_volume_rod", "leakage",
                             "coulomb_friction", "viscous_friction")
