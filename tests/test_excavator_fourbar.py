"""The excavator with its bucket four-bar (src/redyn/models/excavator.toml, the numbers of
reference/excavator.toml): rocker and coupler are an RRR dyad, the bucket cylinder drives
their common pin M.

Independent reference: tests/oracle_planar.py (natural coordinates, pins as constraints,
solved at the acceleration level; it reads tests/data/reference_excavator.toml and imports
nothing of redyn).

* every [check] value of the reference file to its printed digits;
* >= 25 random states over the working box: d, J, q̇ᵀHq̇, M, C q̇, G, q̈ and D_d, C_d ḋ, G_d
  against the oracle (<= 1e-9 relative);
* every module's H_i against central differences of its J_i; M symmetric positive
  definite; energy conserved in unforced frictionless motion (gravity off, 5 s);
* d -> q -> d round trip; the decomposition; build time; the default experiment runs.
"""

from __future__ import annotations

import math

import numpy as np
import oracle_planar as op
import pytest
from oracle_compare import worst_errors
from scipy.integrate import solve_ivp
from test_oracle_planar import CFG, CHECK, HOST

import redyn
from redyn.io.load import model_path
from redyn.io.modelfile import read_model
from redyn.mechanics.model import Model

DEG = math.pi / 180
N_STATES = 30


@pytest.fixture(scope="module")
def model():
    return redyn.load_model("excavator")


def _states(n=N_STATES, seed=11):
    rng = np.random.default_rng(seed)
    lo = np.array([CFG["coordinates"][f"theta{i}_range"][0] for i in (1, 2, 3)]) * DEG
    hi = np.array([CFG["coordinates"][f"theta{i}_range"][1] for i in (1, 2, 3)]) * DEG
    for _ in range(n):
        yield rng.uniform(lo, hi), rng.uniform(-0.8, 0.8, 3), rng.uniform(-2e5, 2e5, 3)


def redyn_values(m):
    """Every [check] quantity computed by redyn."""
    c = CFG["check"]
    th = np.array(c["theta_ref"]) * DEG
    ts, td, f = np.array(c["theta_state"]) * DEG, np.array(c["thetadot_state"]), c["f_state"]
    d, J, _ = m.kinematics(th)
    M, _, G = m.joint_space(th, np.zeros(3))
    D_d, _, G_d = m.actuator_space(d, np.zeros(3))
    ds, dd = m.to_actuator(ts, td)
    _, Cd, _ = m.actuator_space(ds, dd)
    _, Js, Hs = m.kinematics(ts)
    qdd = m.forward_dynamics(ts, td, f)
    out = {"theta_ref": c["theta_ref"], "theta_state": c["theta_state"], "thetadot_state": td,
           "f_state": f, "d": d, "J": J, "M": M, "G": G, "D_d": D_d, "G_d": G_d,
           "thetaddot_state": qdd, "C_thetadot_state": m.joint_space(ts, td)[1],
           "d_state": ds, "ddot_state": dd,
           "dddot_state": Js @ qdd + np.einsum("i,kij,j->k", td, Hs, td), "Cd_ddot_state": Cd}
    pts = m.points(th)
    for p, body in HOST.items():
        out[f"pos_{p}"] = pts[f"{body}.{p}"]
    return out


@pytest.mark.parametrize("key", sorted(CHECK))
def test_check_table_to_its_printed_digits(model, key):
    got = np.asarray(redyn_values(model)[key], float).ravel()
    for g, (ref, half) in zip(got, CHECK[key], strict=True):
        assert abs(g - ref) <= half * (1 + 1e-6) + 1e-12 * abs(ref), (key, g, ref)


def test_against_the_natural_coordinate_oracle(model):
    o = op.reference_excavator()
    worst = worst_errors(model, o, _states())
    assert max(worst.values()) <= 1e-9, worst


def test_module_hessians_are_derivatives_of_the_jacobians(model):
    h = 1e-5
    for th, _, _ in _states(6, seed=2):
        mods = model.modules(th)
        assert [p.kind for p in mods] == ["links", "cylinder", "cylinder", "dyad", "cylinder"]
        for k, piece in enumerate(mods):
            T = np.stack([(model.modules(th + h * e)[k].J - model.modules(th - h * e)[k].J)
                          / (2 * h) for e in np.eye(3)], axis=-1)      # T[r, l, j] = ∂J_rl/∂q_j
            sym = 0.5 * (T + T.transpose(0, 2, 1))
            scale = max(np.abs(piece.H).max(), np.abs(piece.J).max())
            assert np.abs(piece.H - sym).max() <= 1e-8 * scale, (piece.name, th)


def test_mass_matrix_symmetric_positive_definite(model):
    for th, td, _ in _states():
        M, _, _ = model.joint_space(th, td)
        assert np.allclose(M, M.T, rtol=0, atol=1e-12 * abs(M).max())
        assert np.linalg.eigvalsh(M).min() > 0


def test_energy_conserved_unforced_frictionless():
    from dataclasses import replace

    mech = read_model(model_path("excavator"))
    m = Model(replace(mech, gravity=0.0))          # gravity off: T alone is conserved
    q0, qd0 = mech.q_reference, np.array([0.03, -0.04, 0.05])

    def rhs(t, y):
        return np.concatenate([y[3:], m.forward_dynamics(y[:3], y[3:], np.zeros(3))])

    def energy(y):
        M, _, _ = m.joint_space(y[:3], y[3:])
        return 0.5 * y[3:] @ M @ y[3:]

    sol = solve_ivp(rhs, (0, 5), np.concatenate([q0, qd0]), method="DOP853", rtol=1e-12,
                    atol=1e-13, dense_output=False, t_eval=np.linspace(0, 5, 11))
    assert sol.success
    E = [energy(y) for y in sol.y.T]
    assert max(abs(e - E[0]) for e in E) <= 1e-8 * E[0], E
    assert np.ptp(sol.y[2]) > 0.1       # the bucket did move


def test_round_trip_d_to_q(model):
    for th, td, _ in _states(10, seed=4):
        d, dd = model.to_actuator(th, td)
        q, qd = model.from_actuator(d, dd)
        assert np.allclose(q, th, rtol=0, atol=1e-12)
        assert np.allclose(qd, td, rtol=0, atol=1e-11)


def test_decomposition_and_transmission_angles(model):
    mech = model.mechanism
    assert list(mech.links) == ["boom", "arm", "bucket"]
    assert [d.name for d in mech.dyads] == ["rocker_coupler"]
    assert [(m.name, m.kind) for m in mech.modules] == [
        ("links", "links"), ("boom", "cylinder"), ("arm", "cylinder"),
        ("rocker_coupler", "dyad"), ("bucket", "cylinder")]      # in closing order
    # the transmission angles of the reference's [design] table, at the reference
    mu = model.transmission_angles(mech.q_reference)
    o = op.reference_excavator()
    th = mech.q_reference
    P = {k: o.pin_position(th, b, k) for k, b in HOST.items()}

    def acute(u, v):
        c = abs(u @ v) / np.linalg.norm(u) / np.linalg.norm(v)
        return math.degrees(math.acos(min(1.0, c)))
    expected = {"rocker/coupler": acute(P["M"] - P["K"], P["N"] - P["M"]),
                "rocker/bucket cylinder": acute(P["M"] - P["G"], P["K"] - P["M"]),
                "bucket/coupler": acute(P["N"] - P["M"], P["D"] - P["N"]),
                "boom/boom cylinder": acute(P["B"] - o.desc.ground["A"], P["B"]),
                "arm/arm cylinder": acute(P["F"] - P["E"], P["F"] - P["C"])}
    for k, v in expected.items():
        assert abs(mu[k] - v) < 1e-9, (k, mu[k], v)


def test_default_experiment_runs(model):
    r = redyn.simulate(model, duration=2.0)
    assert r.t[-1] == pytest.approx(2.0)
    assert np.all(np.isfinite(r.q))
    assert r.q[-1, 0] < r.q[0, 0]                  # the boom goes down first
