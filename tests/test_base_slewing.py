"""Base parameters of a slewing machine (issue 24 on issue 26's machines, base_fit_spatial.py):
the map β -> named parameters (ten per body) reproduces β exactly and its Jacobian is the
central difference of the map; the consistent point (positive definite pseudo-inertias)
reproduces β and the torques Y_base β at random states with fast swings, through a
written and reloaded file; β no rigid bodies have are refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_base_identify import check_map_jacobian

import redyn
from redyn.errors import InputError
from redyn.identification.base_fit import BaseMap, consistent_point
from redyn.identification.model_update import updated_model_text
from redyn.mechanics.inertial import inertial_parameters, standard_parameters
from redyn.mechanics.inertial_spatial import check_tensors
from redyn.mechanics.regressor import random_states


@pytest.fixture(scope="module")
def model():
    return redyn.load_model("slewing_excavator")


@pytest.fixture(scope="module")
def prior(model):
    return inertial_parameters(model.mechanism)


@pytest.fixture(scope="module")
def bm(model, prior):
    return BaseMap.of(model, prior)


@pytest.fixture(scope="module")
def truth(prior):
    """Rigid bodies other than the file's: masses ±10 %, coms 2 cm off, tensors 10 % up."""
    rng = np.random.default_rng(5)
    out = {}
    for n, v in prior.items():
        kind = n.rsplit(".", 1)[1]
        if n.startswith("payload."):
            continue
        if kind == "mass":
            out[n] = v * rng.uniform(0.9, 1.1)
        elif kind.startswith("com_"):
            out[n] = v + rng.uniform(-0.02, 0.02)
        elif kind.startswith("inertia"):
            out[n] = 1.1 * v
    check_tensors(redyn.load_model("slewing_excavator").mechanism, out)
    return out


def test_the_cylinder_parts_off_axis_combinations_are_held(model, bm):
    """60 base parameters, 45 fitted: the 15 of only cylinder parts' off-axis entries
    (m c_y, products of inertia: zero in every file, no named parameter moves them) held
    (was: refused by name, "their π has ten entries per body")."""
    assert model.base_parameters().rank == 60
    assert bm.rank == 45 and len(bm.held) == 15 and len(bm.targets) == 84
    assert all(".barrel." in h or ".rod." in h for h in bm.held)
    assert all(("mc_y" in h) or ("I_x" in h or "I_yz" in h) for h in bm.held)
    assert np.all(np.abs(bm.P[[i for i, n in enumerate(model.inertial_names)
                              if n.startswith("payload.")]]) == 0)   # the payload held


def test_the_map_reproduces_beta_exactly(bm):
    assert np.max(np.abs(bm.beta(bm.named(bm.beta0)) - bm.beta0) / bm.scales) < 1e-13
    beta = bm.beta0 + 0.1 * bm.scales * np.random.default_rng(1).standard_normal(bm.rank)
    assert np.max(np.abs(bm.beta(bm.named(beta)) - beta) / bm.scales) < 1e-12
    check_map_jacobian(bm, beta, (0, 5, 17, 30, bm.rank - 1))


def test_the_symbolic_jacobian_is_the_numeric_one(bm):
    import casadi as ca
    named = bm.named(bm.beta0)
    x = np.array([named[n] for n in bm.targets])
    s = ca.SX.sym("n", len(x))
    f = ca.Function("J", [s], [bm.jacobian(s)])
    Jn = bm.jacobian(x)
    assert np.allclose(np.array(f(x)), Jn, rtol=1e-12, atol=1e-13 * np.abs(Jn).max())


def _fast_swings(mech, count, seed):
    """Random states with the slew (the first coordinate) at up to ±3 rad/s, ±10 rad/s²."""
    Q, QD, QDD = random_states(mech, count, seed)
    QD[:, 0] *= 3.0
    QDD[:, 0] *= 10.0
    return Q, QD, QDD


def test_the_written_consistent_point_reproduces_beta_and_the_torques(model, bm, prior, truth,
                                                                      tmp_path):
    beta = bm.beta(truth)
    point = consistent_point(bm, beta, prior)
    assert set(point) == set(bm.targets)
    check_tensors(model.mechanism, point)                   # rigid bodies
    assert all(v > 0 for n, v in point.items() if n.endswith(".mass"))
    assert np.max(np.abs(bm.beta(point) - beta) / bm.scales) < 1e-12
    text = Path(model.mechanism.source).read_text(encoding="utf-8")
    path = tmp_path / "base.toml"
    path.write_text(updated_model_text(text, point, current=prior), encoding="utf-8")
    back = redyn.load_model(str(path))
    pi_back = standard_parameters(back.mechanism)
    assert np.max(np.abs(bm.B @ pi_back - beta) / bm.scales) < 1e-12
    bp = model.base_parameters()
    full = bp.matrix(len(pi_back)) @ standard_parameters(model.mechanism, truth)
    for q, qd, qdd in zip(*_fast_swings(model.mechanism, 6, seed=7)):
        Y = model.regressor(q, qd, qdd)
        tau_base = Y[:, bp.independent] @ full              # τ = Y_base β
        assert np.max(np.abs(back.regressor(q, qd, qdd) @ pi_back - tau_base)) <= (
            1e-12 * np.max(np.abs(tau_base)))
        assert np.max(np.abs(Y @ standard_parameters(model.mechanism, truth) - tau_base)) <= (
            1e-10 * np.max(np.abs(tau_base)))


def test_base_parameters_no_rigid_bodies_have_are_refused(bm, prior):
    """Σ axial inertias of the arm cylinder = β(I_xx − I_yy) + β(I_zz) ≈ 1.3 kg m² of two
    ~290 kg m² combinations: 1 % less of the latter needs a negative axial inertia."""
    i = next(k for k, lab in enumerate(bm.labels)
             if lab == "arm.barrel.I_zz + arm.rod.I_zz")
    beta = bm.beta0.copy()
    beta[i] -= 0.01 * bm.scales[i]
    with pytest.raises(InputError, match="no physically consistent set"):
        consistent_point(bm, beta, prior)


@pytest.fixture(scope="module")
def fit(model, prior):
    """identify(fit=["base"]) on 4 s of the slewing excavator's experiment, masses ±10 %
    off the file's (a quiet rig: 20 µm, 10 kPa, so that a short record determines some)."""
    from redyn.identification.identify import identify
    from redyn.identification.synth import synthesize
    rng = np.random.default_rng(5)
    truth = {n: v * rng.uniform(0.9, 1.1) for n, v in prior.items()
             if n.endswith(".mass") and not n.startswith("payload.")}
    record, _ = synthesize(model, seed=1, duration=4.0, spool=None, parameters=truth,
                           position_noise=2e-5, quantization=0.0, pressure_noise=1e4)
    return identify(model, record, fit=["base"], starts=1)


def test_synth_identify_base_round_trip(model, bm, fit, tmp_path):
    """The determined β within 2σ of the truth's; the file written from them (the
    consistent point) has those β exactly and rigid bodies (was: infeasible with the
    prior's β for the undetermined, which no rigid bodies have here)."""
    from redyn.identification.model_update import write_model
    assert fit.names == bm.names and fit.combinations["base.1"] == bm.labels[0]
    z = (fit.values - np.array([fit.truth[n] for n in fit.names])) / fit.std_errors
    assert fit.determined.sum() >= 3, fit.warnings
    assert np.all(np.abs(z[fit.determined]) <= 2.0), dict(zip(fit.names, z))
    path = write_model(fit, tmp_path / "fit.toml", model, which="determined")
    back = redyn.load_model(str(path))
    check_tensors(back.mechanism, inertial_parameters(back.mechanism))
    got = bm.B @ standard_parameters(back.mechanism)
    assert np.max(np.abs(got - fit.values)[fit.determined] / bm.scales[fit.determined]) < 1e-12
    assert "consistent point" in path.read_text(encoding="utf-8")
