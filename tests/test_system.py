"""The state-space model of the whole machine (system.HydraulicSystem, paper eq. 33),
evaluated pointwise — no integration here (that is tests/test_simulate.py).

Independent references: the canonical [check] values of
tests/data/reference_forging_manipulator.toml, the valve law of eq. 27-29 written out by
hand with math.sqrt, central finite differences for the Jacobian.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from redyn import InputError
from redyn.plant.system import HydraulicSystem, SystemOptions

HERE = Path(__file__).resolve().parent
REF = tomllib.loads((HERE / "data" / "reference_forging_manipulator.toml").read_text())
CHECK = REF["check"]
Q0 = np.radians([REF["experiment"]["initial_theta1"], REF["experiment"]["initial_theta2"]])
P_ROD0 = REF["experiment"]["initial_rod_pressure"]
HYD = REF["hydraulics"]
P_S, P_T, DP, RHO, BETA = (HYD[k] for k in ("supply_pressure", "tank_pressure",
                                            "compensator_dp", "density", "bulk_modulus"))
POLY = (0.3, 0.5, 0.2)   # p(sigma) of the reference file
ACT = REF["actuators"]


def gain(x_v, gmax, x0):
    """g(x_v) of the reference file, by hand."""
    if abs(x_v) <= x0:
        return 0.0
    s = min(1.0, (abs(x_v) - x0) / (1 - x0))
    return math.copysign(gmax * sum(c * s ** (k + 1) for k, c in enumerate(POLY)), x_v)


# ------------------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def act_sys(forging):
    return HydraulicSystem(forging, "actuator")


@pytest.fixture(scope="module")
def joint_sys(forging):
    return HydraulicSystem(forging, "joint")


def outputs(system, z, u, p, t=0.0):
    out = system.output_function(t=t, z=z, u=u, p=p)
    return {k: np.array(v).ravel() for k, v in out.items()}


def rhs(system, z, u, p, t=0.0):
    return np.array(system.rhs(t, z, u, p)).ravel()


# ------------------------------------------------------------------ structure and names
def test_state_names_and_sizes(act_sys, joint_sys, boom):
    assert act_sys.state_names() == [
        "d_lift", "ddot_lift", "p_cap_lift", "p_rod_lift",
        "d_horizontal", "ddot_horizontal", "p_cap_horizontal", "p_rod_horizontal"]
    assert joint_sys.state_names() == [
        "theta1", "theta2", "theta1_dot", "theta2_dot",
        "p_cap_lift", "p_rod_lift", "p_cap_horizontal", "p_rod_horizontal"]
    for s in (act_sys, joint_sys):
        assert s.n_z == len(s.state_names()) == 8
        assert s.z.shape == (8, 1) and s.u.shape == (2, 1)
        assert s.p.shape[0] == len(s.parameter_names)
    b = HydraulicSystem(boom)            # not fully actuated: joint coordinates by default
    assert b.coordinates == "joint"
    assert b.state_names() == ["theta1", "theta2", "theta1_dot", "theta2_dot",
                               "p_cap_lift", "p_rod_lift"]


def test_coordinates_validated(forging, boom):
    with pytest.raises(InputError, match="coordinates must be"):
        HydraulicSystem(forging, "cartesian")
    with pytest.raises(InputError, match="joint"):
        HydraulicSystem(boom, "actuator")


def test_parameter_vector_nominal_and_overrides(act_sys):
    nominal = dict(zip(act_sys.parameter_names, act_sys.parameter_vector()))
    for k in ("supply_pressure", "tank_pressure", "compensator_dp", "density", "bulk_modulus"):
        assert nominal[k] == HYD[k]
    for a in ("lift", "horizontal"):
        for k in ("dead_volume_cap", "dead_volume_rod", "leakage", "coulomb_friction",
                  "viscous_friction", "gmax_cap", "gmax_rod", "valve_gain", "deadband"):
            assert nominal[f"{a}.{k}"] == ACT[a][k], (a, k)
    p = dict(zip(act_sys.parameter_names,
                 act_sys.parameter_vector({"lift.leakage": 0, "bulk_modulus": 1.0e9})))
    assert p["lift.leakage"] == 0 and p["bulk_modulus"] == 1.0e9
    assert p["horizontal.leakage"] == ACT["horizontal"]["leakage"]
    with pytest.raises(InputError, match="unknown parameter 'lift.leak'"):
        act_sys.parameter_vector({"lift.leak": 1.0})


@pytest.mark.parametrize("override", [{"lift.dead_volume_cap": -1e-3}, {"density": 0.0},
                                      {"bulk_modulus": float("nan")},
                                      {"compensator_dp": -1.0e6}])
def test_parameter_vector_rejects_impossible_values(act_sys, override):
    with pytest.raises(InputError):
        act_sys.parameter_vector(override)


def test_state_packing_round_trip(act_sys, joint_sys, forging):
    rng = np.random.default_rng(1)
    q = Q0 + rng.uniform(-0.05, 0.05, 2)
    qdot = rng.uniform(-0.1, 0.1, 2)
    pc, pr = rng.uniform(1e6, 1e7, 2), rng.uniform(1e6, 1e7, 2)
    d_ref, ddot_ref = forging.to_actuator(q, qdot)
    for s in (act_sys, joint_sys):
        o = outputs(s, s.state(q, qdot, pc, pr), [0, 0], s.parameter_vector())
        np.testing.assert_allclose(o["q"], q, rtol=0, atol=1e-10)
        np.testing.assert_allclose(o["qdot"], qdot, rtol=0, atol=1e-10)
        np.testing.assert_allclose(o["d"], d_ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(o["ddot"], ddot_ref, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(o["p_cap"], pc)
        np.testing.assert_array_equal(o["p_rod"], pr)


# ---------------------------------------------------------------- initial state, at rest
@pytest.mark.parametrize("coords", ["actuator", "joint"])
def test_equilibrium_matches_reference_and_is_at_rest(forging, act_sys, joint_sys, coords):
    s = act_sys if coords == "actuator" else joint_sys
    p = s.parameter_vector()
    z = s.equilibrium(Q0, P_ROD0, p)
    o = outputs(s, z, [0, 0], p)
    np.testing.assert_allclose(o["p_cap"], CHECK["initial_cap_pressure"], rtol=0, atol=0.01)
    np.testing.assert_array_equal(o["p_rod"], [P_ROD0, P_ROD0])
    np.testing.assert_allclose(o["d"], CHECK["d"], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(o["ddot"], [0, 0])
    # u = 0 and u inside both deadbands (|k_v u| < x0): valve closed, mechanics at rest
    for u in ([0.0, 0.0], [0.5, -0.5], [-0.5, 0.5]):
        o = outputs(s, z, u, p)
        zd = rhs(s, z, u, p)
        assert np.all(o["q_a"] == 0) and np.all(o["q_b"] == 0)
        np.testing.assert_allclose(o["dddot"], 0, atol=1e-9)
        np.testing.assert_allclose(o["qddot"], 0, atol=1e-9)
        mech = [0, 1, 4, 5] if coords == "actuator" else [0, 1, 2, 3]
        np.testing.assert_allclose(zd[mech], 0, atol=1e-9)
        # the only pressure change is the internal leakage, eq. 30
        for i, a in enumerate(("lift", "horizontal")):
            v1 = ACT[a]["dead_volume_cap"] + ACT[a]["area_cap"] * (CHECK["d"][i] - ACT[a]["s_min"])
            v2 = ACT[a]["dead_volume_rod"] + ACT[a]["area_rod"] * (
                ACT[a]["s_min"] + ACT[a]["stroke"] - CHECK["d"][i])
            leak = ACT[a]["leakage"] * (o["p_cap"][i] - o["p_rod"][i])
            k = (4 * i + 2) if coords == "actuator" else (4 + 2 * i)
            assert zd[k] == pytest.approx(-BETA * leak / v1, rel=1e-9)
            assert zd[k + 1] == pytest.approx(BETA * leak / v2, rel=1e-9)


def test_equilibrium_rejects_impossible_states(act_sys):
    with pytest.raises(InputError, match="rod pressure of 'lift', 30 MPa"):
        act_sys.equilibrium(Q0, 3.0e7)
    # The horizontal cylinder hangs almost unloaded: 100 Pa on the rod side needs a
    # negative cap pressure.
    with pytest.raises(InputError, match="'horizontal' at rest needs a cap pressure of -"):
        act_sys.equilibrium(Q0, [2.0e6, 100.0])
    with pytest.raises(InputError, match="outside its stroke"):
        act_sys.equilibrium(np.radians([15.0, -80.0]), P_ROD0)


def test_equilibrium_rejects_negative_rod_pressure(act_sys):
    with pytest.raises(InputError):
        act_sys.equilibrium(Q0, [-5.0e5, 2.0e6])


# ----------------------------------------------------------------- the valve via the system
def _state_with_pressures(s, p1, p2):
    z = s.equilibrium(Q0, P_ROD0).copy()
    k = [2, 6] if s.coordinates == "actuator" else [4, 6]
    for i in range(2):
        z[k[i]], z[k[i] + 1] = p1, p2
    return z


@pytest.mark.parametrize("i,name", [(0, "lift"), (1, "horizontal")])
@pytest.mark.parametrize("u", [10.0, 5.0, 3.0])
def test_compensated_flow_independent_of_load(act_sys, i, name, u):
    s, p = act_sys, act_sys.parameter_vector()
    a = ACT[name]
    root = math.sqrt(2 / RHO)
    x_v = a["valve_gain"] * u
    g1, g2 = gain(x_v, a["gmax_cap"], a["deadband"]), gain(x_v, a["gmax_rod"], a["deadband"])
    assert g1 > 0
    # extending (u > 0): P -> A metered at dP whatever the load, B -> T by the rod pressure
    for p1, p2 in itertools.product(np.linspace(P_T + 0.2e6, P_S - DP - 0.2e6, 6),
                                    [0.5e6, 2e6, 9e6]):
        o = outputs(s, _state_with_pressures(s, p1, p2), [u, u], p)
        assert o["q_a"][i] == pytest.approx(g1 * root * math.sqrt(DP), rel=1e-12)
        assert o["q_b"][i] == pytest.approx(-g2 * root * math.sqrt(p2 - P_T), rel=1e-12)
    # retracting (u < 0): P -> B metered at dP, A -> T by the cap pressure
    for p1, p2 in itertools.product([0.5e6, 3e6, 12e6],
                                    np.linspace(P_T + 0.2e6, P_S - DP - 0.2e6, 6)):
        o = outputs(s, _state_with_pressures(s, p1, p2), [-u, -u], p)
        assert o["q_b"][i] == pytest.approx(g2 * root * math.sqrt(DP), rel=1e-12)
        assert o["q_a"][i] == pytest.approx(-g1 * root * math.sqrt(p1 - P_T), rel=1e-12)


@pytest.mark.parametrize("i,name", [(0, "lift"), (1, "horizontal")])
def test_compensator_saturates_near_supply(act_sys, i, name):
    s, p = act_sys, act_sys.parameter_vector()
    a = ACT[name]
    root = math.sqrt(2 / RHO)
    # P_s - P_load < dP (beyond the 1e5 Pa rounding band, above the 1e5 Pa laminar core):
    # the meter-in edge sees only P_s - P_load
    loads = np.linspace(P_S - DP + 0.15e6, P_S - 0.15e6, 5)
    q_ext, q_ret = [], []
    for pl in loads:
        o = outputs(s, _state_with_pressures(s, pl, 2e6), [10, 10], p)
        q_ext.append(o["q_a"][i])
        assert o["q_a"][i] == pytest.approx(a["gmax_cap"] * root * math.sqrt(P_S - pl), rel=1e-12)
        o = outputs(s, _state_with_pressures(s, 2e6, pl), [-10, -10], p)
        q_ret.append(o["q_b"][i])
        assert o["q_b"][i] == pytest.approx(a["gmax_rod"] * root * math.sqrt(P_S - pl), rel=1e-12)
    assert np.all(np.diff(q_ext) < 0) and np.all(np.diff(q_ret) < 0)
    full = a["gmax_cap"] * root * math.sqrt(DP)
    assert q_ext[-1] < 0.5 * full
    # at and above supply the meter-in flow vanishes or reverses (documented signed root)
    for pl in (P_S, P_S + 2e6):
        o = outputs(s, _state_with_pressures(s, pl, 2e6), [10, 10], p)
        assert o["q_a"][i] <= 0 and np.isfinite(o["q_a"][i])


PRESSURES = [-1.0e6, 0.0, 1.0e3, P_T, 1.0e6, 5.0e6, P_S - DP, P_S, 2.0e7, 5.0e7]
INPUTS = [-10.0, -1.0, 0.0, 1.0, 10.0]


@pytest.mark.parametrize("coords", ["actuator", "joint"])
def test_no_nan_in_rhs_or_jacobian_for_any_pressures(act_sys, joint_sys, coords):
    s = act_sys if coords == "actuator" else joint_sys
    p = s.parameter_vector()
    base = s.equilibrium(Q0, P_ROD0, p)
    vel = [1, 5] if coords == "actuator" else [2, 3]
    pk = [2, 3, 6, 7] if coords == "actuator" else [4, 5, 6, 7]
    zs, us = [], []
    for (p1, p2), u, v in itertools.product(itertools.product(PRESSURES, PRESSURES), INPUTS,
                                            (0.0, 0.05, -0.05)):
        z = base.copy()
        z[pk] = [p1, p2, p2, p1]       # one cylinder with (p1, p2), the other reversed
        z[vel] = [v, -v]
        zs.append(z)
        us.append([u, -u])
    Z, U = np.array(zs).T, np.array(us).T
    N = Z.shape[1]
    P = np.repeat(p[:, None], N, axis=1)
    f = np.array(s.rhs.map(N)(np.zeros((1, N)), Z, U, P))
    assert np.isfinite(f).all(), "NaN/inf in rhs"
    J = s.jacobian.map(N)(np.zeros((1, N)), Z, U, P)
    J = np.array(ca.densify(J))
    assert np.isfinite(J).all(), "NaN/inf in the Jacobian"
    o = s.output_function.map(N)(np.zeros((1, N)), Z, U, P)
    for v in o:
        assert np.isfinite(np.array(v)).all()


def test_valve_closed_in_deadband_for_any_pressures(act_sys):
    s, p = act_sys, act_sys.parameter_vector()
    for p1, p2 in itertools.product(PRESSURES, PRESSURES):
        for u in (-1.0, 0.0, 1.0):           # |k_v u| = 0.1 <= both deadbands
            o = outputs(s, _state_with_pressures(s, p1, p2), [u, u], p)
            assert np.all(o["q_a"] == 0) and np.all(o["q_b"] == 0), (p1, p2, u)


@pytest.mark.parametrize("coords", ["actuator", "joint"])
def test_jacobian_matches_finite_differences(forging, act_sys, joint_sys, coords):
    s = act_sys if coords == "actuator" else joint_sys
    rng = np.random.default_rng(7)
    p = s.parameter_vector()
    # steps: 1e-7 m or rad, 1e-7 m/s or rad/s, 1 Pa
    scale = np.array([1.0 if n.startswith("p_") else 1e-7 for n in s.state_names()])
    for _ in range(6):
        q = Q0 + rng.uniform(-0.08, 0.08, 2)
        qdot = rng.uniform(-0.1, 0.1, 2)
        z = s.state(q, qdot, rng.uniform(2e6, 12e6, 2), rng.uniform(2e6, 12e6, 2))
        u = rng.choice([-1, 1], 2) * rng.uniform(2.0, 9.0, 2)
        J = np.array(s.jacobian(0.0, z, u, p))
        fd = np.empty_like(J)
        for k in range(s.n_z):
            e = np.zeros(s.n_z)
            e[k] = scale[k]
            fd[:, k] = (rhs(s, z + e, u, p) - rhs(s, z - e, u, p)) / (2 * scale[k])
        # compare the change of each rate per step, row by row
        for r in range(s.n_z):
            ref = np.abs(fd[r] * scale).max() + 1e-300
            np.testing.assert_allclose(J[r] * scale, fd[r] * scale, atol=1e-5 * ref, rtol=0,
                                       err_msg=f"row {r} ({s.state_names()[r]})")


def test_options_change_the_model(forging):
    """SystemOptions reach the equations: the laminar core and the cavitation floor."""
    s0 = HydraulicSystem(forging, options=SystemOptions())
    s1 = HydraulicSystem(forging, options=SystemOptions(dp_laminar=3e6))
    p = s0.parameter_vector()
    z = s0.equilibrium(Q0, P_ROD0, p).copy()
    z[3] = P_T + 1e6                      # rod side 1 MPa above tank: inside the wider core
    q0 = outputs(s0, z, [10, 0], p)["q_b"][0]
    q1 = outputs(s1, z, [10, 0], p)["q_b"][0]
    assert q0 == pytest.approx(-ACT["lift"]["gmax_rod"] * math.sqrt(2 / RHO) * math.sqrt(1e6),
                               rel=1e-12)
    assert q1 != pytest.approx(q0, rel=1e-3)


def test_valves_are_interchangeable(forging):
    """A 4/3 valve replaces the compensated one for one cylinder through SystemOptions; the
    system's flows are the valve's own, at a state with the spool open."""
    from redyn.hydraulics import ProportionalValve43

    valve = ProportionalValve43.linear(0.1, 0.7, 870.0, 1.0e-5, 1.0e-5, overlap=0.05)
    system = HydraulicSystem(forging, options=SystemOptions(valve_overrides={"lift": valve}))
    z = system.equilibrium(np.radians([-10.0, -80.0]), 2.0e6)
    p = system.parameter_vector()
    u = np.array([-4.0, -2.3])
    out = dict(zip(system.outputs, system.output_function(0.0, z, u, p)))
    q_a, q_b = (float(ca.DM(v)) for v in valve.flows(u[0], z[2], z[3], 16.0e6, 0.3e6))
    assert float(out["q_a"][0]) == pytest.approx(q_a, rel=1e-12)
    assert float(out["q_b"][0]) == pytest.approx(q_b, rel=1e-12)
    assert q_a < 0 < q_b      # retracting: cap side drains, rod side fed
