"""The wheel loader with its Z-bar linkage (src/redyn/models/wheel_loader.toml): bell
crank and tilt link are an RRR dyad between the lift arm and the bucket, the tilt cylinder
drives the bell crank's upper end from the frame.

Independent reference: tests/oracle_planar.py reading the same file as plain TOML
(natural coordinates, pins as constraints, acceleration level; nothing of redyn).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import oracle_planar as op
import pytest
from oracle_compare import worst_errors
from scipy.integrate import solve_ivp

import redyn
from redyn.io.load import model_path
from redyn.io.modelfile import read_model
from redyn.mechanics.model import Model

N_STATES = 30


@pytest.fixture(scope="module")
def model():
    return redyn.load_model("wheel_loader")


def _states(model, n=N_STATES, seed=7):
    rng = np.random.default_rng(seed)
    lo = np.array([c.lower for c in model.mechanism.coordinates])
    hi = np.array([c.upper for c in model.mechanism.coordinates])
    for _ in range(n):
        yield rng.uniform(lo, hi), rng.uniform(-0.8, 0.8, 2), rng.uniform(-3e5, 3e5, 2)


def test_decomposition(model):
    mech = model.mechanism
    assert list(mech.links) == ["lift_arm", "bucket"]
    assert [d.name for d in mech.dyads] == ["bell_crank_tilt_link"]
    assert [m.kind for m in mech.modules] == ["links", "cylinder", "dyad", "cylinder"]


def test_against_the_natural_coordinate_oracle(model):
    o = op.redyn_model("wheel_loader")
    worst = worst_errors(model, o, _states(model))
    assert max(worst.values()) <= 1e-9, worst


def test_module_hessians_and_mass_matrix(model):
    h = 1e-5
    for th, td, _ in _states(model, 6, seed=3):
        M, _, _ = model.joint_space(th, td)
        assert np.allclose(M, M.T, rtol=0, atol=1e-12 * abs(M).max())
        assert np.linalg.eigvalsh(M).min() > 0
        for k, piece in enumerate(model.modules(th)):
            T = np.stack([(model.modules(th + h * e)[k].J - model.modules(th - h * e)[k].J)
                          / (2 * h) for e in np.eye(2)], axis=-1)
            sym = 0.5 * (T + T.transpose(0, 2, 1))
            scale = max(np.abs(piece.H).max(), np.abs(piece.J).max())
            assert np.abs(piece.H - sym).max() <= 1e-8 * scale, (piece.name, th)


def test_energy_conserved_unforced_frictionless():
    mech = read_model(model_path("wheel_loader"))
    m = Model(replace(mech, gravity=0.0))
    y0 = np.concatenate([mech.q_reference, [0.04, -0.06]])

    def energy(y):
        M, _, _ = m.joint_space(y[:2], y[2:])
        return 0.5 * y[2:] @ M @ y[2:]

    sol = solve_ivp(lambda t, y: np.concatenate([y[2:], m.forward_dynamics(y[:2], y[2:],
                                                                             np.zeros(2))]),
                    (0, 5), y0, method="DOP853", rtol=1e-12, atol=1e-13,
                    t_eval=np.linspace(0, 5, 11))
    assert sol.success
    E = [energy(y) for y in sol.y.T]
    assert max(abs(e - E[0]) for e in E) <= 1e-8 * E[0]


def test_round_trip_and_experiment(model):
    for th, td, _ in _states(model, 8, seed=5):
        d, dd = model.to_actuator(th, td)
        q, qd = model.from_actuator(d, dd)
        assert np.allclose(q, th, rtol=0, atol=1e-12) and np.allclose(qd, td, atol=1e-11)
    r = redyn.simulate(model, duration=3.0)
    assert np.all(np.isfinite(r.q)) and r.t[-1] == pytest.approx(3.0)
