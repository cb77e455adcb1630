"""Feedforward on every circuit (issue 22): the servo valve and the counterbalanced valve
inverted on their own flow law (``invert_edges``, against the forward valve and against the
tabulated 4/3 inverse), the supply pressure of a pump with relief valve and of a load-sensing
pump (``steady_supply_pressure``, against the relief's characteristic written out), the
spool's lead (``spool_lead``, against the spool's ODE integrated), and the feedforward of a
pump-relief crane replayed open loop through redyn.simulate."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import redyn
from redyn.control.feedforward import feedforward, spool_lead
from redyn.control.supply_inverse import steady_supply_pressure
from redyn.control.valve_inverse import invert_43, invert_edges
from redyn.hydraulics import ProportionalValve43
from redyn.hydraulics.counterbalance import CounterbalancedValve, CounterbalanceValve
from redyn.hydraulics.load_sensing import LoadSensingSupply
from redyn.hydraulics.pump_relief import RELIEF_BAND, PumpReliefSupply
from redyn.hydraulics.servo_valve import ServoValve
from redyn.hydraulics.spool import FirstOrderSpool, SpoolDynamics
from redyn.plant.inputs import TableInput

PS, PT, A1, A2 = 20e6, 0.5e6, 0.010, 0.006
RNG = np.random.default_rng(7)


def _forward(v, ps=PS):
    u, p1, p2 = ca.SX.sym("u"), ca.SX.sym("p1"), ca.SX.sym("p2")
    f = ca.Function("valve", [u, p1, p2], list(v.flows(u, p1, p2, ps, PT)))
    return lambda U, P1, P2: tuple(np.array(q).ravel() for q in f.map(len(U))(U, P1, P2))


def _states(n=30):
    """(u, P1, P2) in all four quadrants, the valve well inside its range."""
    u = np.concatenate([RNG.uniform(1.0, 9.0, n), -RNG.uniform(1.0, 9.0, n)])
    p1 = RNG.uniform(3e6, 15e6, 2 * n)
    p2 = RNG.uniform(1e6, 8e6, 2 * n)
    return u, p1, p2


@pytest.mark.parametrize("valve", [
    ServoValve(0.1, 4e-4, 7e6, rated_flow_b=2.5e-4),
    CounterbalancedValve(ServoValve(0.1, 4e-4, 7e6), CounterbalanceValve(
        "cap", 14e6, 3.0, 4e-5, 870.0, opening_band=4e6)),
], ids=["servo", "counterbalanced"])
def test_edge_inverse_gives_the_forward_valves_input_and_pressures_back(valve):
    u, p1, p2 = _states()
    qa, qb = _forward(valve)(u, p1, p2)
    keep = (np.abs(qa) > 1e-6) & (np.abs(qb) > 1e-6)
    u, p1, p2, qa, qb = u[keep], p1[keep], p2[keep], qa[keep], qb[keep]
    assert keep.sum() > 20
    F = A1 * p1 - A2 * p2
    u_i, p1_i, p2_i, flags = invert_edges(valve, qa, qb, F, A1, A2, PS, PT)
    assert np.abs(u_i - u).max() < 1e-4 * 10
    assert np.abs(p2_i - p2).max() < 2e3 and np.abs(p1_i - p1).max() < 2e3
    assert not flags["valve"].any() and not flags["supply"].any()


def test_edge_inverse_agrees_with_the_tabulated_43_inverse():
    v = ProportionalValve43.linear(0.1, 0.7, 850.0, 1e-4, 6e-5, overlap=0.02)
    u, p1, p2 = _states(15)
    qa, qb = _forward(v)(u, p1, p2)
    F = A1 * p1 - A2 * p2
    a = invert_43(v, qa, qb, F, A1, A2, PS, PT)
    b = invert_edges(v, qa, qb, F, A1, A2, PS, PT)
    assert np.abs(a[0] - b[0]).max() < 1e-2          # V (the table's resolution)
    assert np.abs(a[2] - b[2]).max() < 2e4           # Pa


def test_relief_supply_pressure_follows_the_relief_characteristic():
    sup = PumpReliefSupply(1e-3, 20e6, 1e6, 1e-3, PT)
    q = np.array([0.0, 0.2e-3, 0.5e-3, 0.8e-3, 1.2e-3])
    ps, short = steady_supply_pressure(sup, q)
    # the relief takes Q_p - q: smooth_ramp(p_s - P_cr) = dP_ov (1 - q/Q_p), linear part
    x = 1e6 * (1 - q[:4] / 1e-3)
    assert ps[0] == pytest.approx(sup.rest_pressure(), abs=10)
    assert np.allclose(ps[1:4], 20e6 + x[1:4] + RELIEF_BAND / 2, atol=10)
    assert list(short) == [False] * 4 + [True]       # the pump cannot deliver 1.2 L/s


def test_load_sensing_supply_pressure_sits_a_margin_above_the_load():
    sup = LoadSensingSupply(2e6, 1e-3, 22e6, 1e-3, PT, regulator_band=3e5)
    p_ls = np.array([5e6, 10e6, 10e6, 21e6])
    q = np.array([0.0, 0.3e-3, 0.9e-3, 0.1e-3])
    ps, short = steady_supply_pressure(sup, q, p_ls)
    assert ps[0] == pytest.approx(7e6, abs=0.05 * 3e5)           # no flow: at the target
    assert 12e6 - 3e5 < ps[2] < ps[1] < 12e6                     # more flow: further below
    assert ps[3] < 22e6 and not short.any()                      # the cut-off


@pytest.mark.parametrize("spool", [FirstOrderSpool(2 * np.pi * 15),
                                   SpoolDynamics(2 * np.pi * 15, 0.7)], ids=["1st", "2nd"])
def test_spool_lead_makes_the_spool_follow_the_steady_input(spool):
    t = np.linspace(0, 1, 2001)
    u = 5 * np.sin(2 * np.pi * 2 * t) ** 2                 # V, starts at rest
    uc = spool_lead(spool, t, u)

    def rhs(tt, s):
        c = np.interp(tt, t, uc)
        return (spool.state_rates([s[0]], c) if spool.order == 1
                else list(spool.rates(s[0], s[1], c)))
    s0 = [0.0] * spool.order
    sol = solve_ivp(rhs, (0, 1), s0, t_eval=t, max_step=1e-3, rtol=1e-8, atol=1e-10)
    lag = np.abs(sol.y[0] - u).max()
    plain = solve_ivp(lambda tt, s: (spool.state_rates([s[0]], np.interp(tt, t, u))
                                     if spool.order == 1 else
                                     list(spool.rates(s[0], s[1], np.interp(tt, t, u)))),
                      (0, 1), s0, t_eval=t, max_step=1e-3, rtol=1e-8, atol=1e-10)
    assert lag < 0.02 * np.abs(plain.y[0] - u).max()     # the lead removes the lag


def test_feedforward_of_a_pump_relief_crane_replays_open_loop(tmp_path):
    """Refused before ("needs a constant supply pressure"): now p_s is the relief's
    steady pressure, and the inputs replayed through redyn.simulate move the cylinder."""
    src = Path(__file__).parent / "data" / "crane_circuit.toml"
    old = 'kind = "constant"\npressure = "16 MPa"'
    text = src.read_text()
    assert old in text
    path = tmp_path / "pump.toml"
    path.write_text(text.replace(old, 'kind = "pump_relief"\npump_flow = "30 L/min"\n'
                                 'relief_setting = "15 MPa"\nrelief_override = "1.5 MPa"\n'
                                 'line_volume = "0.5 L"'))
    m = redyn.load_model(path)
    exp = m.mechanism.experiment
    d0 = m.kinematics(np.asarray(exp.initial_q if exp else m.mechanism.q_reference, float))[0]
    start = {a: float(x) for a, x in zip(m.actuator_names, d0)}
    a0 = m.actuator_names[0]
    ramp = "(3*sat((t-0.1)/0.5, 0, 1)^2 - 2*sat((t-0.1)/0.5, 0, 1)^3)"
    ref = {**start, a0: f"{start[a0]!r} + 0.01*{ramp}"}
    t = np.arange(0, 1.0 + 1e-9, 1e-3)
    res = feedforward(m, ref, t)
    assert np.isfinite(res.u).all() and not res.limited["supply"].any()
    inputs = {a: TableInput(t, res.u[:, i], f"u_{a}") for i, a in enumerate(m.actuator_names)}
    r = redyn.simulate(m, inputs=inputs, duration=1.0)
    moved = r.d[-1, 0] - r.d[0, 0]
    assert abs(moved - 0.01) < 2e-3, moved
