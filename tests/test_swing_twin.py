"""A swing driven by two cylinders on a crank, cross-connected to one valve (kind =
"cylinders"; mechanics/crank.py, hydraulics/twin_cylinders.py): J and H of each crank by
finite differences of d(ψ) (also on a tilted, offset slew axis), the dead centres, the
port levers against finite differences of the joined volumes, the power identity, the oil
balance, the blocked pair's oil-column mode, the test machine's cycle and its static
equilibrium (trim), and the file's checks."""

from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from swing_moves import assert_replays, swing_feedforward
from test_modelfile import expect_error, mutate, write

import redyn
from redyn.hydraulics.chamber import Cylinder
from redyn.hydraulics.twin_cylinders import TwinCylinderDrive
from redyn.mechanics.crank import Crank
from redyn.control.trim import trim
from redyn.plant.system import HydraulicSystem

FILE = Path(__file__).parent / "data" / "slewing_twin.toml"
A1, A2, S_MIN, STROKE, V0 = 0.007853981634, 0.005890486225, 0.95, 1.5616 - 0.95, 0.5e-3
Z = np.array([0.0, 0.0, 1.0])
CRANKS = (Crank(np.array([-1.25, -0.30, 0.5]), np.array([0.0, -0.30, 0.5]), Z, np.zeros(3)),
          Crank(np.array([-1.25, 0.30, 0.5]), np.array([0.0, 0.30, 0.5]), Z, np.zeros(3)))


def _num(x):
    return float(ca.evalf(ca.SX(x)))


def _pair(**kw):
    cyl = Cylinder(A1, A2, STROKE, S_MIN, V0, V0, kw.pop("leakage", 0.0), 1e9)
    return TwinCylinderDrive(cyl, CRANKS, **kw)


@pytest.fixture(scope="module")
def model():
    return redyn.load_model(str(FILE))


def _tilted() -> Crank:
    """A crank on a tilted slew axis through an offset S, its cylinder out of the slew plane."""
    k = np.array([0.2, -0.1, 1.0]) / np.linalg.norm([0.2, -0.1, 1.0])
    return Crank(np.array([-1.1, 0.4, 0.3]), np.array([0.2, 0.35, 0.45]), k,
                 np.array([0.1, -0.05, 0.2]))


@pytest.mark.parametrize("crank", [*CRANKS, _tilted()], ids=["first", "second", "tilted"])
def test_crank_J_and_H_by_finite_differences(crank):
    """J = ∂d/∂ψ and H = ∂²d/∂ψ² (screw theory) against central differences of d(ψ), and
    d(ψ) itself against |P − S − R(ψ) Q| with R built here by hand (Rodrigues)."""
    h = 1e-4
    k, S = crank.axis, crank.point
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    for psi in (-1.2, -0.4, 0.0, 0.3, 1.1):
        R = np.eye(3) + math.sin(psi) * K + (1 - math.cos(psi)) * K @ K
        d, J, H = crank.kinematics(psi)
        assert d == pytest.approx(np.linalg.norm(S + R @ crank.pin - crank.base), rel=1e-12)
        dm, dp = crank.kinematics(psi - h)[0], crank.kinematics(psi + h)[0]
        assert J == pytest.approx((dp - dm) / (2 * h), rel=1e-7, abs=1e-9)
        assert H == pytest.approx((dp - 2 * d + dm) / h**2, rel=1e-5, abs=1e-6)
        Jm, Jp = crank.kinematics(psi - h)[1], crank.kinematics(psi + h)[1]
        assert H == pytest.approx((Jp - Jm) / (2 * h), rel=1e-7, abs=1e-9)


def test_dead_centres_are_the_extremes_of_d():
    """At its two dead centres a crank's J vanishes and d is |P⊥| − |Q⊥| and |P⊥| + |Q⊥|;
    ``extremes`` over a range holding one of them returns it."""
    c = CRANKS[0]
    lo, hi = c.dead_centres()
    p, q = math.hypot(1.25, 0.30), 0.30
    assert c.kinematics(lo)[0] == pytest.approx(p - q, rel=1e-12)
    assert c.kinematics(hi)[0] == pytest.approx(p + q, rel=1e-12)
    assert abs(c.kinematics(lo)[1]) < 1e-12 and abs(c.kinematics(hi)[1]) < 1e-12
    assert c.toggles(-1.5, 1.5) == pytest.approx((lo,))
    assert c.extremes(-1.5, 0.0)[0] == pytest.approx(p - q, rel=1e-12)
    grid = np.linspace(-1.5, 1.5, 3001)
    d = c.evaluate(grid)[0]
    assert c.extremes(-1.5, 1.5) == pytest.approx((d.min(), d.max()), abs=1e-6)


def test_crank_builds_its_function_once(monkeypatch):
    """A crank's (d, J, H) is built into a CasADi Function once, not at every numeric call
    (the strokes' checks and ``extremes`` call it at every rest state and file load)."""
    built, real = [], ca.Function

    def counting(*args, **kw):
        built.append(args[0])
        return real(*args, **kw)
    monkeypatch.setattr(ca, "Function", counting)
    c = _tilted()
    d = [c.kinematics(psi)[0] for psi in (-0.4, 0.0, 0.3)]
    assert c.evaluate([-0.4, 0.0, 0.3])[0] == pytest.approx(d, rel=1e-14)
    c.extremes(-1.0, 1.0)
    assert built.count("crank") == 1


def test_port_levers_torque_and_power():
    """a_A = ∂V_A/∂ψ and a_B = −∂V_B/∂ψ by differences of the joined volumes (cap 1 + rod 2,
    rod 1 + cap 2); τ = J_1 F_1 + J_2 F_2 = a_A P_A − a_B P_B, so τ ψ̇ is the oil's power
    P_A V̇_A + P_B V̇_B; cylinder 1 extends and 2 retracts towards +ψ."""
    pair, h = _pair(), 1e-5
    for psi in (-1.2, -0.5, 0.0, 0.6, 1.25):
        a_A, a_B = (_num(x) for x in pair.swallows(psi))
        (vam, vbm), (vap, vbp) = ([_num(v) for v in pair.volumes(psi + s)] for s in (-h, h))
        assert a_A == pytest.approx((vap - vam) / (2 * h), rel=1e-7)
        assert a_B == pytest.approx(-(vbp - vbm) / (2 * h), rel=1e-7)
        assert a_A > 0 and a_B > 0
        pA, pB, w = 18e6, 4e6, 0.3
        (j1, j2) = (c.kinematics(psi)[1] for c in CRANKS)
        tau = _num(pair.pressure_force(pA, pB, psi))
        assert tau == pytest.approx(j1 * (A1 * pA - A2 * pB) + j2 * (A1 * pB - A2 * pA))
        assert tau * w == pytest.approx(pA * a_A * w - pB * a_B * w, rel=1e-12)
    assert CRANKS[0].kinematics(0.0)[1] > 0 > CRANKS[1].kinematics(0.0)[1]


def test_oil_balance_of_a_following_pair():
    """Fed exactly the ports' displacement (q_a = a_A ψ̇, q_b = −a_B ψ̇) the pressures hold;
    each cylinder leaks A → B (cylinder 1 cap to rod, cylinder 2 rod ... its cap is B), so
    2 C_t (P_A − P_B) leaves A; a port relief discharges to the tank only."""
    pair, psi, w = _pair(), 0.4, 0.5
    a_A, a_B = (_num(x) for x in pair.swallows(psi))
    rates = pair.pressure_rates(psi, w, 10e6, 5e6, a_A * w, -a_B * w)
    assert [_num(r) for r in rates] == pytest.approx([0.0, 0.0], abs=1e-6)
    leaky = _pair(leakage=1e-12)
    va, vb = (_num(v) for v in leaky.volumes(psi))
    pa, pb = (_num(r) for r in leaky.pressure_rates(psi, 0.0, 10e6, 5e6, 0.0, 0.0))
    assert pa == pytest.approx(-1e9 / va * 2 * 5e-6) and pb == pytest.approx(1e9 / vb * 2 * 5e-6)
    relief = _pair(relief_setting=20e6, tank_pressure=3e5)
    pa, pb = (_num(r) for r in relief.pressure_rates(psi, 0.0, 1e6, 22.3e6, 0.0, 0.0))
    assert pa == 0.0 and pb == pytest.approx(-1e9 / vb * 1e-9 * (2e6 - 0.05e6))


def test_blocked_pair_is_a_torsional_spring(model):
    """Valves closed, brake released, friction and leakage off: the carriage oscillates at
    ω = √(k_h / M_ψψ), k_h = β (a_A²/V_A + a_B²/V_B) at ψ0 from the crank geometry."""
    sysm = HydraulicSystem(model)
    q0 = model.mechanism.experiment.initial_q
    _, _, G_d = model.actuator_space(model.kinematics(q0)[0], np.zeros(4))
    acts = list(model.mechanism.actuators.values())
    p_rod = np.full(4, 15e6)
    p_cap = np.array([(g + a.hydraulics.area_rod * pr) / a.hydraulics.area_cap
                      for g, a, pr in zip(G_d, acts, p_rod)])
    p_cap[0] = 15e6 * _num(_pair().swallows(0.0)[1]) / _num(_pair().swallows(0.0)[0])
    z0 = sysm.state(q0, np.array([0.02, 0.0, 0.0, 0.0]), p_cap, p_rod)
    off = {"swing.brake_torque": 0.0, "swing.coulomb_friction": 0.0, "swing.brake_locked": 0,
           "swing.viscous_friction": 0.0, "swing.leakage": 0.0}
    r = redyn.simulate(model, inputs={k: 0.0 for k in model.actuator_names}, duration=3.0,
                       z0=z0, parameters=off, output_period=0.002, rtol=1e-8)
    w = r.qdot[:, 0]
    crossings = r.t[1:][(w[:-1] > 0) & (w[1:] <= 0)]
    period = float(np.mean(np.diff(crossings)))
    pair = _pair()
    a_A, a_B = (_num(x) for x in pair.swallows(0.0))
    va, vb = (_num(v) for v in pair.volumes(0.0))
    k = 1e9 * (a_A**2 / va + a_B**2 / vb)
    assert _num(pair.hydraulic_stiffness(0.0)) == pytest.approx(k)
    M = model.joint_space(q0, np.zeros(4))[0][0, 0]
    assert len(crossings) >= 2
    assert period == pytest.approx(2 * math.pi * math.sqrt(M / k), rel=0.02)


@pytest.fixture(scope="module")
def cycle(model):
    return redyn.simulate(model)


def test_cycle_of_the_twin_machine(cycle):
    """The file's trench-and-swing cycle: the swing turns out to about 49° and back towards
    0, its brake engages after each swing, every series finite, both pistons within their
    strokes and the ports below the reliefs' setting plus their override."""
    r = cycle
    psi = np.degrees(r.q[:, 0])
    assert 35 < psi.max() < 70 and abs(psi[-1]) < psi.max() - 25
    assert [e[1] for e in r.brake["events"]] == ["engaged", "released", "engaged",
                                                   "released", "engaged"]
    assert np.all(np.isfinite(r.z))
    cols = {name: unit for name, unit, _ in r.columns()}
    assert cols["d_swing"] == "rad" and cols["force_swing"] == "N m"
    for c in CRANKS:
        d = c.evaluate(r.q[:, 0])[0]
        assert d.min() > S_MIN and d.max() < S_MIN + STROKE
    assert max(r.p_cap[:, 0].max(), r.p_rod[:, 0].max()) < 3e5 + 25e6 + 4e6


def test_trim_holds_the_swing_on_a_slope(tmp_path):
    """Static equilibrium of the swing on a slope (the slew axis tilted 10°, so gravity
    turns the carriage): trimmed at rest, the ports' torque a_A P_A − a_B P_B (the crank
    geometry, computed here) balances the gravity torque G_ψ of the joint-space model, and
    the state is at rest."""
    text = mutate(FILE.read_text(), "axis = [0.0, 0.0, 1.0]          # the slew axis: vertical",
                  "axis = [0.0, 0.17364817766693, 0.98480775301221]")
    text = mutate(mutate(text, "s_min = 0.95", "s_min = 0.85"), 'stroke = "1.5616 - 0.95"',
                  "stroke = 0.85")           # the tilted slew moves the pins out of plane
    m = redyn.load_model(str(write(tmp_path, text)))
    system = HydraulicSystem(m)
    q0 = np.asarray(m.mechanism.experiment.initial_q, float)
    op = trim(system, m.kinematics(q0)[0])
    assert op.max_pressure_rate < 1e3 and op.max_acceleration < 1e-6, op
    names = system.state_names()
    z = dict(zip(names, np.asarray(op.z, float)))
    pA, pB = z["p_cap_swing"], z["p_rod_swing"]
    k = m.mechanism.slew.axis
    cranks = [Crank(c.base, c.pin, k, c.point) for c in CRANKS]
    j1, j2 = (c.kinematics(float(q0[0]))[1] for c in cranks)
    tau = j1 * (A1 * pA - A2 * pB) + j2 * (A1 * pB - A2 * pA)
    G = m.joint_space(q0, np.zeros(m.mechanism.n))[2][0]
    assert abs(G) > 5e3                       # the slope's load on the swing is real
    assert tau == pytest.approx(G, rel=1e-6)


@pytest.mark.parametrize("old,new,field,words", [
    ("range = [-75.0, 75.0]", "range = [-80.0, 75.0]", "actuators.swing.cylinder_2",
     ("outside its lengths",)),
    ('kind = "cylinders"', 'kind = "winch"', "actuators.swing.kind", ("cylinders",)),
    ('pin = [0.0, 0.30, 0.50] }', 'pin = "Q2" }', "actuators.swing.cylinder_2.pin",
     ("no point 'Q2'", "carriage")),
    ("cylinder_2 = {", "cylinder_3 = {", "actuators.swing.cylinder_2", ("missing",)),
    ("pin = [0.0, 0.30, 0.50] }", "pin = [0.0, 0.30] }", "actuators.swing.cylinder_2.pin",
     ("3 numbers",)),
])
def test_file_errors(tmp_path, old, new, field, words):
    """The file's checks: a range that takes a piston out of its stroke, a wrong kind, a
    missing cylinder, a pin that is not a 3-D point: a ModelFileError naming the field."""
    expect_error(write(tmp_path, mutate(FILE.read_text(), old, new)), field, *words)


def test_a_pin_may_name_a_carriage_point(tmp_path, model):
    """pin = "Q2", a point of [links.carriage], is that point: the same machine."""
    text = mutate(FILE.read_text(), "A = [0.604, -0.30, 0.617] }",
                  "A = [0.604, -0.30, 0.617], Q2 = [0.0, 0.30, 0.50] }")
    text = mutate(text, 'pin = [0.0, 0.30, 0.50] }', 'pin = "Q2" }')
    m = redyn.load_model(str(write(tmp_path, text)))
    a, b = (x.mechanism.actuators["swing"].hydraulics.cranks.cranks[1] for x in (m, model))
    assert np.array_equal(a.pin, b.pin) and np.array_equal(a.base, b.base)


def test_pair_dead_centre_inside_the_range_is_refused(tmp_path):
    """A longer stroke lets the range reach past ±86°, where port A (or B) no longer turns
    the slew its way: refused, naming the angle and the field."""
    text = mutate(FILE.read_text(), "range = [-75.0, 75.0]", "range = [-100.0, 100.0]")
    text = mutate(text, 'stroke = "1.5616 - 0.95"', "stroke = 1.0")
    text = mutate(text, "s_min = 0.95", "s_min = 0.8")
    e = expect_error(write(tmp_path, text), "actuators.swing.cylinder_1", "dead centre")
    assert "port A" in str(e) or "port B" in str(e)


@pytest.mark.parametrize("machine", ["slewing_twin", "slewing_rack"])
def test_rest_state_on_a_slope_holds_the_swing(tmp_path, machine):
    """The file's initial state (plant/initial_state.py) and HydraulicSystem.equilibrium on
    a 10° slope: the swing's port pressures give the gravity torque G_ψ through the drive's
    levers (``plant.rest.levers``: a rack's r A1, r A2; the pair's a_A(ψ), a_B(ψ)) — with
    the piston areas alone (before) a rack held G_ψ / r and the pair the wrong ratio."""
    path = Path(__file__).parent / "data" / f"{machine}.toml"
    text = mutate(path.read_text(), "axis = [0.0, 0.0, 1.0]          # the slew axis: vertical",
                  "axis = [0.0, 0.17364817766693, 0.98480775301221]")
    if machine == "slewing_twin":
        text = mutate(mutate(text, "s_min = 0.95", "s_min = 0.85"),
                      'stroke = "1.5616 - 0.95"', "stroke = 0.85")
    m = redyn.load_model(str(write(tmp_path, text)))
    system = HydraulicSystem(m)
    q0 = np.asarray(m.mechanism.experiment.initial_q, float)
    G = m.joint_space(q0, np.zeros(m.mechanism.n))[2][0]
    h = m.mechanism.actuators["swing"].hydraulics
    names = system.state_names()
    for z in (redyn.plant.initial_state.initial_state(system).z,
              system.equilibrium(q0, np.full(4, 10e6))):
        z = dict(zip(names, np.asarray(z, float)))
        pA, pB = z["p_cap_swing"], z["p_rod_swing"]
        if machine == "slewing_rack":
            tau = 0.25 * (h.area_cap * pA - h.area_rod * pB)
        else:
            j1, j2 = (Crank(c.base, c.pin, m.mechanism.slew.axis, c.point).kinematics(
                float(q0[0]))[1] for c in CRANKS)
            tau = j1 * (A1 * pA - A2 * pB) + j2 * (A1 * pB - A2 * pA)
        assert abs(G) > 5e3 and tau == pytest.approx(G, rel=1e-6)


def test_feedforward_through_the_pair(model):
    """The valve inverse on the ports (areas a_A(ψ), a_B(ψ), the joined volumes, the torque
    as force): a slew accelerated to 0.12 rad/s in 1 s (a C2 start) and held there, the
    front held, replayed open loop, follows its reference (angle and speed to 1 %, port A to
    0.2 MPa); the oil it meters into port A is ΔV_A + (V_A/β) ΔP_A, V_A(ψ) of the crank
    geometry (± 2 %: leakage)."""
    t, res = swing_feedforward(model)
    pair = _pair()
    (va0, _), (va1, _) = ([_num(v) for v in pair.volumes(float(res.d[k, 0]))] for k in (0, -1))
    dp = res.p_cap[-1, 0] - res.p_cap[0, 0]
    assert np.trapezoid(res.q_a[:, 0], t) == pytest.approx(va1 - va0 + 0.5 * (va0 + va1)
                                                           / 1e9 * dp, rel=0.02)
    assert_replays(model, t, res)


def test_extended_cylinder_stops_the_slew(model):
    """Swung hard to +ψ (the valve open towards +ψ throughout), the carriage is turned back
    where cylinder 1 reaches its extended end (+78°, d_1 = s_min + stroke): the piston's end
    stop acts on the slew through J_1 (−τ_es, the only torque against +ψ there). The stop's
    defaults (k = 1e9 N/m, c = 1e7 N s/m, chamber.py) are tuned for a linear load; the slew's
    inertia seen at the piston, M_ψψ / J_1² ≈ 2e7 kg, bounces off it: it enters 8-9° (13 mm of
    piston) and no more than 20 mm."""
    r = redyn.simulate(model, inputs={"swing": "10*step(t - 0.1)", "boom": 0.0, "arm": 0.0,
                                      "bucket": 0.0}, duration=2.8, output_period=0.01)
    psi, w = np.degrees(r.q[:, 0]), r.qdot[:, 0]
    d1 = CRANKS[0].evaluate(r.q[:, 0])[0]
    top = int(np.argmax(psi))
    assert 78.0 < psi[top] < 90.0 and d1.max() < S_MIN + STROKE + 20e-3
    assert w[top + 5] < 0 and np.all(r.end_stop[top - 2:top + 3, 0] < -1e5)
    assert np.all(r.end_stop[psi < 77.0, 0] == 0.0)


def test_weighing_takes_the_drive_levers_per_sample(model):
    """The weighing's drive forces (identification/weigh_record.areas) at the samples d:
    the pair's port levers at each ψ (they change with it), a rack's r A1, r A2 — with the
    piston areas alone (before) both swing torques were wrong."""
    from redyn.identification import weigh_record

    psi = np.radians([-60.0, 0.0, 45.0])
    d = np.column_stack([psi, np.tile(model.kinematics(
        np.asarray(model.mechanism.experiment.initial_q, float))[0][1:], (3, 1))])
    A1s, A2s = weigh_record.areas(model.mechanism, d)
    for k, x in enumerate(psi):
        a_A, a_B = (_num(v) for v in _pair().swallows(float(x)))
        assert (A1s[k, 0], A2s[k, 0]) == pytest.approx((a_A, a_B), rel=1e-12)
    boom = model.mechanism.actuators["boom"].hydraulics
    assert np.all(A1s[:, 1] == boom.area_cap) and np.all(A2s[:, 1] == boom.area_rod)
    rack = redyn.load_model(str(Path(__file__).parent / "data" / "slewing_rack.toml"))
    h = rack.mechanism.actuators["swing"].hydraulics
    A1r, A2r = weigh_record.areas(rack.mechanism, d)
    assert A1r[0, 0] == pytest.approx(0.25 * h.area_cap) and A2r[2, 0] == pytest.approx(
        0.25 * h.area_rod)


def test_a_cylinder_passing_its_dead_centre_is_reported(tmp_path):
    """A thin-rod pair over ±80° (its port levers stay positive): each cylinder passes its
    own dead centre (J_k = 0 at ∓76.5°, atan(L/r) from the axis) while the other drives —
    accepted, and ``redyn model show`` reports both angles."""
    from redyn.cli.describe import describe_model

    text = mutate(FILE.read_text(), "area_rod = 0.005890486225", "area_rod = 0.002")
    text = mutate(text, "range = [-75.0, 75.0]", "range = [-80.0, 80.0]")
    text = mutate(mutate(text, "s_min = 0.95", "s_min = 0.90"), 'stroke = "1.5616 - 0.95"',
                  "stroke = 0.7")
    shown = describe_model(redyn.load_model(str(write(tmp_path, text))))
    at = math.degrees(math.atan2(1.25, 0.30))
    assert f"dead centre at {-at:.4g} deg" in shown and f"dead centre at {at:.4g} deg" in shown
    assert "dead centre" not in describe_model(redyn.load_model(str(FILE)))


def test_fmu_describes_the_pair(model):
    """The FMU's variables of the pair say what they are: ports A and B join cylinder 1's
    cap with cylinder 2's rod and the other two; reliefs to the tank; each cylinder's
    leakage (the motor's texts were port A/B of a motor and crossport reliefs)."""
    from redyn.export.fmu.functions import fmu_functions
    from redyn.export.fmu.variables import fmu_interface

    text = {v.name: v.description for v in
            fmu_interface(fmu_functions(HydraulicSystem(model), "twin_fmu"), "cs").variables}
    assert "cylinder 1's cap and cylinder 2's rod" in text["p_cap_swing"]
    assert "to tank" in text["swing.relief_setting"] and "each cylinder" in text["swing.leakage"]
    assert "motor" not in text["p_rod_swing"]


def _equivalent_rack(tmp_path):
    """slewing_rack with the pair's small-angle drive: a pinion of the crank radius 0.30 m, a
    symmetric cylinder of area A1 + A2 (the pair's port lever at ψ = 0 is (A1 + A2) r, flat
    to first order: H_k(0) = 0), chamber volumes those of the joined ports at ψ = 0, twice
    the leakage (two cylinders leak A → B)."""
    rack = (Path(__file__).parent / "data" / "slewing_rack.toml").read_text()
    a, x0 = A1 + A2, 0.2
    v_port = 2 * V0 + A1 * (1.25 - S_MIN) + A2 * (STROKE - (1.25 - S_MIN))
    for old, new in (("pinion_radius = 0.25", "pinion_radius = 0.30"),
                     ("rack_stroke = 1.1", "rack_stroke = 0.4"),
                     ("rack_offset = 0.55", f"rack_offset = {x0}"),
                     ("area_cap = 0.01227184630", f"area_cap = {a!r}"),
                     ("area_rod = 0.008423782471", f"area_rod = {a!r}"),
                     ("range = [-120.0, 120.0]", "range = [-35.0, 35.0]"),
                     ('dead_volume_cap = "1.0 L"', f"dead_volume_cap = {v_port - a * x0!r}"),
                     ('dead_volume_rod = "1.0 L"', f"dead_volume_rod = {v_port - a * x0!r}"),
                     ("leakage = 1.0e-13\ncoulomb_friction = \"2.0 kN m\"",
                      "leakage = 2.0e-13\ncoulomb_friction = \"2.0 kN m\"")):
        rack = mutate(rack, old, new)
    return redyn.load_model(str(write(tmp_path, rack, "rack.toml")))


def test_small_swings_match_the_equivalent_rack(model, tmp_path):
    """A 0.5-s, 3-V swing pulse (about 5°) and its stop by the brake, with the front's
    valves closed: the pair and its small-angle rack (``_equivalent_rack``) turn the same
    way, ψ(t) within 0.6 % of the swing and the port pressures within 0.25 MPa — the whole
    chain (crank kinematics, joined volumes, torque, system assembly) against the rack's
    constant lever."""
    inputs = {"swing": "3*step(t - 0.1)*(1 - step(t - 0.6))", "boom": 0.0, "arm": 0.0,
              "bucket": 0.0}
    runs = [redyn.simulate(m, inputs=inputs, duration=1.5, output_period=0.01)
            for m in (model, _equivalent_rack(tmp_path))]
    twin, rack = runs
    swing = np.abs(rack.q[:, 0]).max()
    assert np.radians(2.0) < swing < np.radians(10.0)
    assert np.abs(twin.q[:, 0] - rack.q[:, 0]).max() < 0.006 * swing        # 0.24 %
    for p in ("p_cap", "p_rod"):
        assert np.abs(getattr(twin, p)[:, 0] - getattr(rack, p)[:, 0]).max() < 2.5e5, p  # 0.16 MPa


def test_rest_outside_the_strokes_is_refused(model):
    """A rest state asked at ψ = 77° (inside the cylinders' reach, outside the file's range)
    passes; at 80°, beyond cylinder 1's extended end (78°), it is refused naming it."""
    sysm = HydraulicSystem(model)
    q = np.asarray(model.mechanism.experiment.initial_q, float).copy()
    q[0] = np.radians(77.0)
    assert np.all(np.isfinite(sysm.equilibrium(q, np.full(4, 10e6))))
    q[0] = np.radians(80.0)
    with pytest.raises(redyn.errors.InputError, match="cylinder 1 of swing drive 'swing'"):
        sysm.equilibrium(q, np.full(4, 10e6))
