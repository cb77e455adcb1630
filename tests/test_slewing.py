"""The slewing excavator (issue 26): spatial kinematics and dynamics of the reduced method
against the reference's [check] table and an independent spatial oracle
(tests/oracle_spatial.py: absolute coordinates, Newton–Euler per body, Lagrange
multipliers), and the identities every mechanical model obeys."""

from __future__ import annotations

import math

import numpy as np
import pytest
from oracle_spatial import slewing_excavator

import redyn

DEG = math.pi / 180
CHECK = slewing_excavator().check


@pytest.fixture(scope="module")
def model():
    return redyn.load_model("slewing_excavator")


@pytest.fixture(scope="module")
def planar():
    return redyn.load_model("excavator")


def _printed(value, printed) -> None:
    """``value`` agrees with ``printed`` to its printed (10 significant) digits."""
    value, printed = np.asarray(value, float), np.asarray(printed, float)
    assert value.shape == printed.shape
    scale = np.where(printed == 0, 1e-9, 10.0 ** (np.floor(np.log10(np.abs(printed) + 1e-300)) - 9))
    bad = np.abs(value - printed) > 0.5 * scale * 1.001
    assert not bad.any(), (value[bad], printed[bad])


def _states(n=25, seed=7):
    """Random states in the working box, swing rates up to 3 rad/s (fast swings)."""
    rng = np.random.default_rng(seed)
    lo = np.array([-180.0, -30.0, -150.0, -130.0]) * DEG
    hi = np.array([180.0, 45.0, -50.0, 10.0]) * DEG
    for _ in range(n):
        q = rng.uniform(lo, hi)
        qd = rng.uniform(-1.0, 1.0, 4) * np.array([3.0, 1.0, 1.0, 1.5])
        u = rng.uniform(-1.0, 1.0, 4) * np.array([8e4, 3e5, 1e5, 5e4])
        yield q, qd, u


@pytest.mark.parametrize("k", [1, 2])
def test_reference_check_table(model, k):
    q, qd, u = np.array(CHECK[f"q{k}"]) * DEG, np.array(CHECK[f"qd{k}"]), CHECK[f"u{k}"]
    M, Cqd, G = model.joint_space(q, qd)
    _printed(M, CHECK[f"M{k}"])
    _printed(Cqd, CHECK[f"Cqd{k}"])
    _printed(G, CHECK[f"G{k}"])
    _printed(model.forward_dynamics(q, qd, u), CHECK[f"qdd{k}"])
    if k == 1:
        d, J, _ = model.kinematics(q)
        _printed(d, CHECK["d1"])
        _printed(J, CHECK["J1"])
        _printed(0.5 * qd @ M @ qd, CHECK["T1"])
        D_d, _, G_d = model.actuator_space(d, np.zeros(4))
        _printed(D_d, CHECK["D_d1"])
        _printed(G_d, CHECK["G_d1"])
        pts = model.positions(q)
        for key, value in CHECK.items():
            if key.startswith("pos1_") and key != "pos1_com_boom":
                name = key[5:]
                body = {"O": "carriage", "A": "carriage", "B": "boom", "C": "arm", "E": "boom",
                        "F": "arm", "G": "arm", "K": "arm", "D": "bucket", "M": "rocker",
                        "N": "bucket", "tip": "bucket"}[name]
                _printed(pts[f"{body}.{name}"], value)
        np.testing.assert_allclose(pts["boom.O"], pts["carriage.O"], atol=1e-15)
        side = model.points(q)                      # the side view: the front plane
        np.testing.assert_allclose(side["arm.D"], [6.806247938, -0.561958854], atol=1e-9)
    else:
        d, dd = model.to_actuator(q, qd)
        _printed(d, CHECK["d2"])
        _printed(dd, CHECK["ddot2"])
        D_d, Cd, G_d = model.actuator_space(d, dd)
        _printed(D_d, CHECK["D_d2"])
        _printed(Cd, CHECK["Cd2"])
        _printed(G_d, CHECK["G_d2"])
        f = np.linalg.solve(D_d, np.asarray(u) - Cd - G_d)
        _printed(f, CHECK["dddot2"])


def test_against_spatial_oracle(model):
    """M, C q̇, G and q̈ ≤ 1e-9 relative at 25 random states with fast swings; J too."""
    oracle = slewing_excavator()
    worst = 0.0
    for q, qd, u in _states():
        M, Cqd, G = model.joint_space(q, qd)
        M_o, C_o, G_o, J_o = oracle.terms(q, qd)
        for a, b in ((M, M_o), (Cqd, C_o), (G, G_o), (model.kinematics(q)[1], J_o),
                     (model.forward_dynamics(q, qd, u), oracle.qddot(q, qd, u))):
            err = np.linalg.norm(a - b) / np.linalg.norm(b)
            worst = max(worst, err)
            assert err <= 1e-9, (q, qd, err)
        np.testing.assert_allclose(model.kinematics(q)[0], oracle.lengths(q), rtol=1e-12)
    assert worst > 0          # the comparison compared something


def test_inertia_symmetric_positive_definite_and_power_identity(model):
    """M = Mᵀ ≻ 0, and q̇ᵀ(Ṁ − 2C)q̇ = 0: q̇ᵀ C q̇ = ½ q̇ᵀ Ṁ q̇ (Ṁ by central differences)."""
    h = 1e-6
    for q, qd, _ in _states(25, seed=3):
        M, Cqd, _ = model.joint_space(q, qd)
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-9 * np.abs(M).max())
        assert np.linalg.eigvalsh(M).min() > 0
        M_plus, M_minus = (model.joint_space(q + s * h * qd, qd)[0] for s in (1, -1))
        Mdot = (M_plus - M_minus) / (2 * h)
        power = qd @ Cqd - 0.5 * qd @ Mdot @ qd
        assert abs(power) <= 1e-6 * (abs(qd @ Cqd) + 0.5 * abs(qd @ Mdot @ qd) + 1.0)


def test_psi_is_cyclic(model):
    """Gravity along the slew axis: M, C q̇, G and q̈ do not depend on ψ."""
    q, qd, u = next(_states(1, seed=11))
    ref = model.joint_space(q, qd)
    for psi in (-2.5, 0.3, 1.7):
        q2 = q.copy()
        q2[0] = psi
        for a, b in zip(model.joint_space(q2, qd), ref):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-9)


def test_swing_locked_is_the_planar_excavator(model, planar):
    """With ψ̇ = 0 and ψ̈ = 0 the front's equations are those of the planar excavator."""
    for q, qd, u in _states(25, seed=5):
        qd = qd.copy()
        qd[0] = 0.0
        M, Cqd, G = model.joint_space(q, qd)
        Mp, Cp, Gp = planar.joint_space(q[1:], qd[1:])
        for a, b in ((M[1:, 1:], Mp), (Cqd[1:], Cp), (G[1:], Gp)):
            assert np.linalg.norm(a - b) <= 1e-12 * np.linalg.norm(b)
        _, J, _ = model.kinematics(q)
        qdd_f = np.linalg.solve(M[1:, 1:], J[1:, 1:].T @ u[1:] - Cqd[1:] - G[1:])
        ref = planar.forward_dynamics(q[1:], qd[1:], u[1:])
        assert np.linalg.norm(qdd_f - ref) <= 1e-12 * np.linalg.norm(ref)


def test_energy_conserved_unforced(model):
    """Frictionless, constant cylinder forces (a potential −f·d), no swing torque: T + V
    with V from the oracle's centres of mass is conserved over 5 s (drift ≤ 1e-8)."""
    from scipy.integrate import solve_ivp
    oracle = slewing_excavator()
    q0 = model.mechanism.q_reference
    d0, _, _ = model.kinematics(q0)
    _, _, G_d = model.actuator_space(d0, np.zeros(4))
    f = G_d.copy()
    f[0] = 0.0
    fd = model.native_forward_dynamics

    def rhs(_, x):
        return np.concatenate([x[4:], fd(x[:4], x[4:], f)])

    def energy(x):
        poses, _ = oracle.poses(x[:4])
        V = sum(p.m * oracle.g * p.c[2] for p in poses.values())
        M = model.joint_space(x[:4], x[4:])[0]
        return 0.5 * x[4:] @ M @ x[4:] + V - f @ model.kinematics(x[:4])[0]
    x0 = np.concatenate([q0, [0.6, 0.05, -0.05, 0.1]])
    sol = solve_ivp(rhs, (0, 5.0), x0, method="DOP853", rtol=1e-12, atol=1e-12,
                    t_eval=np.linspace(0, 5.0, 11))
    assert sol.success
    E = np.array([energy(x) for x in sol.y.T])
    T0 = 0.5 * x0[4:] @ model.joint_space(q0, x0[4:])[0] @ x0[4:]
    assert np.ptp(sol.y[0]) > 0.5                     # it did swing
    assert np.max(np.abs(E - E[0])) <= 1e-8 * T0
    # angular momentum about the slew axis, (M q̇)_ψ, is conserved too (ψ cyclic, τ = 0)
    L = [(model.joint_space(x[:4], x[4:])[0] @ x[4:])[0] for x in sol.y.T]
    assert np.ptp(L) <= 1e-8 * abs(L[0])


def test_module_pieces_merge_to_the_model(model):
    """The 3-D modules' D_i, H_Ci (3-index, from the bodies' screw coefficients), J_i, H_i
    merged by virtual work (eq. 12) give the compiled M and C q̇ (which sums body by body,
    H_Ci never formed); every module's coordinates gain ψ (the slew) in front."""
    for q, qd, _ in _states(5, seed=13):
        pieces = model.modules(q)
        M = sum(p.J.T @ p.D @ p.J for p in pieces)
        C = sum(p.J.T @ (p.D @ np.einsum("kij,i,j->k", p.H, qd, qd)
                         + np.einsum("kij,i,j->k", p.H_C, p.J @ qd, p.J @ qd)) for p in pieces)
        M_ref, C_ref, _ = model.joint_space(q, qd)
        np.testing.assert_allclose(M, M_ref, rtol=1e-12, atol=1e-9 * np.abs(M_ref).max())
        np.testing.assert_allclose(C, C_ref, rtol=1e-10, atol=1e-10 * np.abs(C_ref).max())
        for p in pieces:
            if p.kind != "links":
                np.testing.assert_array_equal(p.J[0], np.eye(4)[0])     # ψ first


def _tilted_file(tmp_path, Q):
    """The slewing excavator turned as a whole by the rotation Q (3, 3): its slew axis Q z
    (a machine on a slope), every 3-D datum of [slew], [front_plane] and the carriage
    turned alike (the carriage frame at ψ = 0 is the base frame)."""
    from importlib import resources
    text = (resources.files("redyn.models") / "slewing_excavator.toml").read_text()

    def vec(v):
        return "[" + ", ".join(repr(float(x)) for x in v) + "]"

    def sub(old, new):
        nonlocal text
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    sl = redyn.load_model("slewing_excavator").mechanism.slew
    sub("axis = [0.0, 0.0, 1.0]          # the slew axis: vertical", f"axis = {vec(Q[:, 2])}")
    sub("origin = [0.15, -0.30, 1.90]", f"origin = {vec(Q @ sl.origin)}")
    sub("axis_y = [1.0, 0.0, 0.0]", f"axis_y = {vec(Q @ sl.frame[:, 1])}")
    sub("axis_z = [0.0, 0.0, 1.0]", f"axis_z = {vec(Q @ sl.frame[:, 2])}")
    pts = ", ".join(f"{k} = {vec(Q @ p)}" for k, p in sl.points.items())
    sub("points = { S = [0.0, 0.0, 0.0], O = [0.15, -0.30, 1.90], A = [0.604, -0.30, 0.617] }",
        f"points = {{ {pts} }}")
    sub("com = [-0.85, 0.10, 1.10]", f"com = {vec(Q @ sl.body.com)}")
    I = Q @ sl.body.inertia @ Q.T
    sub("inertia = [[12410.0, -900.0, 1800.0], [-900.0, 40000.0, -300.0], [1800.0, -300.0, "
        "44410.0]]", "inertia = [" + ", ".join(vec(r) for r in (I + I.T) / 2) + "]")
    path = tmp_path / "tilted.toml"
    path.write_text(text)
    return path


def test_tilted_slew_axis(model, tmp_path):
    """A slew axis tilted by 8° (the machine on a slope): M and C q̇ those of the level
    machine (the same machine turned), G — now depending on ψ — and q̈ those of the oracle
    with gravity turned into the level machine's frame, ≤ 1e-9."""
    a = 8 * DEG
    Q = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    tilted = redyn.load_model(str(_tilted_file(tmp_path, Q)))
    oracle = type(slewing_excavator())(gravity=Q.T @ np.array([0, 0, -9.81]))
    Gs = []
    for q, qd, u in _states(10, seed=17):
        M, Cqd, G = tilted.joint_space(q, qd)
        M0, C0, _ = model.joint_space(q, qd)
        assert np.linalg.norm(M - M0) <= 1e-12 * np.linalg.norm(M0)
        assert np.linalg.norm(Cqd - C0) <= 1e-10 * np.linalg.norm(C0)
        _, _, G_o, _ = oracle.terms(q, qd)
        assert np.linalg.norm(G - G_o) <= 1e-9 * np.linalg.norm(G_o)
        qdd_o = oracle.qddot(q, qd, u)
        qdd = tilted.forward_dynamics(q, qd, u)
        assert np.linalg.norm(qdd - qdd_o) <= 1e-9 * np.linalg.norm(qdd_o)
        Gs.append(G[0])
    assert np.ptp(Gs) > 1e3                    # the slope loads the swing: G_ψ ≠ 0
    np.testing.assert_allclose(tilted.positions(q)["arm.D"], Q @ model.positions(q)["arm.D"],
                               atol=1e-12)
