"""The regressor of a slewing machine (mechanics/regressor.py on inertial_spatial.py): the
spatial parametrization, 10 per body, τ = Y(q, q̇, q̈) π in joint and actuator coordinates,
checked against the compiled dynamics and against the independent spatial oracle
(tests/oracle_spatial.py: Newton–Euler in absolute coordinates) run on random inertial
parameters, at random states with fast swings; the base parameters by QR."""

from __future__ import annotations

import copy

import numpy as np
import pytest

import redyn
from redyn.mechanics.inertial import inertial_parameters
from redyn.mechanics.regressor import random_states

from oracle_spatial import slewing_excavator

TOL = 1e-10


@pytest.fixture(scope="module")
def model():
    return redyn.load_model("slewing_excavator")


@pytest.fixture(scope="module")
def states(model):
    Q, QD, QDD = random_states(model.mechanism, 25, seed=4)
    QD[:, 0] = np.linspace(-3.0, 3.0, len(QD))       # fast swings, ±3 rad/s
    return Q, 2.0 * QD, 3.0 * QDD


def _rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - b)) / max(np.max(np.abs(b)), 1e-300))


def test_names_and_order(model):
    names = model.inertial_names
    assert len(names) == 10 * 13       # carriage, 5 front bodies, 3 × 2 parts, payload
    assert names[-10:] == [f"payload.{k}" for k in (
        "m", "mc_x", "mc_y", "mc_z", "I_xx", "I_yy", "I_zz", "I_xy", "I_xz", "I_yz")]
    assert names[:10] == [f"links.carriage.{k}" for k in (
        "m", "mc_x", "mc_y", "mc_z", "I_xx", "I_yy", "I_zz", "I_xy", "I_xz", "I_yz")]
    pi = model.inertial_vector()
    boom = names.index("links.boom.m")
    m, c = 1800.0, np.array([2.75, 0.42, 0.03])
    assert np.allclose(pi[boom:boom + 4], [m, *(m * c)])
    # the tensor about the frame's origin: the parallel-axis theorem, entry by entry
    I_c = np.array([[360.0, 150.0, -12.0], [150.0, 4960.0, 5.0], [-12.0, 5.0, 5200.0]])
    I_O = I_c + m * (c @ c * np.eye(3) - np.outer(c, c))
    assert np.allclose(pi[boom + 4:boom + 10], [I_O[0, 0], I_O[1, 1], I_O[2, 2], I_O[0, 1],
                                                I_O[0, 2], I_O[1, 2]], rtol=1e-14)


def test_against_the_compiled_dynamics(model, states):
    pi = model.inertial_vector()
    worst = 0.0
    for q, qd, qdd in zip(*states):
        M, Cqd, G = model.joint_space(q, qd)
        tau = M @ qdd + np.ravel(Cqd) + np.ravel(G)
        worst = max(worst, _rel(model.regressor(q, qd, qdd) @ pi, tau))
    assert worst <= TOL, worst


def _random_bodies(oracle, rng):
    """The oracle's reference with every mass, com and tensor drawn at random (physical:
    positive definite, the triangle inequality), and the same as redyn's parameters."""
    ref = copy.deepcopy(oracle.link), copy.deepcopy(oracle.cyl)
    values = {}
    for name, L in ref[0].items():
        m = L["mass"] * rng.uniform(0.5, 1.5)
        c = np.array(L["com"], float) + rng.normal(0, 0.2, 3)
        A = rng.normal(size=(3, 3))
        R = np.linalg.qr(A)[0]
        moments = np.array(sorted(rng.uniform(0.3, 1.0, 3) * np.max(L["inertia"])))
        moments[2] = min(moments[2], moments[0] + moments[1])
        T = R @ np.diag(moments) @ R.T
        L.update(mass=m, com=list(c), inertia=T.tolist())
        prefix = f"links.{name}"
        values.update({f"{prefix}.mass": m, f"{prefix}.com_x": c[0], f"{prefix}.com_y": c[1],
                       f"{prefix}.com_z": c[2], f"{prefix}.inertia": T[2, 2]})
        values.update({f"{prefix}.inertia_{k}": T[ij] for k, ij in (
            ("xx", (0, 0)), ("yy", (1, 1)), ("xy", (0, 1)), ("xz", (0, 2)), ("yz", (1, 2)))})
    for cname, cy in ref[1].items():
        for part, key in (("barrel", "com_from_base"), ("rod", "com_from_eye")):
            b = cy[part]
            b.update(mass=b["mass"] * rng.uniform(0.5, 1.5), inertia=b["inertia"] * rng.uniform(
                0.5, 1.5), inertia_axial=b["inertia_axial"] * rng.uniform(0.5, 1.5))
            b[key] = b[key] * rng.uniform(0.7, 1.3)
            values.update({f"{cname}.{part}.mass": b["mass"], f"{cname}.{part}.com": b[key],
                           f"{cname}.{part}.inertia": b["inertia"],
                           f"{cname}.{part}.inertia_axial": b["inertia_axial"]})
    return ref, values


def test_against_the_spatial_oracle_on_random_parameters(model, states):
    """τ = Y π at π of random masses, coms and tensors against Newton–Euler of the oracle
    with the same bodies: independent of redyn's engine."""
    base = slewing_excavator()
    rng = np.random.default_rng(11)
    worst = 0.0
    for k, (q, qd, qdd) in enumerate(zip(*states)):
        if k % 5 == 0:                                # new bodies every fifth state
            oracle = copy.copy(base)
            (oracle.link, oracle.cyl), values = _random_bodies(base, rng)
            assert set(values) <= set(inertial_parameters(model.mechanism))
            pi = model.inertial_vector(values)
        M, Cqd, G, _ = oracle.terms(q, qd)
        worst = max(worst, _rel(model.regressor(q, qd, qdd) @ pi, M @ qdd + Cqd + G))
    assert worst <= 1e-9, worst


def test_linear_in_pi(model, states):
    """Y does not depend on π: the torques of the engine run on π itself (nonzero masses)
    at random π equal Y π, and Y's columns equal their differences in π."""
    R = model._regressor
    rng = np.random.default_rng(2)
    q, qd, qdd = (x[3] for x in states)
    Y = model.regressor(q, qd, qdd)
    pi = model.inertial_vector({"payload.mass": 800.0}) * rng.uniform(0.5, 1.5, Y.shape[1])
    assert _rel(R.torques(q, qd, qdd, pi), Y @ pi) <= TOL
    for j in rng.choice(Y.shape[1], 6, replace=False):
        e = np.zeros(Y.shape[1])
        e[j] = 1.0
        column = R.torques(q, qd, qdd, pi + e) - R.torques(q, qd, qdd, pi)
        assert np.allclose(column, Y[:, j], rtol=1e-6, atol=1e-6 * np.abs(Y).max())


def test_actuator_coordinates(model, states):
    """f = Y_d(d, ḋ, d̈) π with the swing's torque and the cylinders' forces."""
    pi = model.inertial_vector()
    worst = 0.0
    for q, qd, qdd in list(zip(*states))[:10]:
        d, J, H = model.kinematics(q)
        ddot = J @ qd
        dddot = J @ qdd + np.einsum("kij,i,j->k", H, qd, qd)
        M, Cqd, G = model.joint_space(q, qd)
        f = np.linalg.solve(J.T, M @ qdd + np.ravel(Cqd) + np.ravel(G))
        worst = max(worst, _rel(model.actuator_regressor(d, ddot, dddot) @ pi, f))
    assert worst <= TOL, worst


def test_base_parameters(model, states):
    """The base parameters reproduce the torques at states the QR did not see; their
    number is the stack's rank by an SVD; the carriage turning about the vertical axis
    shows only its moment about that axis (its mass and com do not enter)."""
    bp = model.base_parameters()
    pi = model.inertial_vector()
    names = model.inertial_names
    R = model._regressor
    Y = R.batch(*states)
    beta = bp.values(pi)
    assert _rel(Y[:, :, bp.independent] @ beta, Y @ pi) <= TOL
    W = Y.reshape(-1, Y.shape[2])
    W = W / np.maximum(np.linalg.norm(W, axis=0), 1e-300)
    s = np.linalg.svd(W, compute_uv=False)
    assert bp.rank == int(np.sum(s > 1e-8 * s[0]))
    carriage = [j for j, n in enumerate(names) if n.startswith("links.carriage.")]
    live = [names[j] for j in carriage if np.linalg.norm(Y[:, :, j]) > 0]
    assert live == ["links.carriage.I_zz"]
    assert 20 < bp.rank < len(names)
    # the payload rides in the bucket's frame: its ten columns are the bucket's, so a
    # dynamic fit of the whole machine cannot tell a payload from a heavier bucket
    payload = [names.index(f"payload.{k}") for k in ("m", "mc_x", "I_yz")]
    bucket = [names.index(f"links.bucket.{k}") for k in ("m", "mc_x", "I_yz")]
    assert np.allclose(Y[:, :, payload], Y[:, :, bucket], rtol=1e-12, atol=1e-12)
