"""Hydraulic components, each formula against an independent computation.

Numbers are the forging manipulator's (reference/forging_manipulator.toml, lift actuator).
Symbolic expressions are evaluated numerically through casadi.Function.
"""

import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from redyn.errors import InputError, ModelFileError
from redyn.hydraulics import (
    ConstantBulkModulus,
    ConstantPressureSupply,
    Cylinder,
    EntrainedAirBulkModulus,
    FlowGain,
    Friction,
    LinearOpening,
    PolynomialOpening,
    PressureCompensatedValve,
    ProportionalValve43,
    SpoolDynamics,
    Valve,
    signed_sqrt,
)
from redyn.hydraulics.smooth import smooth_max, smooth_min, smooth_ramp, smooth_step

# [hydraulics] and [actuators.lift] of the reference file
P_S, P_T, DP, RHO, BETA = 16.0e6, 0.3e6, 1.0e6, 870.0, 8.0e8
A1, A2, STROKE, S_MIN, V01, V02, C_T = 0.024544, 0.011820, 0.6, 0.902, 2.0e-3, 2.0e-3, 2.0e-13
GMAX_CAP, GMAX_ROD, X0, K_V = 2.04e-5, 2.45e-5, 0.15, 0.1


def scalar_function(expression, n):
    """A numeric f(*xs) -> (value, gradient) of expression(*symbols) with n scalar inputs."""
    xs = [ca.SX.sym(f"x{i}") for i in range(n)]
    out = expression(*xs)
    out = ca.vertcat(*out) if isinstance(out, tuple) else ca.vertcat(out)
    f = ca.Function("f", xs, [out, ca.jacobian(out, ca.vertcat(*xs))])

    def evaluate(*values):
        value, jac = f(*values)
        return np.array(value).ravel(), np.array(jac)

    return evaluate


def lift_valve():
    return PressureCompensatedValve(FlowGain(GMAX_CAP, X0), FlowGain(GMAX_ROD, X0), K_V, DP,
                                    RHO)


def lift_cylinder(**changes):
    parameters = dict(area_cap=A1, area_rod=A2, stroke=STROKE, s_min=S_MIN,
                      dead_volume_cap=V01, dead_volume_rod=V02, leakage=C_T,
                      bulk_modulus=BETA)
    return Cylinder(**(parameters | changes))


def gain_by_hand(x_v, gmax, x0=X0):
    """The TOML's g(x_v), written out with math and Python branches."""
    if abs(x_v) <= x0:
        return 0.0
    s = min(1.0, (abs(x_v) - x0) / (1 - x0))
    return math.copysign(gmax * (0.3 * s + 0.5 * s**2 + 0.2 * s**3), x_v)


# ------------------------------------------------------------------ regularizations
def test_signed_sqrt_equals_square_root_outside_laminar_core():
    f = scalar_function(lambda dp: signed_sqrt(dp, 1e5), 1)
    for dp in [1e5, 2e5, 1e6, 3e7, -1e5, -4e6]:
        value, slope = f(dp)
        assert value[0] == pytest.approx(math.copysign(math.sqrt(abs(dp)), dp), rel=1e-14)
        assert slope[0, 0] == pytest.approx(0.5 / math.sqrt(abs(dp)), rel=1e-12)


def test_signed_sqrt_is_c1_at_transition_and_finite_at_zero():
    dp_lam = 1e5
    f = scalar_function(lambda dp: signed_sqrt(dp, dp_lam), 1)
    for edge in [dp_lam, -dp_lam]:
        (inside, inside_slope), (outside, outside_slope) = (f(edge * (1 - 1e-10)),
                                                            f(edge * (1 + 1e-10)))
        assert inside[0] == pytest.approx(outside[0], rel=1e-9)
        assert inside_slope[0, 0] == pytest.approx(outside_slope[0, 0], rel=1e-8)
        assert outside_slope[0, 0] == pytest.approx(0.5 / math.sqrt(dp_lam), rel=1e-8)
    value, slope = f(0.0)
    assert value[0] == 0.0
    assert slope[0, 0] == pytest.approx(1.25 / math.sqrt(dp_lam), rel=1e-14)
    # odd and strictly increasing through the laminar core
    grid = np.linspace(-3 * dp_lam, 3 * dp_lam, 601)
    values = np.array([f(dp)[0][0] for dp in grid])
    assert np.all(np.diff(values) > 0)
    np.testing.assert_allclose(values, -values[::-1], atol=1e-12)


def test_signed_sqrt_derivative_matches_finite_differences():
    f = scalar_function(lambda dp: signed_sqrt(dp, 1e5), 1)
    h = 1e-3
    for dp in [-5e5, -7e4, -1e3, 3e4, 9e4, 2e6]:
        central = (f(dp + h)[0][0] - f(dp - h)[0][0]) / (2 * h)
        assert f(dp)[1][0, 0] == pytest.approx(central, rel=1e-5)


def test_signed_sqrt_rejects_non_positive_laminar_scale():
    with pytest.raises(ModelFileError, match="dp_laminar"):
        signed_sqrt(ca.SX.sym("dp"), 0.0)


def test_smooth_min_max_ramp_step_are_exact_outside_band_and_c1():
    f = scalar_function(lambda a: ca.vertcat(smooth_min(a, 1.0, 0.5), smooth_max(a, 1.0, 0.5),
                                             smooth_ramp(a, 0.5), smooth_step(a, 0.5)), 1)
    for a in [-3.0, 0.4, 1.6, 4.0]:
        assert f(a)[0][:2] == pytest.approx([min(a, 1.0), max(a, 1.0)], abs=1e-15)
    assert f(-1.0)[0][2:] == pytest.approx([0.0, 0.0])
    assert f(2.0)[0][2:] == pytest.approx([2.0 - 0.25, 1.0])
    for a in [0.5, 1.5, 0.0]:  # band edges of min/max, ends of ramp/step
        below, above = f(a - 1e-9), f(a + 1e-9)
        np.testing.assert_allclose(below[0], above[0], atol=1e-8)
        np.testing.assert_allclose(below[1], above[1], atol=1e-7)
    assert f(1.0)[0][:2] == pytest.approx([1.0 - 0.125, 1.0 + 0.125])


# ------------------------------------------------------------------ flow gain
def test_flow_gain_deadband_saturation_symmetry_and_hand_value():
    g = scalar_function(FlowGain(GMAX_ROD, X0), 1)
    for x in np.linspace(-X0, X0, 13):
        assert g(x)[0][0] == 0.0
    for x in [1.0, 1.5, 10.0]:
        assert g(x)[0][0] == pytest.approx(GMAX_ROD, rel=1e-15)
        assert g(-x)[0][0] == pytest.approx(-GMAX_ROD, rel=1e-15)
    for x in np.linspace(0, 1.2, 25):
        assert g(-x)[0][0] == -g(x)[0][0]
        assert g(x)[0][0] == pytest.approx(gain_by_hand(x, GMAX_ROD), rel=1e-13, abs=1e-25)
    # x_v = 0.575: sigma = 0.5, p = 0.15 + 0.125 + 0.025 = 0.3
    assert g(0.575)[0][0] == pytest.approx(0.3 * GMAX_ROD, rel=1e-13)


def test_flow_gain_custom_polynomial_and_validation():
    g = scalar_function(FlowGain(1.0, 0.0, (0.0, 1.0)), 1)
    assert g(0.5)[0][0] == pytest.approx(0.25)
    with pytest.raises(ModelFileError, match="deadband") as error:
        FlowGain(1e-5, 1.0)
    assert error.value.field == "deadband"
    with pytest.raises(ModelFileError, match="coefficients"):
        FlowGain(1e-5, 0.1, (0.3, 0.5))
    with pytest.raises(ModelFileError, match="gmax"):
        FlowGain(-1e-5, 0.1)


# ------------------------------------------------------------------ compensated valve
def valve_function(valve):
    """f(u, p1, p2) -> ([q_a, q_b], d(q_a, q_b)/d(u, p1, p2)) at the forging supply."""
    return scalar_function(lambda u, p1, p2: valve.flows(u, p1, p2, P_S, P_T), 3)


def test_compensated_meter_in_flow_is_independent_of_load():
    f = valve_function(lift_valve())
    for u in [1.6, 3.8, 5.0, 10.0]:
        q_in_cap = gain_by_hand(K_V * u, GMAX_CAP) * math.sqrt(2 * DP / RHO)
        q_in_rod = -gain_by_hand(-K_V * u, GMAX_ROD) * math.sqrt(2 * DP / RHO)
        for load in [0.3e6, 2e6, 5e6, 9e6, 13e6, P_S - 1.2 * DP]:
            assert f(u, load, 2e6)[0][0] == pytest.approx(q_in_cap, rel=1e-13)
            assert f(-u, 2e6, load)[0][1] == pytest.approx(q_in_rod, rel=1e-13)
        assert q_in_cap > 0 and q_in_rod > 0


def test_compensated_valve_drains_the_other_chamber_through_a_plain_orifice():
    f = valve_function(lift_valve())
    for p in [1e6, 4e6, 12e6]:
        q_a, q_b = f(5.0, 3e6, p)[0]
        assert q_b == pytest.approx(-gain_by_hand(0.5, GMAX_ROD) * math.sqrt(2 * (p - P_T) / RHO))
        q_a, q_b = f(-5.0, p, 3e6)[0]
        assert q_a == pytest.approx(gain_by_hand(-0.5, GMAX_CAP) * math.sqrt(2 * (p - P_T) / RHO))


def test_compensator_saturates_and_flow_reverses_above_supply():
    f = valve_function(lift_valve())
    g1 = gain_by_hand(0.5, GMAX_CAP)
    assert f(5.0, P_S - 0.5e6, 1e6)[0][0] == pytest.approx(g1 * math.sqrt(2 * 0.5e6 / RHO))
    assert f(5.0, P_S, 1e6)[0][0] == 0.0
    assert f(5.0, P_S + 1e6, 1e6)[0][0] == pytest.approx(-g1 * math.sqrt(2 * 1e6 / RHO))
    loads = np.linspace(P_S - 2 * DP, P_S + 2 * DP, 401)
    flows = np.array([f(5.0, p, 1e6)[0][0] for p in loads])
    assert np.all(np.isfinite(flows)) and np.all(np.diff(flows) <= 0)
    assert flows[0] == pytest.approx(g1 * math.sqrt(2 * DP / RHO)) and flows[-1] < 0


def test_compensated_valve_never_nan_and_jacobian_finite_on_pressure_grid():
    valve = lift_valve()
    u, p1, p2 = ca.SX.sym("u"), ca.SX.sym("p1"), ca.SX.sym("p2")
    q = ca.vertcat(*valve.flows(u, p1, p2, P_S, P_T))
    f = ca.Function("f", [u, p1, p2], [q, ca.jacobian(q, ca.vertcat(u, p1, p2))])
    pressures = np.union1d(np.linspace(-1e6, 3e7, 63), [P_T, P_S - DP, P_S, P_T + 1e5])
    grid1, grid2 = (a.ravel() for a in np.meshgrid(pressures, pressures))
    batch = f.map(grid1.size)
    for voltage in [-10.0, -3.8, -1.5, -1e-9, 0.0, 1e-9, 1.5, 3.8, 10.0]:
        q_values, jacobians = batch(np.full(grid1.size, voltage), grid1, grid2)
        assert np.all(np.isfinite(np.array(q_values))), voltage
        assert np.all(np.isfinite(np.array(jacobians))), voltage
    for p in [P_T, 5e6, P_S]:  # equal pressures, both signs and zero input
        for voltage in [-5.0, 0.0, 5.0]:
            assert np.all(np.isfinite(np.array(f(voltage, p, p)[1])))


def test_compensated_valve_jacobian_matches_finite_differences():
    f = valve_function(lift_valve())
    for point in [(5.0, 3e6, 2e6), (-3.8, 8e6, 1e6), (4.0, P_S - 1.05e6, P_T + 5e4)]:
        jac = f(*point)[1]
        for k, h in enumerate([1e-6, 1.0, 1.0]):
            up, down = list(point), list(point)
            up[k] += h
            down[k] -= h
            central = (f(*up)[0] - f(*down)[0]) / (2 * h)
            np.testing.assert_allclose(jac[:, k], central, rtol=1e-5, atol=1e-16)


def test_compensated_valve_flows_are_continuous_through_zero_input():
    f = valve_function(lift_valve())
    for p1, p2 in [(3e6, 2e6), (P_S + 1e6, -1e6)]:
        np.testing.assert_array_equal(f(0.0, p1, p2)[0], [0.0, 0.0])
        np.testing.assert_array_equal(f(0.99 * X0 / K_V, p1, p2)[0], [0.0, 0.0])


def test_valve_validation_names_the_parameter():
    with pytest.raises(ModelFileError, match="compensator_dp"):
        PressureCompensatedValve(FlowGain(1e-5), FlowGain(1e-5), 0.1, -1.0, RHO)
    with pytest.raises(ModelFileError, match="gain_rod"):
        PressureCompensatedValve(FlowGain(1e-5), 1e-5, 0.1, DP, RHO)


# ------------------------------------------------------------------ 4/3 valve
def valve_43(overlap=0.05):
    return ProportionalValve43.linear(K_V, 0.61, RHO, area_a=1e-4, area_b=5e-5,
                                      overlap=overlap)


def test_valves_satisfy_the_valve_interface():
    assert isinstance(lift_valve(), Valve) and isinstance(valve_43(), Valve)


def test_4_3_valve_closed_centre_with_overlap():
    f = valve_function(valve_43(overlap=0.05))
    for u in [0.0, 0.4, -0.4]:  # |x_v| <= overlap
        np.testing.assert_array_equal(f(u, 5e6, 2e6)[0], [0.0, 0.0])


def test_4_3_valve_flows_against_hand_orifice_equation():
    f = valve_function(valve_43(overlap=0.05))
    cd, p1, p2 = 0.61, 6e6, 2e6
    opening = (0.5 - 0.05) / (1 - 0.05)
    q_a, q_b = f(5.0, p1, p2)[0]  # x_v = 0.5: P -> A, B -> T
    assert q_a == pytest.approx(cd * 1e-4 * opening * math.sqrt(2 * (P_S - p1) / RHO), rel=1e-13)
    assert q_b == pytest.approx(-cd * 5e-5 * opening * math.sqrt(2 * (p2 - P_T) / RHO), rel=1e-13)
    q_a, q_b = f(-5.0, p1, p2)[0]  # x_v = -0.5: A -> T, P -> B
    assert q_a == pytest.approx(-cd * 1e-4 * opening * math.sqrt(2 * (p1 - P_T) / RHO), rel=1e-13)
    assert q_b == pytest.approx(cd * 5e-5 * opening * math.sqrt(2 * (P_S - p2) / RHO), rel=1e-13)
    q_a, _ = f(20.0, p1, p2)[0]  # saturated opening
    assert q_a == pytest.approx(cd * 1e-4 * math.sqrt(2 * (P_S - p1) / RHO), rel=1e-13)


def test_4_3_valve_underlap_leaks_at_centre_and_never_nan():
    f = valve_function(valve_43(overlap=-0.02))
    area = 0.61 * 1e-4 * 0.02 / 1.02
    p1 = 4e6
    expected = area * (math.sqrt(2 * (P_S - p1) / RHO) - math.sqrt(2 * (p1 - P_T) / RHO))
    assert f(0.0, p1, 2e6)[0][0] == pytest.approx(expected, rel=1e-12)
    for p in [-1e6, P_T, 8e6, P_S, 3e7]:
        for u in [-10.0, 0.0, 10.0]:
            value, jac = f(u, p, p)
            assert np.all(np.isfinite(value)) and np.all(np.isfinite(jac))


def test_polynomial_opening_is_one_sided_flow_gain():
    gain = FlowGain(3e-5, 0.1)
    opens, closes = (scalar_function(PolynomialOpening(gain, s), 1) for s in (1, -1))
    for x in [0.3, 0.7, 1.2]:
        assert opens(x)[0][0] == pytest.approx(gain_by_hand(x, 3e-5, 0.1), rel=1e-13)
        assert opens(-x)[0][0] == 0.0 and closes(x)[0][0] == 0.0
        assert closes(-x)[0][0] == pytest.approx(gain_by_hand(x, 3e-5, 0.1), rel=1e-13)
    with pytest.raises(ModelFileError, match="direction"):
        LinearOpening(1e-4, 0.0, 2)


# ------------------------------------------------------------------ spool
def test_spool_dynamics_is_a_second_order_lag():
    spool = SpoolDynamics(natural_frequency=200.0, damping=0.7)
    x, v, c = ca.SX.sym("x"), ca.SX.sym("v"), ca.SX.sym("c")
    rates = ca.vertcat(*spool.rates(x, v, c))
    f = ca.Function("f", [x, v, c], [rates, ca.jacobian(rates, ca.vertcat(x, v))])
    value, jac = f(0.1, 2.0, 0.3)
    assert np.array(value).ravel() == pytest.approx([2.0, 200.0**2 * 0.2 - 2 * 0.7 * 200 * 2])
    eigenvalues = np.linalg.eigvals(np.array(jac))
    assert np.abs(eigenvalues) == pytest.approx([200.0, 200.0])
    assert -eigenvalues.real / np.abs(eigenvalues) == pytest.approx([0.7, 0.7])
    with pytest.raises(ModelFileError, match="natural_frequency"):
        SpoolDynamics(0.0, 0.7)


# ------------------------------------------------------------------ cylinder
def test_cylinder_volumes_and_guard():
    cylinder = lift_cylinder()
    f = scalar_function(lambda d: ca.vertcat(*cylinder.volumes(d)), 1)
    for x in [0.0, 0.2, STROKE]:
        assert f(S_MIN + x)[0] == pytest.approx([V01 + A1 * x, V02 + A2 * (STROKE - x)],
                                                rel=1e-14)
    for d in [S_MIN - 1.0, S_MIN + STROKE + 1.0]:  # far past the stops
        v, jac = f(d)
        assert np.all(v >= [V01 / 4, V02 / 4]) and np.all(np.isfinite(jac))


@pytest.mark.parametrize("x", [0.0, 0.15, 0.4, STROKE])
def test_blocked_cylinder_stiffness_from_pressure_rates(x):
    cylinder = lift_cylinder(leakage=0.0)
    d, ddot, p1, p2 = (ca.SX.sym(n) for n in ("d", "ddot", "p1", "p2"))
    force = cylinder.pressure_force(p1, p2)
    rates = ca.vertcat(*cylinder.pressure_rates(d, ddot, p1, p2, 0.0, 0.0))
    force_rate = ca.jacobian(force, ca.vertcat(p1, p2)) @ rates  # dF/dt of the blocked cylinder
    f = ca.Function("f", [d, ddot, p1, p2],
                    [ca.jacobian(force_rate, ddot), cylinder.hydraulic_stiffness(d)])
    by_hand = BETA * (A1**2 / (V01 + A1 * x) + A2**2 / (V02 + A2 * (STROKE - x)))
    for velocity in [-0.05, 0.0, 0.05]:
        slope, stiffness = (float(v) for v in f(S_MIN + x, velocity, 5e6, 2e6))
        assert -slope == pytest.approx(by_hand, rel=1e-13)
        assert stiffness == pytest.approx(by_hand, rel=1e-13)


def test_blocked_cylinder_stiffness_with_pressure_dependent_bulk_modulus():
    beta = EntrainedAirBulkModulus(1.6e9, 0.01)
    cylinder = lift_cylinder(leakage=0.0, bulk_modulus=beta)
    ddot = ca.SX.sym("ddot")
    d, p1, p2 = S_MIN + 0.3, 6e6, 1.5e6
    rates = ca.vertcat(*cylinder.pressure_rates(d, ddot, p1, p2, 0.0, 0.0))
    slope = ca.Function("f", [ddot], [ca.jacobian(A1 * rates[0] - A2 * rates[1], ddot)])
    expected = cylinder.hydraulic_stiffness(d, p1, p2)
    assert -float(slope(0.01)) == pytest.approx(float(expected), rel=1e-13)
    with pytest.raises(InputError, match="p1 and p2"):
        cylinder.hydraulic_stiffness(d)


def test_cylinder_mass_conservation_identity():
    cylinder = lift_cylinder()
    f = scalar_function(lambda *z: ca.vertcat(*cylinder.pressure_rates(*z)), 6)
    rng = np.random.default_rng(1)
    for _ in range(20):
        d = S_MIN + rng.uniform(0, STROKE)
        ddot, p1, p2 = rng.uniform(-0.1, 0.1), rng.uniform(0.5e6, 3e7), rng.uniform(0.5e6, 3e7)
        q_a, q_b = rng.uniform(-1e-3, 1e-3, 2)
        rate1, rate2 = f(d, ddot, p1, p2, q_a, q_b)[0]
        v1, v2 = V01 + A1 * (d - S_MIN), V02 + A2 * (STROKE - d + S_MIN)
        leak = C_T * (p1 - p2)
        assert v1 * rate1 / BETA + A1 * ddot == pytest.approx(q_a - leak, rel=1e-12, abs=1e-18)
        assert v2 * rate2 / BETA - A2 * ddot == pytest.approx(q_b + leak, rel=1e-12, abs=1e-18)


@pytest.mark.parametrize("floor", [0.0, -1e5])
def test_drained_chamber_stays_above_cavitation_floor(floor):
    cylinder = lift_cylinder(cavitation_pressure=floor)
    t, p = ca.SX.sym("t"), ca.SX.sym("p", 2)
    # the piston is pulled out while the cap port is sucked empty; the rod side drains freely
    d = S_MIN + 0.1 + 0.05 * t
    rates = ca.vertcat(*cylinder.pressure_rates(d, 0.05, p[0], p[1], -1e-3, -A2 * 0.05))
    f = ca.Function("f", [t, p], [rates, ca.jacobian(rates, p)])
    solution = solve_ivp(lambda s, y: np.array(f(s, y)[0]).ravel(), (0.0, 3.0), [5e6, 2e6],
                         method="BDF", jac=lambda s, y: np.array(f(s, y)[1]),
                         rtol=1e-8, atol=1e-3)
    assert solution.success and np.all(np.isfinite(solution.y))
    assert solution.y[0].min() >= floor - 1e-3  # the integrator's absolute tolerance
    assert np.all(solution.y[1] > 1e6)  # the rod side only loses what leaks across
    assert solution.y[0, -1] == pytest.approx(floor, abs=1.0)
    # from below the floor (an inconsistent initial state) outflow pushes the pressure up
    assert float(f(0.0, [floor - 5e4, 2e6])[0][0]) > 0


def test_cavitation_floor_leaves_eq_30_unchanged_above_band():
    plain = lift_cylinder()
    f = scalar_function(lambda p1: ca.vertcat(*plain.pressure_rates(S_MIN, 0.1, p1, 1e6, 0, 0)),
                        1)
    for p1 in [1e5 + 1.0, 1e6]:  # an outflow at the band's edge and above
        assert f(p1)[0][0] == pytest.approx(BETA / V01 * (-A1 * 0.1 - C_T * (p1 - 1e6)),
                                            rel=1e-13)


def test_end_stop_force_zero_inside_opposing_outside_continuous():
    cylinder = lift_cylinder()
    f = scalar_function(cylinder.end_stop_force, 2)
    for d in np.linspace(S_MIN, S_MIN + STROKE, 31):
        for v in [-0.1, 0.0, 0.1]:
            assert f(d, v)[0][0] == 0.0
    for depth in [1e-5, 1e-4, 1e-3, 1e-2]:
        for v in [-0.1, 0.0]:  # at rest or moving further out
            assert f(S_MIN - depth, v)[0][0] > 0
            assert f(S_MIN + STROKE + depth, -v)[0][0] < 0
    for limit in [S_MIN, S_MIN + STROKE]:
        for v in [-0.1, 0.1]:
            value, jac = f(limit + 1e-12, v)
            assert abs(value[0]) < 1e-2 and np.all(np.isfinite(jac))
    # static part: k (depth - width/2) beyond the rounded corner
    assert f(S_MIN - 1e-3, 0.0)[0][0] == pytest.approx(1e9 * (1e-3 - 0.5e-4), rel=1e-13)


def test_end_stop_stops_a_heavy_machine_within_a_millimetre():
    cylinder, mass, push = lift_cylinder(), 2.0e4, -4.0e5  # pushed into the retracted stop
    d, v = ca.SX.sym("d"), ca.SX.sym("v")
    rhs = ca.vertcat(v, (push + cylinder.end_stop_force(d, v)) / mass)
    f = ca.Function("f", [ca.vertcat(d, v)], [rhs, ca.jacobian(rhs, ca.vertcat(d, v))])
    solution = solve_ivp(lambda t, y: np.array(f(y)[0]).ravel(), (0.0, 0.3),
                         [S_MIN + 1e-3, -0.1], method="BDF",
                         jac=lambda t, y: np.array(f(y)[1]), rtol=1e-8, atol=1e-10)
    depth = S_MIN - solution.y[0]
    assert solution.success and depth.max() < 1e-3
    assert depth[-1] == pytest.approx(-push / 1e9 + 0.5e-4, rel=1e-3)


def test_cylinder_validation_names_the_parameter():
    with pytest.raises(ModelFileError, match="area_rod") as error:
        lift_cylinder(area_rod=A1 * 1.1)
    assert error.value.field == "area_rod"
    for name in ["area_cap", "stroke", "dead_volume_cap", "leakage"]:
        with pytest.raises(ModelFileError, match=name):
            lift_cylinder(**{name: -1.0})
    with pytest.raises(ModelFileError, match="bulk_modulus"):
        lift_cylinder(bulk_modulus="oil")
    lift_cylinder(area_rod=A1)  # symmetric


def test_cylinder_accepts_symbolic_parameters_to_identify():
    leakage, beta = ca.SX.sym("C_t"), ca.SX.sym("beta")
    cylinder = lift_cylinder(leakage=leakage, bulk_modulus=beta)
    rates = ca.vertcat(*cylinder.pressure_rates(S_MIN, 0.0, 3e6, 1e6, 0.0, 0.0))
    f = ca.Function("f", [leakage, beta], [rates])
    assert np.array(f(1e-12, 1e9)).ravel() == pytest.approx(
        [-1e9 / V01 * 2e-6, 1e9 / (V02 + A2 * STROKE) * 2e-6])


# ------------------------------------------------------------------ friction
def test_friction_odd_and_asymptotically_coulomb_plus_viscous():
    friction = Friction(3000.0, 2.0e4)
    f = scalar_function(friction.force, 1)
    for v in [1e-4, 1e-3, 0.01, 0.05]:
        assert f(-v)[0][0] == -f(v)[0][0]
    for v in [0.02, 0.05, 0.2]:  # 20 v_s and more: tanh(v/v_s) = 1 to double precision
        assert f(v)[0][0] == pytest.approx(3000.0 + 2.0e4 * v, rel=1e-12)
        assert f(-v)[0][0] == pytest.approx(-3000.0 - 2.0e4 * v, rel=1e-12)
    assert f(0.0)[1][0, 0] == pytest.approx(3000.0 / 1e-3 + 2.0e4)


def test_friction_stribeck_peak():
    friction = Friction(3000.0, 2.0e4, smoothing_velocity=1e-4, stribeck=(5000.0, 0.01))
    f = scalar_function(friction.force, 1)
    speeds = np.linspace(1e-5, 0.1, 2001)
    forces = np.array([f(v)[0][0] for v in speeds])
    peak = forces.argmax()
    assert forces[peak] == pytest.approx(5000.0, rel=0.01) and speeds[peak] < 0.002
    assert forces[-1] == pytest.approx(3000.0 + 2.0e4 * 0.1, rel=1e-12)
    assert np.all(forces[peak:] > 3000.0 + 2.0e4 * speeds[peak:] - 1e-9)
    with pytest.raises(ModelFileError, match="stribeck"):
        Friction(3000.0, 2.0e4, stribeck=(2000.0, 0.01))


# ------------------------------------------------------------------ bulk modulus, supply
def test_constant_bulk_modulus():
    assert ConstantBulkModulus(BETA)(3e6) == BETA
    with pytest.raises(ModelFileError, match="beta"):
        ConstantBulkModulus(0.0)


def test_entrained_air_bulk_modulus_limits_and_mixture_volume():
    beta_oil, fraction, p_atm, n = 1.6e9, 0.01, 1.0e5, 1.4
    beta = scalar_function(EntrainedAirBulkModulus(beta_oil, fraction, p_atm, n), 1)
    assert beta(3e7)[0][0] == pytest.approx(beta_oil, rel=0.01)
    assert beta(p_atm)[0][0] < beta_oil / 50
    assert scalar_function(EntrainedAirBulkModulus(beta_oil, 0.0), 1)(2e5)[0][0] == beta_oil

    def volume(p):  # oil and free air of a unit mixture volume at p_atm
        oil = (1 - fraction) * math.exp(-(p - p_atm) / beta_oil)
        return oil + fraction * (p_atm / p) ** (1 / n)

    for p in [1.5e5, 3e5, 1e6, 5e6]:
        h = p * 1e-6
        secant = -volume(p) * 2 * h / (volume(p + h) - volume(p - h))
        assert beta(p)[0][0] == pytest.approx(secant, rel=1e-3)
    for p in [-1e6, 0.0]:
        value, jac = beta(p)
        assert value[0] > 0 and np.all(np.isfinite(jac))


def test_constant_pressure_supply_validation():
    supply = ConstantPressureSupply(P_S, P_T)
    assert (supply.p_supply, supply.p_tank) == (P_S, P_T)
    with pytest.raises(ModelFileError, match="p_supply"):
        ConstantPressureSupply(P_T, P_S)
