"""Linearization and operating points (redyn.control): against central differences of the
nonlinear right-hand side and the textbook natural frequency of blocked cylinders."""

from __future__ import annotations

import numpy as np
import pytest

from redyn.control import linearize, trim
from redyn.errors import InputError
from redyn.plant.system import HydraulicSystem


@pytest.fixture(scope="module")
def system(forging):
    return HydraulicSystem(forging)


@pytest.fixture(scope="module")
def hold(system, forging):
    d = forging.kinematics(forging.mechanism.experiment.initial_q)[0]
    return trim(system, d)


def test_trim_holds_the_load_without_drift(system, forging, hold):
    exp = forging.mechanism.experiment
    p = system.parameter_vector()
    z_eq = system.equilibrium(exp.initial_q, exp.initial_rod_pressure, p)
    drift = np.abs(np.array(system.rhs(0, z_eq, [0, 0], p)).ravel()[2::4]).max()
    assert drift > 1e4                          # today's equilibrium: tens of kPa/s
    assert hold.max_pressure_rate < 1e-3        # Pa/s
    assert hold.max_acceleration < 1e-9
    # the valves sit just outside their deadbands, on the side that makes up for leakage
    k_v, x0 = 0.1, np.array([0.15, 0.10])
    assert np.all(np.abs(hold.u) * k_v > x0) and np.all(np.abs(hold.u) * k_v < x0 + 0.01)
    # the pressure-compensated valve fixes the meter-out pressure: √(P − P_T) = g1/g2 √ΔP
    assert hold.z[3] == pytest.approx(0.3e6 + (2.04 / 2.45) ** 2 * 1e6, rel=1e-3)


def test_trim_steady_motion_and_refusal(system, hold):
    d = hold.z[0::4]
    op = trim(system, d, [0.02, -0.03])
    assert op.max_pressure_rate < 1e-2 and op.max_acceleration < 1e-8
    assert op.u[0] > 0 > op.u[1]
    with pytest.raises(InputError, match="fully open valve"):
        trim(system, d, [0.2, 0.0])             # beyond the lift valve's flow


def test_linearization_matches_central_differences(system, hold):
    p = system.parameter_vector()
    for z, u in ((hold.z, hold.u), (hold.z + np.r_[0, 0.03, 2e5, -1e5, 0, -0.02, 1e5, 3e5],
                                    hold.u + [2.0, -1.5])):
        L = linearize(system, z, u, p)
        f = lambda zz, uu: np.array(system.rhs(0, zz, uu, p)).ravel()  # noqa: E731
        scale = np.array([1e-3, 1e-3, 1e3, 1e3] * 2)
        A = np.column_stack([(f(z + h * e, u) - f(z - h * e, u)) / (2 * h)
                             for h, e in zip(scale * 1e-3, np.eye(8))])
        B = np.column_stack([(f(z, u + 1e-5 * e) - f(z, u - 1e-5 * e)) / 2e-5 for e in np.eye(2)])
        for exact, fd in ((L.A, A), (L.B, B)):
            err = np.abs(exact - fd) / (np.abs(exact) + np.abs(exact).max(axis=1, keepdims=True) * 1e-9 + 1e-300)
            assert np.max(np.where(np.abs(exact) > 0, err, 0)) < 1e-6
        assert np.allclose(L.C, np.kron(np.eye(2), [1, 0, 0, 0])) and not L.D.any()


def test_blocked_cylinders_have_the_textbook_frequency(system, forging, hold):
    """Valves closed (inside the deadband), no friction, no leakage: the hydraulic modes are
    ω² = eig(D_d⁻¹ (K_h + ∂G_d/∂d)) with k_h = β (A1²/V1 + A2²/V2) per cylinder."""
    over = {f"{a}.{k}": 0.0 for a in forging.actuator_names
            for k in ("coulomb_friction", "viscous_friction", "leakage")}
    p = system.parameter_vector(over)
    z = hold.z.copy()
    L = linearize(system, z, [0.0, 0.0], p)
    assert not L.B.any()                          # the deadband: no input at all
    d = z[0::4]
    D_d, _, G_d = forging.actuator_space(d, [0, 0])
    dG = np.column_stack([(forging.actuator_space(d + h, [0, 0])[2]
                           - forging.actuator_space(d - h, [0, 0])[2]) / 2e-6
                          for h in np.eye(2) * 1e-6])
    k_h = []
    for i, act in enumerate(forging.mechanism.actuators.values()):
        h = act.hydraulics
        x = d[i] - act.s_min
        V1, V2 = h.dead_volume_cap + h.area_cap * x, h.dead_volume_rod + h.area_rod * (act.stroke - x)
        k_h.append(8e8 * (h.area_cap ** 2 / V1 + h.area_rod ** 2 / V2))
    w_textbook = np.sort(np.sqrt(np.linalg.eigvals(np.linalg.solve(D_d, np.diag(k_h) + dG)).real))
    w = np.sort([m.natural_frequency for m in L.modes() if m.oscillatory])
    assert w == pytest.approx(w_textbook, rel=1e-6)
    assert all(abs(m.damping) < 1e-9 for m in L.modes() if m.oscillatory)


def test_zero_order_hold_discretization(system, hold):
    L = linearize(system, hold.z, hold.u)
    T = 1e-3
    Phi, Gam = L.discretize(T)
    # against a fine explicit integration of the linear system over one period
    x, n = np.zeros(8), 20000
    u = np.array([0.3, -0.2])
    for _ in range(n):
        x = x + T / n * (L.A @ x + L.B @ u)
    assert np.allclose(Gam @ u, x, rtol=1e-3, atol=1e-9 * np.abs(x).max())
    assert np.allclose(np.abs(np.linalg.eigvals(Phi)), np.abs(np.exp(L.eigenvalues() * T)), rtol=1e-8)


def test_to_statespace_needs_python_control(system, hold):
    L = linearize(system, hold.z, hold.u)
    try:
        import control  # noqa: F401
    except ImportError:
        with pytest.raises(InputError, match="pip install control"):
            L.to_statespace()
        return
    sys_c = L.to_statespace(1e-3)
    assert sys_c.dt == 1e-3


def test_compiled_linearization_equals_the_virtual_machine(system, hold):
    """After its warm-up calls linearize runs compiled (control/linearize.py, _Compiled):
    the same matrices (to rounding) and the same refusals."""
    from redyn.control.linearize import _Compiled, _functions

    rng = np.random.default_rng(5)
    fast, p = _Compiled(system), system.parameter_vector()
    for _ in range(20):
        z = hold.z * (1 + 0.01 * rng.standard_normal(system.n_z))
        u = hold.u + 0.5 * rng.standard_normal(system.n_act)
        a = fast(z, u)
        for key, ref in zip(("zdot", "A", "B", "C", "D"), _functions(system)(z, u, p)):
            ref = np.array(ref).reshape(np.shape(getattr(a, key)))
            np.testing.assert_allclose(getattr(a, key), ref, rtol=1e-12,
                                       atol=1e-12 * np.abs(ref).max())
    assert a.state_names == tuple(system.state_names())
    p2 = p.copy()
    p2[system.parameter_names.index("bulk_modulus")] *= 2      # other parameters, then nominal
    stiffer, nominal = fast(hold.z, hold.u, p2), fast(hold.z, hold.u)
    np.testing.assert_allclose(stiffer.A, np.array(_functions(system)(hold.z, hold.u, p2)[1]),
                               rtol=1e-12, atol=1e-12 * np.abs(stiffer.A).max())
    np.testing.assert_allclose(nominal.A, np.array(_functions(system)(hold.z, hold.u, p)[1]),
                               rtol=1e-12, atol=1e-12 * np.abs(nominal.A).max())
    assert not np.allclose(stiffer.A, nominal.A)
    with pytest.raises(InputError, match="needs z"):
        fast(hold.z[:3], hold.u)
    with pytest.raises(InputError, match="not finite"):
        fast(hold.z * np.nan, hold.u)
    with pytest.raises(InputError, match="needs p"):
        fast(hold.z, hold.u, np.zeros(2))
