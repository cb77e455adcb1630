"""Self-tests of the independent dynamics oracle (tests/oracle.py).

* every value of the [check] table of the forging-manipulator reference file is
  reproduced to half a unit in its last printed digit;
* M is symmetric positive definite, Mdot - 2C is skew-symmetric, C qdot == Cqdot,
  Mdot matches a finite difference of M, and the power balance
  qdot^T (M qddot + 1/2 Mdot qdot + G) = qdot^T J^T f holds, for both machines;
* the luffing boom's potential energy (and one inertia entry) against hand computations.
"""

import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import oracle  # noqa: E402

DEG = math.pi / 180.0
_NUM = re.compile(r"[-+]?\d+\.\d*(?:[eE][-+]?\d+)?|[-+]?\d+(?:[eE][-+]?\d+)?")


def _check_table_with_digits(path=oracle.FORGING_TOML):
    """{key: [(value, half_last_digit), ...]} from the raw text of the [check] table."""
    text = Path(path).read_text()
    sect = text.split("[check]", 1)[1]
    out = {}
    for line in sect.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or line.startswith("["):
            if line.startswith("["):
                break
            continue
        key, val = (s.strip() for s in line.split("=", 1))
        items = []
        for tok in _NUM.findall(val):
            mant = re.split("[eE]", tok)[0]
            exp = int(re.split("[eE]", tok)[1]) if re.search("[eE]", tok) else 0
            dec = len(mant.split(".")[1]) if "." in mant else 0
            items.append((float(tok), 0.5 * 10.0 ** (exp - dec)))
        out[key] = items
    return out


CHECK = _check_table_with_digits()
CFG = oracle.load_forging_toml()


def _forging_values():
    m = oracle.forging()
    exp = CFG["experiment"]
    q0 = np.array([exp["initial_theta1"], exp["initial_theta2"]]) * DEG
    assert np.allclose(q0, [-10 * DEG, -80 * DEG])
    Da, Ga = oracle.actuator_space(m, q0)
    q1 = np.array([-20.0, -70.0]) * DEG
    return {
        "d": m.d(q0),
        "J": m.J(q0),
        "M": m.M(q0),
        "G": m.G(q0),
        "D_actuator": Da,
        "G_actuator": Ga,
        "initial_cap_pressure": oracle.initial_cap_pressure(m, q0),
        "qddot": m.qddot(q1, [0.1, -0.2], [1.0e5, -2.0e4]),
    }


def test_check_table_parsed_consistently():
    # the digit-aware parse agrees with tomllib
    assert set(CHECK) == set(CFG["check"])
    for key, items in CHECK.items():
        ref = np.asarray(CFG["check"][key], dtype=float).reshape(-1)
        assert np.array_equal(ref, [v for v, _ in items]), key


@pytest.mark.parametrize("key", sorted(CFG["check"]))
def test_forging_check_values(key):
    got = np.asarray(_forging_values()[key], dtype=float).reshape(-1)
    items = CHECK[key]
    assert got.size == len(items), key
    for g, (ref, half) in zip(got, items):
        # within half a unit of the last printed digit (plus float round-off slack)
        assert abs(g - ref) <= half * (1 + 1e-6) + 1e-12 * abs(ref), (key, g, ref, half)
        assert abs(g - ref) <= 1e-7 * abs(ref), (key, g, ref)


def _machines():
    return [oracle.forging(), oracle.luffing_boom()]


def _random_states(m, k=6, seed=0):
    rng = np.random.default_rng(seed)
    if m.name == "forging_manipulator":
        lo, hi = np.array([-35, -110]) * DEG, np.array([15, -50]) * DEG
    else:
        lo, hi = np.array([5, -150]) * DEG, np.array([75, -30]) * DEG
    for _ in range(k):
        q = rng.uniform(lo, hi)
        qd = rng.uniform(-1.0, 1.0, m.n)
        f = rng.uniform(-1e5, 1e5, m.n_act)
        yield q, qd, f


@pytest.mark.parametrize("mi", [0, 1])
def test_M_symmetric_positive_definite(mi):
    m = _machines()[mi]
    for q, _, _ in _random_states(m):
        M = m.M(q)
        assert M.shape == (m.n, m.n)
        assert np.allclose(M, M.T, rtol=0, atol=1e-9 * np.abs(M).max())
        assert np.linalg.eigvalsh(M).min() > 0


@pytest.mark.parametrize("mi", [0, 1])
def test_christoffel_and_skew_symmetry(mi):
    m = _machines()[mi]
    for q, qd, _ in _random_states(m):
        C = m.C(q, qd)
        Md = m.Mdot(q, qd)
        scale = np.abs(Md).max() + np.abs(C).max() + 1.0
        S = Md - 2 * C
        assert np.allclose(S, -S.T, rtol=0, atol=1e-10 * scale)
        assert np.allclose(C @ qd, m.Cqdot(q, qd), rtol=1e-10, atol=1e-9 * scale)
        # Mdot by central differences along qdot
        h = 1e-6
        fd = (m.M(q + h * qd) - m.M(q - h * qd)) / (2 * h)
        assert np.allclose(Md, fd, rtol=1e-6, atol=1e-6 * np.abs(m.M(q)).max())


@pytest.mark.parametrize("mi", [0, 1])
def test_power_balance_and_J(mi):
    m = _machines()[mi]
    for q, qd, f in _random_states(m):
        J = m.J(q)
        assert J.shape == (m.n_act, m.n)
        h = 1e-6
        Jfd = np.column_stack(
            [(m.d(q + h * e) - m.d(q - h * e)) / (2 * h) for e in np.eye(m.n)]
        )
        assert np.allclose(J, Jfd, rtol=1e-7, atol=1e-9)
        qdd = m.qddot(q, qd, f)
        # equations of motion reproduce tau
        tau = m.M(q) @ qdd + m.Cqdot(q, qd) + m.G(q)
        assert np.allclose(tau, J.T @ f, rtol=1e-9, atol=1e-6)
        # dE/dt = qdot^T tau
        dE = qd @ (m.M(q) @ qdd + 0.5 * m.Mdot(q, qd) @ qd + m.G(q))
        assert dE == pytest.approx(qd @ J.T @ f, rel=1e-9, abs=1e-6)
        # energy along a short step: dE/dt by central differences of E(q(t), qdot(t))
        dt = 1e-6
        Ep = m.energy(q + dt * qd + 0.5 * dt**2 * qdd, qd + dt * qdd)
        Em = m.energy(q - dt * qd + 0.5 * dt**2 * qdd, qd - dt * qdd)
        assert (Ep - Em) / (2 * dt) == pytest.approx(qd @ J.T @ f, rel=1e-5, abs=1e-2)


def test_luffing_boom_potential_by_hand():
    m = oracle.luffing_boom()
    assert (m.n, m.n_act) == (2, 1)
    g = 9.81
    t1, t2 = 30 * DEG, -100 * DEG
    # boom
    z_boom = 1.8 * math.sin(t1)
    # lift cylinder
    Ky, Kz = 1.5 * math.cos(t1 - 8 * DEG), 1.5 * math.sin(t1 - 8 * DEG)
    ey, ez = Ky - 0.8, Kz + 0.6
    dl = math.hypot(ey, ez)
    z_barrel = -0.6 + 0.4 * ez / dl
    z_rod = Kz - 0.35 * ez / dl
    # pendulum + load hanging from the tip
    zT = 4.0 * math.sin(t1)
    z_pend = zT + 0.75 * math.sin(t2)
    z_load = zT + 1.5 * math.sin(t2)
    V = g * (800 * z_boom + 60 * z_barrel + 30 * z_rod + 40 * z_pend + 1000 * z_load)
    q = [t1, t2]
    assert m.potential(q) == pytest.approx(V, rel=1e-12)
    assert m.energy(q, [0, 0]) == pytest.approx(V, rel=1e-12)
    assert m.d(q)[0] == pytest.approx(dl, rel=1e-12)
    # gravity vector: dV/dtheta2 only from pendulum + load
    G = m.G(q)
    assert G[1] == pytest.approx(g * (40 * 0.75 + 1000 * 1.5) * math.cos(t2), rel=1e-12)
    # inertia: pendulum + load about T (absolute theta2), and cylinder not involved
    M = m.M(q)
    assert M[1, 1] == pytest.approx(7.5 + 40 * 0.75**2 + 20.0 + 1000 * 1.5**2, rel=1e-12)
    assert M[0, 1] == pytest.approx(
        4.0 * (40 * 0.75 + 1000 * 1.5) * math.cos(t1 - t2), rel=1e-12)
    # d depends on theta1 only
    assert m.J(q)[0, 1] == 0.0


def test_forging_geometry_consistency():
    """Parallelograms hold and the tong carrier keeps its 135 deg direction."""
    m = oracle.forging()
    names = m.point_names
    for q, _, _ in _random_states(m, k=3):
        P = dict(zip(names, np.array(m._f_points(q)).T))
        l3 = CFG["geometry"]["l3"]
        for a, b in (("F", "B"), ("H", "I"), ("D", "C"), ("G", "A")):
            v = P[b] - P[a]
            assert np.linalg.norm(v) == pytest.approx(l3, rel=1e-5)
            assert math.degrees(math.atan2(v[1], v[0])) == pytest.approx(135.0, abs=1e-4)
