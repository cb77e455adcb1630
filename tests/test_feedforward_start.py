"""Feedforward on closed-centre 4/3 valves from rest (tests/data/palletizer.toml): the
quasi-static inverse's pressures jumped to the tank and on to the moving state where the
displacement flow overtook the leakage, the spool lead saturated on the jump of x_v across
the overlap, and ``feedforward`` warned "the demanded flow exceeds the fully open valve"
on a gentle min-jerk start. Now the pressures march (control/march_43.py): checked against
the forward valve (the flows it passes are the chambers' demands with the compression
flows), for continuity, and replayed open loop through redyn.simulate."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import redyn
from redyn.control.circuit import control_circuit
from redyn.control.feedforward import feedforward
from redyn.control.march_43 import cross_centre
from redyn.control.trim import trim
from redyn.hydraulics import ProportionalValve43
from redyn.hydraulics.spool import SpoolDynamics
from redyn.plant.inputs import TableInput

FILE = Path(__file__).parent / "data" / "palletizer.toml"
D0 = {"lift": 1.0592759470026099, "tilt": 1.176807654312391}     # the experiment's start
S = "sat(t/2, 0, 1)"
MIN_JERK = f"(10*{S}^3 - 15*{S}^4 + 6*{S}^5)"                    # 0 -> 1 in 2 s


@pytest.fixture(scope="module")
def lifting():
    """Both cylinders extend 20 mm by a min-jerk move from rest (the valves leave the
    retracting side the leakage holds them on at rest: they cross the closed centre)."""
    m = redyn.load_model(FILE)
    ref = {a: f"{d!r} + 0.02*{MIN_JERK}" for a, d in D0.items()}
    t = np.arange(0, 0.6 + 1e-9, 1e-3)
    return m, feedforward(m, ref, t)


def test_a_gentle_start_is_continuous_and_not_saturated(lifting):
    _, ff = lifting
    assert ff.warnings == ()                      # was: lift/tilt beyond the valve, cavitation
    assert not any(f.any() for f in ff.limited.values())
    assert np.abs(np.diff(ff.p_cap, axis=0)).max() < 5e4        # Pa per ms (was 7.5 MPa)
    assert np.abs(np.diff(ff.p_rod, axis=0)).max() < 5e4
    assert np.abs(np.diff(ff.u, axis=0)).max() < 0.15           # V per ms (was 20)
    assert ff.p_cap.min() > 1e6 and ff.p_rod.min() > 1e6         # no fall to the tank
    x = ff.u[-1] * 0.1                                           # k_v = 0.1 /V
    assert (x > 0.03).all() and (ff.u[0] < -0.2).all()           # crossed the centre


def test_marched_pressures_are_the_valves_flows(lifting):
    """Independent of the inverse: the forward valve (CasADi, its own edges, not the
    table) at the march's steady spool and pressures passes what the chambers take,
    A ḋ + C_t (P1 − P2) + V/β Ṗ (backward differences), to a few % of the flow."""
    m, ff = lifting
    system = redyn.HydraulicSystem(m)
    circuit = control_circuit(system, system.parameter_vector())
    pars = dict(zip(system.parameter_names, system.parameter_vector()))
    k = slice(1, 300)                              # start, crossing and acceleration
    h = np.diff(ff.t)[0]
    for i, (name, act) in enumerate(m.mechanism.actuators.items()):
        valve = circuit.drives[name].valve
        assert isinstance(valve, ProportionalValve43)
        h_ = act.hydraulics
        x = ff.d[:, i] - act.s_min
        V1 = pars[f"{name}.dead_volume_cap"] + h_.area_cap * x
        V2 = pars[f"{name}.dead_volume_rod"] + h_.area_rod * (act.stroke - x)
        p1, p2 = ff.p_cap[:, i], ff.p_rod[:, i]
        leak = pars[f"{name}.leakage"] * (p1 - p2)
        beta = circuit.beta(p1[:-1]), circuit.beta(p2[:-1])
        qa = h_.area_cap * ff.ddot[1:, i] + leak[1:] + V1[1:] / beta[0] * np.diff(p1) / h
        qb = -h_.area_rod * ff.ddot[1:, i] - leak[1:] + V2[1:] / beta[1] * np.diff(p2) / h
        xv, a, b = ca.SX.sym("x"), ca.SX.sym("a"), ca.SX.sym("b")
        f = ca.Function("q", [xv, a, b], list(valve.spool_flows(xv, a, b, circuit.p_supply,
                                                                  circuit.p_tank)))
        # the steady spool: the lead's inverse is the spool, so simulate it on the command
        spool = circuit.drives[name].spool
        xs = _spool_response(spool, ff.t, ff.u[:, i] * valve.valve_gain)
        fa, fb = (np.array(q).ravel() for q in f.map(len(ff.t))(xs, p1, p2))
        scale = np.maximum(np.abs(qa[k]), 2e-6)
        late = slice(80, 300)      # after the spool's crossing period (67 ms), which
        assert np.abs(fa[1:][late] - qa[late]).max() < 0.05 * scale.max(), name   # shuts
        assert np.median(np.abs(fa[1:][k] - qa[k]) / scale) < 0.05, name
        assert np.median(np.abs(fb[1:][k] - qb[k]) / np.maximum(np.abs(qb[k]), 2e-6)) < 0.05


def _spool_response(spool, t, xc):
    """The second-order spool x'' = ω² (x_c − x) − 2ζω x' from rest at x_c[0], by the
    exact step response of each (piecewise linear) command interval (fine steps)."""
    w, z = spool.natural_frequency, spool.damping
    x, v, out = xc[0], 0.0, [xc[0]]
    n = 20
    for j in range(1, len(t)):
        dt = (t[j] - t[j - 1]) / n
        for s in range(n):
            c = xc[j - 1] + (xc[j] - xc[j - 1]) * (s + 0.5) / n
            a = w * w * (c - x) - 2 * z * w * v
            v += dt * a
            x += dt * v
        out.append(x)
    return np.array(out)


def test_the_start_replays_open_loop(lifting):
    """The inputs replayed through redyn.simulate from the feedforward's start (the
    operating point trimmed there, spool states included) move both cylinders along the
    reference: the plant's own valve, spool and chambers (was 0.2 mm off by 0.6 s, 0.48 mm
    by 3 s)."""
    m, ff = lifting
    inputs = {a: TableInput(ff.t, ff.u[:, i], f"u_{a}") for i, a in enumerate(ff.actuators)}
    z0 = trim(redyn.HydraulicSystem(m), ff.d[0], ff.ddot[0]).z
    r = redyn.simulate(m, inputs=inputs, z0=z0, duration=float(ff.t[-1]))
    ref = np.column_stack([np.interp(r.t, ff.t, ff.d[:, i]) for i in range(2)])
    assert np.abs(r.d - ref).max() < 0.03e-3           # m; the move is 1.3 mm by 0.6 s
    assert (r.d[-1] - r.d[0] > 1e-3).all()


def test_cross_centre_spreads_the_jump_over_one_spool_period():
    v = ProportionalValve43.linear(0.1, 0.7, 850.0, 5e-6, 5e-6, overlap=0.03)
    spool = SpoolDynamics(2 * np.pi * 15, 0.7)
    t = np.arange(0, 0.4 + 1e-9, 1e-3)
    x = np.sign(t - 0.2005) * (0.03 + 0.01 * np.abs(t - 0.2005))   # crosses at 0.2005 s
    u = cross_centre(v, spool, t, x / 0.1)
    far = (t < 0.2 - 1 / 15 - 1e-3) | (t > 0.201)        # the period before the jump
    assert np.allclose(u[far], x[far] / 0.1)            # outside the period: untouched
    assert np.abs(np.diff(u)).max() < 0.6 / (1 / 15 / 1e-3) * 2.0   # V per sample
    assert np.array_equal(cross_centre(v, None, t, x / 0.1), x / 0.1)   # no spool: as is


def test_a_move_beyond_the_valve_is_still_flagged():
    """60 mm in 0.4 s (0.28 m/s, far beyond the 5 mm² edges): still flagged."""
    m = redyn.load_model(FILE)
    s = "sat(t/0.4, 0, 1)"
    ref = {"lift": f"{D0['lift']!r} + 0.06*(10*{s}^3 - 15*{s}^4 + 6*{s}^5)",
           "tilt": D0["tilt"]}
    ff = feedforward(m, ref, np.arange(0, 0.3 + 1e-9, 1e-3))
    valve = ff.limited["valve"][:, 0]
    assert valve.mean() > 0.3
    assert any(w.startswith("lift: the demanded flow exceeds the fully open valve")
               for w in ff.warnings)
