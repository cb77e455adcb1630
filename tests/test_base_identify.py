"""Base parameters fitted directly (issue 24 point 4): ``identify(fit=["base", ...])`` on a
synthetic forging manipulator whose masses and inertias differ from the file; the exact
Jacobian in β against central differences; the map β -> named parameters (the
nearest-to-prior point) reproduces β exactly; the written file reproduces the fitted β and
the torques at random states."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import redyn
from redyn.errors import InputError
from redyn.identification.base_fit import BaseMap
from redyn.identification.identify import Problem, identify
from redyn.identification.model_update import write_model
from redyn.identification.report import report_markdown
from redyn.identification.synth import perturbed_parameters, synthesize
from redyn.mechanics.inertial import inertial_parameters, standard_parameters
from redyn.mechanics.regressor import random_states

FRICTION = [f"{a}.{k}" for a in ("lift", "horizontal")
            for k in ("coulomb_friction", "viscous_friction")]
R = 12      # the forging manipulator's base parameters (of 44 standard ones)


@pytest.fixture(scope="module")
def forging():
    return redyn.load_model("forging_manipulator")


@pytest.fixture(scope="module")
def record(forging):
    rng = np.random.default_rng(5)
    truth = perturbed_parameters(forging, 1, 0.3, names=FRICTION)
    for n, v in inertial_parameters(forging.mechanism).items():
        if n.rsplit(".", 1)[1] in ("mass", "inertia") and v > 0:
            truth[n] = v * rng.uniform(0.85, 1.15)
    return synthesize(forging, seed=1, duration=4.0, spool=None, parameters=truth)


@pytest.fixture(scope="module")
def fit(forging, record):
    return identify(forging, record[0], fit=["base", *FRICTION], starts=1)


def test_a_translating_body_s_first_moments_are_in_no_base_parameter(forging):
    """The gripper stays level (a parallelogram): its m c_x, m c_y enter no torque, their
    regressor columns are round-off (~1e-15 of the largest) — zero, not independent (was:
    two base parameters that no record determines, rank 14)."""
    bp = forging.base_parameters()
    names = forging.inertial_names
    gripper = {names.index("links.gripper.mc_x"), names.index("links.gripper.mc_y")}
    assert bp.rank == R and not gripper & set(bp.independent.tolist())
    assert not np.any(bp.K[:, [list(bp.dependent).index(g) for g in gripper]])


def test_the_map_reproduces_beta_exactly(forging):
    prior = inertial_parameters(forging.mechanism)
    bm = BaseMap.of(forging, prior)
    assert bm.rank == R and len(bm.names) == R
    assert np.allclose(bm.beta(bm.named(bm.beta0)), bm.beta0, rtol=1e-13, atol=0)
    beta = bm.beta0 + 0.1 * bm.scales * np.random.default_rng(1).standard_normal(bm.rank)
    got = bm.beta(bm.named(beta))
    assert np.max(np.abs(got - beta) / bm.scales) < 1e-12
    check_map_jacobian(bm, beta, range(bm.rank))


def check_map_jacobian(bm, beta, columns) -> None:
    """∂named/∂β of the map ``bm`` at ``beta`` against central differences of the map
    itself, column by column (also used by test_base_slewing.py)."""
    J = bm.jacobian(np.array([bm.named(beta)[n] for n in bm.targets]))
    for i in columns:
        h = 1e-4 * bm.scales[i]
        e = np.zeros(bm.rank)
        e[i] = h
        fd = (np.array(list(bm.named(beta + e).values()))
              - np.array(list(bm.named(beta - e).values()))) / (2 * h)
        assert np.allclose(fd, J[:, i], rtol=1e-5, atol=1e-8 * np.abs(J).max()), bm.names[i]


def test_jacobian_in_base_parameters_is_the_exact_sensitivity(forging, record):
    prob = Problem(forging, record[0], ["base", *FRICTION], rtol=1e-10)
    k = len(prob.names)
    x = np.concatenate([prob.start / prob.scales, np.zeros(prob.n_nuisance)])
    x[:k] *= 1 + 0.05 * np.random.default_rng(0).standard_normal(k)
    r, J = prob.evaluate(x)
    biggest = np.linalg.norm(J[:, :k], axis=0).max()
    for c in (1, 3, 8, 10, k - 1):                      # strong and weak columns
        h = 1e-3
        xp, xm = x.copy(), x.copy()
        xp[c] += h
        xm[c] -= h
        fd = (prob.residuals(xp) - prob.residuals(xm)) / (2 * h)
        assert np.linalg.norm(fd - J[:, c]) < 2e-3 * np.linalg.norm(J[:, c]) + 1e-5 * biggest, \
            prob.names[c]


def test_base_parameters_identified_with_the_friction(fit, record):
    assert fit.names[:R] == tuple(f"base.{i}" for i in range(1, R + 1))
    assert fit.combinations["base.2"].startswith("links.suspension_FD.mc_x + ")
    assert "·" in fit.combinations["base.2"]
    assert fit.units[fit.names.index("base.1")] == "kg m^2"
    z = (fit.values - np.array([fit.truth[n] for n in fit.names])) / fit.std_errors
    assert fit.determined[:R].any()                     # the record fixes some β
    assert np.all(np.abs(z[fit.determined]) <= 2.0), dict(zip(fit.names, z))
    text = report_markdown(fit)
    assert "## Base parameters" in text and f"- base.2 = {fit.combinations['base.2']}" in text
    assert all(row["combination"] for row in fit.rows()[:R])


def test_the_written_file_reproduces_the_base_parameters(forging, fit, tmp_path):
    """β 1 % off the prior, written as its nearest-to-prior point, reads back with the same
    β and the torques Y_base β at random states; so does identify's fit, written as the
    consistent point (masses > 0, inertias ≥ 0) nearest to the prior."""
    from redyn.identification.model_update import updated_model_text
    prior = inertial_parameters(forging.mechanism)
    bm = BaseMap.of(forging, prior)
    beta = bm.beta0 + 0.01 * bm.scales * np.random.default_rng(3).standard_normal(bm.rank)
    text = Path(forging.mechanism.source).read_text(encoding="utf-8")
    path = tmp_path / "base.toml"
    path.write_text(updated_model_text(text, bm.named(beta), current=prior), encoding="utf-8")
    back = redyn.load_model(str(path))
    pi_back = standard_parameters(back.mechanism)
    assert np.max(np.abs(bm.B @ pi_back - beta) / bm.scales) < 1e-12
    base = forging.base_parameters()
    for q, qd, qdd in zip(*random_states(forging.mechanism, 5, seed=7)):
        Y = forging.regressor(q, qd, qdd)
        tau_base = Y[:, base.independent] @ beta            # τ = Y_base β
        tau_file = back.regressor(q, qd, qdd) @ pi_back
        assert np.max(np.abs(tau_file - tau_base)) <= 1e-8 * np.max(np.abs(tau_base))
    # identify's fit, written as the consistent point nearest to the prior: every β
    # as fitted (a point 1 % off may already need a negative inertia, this one must not).
    written = redyn.load_model(str(write_model(fit, tmp_path / "fit.toml", forging)))
    got = inertial_parameters(written.mechanism)
    assert all(v > 0 for n, v in got.items() if n.endswith(".mass") and n != "payload.mass")
    assert all(v >= 0 for n, v in got.items() if n.endswith(".inertia"))
    pi_w = standard_parameters(written.mechanism)
    assert np.max(np.abs(bm.B @ pi_w - fit.values[:R]) / bm.scales) < 1e-12
    for q, qd, qdd in zip(*random_states(forging.mechanism, 5, seed=8)):
        Y = forging.regressor(q, qd, qdd)
        tau_base = Y[:, base.independent] @ fit.values[:R]
        assert np.max(np.abs(written.regressor(q, qd, qdd) @ pi_w - tau_base)) <= (
            1e-8 * np.max(np.abs(tau_base)))
    assert "consistent point" in (tmp_path / "fit.toml").read_text()
    from redyn.identification.model_update import base_point
    assert all(got[n] == v for n, v in base_point(fit, forging).items())   # the Python API


def test_bad_base_requests(forging, record):
    with pytest.raises(InputError, match="not base.3"):
        Problem(forging, record[0], ["base.3"])
    with pytest.raises(InputError, match="links.gripper.mass"):
        Problem(forging, record[0], ["base", "links.gripper.mass"])


def test_cli_identify_base(record, tmp_path):
    from commands import run_cli

    from redyn.io.measurement import write_measurement

    write_measurement(tmp_path / "m.csv", record[0])
    r = run_cli("identify", "m.csv", "--model", "forging_manipulator", "--param", "base",
                *FRICTION, "--starts", "1", "--out", "fit", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "base.2 = links.suspension_FD.mc_x + " in r.stdout
    assert "## Base parameters" in (tmp_path / "fit" / "identification.md").read_text()
    redyn.load_model(str(tmp_path / "fit" / "forging_manipulator_identified.toml"))
    bad = run_cli("identify", "m.csv", "--model", "forging_manipulator", "--param", "base",
                  "links.gripper.mass", "--out", "bad", cwd=tmp_path)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert "links.gripper.mass" in bad.stderr and not list(tmp_path.glob("bad/*"))


def test_the_plan_for_base_parameters_has_identifys_information(forging):
    """design-experiment's PlanModel takes "base" too: its Fisher information on a short
    multilevel plan equals JᵀJ of identify's Problem on a noise-free record of it."""
    from redyn.identification.design import run_plan
    from redyn.identification.excitation import Excitation
    from redyn.identification.plan import PlanModel
    from redyn.plant.inputs import TableInput

    fit = ["base", "lift.coulomb_friction"]
    noise = {"position": 0.5e-3, "quantization": 0.1e-3, "pressure": 0.05e6}
    exc = Excitation(tuple(forging.actuator_names),
                     [[3.0, -2.0], [-4.0, 3.0], [2.0, 4.0], [-3.0, -3.0]], 0.5, 0.1, 0.01)
    pm = PlanModel(forging, fit, options=None, parameters=None, noise=noise,
                   use_pressures=True, sample_period=0.01, samples=50, rtol=1e-7)
    assert pm.names == [*(f"base.{i}" for i in range(1, R + 1)), "lift.coulomb_friction"]
    _, F = run_plan(pm, exc, pm.p_nominal)
    t = exc.times()
    u = exc.evaluate(t)
    tables = {a: TableInput(t, u[:, j], "the plan") for j, a in enumerate(forging.actuator_names)}
    m, _ = synthesize(forging, inputs=tables, sample_period=0.01, duration=exc.duration,
                      parameters={}, position_noise=0.0, quantization=0.0,
                      pressure_noise=0.0, spool=None)
    prob = Problem(forging, m, fit, noise, 1e-7)
    _, J = prob.evaluate(np.concatenate([prob.start / prob.scales, np.zeros(prob.n_nuisance)]))
    G = J.T @ J
    scale = np.sqrt(np.outer(np.diag(F), np.diag(F)))
    assert np.max(np.abs(G - F) / scale) < 2e-3


def test_base_parameters_no_body_can_have_are_not_written(forging, fit, tmp_path, capsys):
    """β beyond what masses > 0 and inertias ≥ 0 allow: write_model refuses before
    writing anything; the command writes the identifiable ones instead and says so."""
    import dataclasses

    from redyn.cli.workflow import _write_identified

    values = fit.values.copy()
    values[1] *= 3.0                     # base.2, a first moment combination, far off
    values[3] *= 0.05                    # base.4, an inertia combination, near nothing
    wild = dataclasses.replace(fit, values=values)
    with pytest.raises(InputError, match="physically consistent"):
        write_model(wild, tmp_path / "wild.toml", forging)
    assert not (tmp_path / "wild.toml").exists()
    path = _write_identified(wild, tmp_path / "wild.toml", forging, False)
    assert "wrote the identifiable values instead" in capsys.readouterr().out
    back = standard_parameters(redyn.load_model(str(path)).mechanism)
    bm = BaseMap.of(forging, fit.base_prior)
    want = np.where(fit.identifiable[:R], values[:R], bm.beta0)
    assert np.max(np.abs(bm.B @ back - want) / bm.scales) < 1e-12
