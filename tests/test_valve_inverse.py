"""The 4/3 valve's inverse (control/valve_inverse.py, ``invert_43``) against the forward
valve model (hydraulics/valve_4_3.py, evaluated by CasADi): flows made by a known input
and known chamber pressures, in all four quadrants, give that input and those pressures
back; demands beyond the valve or the supply are flagged."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from redyn.control.valve_inverse import invert_43
from redyn.hydraulics import ProportionalValve43

PS, PT, A1, A2 = 20e6, 0.5e6, 0.010, 0.006     # Pa, Pa, m², m²
K_V = 0.1                                       # 1/V: ±10 V is the full opening


def _valve(overlap=0.02, area_a=1e-4, area_b=6e-5):
    return ProportionalValve43.linear(K_V, 0.7, 850.0, area_a, area_b, overlap=overlap)


def _forward(v):
    """(q_a, q_b) (m³/s) of u (V), P1, P2 (Pa) from the valve's own expressions."""
    u, p1, p2 = ca.SX.sym("u"), ca.SX.sym("p1"), ca.SX.sym("p2")
    f = ca.Function("valve", [u, p1, p2], list(v.flows(u, p1, p2, PS, PT)))
    return lambda U, P1, P2: tuple(np.array(q).ravel() for q in f.map(len(U))(U, P1, P2))


def _quadrant(rng, k, n=40):
    """n states of quadrant k: (u, P1, P2). Extending (u > 0) against a load (P1 high,
    F > 0) or pulled by one (P2 high, F < 0); retracting (u < 0) pushed by a load (P1
    high) or against one (P2 high)."""
    sign = 1.0 if k in (0, 1) else -1.0
    high_cap = k in (0, 2)
    u = sign * rng.uniform(0.05, 0.95, n) / K_V
    hi, lo = rng.uniform(6e6, 17e6, n), rng.uniform(0.6e6, 3e6, n)
    return u, (hi if high_cap else lo), (lo if high_cap else hi)


@pytest.mark.parametrize("quadrant", [0, 1, 2, 3])
@pytest.mark.parametrize("overlap", [0.0, 0.05])
def test_inverse_gives_back_input_and_pressures(quadrant, overlap):
    v = _valve(overlap)
    rng = np.random.default_rng(10 * quadrant + int(overlap * 100))
    u, p1, p2 = _quadrant(rng, quadrant)
    u = np.where(np.abs(K_V * u) < overlap + 0.02, np.sign(u) * (overlap + 0.05) / K_V, u)
    qa, qb = _forward(v)(u, p1, p2)
    F = A1 * p1 - A2 * p2
    assert np.all(np.sign(qa) == np.sign(u)) and np.all(np.sign(qb) == -np.sign(u))
    assert (np.all(F > 0) if quadrant in (0, 2) else np.all(F < 0))
    u_inv, p1_inv, p2_inv, flags = invert_43(v, qa, qb, F, A1, A2, PS, PT)
    np.testing.assert_allclose(u_inv, u, rtol=0, atol=1e-5)           # V
    np.testing.assert_allclose(p1_inv, p1, rtol=1e-6, atol=10.0)      # Pa
    np.testing.assert_allclose(p2_inv, p2, rtol=1e-6, atol=10.0)
    np.testing.assert_allclose(A1 * p1_inv - A2 * p2_inv, F, rtol=1e-12)
    qa_inv, qb_inv = _forward(v)(u_inv, p1_inv, p2_inv)    # the forward model agrees
    np.testing.assert_allclose(qa_inv, qa, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(qb_inv, qb, rtol=1e-6, atol=1e-12)
    assert not flags["valve"].any() and not flags["supply"].any()


def test_inverse_in_the_laminar_core():
    """Pressure drops across the metering edges below dp_laminar (1e5 Pa): the orifice's
    laminar branch is inverted too."""
    v = _valve(0.0)
    u = np.array([2.0, 5.0, -3.0, -6.0])
    p1 = np.array([PS - 4e4, PT + 9e4, PT + 5e4, PS - 8e4])     # near the supply or tank
    p2 = np.array([PT + 6e4, PT + 3e4, PS - 7e4, PT + 8e4])
    qa, qb = _forward(v)(u, p1, p2)
    u_inv, p1_inv, p2_inv, _ = invert_43(v, qa, qb, A1 * p1 - A2 * p2, A1, A2, PS, PT)
    np.testing.assert_allclose(u_inv, u, atol=1e-5)
    np.testing.assert_allclose(np.c_[p1_inv, p2_inv], np.c_[p1, p2], rtol=1e-6, atol=10.0)


def test_demands_beyond_the_valve_and_the_supply_are_flagged():
    v = _valve(0.02)
    fwd = _forward(v)
    full_a, full_b = fwd(np.array([10.0]), np.array([8e6]), np.array([2e6]))
    qa, qb = 2 * full_a, 2 * full_b          # twice what the open valve passes there
    u, _, _, flags = invert_43(v, qa, qb, np.array([A1 * 8e6 - A2 * 2e6]), A1, A2, PS, PT)
    assert flags["valve"].all() and u[0] == pytest.approx(10.0)
    # a load that needs a cap pressure above the supply
    F = np.array([A1 * (PS + 3e6) - A2 * 1e6])
    _, p1, _, flags = invert_43(v, np.array([1e-4]), np.array([-6e-5]), F, A1, A2, PS, PT)
    assert flags["supply"].all() and p1[0] > PS
