"""tests/data/palletizer.toml, a new user's machine (docs/model-format.md only): its
mechanics against an independent Lagrangian written here from the geometry by hand — the
parallelogram makes the tie rod turn with the lower arm and the upper arm with the crank,
θ_upper = θ2 − π — with the cylinders made massless so that only the links and the
payload carry energy. M and G by finite differences of the bodies' positions, C q̇ from
the Christoffel symbols of that M (central differences), the cylinder lengths by the law
of cosines' vector form."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import redyn

FILE = Path(__file__).parent / "data" / "palletizer.toml"


def _e(a):
    return np.array([np.cos(a), np.sin(a)])


def _bodies(q):
    """(mass kg, com (2,) m, angle rad, inertia kg m²) of each body at q."""
    t1, t2 = q
    phi = t2 - np.pi                                  # the parallelogram: upper ∥ crank
    A, C = 1.6 * _e(t1), 0.4 * _e(t2)
    return [(150.0, 0.8 * _e(t1), t1, 32.0), (20.0, 0.2 * _e(t2), t2, 0.3),
            (15.0, C + 0.8 * _e(t1), t1, 3.2), (120.0, A + 0.7 * _e(phi), phi, 40.0),
            (200.0, A + 1.8 * _e(phi), phi, 0.0)]      # the payload at upper.T


def _mass_gravity(q, h=1e-6):
    n = len(q)
    parts = [[], []]
    for k in range(n):
        dq = np.zeros(n)
        dq[k] = h
        up, dn = _bodies(q + dq), _bodies(q - dq)
        parts[k] = [((a[1] - b[1]) / (2 * h), (a[2] - b[2]) / (2 * h)) for a, b in zip(up, dn)]
    M, G = np.zeros((n, n)), np.zeros(n)
    for j, (m, _, _, inertia) in enumerate(_bodies(q)):
        Jv = np.column_stack([parts[k][j][0] for k in range(n)])
        Jw = np.array([parts[k][j][1] for k in range(n)])
        M += m * Jv.T @ Jv + inertia * np.outer(Jw, Jw)
        G += m * 9.81 * Jv[1]
    return M, G


def _coriolis(q, qd, h=1e-5):
    """C(q, q̇) q̇ = Ṁ q̇ − ½ ∂(q̇ᵀ M q̇)/∂q, both by central differences of M."""
    n = len(q)
    dM = []
    for k in range(n):
        dq = np.zeros(n)
        dq[k] = h
        dM.append((_mass_gravity(q + dq)[0] - _mass_gravity(q - dq)[0]) / (2 * h))
    Mdot = sum(dM[k] * qd[k] for k in range(n))
    return Mdot @ qd - 0.5 * np.array([qd @ dM[k] @ qd for k in range(n)])


@pytest.fixture(scope="module")
def massless(tmp_path_factory):
    text = FILE.read_text()
    for part in ("barrel", "rod"):
        for old in ("mass = 12.0, com = 0.3, inertia = 0.4", "mass = 6.0, com = 0.3, inertia = 0.2",
                    "mass = 10.0, com = 0.3, inertia = 0.3",
                    "mass = 5.0, com = 0.3, inertia = 0.15"):
            text = text.replace(f"{part} = {{ {old} }}", f"{part} = {{ mass = 0.0, com = 0.3, "
                                "inertia = 0.0 }")
    assert text.count("mass = 0.0, com = 0.3, inertia = 0.0") == 4
    path = tmp_path_factory.mktemp("palletizer") / "massless.toml"
    path.write_text(text)
    return redyn.load_model(path)


def test_joint_space_equals_a_hand_written_lagrangian(massless):
    rng = np.random.default_rng(7)
    lo = np.array([c.lower for c in massless.mechanism.coordinates])
    hi = np.array([c.upper for c in massless.mechanism.coordinates])
    for _ in range(4):
        q = lo + (hi - lo) * rng.uniform(0.05, 0.95, 2)
        qd = rng.normal(0, 0.4, 2)
        M, Cqd, G = massless.joint_space(q, qdot=qd)
        M0, G0 = _mass_gravity(q)
        assert np.abs(M - M0).max() < 1e-6 * np.abs(M0).max()
        assert np.abs(G - G0).max() < 1e-6 * np.abs(G0).max()
        C0 = _coriolis(q, qd)
        assert np.abs(Cqd - C0).max() < 1e-5 * max(np.abs(C0).max(), 1.0)


def test_cylinder_lengths_and_jacobian_by_hand(massless):
    q = np.radians([72.0, 160.0])
    d, J, _ = massless.kinematics(q)
    B1, B2 = np.array([0.5, -0.3]), np.array([-0.4, -1.2])

    def lengths(q):
        t1, t2 = q
        K = 0.7 * _e(t1)
        E = 0.3 * _e(t2) + 0.08 * _e(t2 + np.pi / 2)
        return np.array([np.linalg.norm(K - B1), np.linalg.norm(E - B2)])
    assert np.allclose(d, lengths(q), atol=1e-12)
    h = 1e-6
    Jfd = np.column_stack([(lengths(q + h * e) - lengths(q - h * e)) / (2 * h)
                           for e in np.eye(2)])
    assert np.allclose(J, Jfd, atol=1e-8)
