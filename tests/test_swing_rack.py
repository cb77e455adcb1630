"""A swing driven by a cylinder through rack and pinion (issue 26 point 3;
hydraulics/rack.py, kind = "rack"): x = r ψ + x_0 with J = r and H = 0 by finite
differences, the oil balance of a cylinder that follows the valve, the blocked cylinder's
oil-column mode at ω = √(r² k_h / M_ψψ), the test machine's cycle with its brake, its
port reliefs bounding the pressures, why it returns part of the way, feedforward through
the rack, identify/validate from a swing record, the plan view, the FMU's texts, and the
file's checks."""

from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from swing_moves import assert_replays, swing_feedforward
from test_modelfile import expect_error, mutate, write

import redyn
from redyn.errors import InputError
from redyn.hydraulics.chamber import Cylinder
from redyn.hydraulics.rack import RackDrive
from redyn.plant.system import HydraulicSystem

FILE = Path(__file__).parent / "data" / "slewing_rack.toml"
A1, A2, R, X0, STROKE = 0.01227184630, 0.008423782471, 0.25, 0.55, 1.1


def _num(x):
    return float(ca.evalf(ca.SX(x)))


def _rack(**kw):
    cyl = Cylinder(A1, A2, STROKE, 0.0, 1e-3, 1e-3, kw.pop("leakage", 0.0), 1e9)
    return RackDrive(cyl, R, X0, **kw)


@pytest.fixture(scope="module")
def model():
    return redyn.load_model(str(FILE))


def test_rack_kinematics_by_finite_differences():
    """J = ∂x/∂ψ = r and H = ∂²x/∂ψ² = 0, central differences of x(ψ) at several ψ;
    the torque r (A1 P1 − A2 P2) and the power identity τ ψ̇ = (A1 P1 − A2 P2) ẋ."""
    rack, h = _rack(), 1e-4
    for psi in (-1.5, -0.3, 0.0, 0.7, 1.9):
        x = [_num(rack.length(psi + k * h)) for k in (-1, 0, 1)]
        assert (x[2] - x[0]) / (2 * h) == pytest.approx(R, rel=1e-9)
        assert abs(x[2] - 2 * x[1] + x[0]) / h**2 < 1e-6
    tau = _num(rack.pressure_force(20e6, 5e6))
    w = 0.4
    assert tau == pytest.approx(R * (A1 * 20e6 - A2 * 5e6))
    assert tau * w == pytest.approx((A1 * 20e6 - A2 * 5e6) * R * w)


def test_oil_balance_of_a_following_cylinder():
    """A cylinder fed exactly its displacement A1 ẋ, A2 ẋ keeps its pressures; leakage
    passes from the high chamber to the low one; a relief opens above its setting."""
    rack, w = _rack(), 0.6
    rates = rack.pressure_rates(0.2, w, 10e6, 5e6, A1 * R * w, -A2 * R * w)
    assert [_num(r) for r in rates] == pytest.approx([0.0, 0.0], abs=1e-6)
    leaky = _rack(leakage=1e-12)
    p1, p2 = (_num(r) for r in leaky.pressure_rates(0.0, 0.0, 10e6, 5e6, 0.0, 0.0))
    v1, v2 = 1e-3 + A1 * X0, 1e-3 + A2 * (STROKE - X0)
    assert p1 == pytest.approx(-1e9 / v1 * 5e-6) and p2 == pytest.approx(1e9 / v2 * 5e-6)
    relief = _rack(relief_setting=20e6, tank_pressure=3e5)
    p1, _ = (_num(r) for r in relief.pressure_rates(0.0, 0.0, 22e6, 0.0, 0.0, 0.0))
    assert p1 < 0
    # port reliefs discharge to the tank: the other chamber gets none of it, and each
    # relieves 1 L/s per MPa above p_t + p_r (beyond the 0.1 MPa rounding)
    p1, p2 = (_num(r) for r in relief.pressure_rates(0.0, 0.0, 1e6, 22.3e6, 0.0, 0.0))
    assert p1 == 0.0 and p2 == pytest.approx(-1e9 / v2 * 1e-9 * (2e6 - 0.05e6))


def test_blocked_rack_is_a_torsional_spring(model):
    """Valves closed, brake (its state fixed released), friction and leakage off: the
    carriage oscillates at ω = √(r² k_h / M_ψψ), k_h = β (A1²/V1 + A2²/V2) at x_0."""
    sysm = HydraulicSystem(model)
    q0 = model.mechanism.experiment.initial_q
    _, _, G_d = model.actuator_space(model.kinematics(q0)[0], np.zeros(4))
    acts = list(model.mechanism.actuators.values())
    p_rod = np.full(4, 15e6)
    p_cap = np.array([(g + a.hydraulics.area_rod * pr) / a.hydraulics.area_cap
                      for g, a, pr in zip(G_d, acts, p_rod)])
    z0 = sysm.state(q0, np.array([0.03, 0.0, 0.0, 0.0]), p_cap, p_rod)
    off = {"swing.brake_torque": 0.0, "swing.coulomb_friction": 0.0, "swing.brake_locked": 0,
           "swing.viscous_friction": 0.0, "swing.leakage": 0.0}
    r = redyn.simulate(model, inputs={k: 0.0 for k in model.actuator_names}, duration=4.0,
                       z0=z0, parameters=off, output_period=0.002, rtol=1e-8)
    w = r.qdot[:, 0]
    crossings = r.t[1:][(w[:-1] > 0) & (w[1:] <= 0)]
    period = float(np.mean(np.diff(crossings)))
    V1, V2 = 1e-3 + A1 * X0, 1e-3 + A2 * (STROKE - X0)
    k = R**2 * 1e9 * (A1**2 / V1 + A2**2 / V2)
    M = model.joint_space(q0, np.zeros(4))[0][0, 0]
    assert len(crossings) >= 2
    assert period == pytest.approx(2 * math.pi * math.sqrt(M / k), rel=0.02)


@pytest.fixture(scope="module")
def cycle(model):
    return redyn.simulate(model)


def _override(q: float, g: float = 1.0e-9, band: float = 1.0e5) -> float:
    """Δp [Pa] over its setting of a relief passing q [m^3/s] by its law q = g ramp(Δp),
    ramp rounded over band (x²/(2 band) below it, x − band/2 above), inverted by hand."""
    y = max(q, 0.0) / g
    return y + band / 2 if y >= band / 2 else math.sqrt(2 * band * y)


def test_cycle_of_the_rack_machine(cycle):
    """The test machine's trench-and-swing cycle: the swing turns about 110° and part of
    the way back, its brake switches as on the motor-driven one, every series finite, the
    swing's series in rad and N m."""
    r = cycle
    psi = np.degrees(r.q[:, 0])
    assert 90 < psi.max() < 120 and 20 < psi[-1] < psi.max() - 30
    assert [e[1] for e in r.brake["events"]] == ["engaged", "released", "engaged",
                                                   "released", "engaged"]
    assert np.all(np.isfinite(r.z))
    cols = {name: unit for name, unit, _ in r.columns()}
    assert cols["d_swing"] == "rad" and cols["force_swing"] == "N m"
    x = R * r.q[:, 0] + X0                                    # within the stroke
    assert x.min() > 0 and x.max() < STROKE


def test_port_reliefs_bound_the_pressures(cycle):
    """Each chamber stays below p_t + p_r + the override of its relief at the most oil the
    chamber is ever given (valve flow plus displacement, q_a − A1 ẋ, q_b + A2 ẋ: at a
    pressure peak all of it leaves through the relief), the override from the relief law
    inverted by hand; crossport reliefs let both chambers reach 41 MPa (the trapped area
    difference, hydraulics/rack.py)."""
    r, pt, pr = cycle, 3e5, 25e6
    xdot = R * r.qdot[:, 0]
    for p, inflow in ((r.p_cap[:, 0], r.q_a[:, 0] - A1 * xdot),
                      (r.p_rod[:, 0], r.q_b[:, 0] + A2 * xdot)):
        bound = pt + pr + _override(float(inflow.max()))
        assert p.max() <= bound + 1e4, (p.max(), bound)
        assert bound < 34e6                  # the override is the relief's, not a spike
    # held by the brake at the end, both chambers below the setting (nothing trapped)
    assert max(r.p_cap[-1, 0], r.p_rod[-1, 0]) < pt + pr


def test_partial_return_is_the_unequal_areas(cycle, tmp_path):
    """The cycle's equal and opposite 2-s swing commands return the carriage only part of
    the way: accelerating at the reliefs' pressure the cap side (A1) drives harder than the
    rod side (A2), the angles turned during the commands in the ratio A1/A2 (±10 %); the
    same machine with area_rod = area_cap comes back to within 5° of 0."""
    r = cycle
    psi = np.degrees(r.q[:, 0])
    at = lambda t: psi[np.argmin(np.abs(r.t - t))]            # noqa: E731
    ratio = (at(5.0) - at(3.0)) / (at(9.0) - at(11.0))
    assert ratio == pytest.approx(A1 / A2, rel=0.10)
    text = mutate(FILE.read_text(), "area_rod = 0.008423782471", f"area_rod = {A1}")
    sym = redyn.simulate(redyn.load_model(str(write(tmp_path, text))))
    assert abs(np.degrees(sym.q[-1, 0])) < 5.0 and np.degrees(sym.q[:, 0]).max() > 90


def test_feedforward_through_the_rack(model):
    """The valve inverse of the rack cylinder (the planar one at x = r ψ + x_0, ẋ = r ψ̇,
    F = τ / r): a slew accelerated to 0.12 rad/s in 1 s (a C2 start) and held there, the
    front held, replayed open loop, follows its reference (angle and speed to 1 %, the cap
    pressure to 0.2 MPa); the oil it meters into the cap is the cylinder's,
    ∫ q_a dt = A1 r Δψ + (V1/β) ΔP1 (± 2 %: leakage)."""
    t, res = swing_feedforward(model)
    dpsi, dp1 = res.d[-1, 0] - res.d[0, 0], res.p_cap[-1, 0] - res.p_cap[0, 0]
    V1 = 1e-3 + A1 * (R * 0.5 * (res.d[0, 0] + res.d[-1, 0]) + X0)
    assert np.trapezoid(res.q_a[:, 0], t) == pytest.approx(A1 * R * dpsi + V1 / 1e9 * dp1,
                                                           rel=0.02)
    assert_replays(model, t, res)


@pytest.mark.parametrize("old,new,field,words", [
    ("rack_offset = 0.55", "rack_offset = 1.5", "actuators.swing.rack_offset", ("stroke",)),
    ("range = [-120.0, 120.0]", "range = [-170.0, 170.0]", "actuators.swing.rack_stroke",
     ("outside its", "stroke")),
    ("area_rod = 0.008423782471", "area_rod = 0.02", "actuators.swing.area_rod",
     ("at most area_cap",)),
    ("pinion_radius = 0.25\n", "", "actuators.swing.pinion_radius", ("missing",)),
    ('kind = "rack"', 'kind = "winch"', "actuators.swing.kind", ("rack",)),
])
def test_bad_rack_fields(tmp_path, old, new, field, words):
    expect_error(write(tmp_path, mutate(FILE.read_text(), old, new)), field, *words)


def test_identify_and_validate_from_a_swing_record(model):
    """synth of the cycle's first swing (5.5 s: the slew out and its relief-braked stop) on
    a rig whose swing friction is off the file's (Coulomb +30 %, viscous −30 %) → identify
    both from the file's values: each within 3σ + 3 % of the truth → validate: the swing's
    angle within 2 % of its range."""
    fit = ["swing.coulomb_friction", "swing.viscous_friction"]
    truth = {fit[0]: 1.3 * 2.0e3, fit[1]: 0.7 * 1.0e4}
    meas, _ = redyn.synthesize(model, seed=3, spool=None, duration=5.5, sample_period=0.02,
                               parameters=truth)
    assert np.ptp(meas.d[:, 0]) > 1.0                         # the record swings (rad)
    res = redyn.identify(model, meas, fit=fit, starts=1, max_evaluations=20)
    got = dict(zip(res.names, res.values))
    for k, se in zip(res.names, res.std_errors):
        assert abs(got[k] - truth[k]) < 3 * se + 0.03 * truth[k], (k, got[k], truth[k], se)
    v = redyn.validate(model, meas, parameters=got, settle=0.1, tail=0.1)
    swing = next(x for x in v.metrics if x.actuator == "swing" and x.signal == "position"
                 and x.reference == "measured")
    assert swing.unit == "rad" and swing.max_error_percent < 2.0


def test_plan_view_shows_the_swing(model):
    """`model draw` of the rack machine: a side and a plan view, the plan's pins the
    model's 3-D positions (x, y); the bucket tip's bearing about the slew axis (through
    the origin) turns by ψ: atan2 of the tip at ψ = 60° against at 0."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from redyn.draw import draw_machine
    from redyn.draw.plan import plan_pin_positions

    tips = []
    for psi in (0.0, 60.0):
        q = np.radians([psi, 20.0, -80.0, -50.0])
        fig = draw_machine(model, q)
        assert len(fig.axes) == 2
        plan, xyz = plan_pin_positions(fig), model.positions(q)
        for k, p in plan.items():
            if k in xyz:
                np.testing.assert_allclose(p, xyz[k][:2], atol=1e-12, err_msg=k)
        tips.append(plan["bucket.tip"])
        plt.close(fig)
    turn = np.degrees(np.arctan2(tips[1][1], tips[1][0]) - np.arctan2(tips[0][1], tips[0][0]))
    assert turn == pytest.approx(60.0, abs=1e-9)


def test_fmu_describes_the_rack(model):
    """The FMU's variables of the rack drive say what they are: its reliefs discharge to
    the tank, its chambers and leakage are the cylinder's, its pinion and stroke listed
    (the motor's texts were port A/B and crossport reliefs)."""
    from redyn.export.fmu.functions import fmu_functions
    from redyn.export.fmu.variables import fmu_interface

    sysm = HydraulicSystem(model)
    text = {v.name: v.description for v in
            fmu_interface(fmu_functions(sysm, "rack_fmu"), "cs").variables}
    assert "to tank" in text["swing.relief_setting"]
    assert "crossport" not in text["swing.relief_setting"]
    assert "rack cylinder" in text["swing.leakage"] and "rack cylinder" in text["p_cap_swing"]
    assert "pinion radius" in text["swing.pinion_radius"]
    assert "motor port A" not in text["swing.dead_volume_cap"]
