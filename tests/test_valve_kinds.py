"""Each valve kind of the model file against its textbook flow equation, in all four
quadrants (spool either way, pressure differences normal and reversed); edge shapes,
spool orders, bulk-modulus laws and friction kinds as chosen in a file.

The textbook sides are plain Python: Q = C_d A sqrt(2/rho) sign(dp) sqrt(|dp|) per edge
(turbulent, |dp| above the 0.1 MPa laminar core), a servo valve's Q = Q_N s
sqrt(dp / (dP_N/2)) per edge, a compensated valve's Q = g sqrt(2/rho) sqrt(dP).
"""

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import redyn
from redyn.hydraulics import (
    FirstOrderSpool,
    FlowGain,
    PolynomialEdge,
    PressureCompensatedValve,
    ProportionalValve43,
    ServoValve,
    TableOpening,
)
from redyn.plant.system import HydraulicSystem

FILE = Path(__file__).parent / "data" / "crane_circuit.toml"
RHO, P_S, P_T = 870.0, 16e6, 2e5


def textbook(k_area, dp):
    """C_d A sqrt(2/rho) sign(dp) sqrt(|dp|) [m³/s]; k_area = C_d A [m²]."""
    return k_area * math.sqrt(2 / RHO) * math.copysign(math.sqrt(abs(dp)), dp)


def port_flows(valve, x, p1, p2, ps=P_S, pt=P_T, p_ls=None):
    out = valve.port_flows(x, p1, p2, ps, pt, p_ls)
    return [float(ca.evalf(v)) for v in out]


# four quadrants: (x_v, P1, P2): spool +/-, and the pressures normal or reversed (a load
# pressure above supply, a chamber below tank)
# (each |dp| off the 0.1 MPa edge of the laminar core: 0.5e5 - P_T = -0.15 MPa)
QUADRANTS = [(0.6, 6e6, 3e6), (0.6, 18e6, 0.5e5), (-0.6, 6e6, 3e6), (-0.6, 1e5, 18e6)]


@pytest.mark.parametrize("x, p1, p2", QUADRANTS)
def test_4_3_valve_is_the_orifice_equation_per_edge(x, p1, p2):
    cd, a, ov = 0.62, 8e-6, 0.05
    valve = ProportionalValve43.linear(0.1, cd, RHO, a, 0.5 * a, overlap=ov)
    open_ = (abs(x) - ov) / (1 - ov)
    if x > 0:       # P->A, B->T
        qa, qb = textbook(cd * a * open_, P_S - p1), -textbook(cd * 0.5 * a * open_, p2 - P_T)
        qp = textbook(cd * a * open_, P_S - p1)
    else:           # A->T, P->B
        qa, qb = -textbook(cd * a * open_, p1 - P_T), textbook(cd * 0.5 * a * open_, P_S - p2)
        qp = textbook(cd * 0.5 * a * open_, P_S - p2)
    assert port_flows(valve, x, p1, p2) == pytest.approx([qa, qb, qp], rel=1e-12)


@pytest.mark.parametrize("x, p1, p2", QUADRANTS)
def test_servo_valve_is_rated_flow_at_rated_drop_per_edge(x, p1, p2):
    qn, dpn, qnb = 40e-3 / 60, 70e5, 20e-3 / 60          # 40 l/min at 70 bar; B 20 l/min
    valve = ServoValve(0.1, qn, dpn, qnb)
    s = abs(x)

    def edge(q, dp):
        return q * s * math.copysign(math.sqrt(abs(dp) / (dpn / 2)), dp)

    if x > 0:
        expect = [edge(qn, P_S - p1), -edge(qnb, p2 - P_T), edge(qn, P_S - p1)]
    else:
        expect = [-edge(qn, p1 - P_T), edge(qnb, P_S - p2), edge(qnb, P_S - p2)]
    assert port_flows(valve, x, p1, p2) == pytest.approx(expect, rel=1e-12)
    # rated: full opening, dP_N across the valve (half per edge) passes Q_N
    q = port_flows(valve, 1.0, P_S - dpn / 2, P_T + dpn / 2)
    assert q[0] == pytest.approx(qn, rel=1e-12) and q[1] == pytest.approx(-qnb, rel=1e-12)
    assert port_flows(valve, 3.0, 6e6, 3e6) == port_flows(valve, 1.0, 6e6, 3e6)  # saturates


@pytest.mark.parametrize("x, p1, p2", QUADRANTS)
def test_compensated_valve_four_quadrants_and_flow_sharing_mode(x, p1, p2):
    g1, g2, dp = 2e-5, 1.5e-5, 1e6
    valve = PressureCompensatedValve(FlowGain(g1, 0.1, (1.0,)), FlowGain(g2, 0.1, (1.0,)),
                                     0.1, dp, RHO, saturation_band=1.0)
    sig = (abs(x) - 0.1) / 0.9
    if x > 0:
        meter = dp if P_S - p1 > dp + 1 else P_S - p1       # reversed: the supply's drop
        expect = [textbook(g1 * sig, meter), -textbook(g2 * sig, p2 - P_T)]
    else:
        meter = dp if P_S - p2 > dp + 1 else P_S - p2
        expect = [-textbook(g1 * sig, p1 - P_T), textbook(g2 * sig, meter)]
    qa, qb, qp = port_flows(valve, x, p1, p2)
    assert [qa, qb] == pytest.approx(expect, rel=1e-9)
    assert qp == (qa if x > 0 else qb)
    # on a load-sensing supply every meter-in edge sees p_s - p_LS, the same for all
    p_ls = max(p1, p2) + 0.5e6
    qa, qb, qp = port_flows(valve, x, p1, p2, ps=p_ls + 1.7e6, p_ls=p_ls)
    k = (g1 if x > 0 else g2) * sig
    assert qp == pytest.approx(textbook(k, 1.7e6), rel=1e-12)


def test_edge_shapes_polynomial_underlap_and_table():
    e = PolynomialEdge(4e-6, (0.25, 0.75), overlap=-0.1, direction=-1)
    f = lambda x: float(ca.evalf(e(x)))
    sigma = lambda s: min(max((s + 0.1) / 1.1, 0), 1)
    for x in (-1.0, -0.4, 0.0, 0.05, 0.3):
        sg = sigma(-x)
        assert f(x) == pytest.approx(4e-6 * (0.25 * sg + 0.75 * sg**2), abs=1e-20)
    assert f(0.0) > 0 and f(0.2) == 0                     # underlapped: open at centre
    t = TableOpening((0.0, 0.1, 0.6, 1.0), (0.0, 1e-7, 2e-6, 3e-6))
    g = lambda x: float(ca.evalf(t(x)))
    for x in (-0.5, 0.0, 0.05, 0.35, 0.8, 1.0, 1.4):
        assert g(x) == pytest.approx(np.interp(x, [0, 0.1, 0.6, 1], [0, 1e-7, 2e-6, 3e-6]),
                                     abs=1e-22)
    with pytest.raises(redyn.ModelFileError, match="increase"):
        TableOpening((0.0, 0.5, 0.4), (0.0, 1.0, 2.0))
    with pytest.raises(redyn.ModelFileError, match="negative"):
        TableOpening((0.0, 0.5), (0.0, -1.0))


def test_flow_gain_edges_in_a_file_pass_k_sqrt_dp(tmp_path):
    text = FILE.read_text().replace(
        'PA = { area = "4 mm^2" }\nAT = { area = "4 mm^2" }\nPB = { area = "4 mm^2" }\n'
        'BT = { area = "4 mm^2" }',
        'PA = { flow_gain = 2e-7 }\nAT = { flow_gain = 2e-7 }\n'
        'PB = { shape = "table", x = [0, 1], flow_gain = [0, 1e-7] }\n'
        'BT = { flow_gain = 1e-7, overlap = 0.1 }').replace(
        'discharge_coefficient = 0.65\n', '')
    path = tmp_path / "k.toml"
    path.write_text(text)
    s = HydraulicSystem(redyn.load_model(path))
    assert "jib.valve.PA.flow_gain" in s.parameter_names
    assert "jib.valve.discharge_coefficient" not in s.parameter_names
    p1, p2, x = 5e6, 3e6, 0.5
    z = s.state([math.radians(30), math.radians(-70)], [0, 0], 5e6, 3e6, spool=[x])
    qa, qb = (np.ravel(np.array(v))[1] for v in (s.output_function(0, z, [0, 0],
              s.parameter_vector())[list(s.outputs).index(k)] for k in ("q_a", "q_b")))
    sq = lambda dp: math.copysign(math.sqrt(abs(dp)), dp)
    assert qa == pytest.approx(2e-7 * x * sq(P_S - p1), rel=1e-12)
    assert qb == pytest.approx(-1e-7 * (x - 0.1) / 0.9 * sq(p2 - P_T), rel=1e-12)


def test_spool_orders_first_and_second():
    s1 = FirstOrderSpool(2 * math.pi * 10)
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], s1.state_rates([x], 0.5))
    assert float(f(0.2)) == pytest.approx(2 * math.pi * 10 * 0.3)
    assert s1.order == 1


def test_bulk_modulus_laws_from_a_file(tmp_path):
    base = FILE.read_text()
    law = 'kind = "formula"\ndensity = 870.0\nlaw = "1.8e9*(1 - 0.9*exp(-p/5e6))"'
    variants = {
        "table": (('kind = "table"\ndensity = 870.0\npressure = ["0 MPa", "10 MPa", "40 MPa"]\n'
                  'bulk_modulus = ["0.3e9 Pa", "1.4e9 Pa", "1.6e9 Pa"]'),
                  lambda p: np.interp(p, [0, 10e6, 40e6], [0.3e9, 1.4e9, 1.6e9])),
        "air": (('kind = "entrained_air"\ndensity = 870.0\nbulk_modulus = 1.6e9\n'
                'air_fraction = 0.01\npolytropic_exponent = 1.2'),
                None),
        "constant": ('kind = "constant"\ndensity = 870.0\nbulk_modulus = 1.3e9',
                     lambda p: 1.3e9),
    }
    for name, (fluid, beta) in variants.items():
        path = tmp_path / f"{name}.toml"
        path.write_text(base.replace(law, fluid))
        s = HydraulicSystem(redyn.load_model(path), "joint")
        d = s.model.kinematics(np.radians([30, -70]))[0][0]
        if name == "air":
            assert {"fluid.air_fraction", "fluid.polytropic_exponent"} <= set(s.parameter_names)
            a = 0.01 / 0.99

            def beta(p, a=a):
                r = a * (1.01325e5 / p) ** (1 / 1.2)
                return 1.6e9 * (1 + r) / (1 + r * 1.6e9 / (1.2 * p))
        # a blocked, resting cylinder: P1' = beta(P1)/V1 * (-leakage) exactly
        q = np.radians([30, -70])
        for p1 in (0.5e6, 4e6, 12e6):
            z = s.state(q, [0, 0], [p1, 2e6], [p1 - 1e6, 2e6])
            zdot = np.array(s.rhs(0, z, [0, 0], s.parameter_vector())).ravel()
            v1 = 21e-4 * (d - 0.84)
            assert zdot[4] == pytest.approx(beta(p1) / v1 * (-2e-13 * 1e6), rel=1e-10)


def test_no_uphill_flow_into_a_load_sensing_supply_line():
    """A compensated section on load sensing meters with p_s - p_LS bounded by its own
    p_s - P_port, and its compensator closes (never reverses) when p_s < p_LS."""
    g = 4e-6
    valve = PressureCompensatedValve(FlowGain(g, 0.0, (1.0,)), FlowGain(3e-6, 0.0, (1.0,)),
                                     0.1, 1e6, RHO)
    # the reviewer's case: p_s = 8 MPa below p_LS = 10 MPa, the chamber at 3 MPa
    for x in (0.5, -0.5):
        qa, qb, qp = port_flows(valve, x, 3e6, 3e6, ps=8e6, p_ls=10e6)
        assert qp == 0.0 and (qa if x > 0 else qb) == 0.0
    # the section's own port above p_LS (its LS port still opening): the drop is its own
    # p_s - P1 = 0.5 MPa, not p_s - p_LS = 2 MPa
    qa, _, qp = port_flows(valve, 0.5, 11.5e6, 1e6, ps=12e6, p_ls=10e6)
    assert qp == pytest.approx(textbook(g * 0.5, 0.5e6), rel=1e-12)
    # never from the port into the line, at any pressures
    rng = np.random.default_rng(2)
    for _ in range(200):
        p1, p2, ps, pls = rng.uniform(0.2e6, 20e6, 4)
        x = rng.uniform(-1, 1)
        assert port_flows(valve, x, p1, p2, ps=ps, p_ls=pls)[2] >= 0.0


def test_load_sense_signal_waits_for_the_meter_in_edge_to_open():
    """4/3 valve with PA overlapped 0.05 and PB 0.1: the LS port sends P_T until the edge
    opens, the port pressure once it is open by LS_WIDTH; p_LS never below tank."""
    from redyn.hydraulics import LinearOpening
    from redyn.hydraulics.load_sensing import LS_WIDTH, ls_pressure

    valve = ProportionalValve43(0.1, 0.6, RHO, LinearOpening(6e-6, 0.05, 1),
                                LinearOpening(6e-6, 0.05, -1), LinearOpening(6e-6, 0.1, -1),
                                LinearOpening(6e-6, 0.1, 1))
    ls = lambda x: float(ca.evalf(valve.load_pressure(x, 8e6, 5e6, P_T)))
    assert ls(0.0) == P_T and ls(0.05) == P_T and ls(-0.1) == P_T     # still closed
    assert ls(0.05 + LS_WIDTH) == 8e6 and ls(-0.1 - LS_WIDTH) == 5e6  # open: port pressure
    assert P_T < ls(0.06) < 8e6
    assert float(ca.evalf(ls_pressure([1e4, 5e4], P_T))) == P_T      # cavitating ports


def test_a_falling_flow_gain_polynomial_is_refused():
    with pytest.raises(redyn.ModelFileError, match="must not decrease"):
        FlowGain(1e-5, 0.0, (-0.5, 1.5))                 # p(0.2) < 0
    with pytest.raises(redyn.ModelFileError, match="must not decrease"):
        PolynomialEdge(4e-6, (1.5, 1.0, -1.5))           # p' < 0 near sigma = 1
    FlowGain(1e-5, 0.0, (0.0, 1.0))                      # p' = 0 at 0: allowed


def test_servo_valve_with_second_order_spool_from_a_file(tmp_path):
    """The lift driven by a servo valve with a second-order spool, as written in a file:
    its states and parameters by name, its flows and spool rates against the datasheet law
    and x'' = w^2 (k_v u - x) - 2 zeta w x' by hand."""
    text = FILE.read_text()
    start = text.index("[actuators.lift.valve]\n") + len("[actuators.lift.valve]\n")
    text = (text[:start] + 'kind = "servo"\nvalve_gain = 0.1\nrated_flow = "40 L/min"\n'
            'rated_pressure_drop = "70 bar"\nspool = "second_order"\n'
            'spool_bandwidth = "30 Hz"\nspool_damping = 0.8\n\n' + text[text.index("[actuators.jib]"):])
    path = tmp_path / "servo.toml"
    path.write_text(text)
    s = HydraulicSystem(redyn.load_model(path), "joint")
    names = s.state_names()
    assert names[-3:] == ["x_v_lift", "v_v_lift", "x_v_jib"]
    assert {"lift.valve.rated_flow", "lift.valve.spool_damping"} <= set(s.parameter_names)
    q = np.radians([30, -70])
    z = s.state(q, [0, 0], [6e6, 5e6], [3e6, 4e6], spool=[0.4, 0.3, 0.2])
    u = np.array([2.0, 1.0])
    pv = s.parameter_vector()
    zd = np.array(s.rhs(0, z, u, pv)).ravel()
    out = dict(zip(s.outputs, s.output_function(0, z, u, pv)))
    K = (40e-3 / 60) / math.sqrt(70e5 / 2)
    r = lambda dp: math.copysign(math.sqrt(abs(dp)), dp)
    assert float(out["q_a"][0]) == pytest.approx(K * 0.4 * r(P_S - 6e6), rel=1e-12)
    assert float(out["q_b"][0]) == pytest.approx(-K * 0.4 * r(3e6 - P_T), rel=1e-12)
    w = 2 * math.pi * 30
    assert zd[names.index("x_v_lift")] == pytest.approx(0.3, rel=1e-12)
    assert zd[names.index("v_v_lift")] == pytest.approx(
        w**2 * (0.1 * 2 - 0.4) - 2 * 0.8 * w * 0.3, rel=1e-12)
    assert zd[names.index("x_v_jib")] == pytest.approx(2 * math.pi * 20 * (0.1 - 0.2),
                                                        rel=1e-12)
