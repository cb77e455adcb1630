"""Feedforward through closed-centre 4/3 valves at a reversal of the motion under load
(tests/data/palletizer.toml, the control-demo's reference: the lift cylinder lowers and
rises again, reversing at t = 2 s). There the quasi-static inverse's pressures stay far
above the tank, so the march (control/march_43.py) did not engage, and they jumped
1.5 MPa (cap) and 2.2 MPa (rod) in one sample, the command 0.38 V: the valve shut in
between cannot pass the compression flow such a step needs. Now a crossing of the centre
where the motion reverses and the quasi-static pressures jump is marched."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import redyn
from redyn.control.demo import demanding_reference
from redyn.control.feedforward import feedforward
from redyn.control.trim import trim
from redyn.plant.inputs import TableInput

FILE = Path(__file__).parent / "data" / "palletizer.toml"
T0 = 1.8                       # the lift reverses at t = 2 s


@pytest.fixture(scope="module")
def reversing():
    m = redyn.load_model(FILE)
    t = np.arange(T0, 2.3 + 1e-9, 1e-3)
    return m, feedforward(m, demanding_reference(m), t)


def test_the_reversal_is_continuous_and_not_flagged(reversing):
    _, ff = reversing
    assert ff.warnings == ()
    assert not any(f.any() for f in ff.limited.values())
    lift = list(ff.actuators).index("lift")
    k = np.searchsorted(ff.t, 2.0)
    assert ff.ddot[k - 5, lift] < 0 < ff.ddot[k + 5, lift]        # it does reverse
    assert np.abs(np.diff(ff.p_cap, axis=0)).max() < 5e4          # Pa per ms (was 1.5 MPa)
    assert np.abs(np.diff(ff.p_rod, axis=0)).max() < 5e4          # (was 2.2 MPa)
    assert np.abs(np.diff(ff.u, axis=0)).max() < 0.15             # V per ms (was 0.38)
    assert ff.p_cap.min() > 1e6 and ff.p_rod.min() > 1e6


def test_the_reversal_replays_open_loop(reversing):
    """The inputs replayed through redyn.simulate from the operating point trimmed at
    t = 1.8 s (moving) follow the reference through the reversal, as the start does (was
    0.17 mm off by 2.3 s: the spool's crossing spread before the jump withheld the
    lowering flow, and the quasi-static pressures' step)."""
    m, ff = reversing
    inputs = {a: TableInput(ff.t - T0, ff.u[:, i], f"u_{a}")
              for i, a in enumerate(ff.actuators)}
    z0 = trim(redyn.HydraulicSystem(m), ff.d[0], ff.ddot[0]).z
    r = redyn.simulate(m, inputs=inputs, z0=z0, duration=float(ff.t[-1] - T0))
    ref = np.column_stack([np.interp(r.t + T0, ff.t, ff.d[:, i]) for i in range(2)])
    lift = list(ff.actuators).index("lift")
    e = np.abs(r.d - ref)
    through = r.t + T0 > 1.95                          # the march begins at 1.93 s
    assert e[through, lift].max() < 0.03e-3            # m (was 0.17 mm)
    assert e[-1, lift] < 0.02e-3                       # no drift after it
    assert e.max() < 0.06e-3    # before: the transient of a start trimmed while moving


def test_a_stop_is_not_a_reversal():
    """Where x_v crosses the centre at a stop (a step of the force: ḋ falls to 0 and
    stays) the march does not start; at the same crossing with ḋ reversing it does."""
    from redyn.control.march_43 import _starts

    t = np.arange(0, 0.2 + 1e-9, 1e-3)
    u = np.where(t < 0.1, 0.5, -0.5)                   # crosses at t = 0.1
    p = np.full(len(t), 1e7)                           # far above the tank
    jumps = np.zeros(len(t), bool)
    jumps[99:102] = True
    stop = np.where(t < 0.1, 0.01 * (0.1 - t), 0.0)
    assert not _starts(t, stop, u, p, p, 1e5, jumps, 0.05).any()
    rev = 0.01 * (0.1 - t)
    s = _starts(t, rev, u, p, p, 1e5, jumps, 0.05)
    assert np.flatnonzero(s).tolist() == [50]          # a spool period before it
    assert not _starts(t, rev, u, p, p, 1e5, np.zeros(len(t), bool), 0.05).any()


def test_cross_centre_centres_the_step_on_a_reversal():
    """With the velocity reversing at the jump the min-jerk step is centred on it (half a
    spool period each side, odd about it); without, it ends at the jump as before."""
    from redyn.control.march_43 import cross_centre
    from redyn.hydraulics import ProportionalValve43
    from redyn.hydraulics.spool import SpoolDynamics

    v = ProportionalValve43.linear(0.1, 0.7, 850.0, 5e-6, 5e-6, overlap=0.03)
    spool = SpoolDynamics(2 * np.pi * 10, 0.7)          # period 0.1 s
    t = np.arange(0, 0.4 + 1e-9, 1e-3)
    x = np.sign(t - 0.2005) * (0.03 + 0.01 * np.abs(t - 0.2005))
    u = cross_centre(v, spool, t, x / 0.1, xdot=t - 0.2005)
    c = x / 0.1 - np.sign(x) * 0.3                     # the opening beyond the centre
    centre = u - c
    assert np.allclose(centre[t < 0.15], -0.3) and np.allclose(centre[t > 0.251], 0.3)
    mid = (t > 0.15) & (t < 0.251)
    assert np.allclose(centre[mid], -centre[mid][::-1], atol=1e-9)   # odd about 0.2005 s
    ended = cross_centre(v, spool, t, x / 0.1)
    assert np.allclose(ended[t > 0.201] - c[t > 0.201], 0.3)


def test_the_end_of_a_march_hands_over_smoothly():
    """Where the march meets the quasi-static solution again its last input is a few mV
    off (on the control-demo's 6 s, 3.9 mV for the lift at 4.83 s: a 0.21 V blip of the
    command through the spool's lead); that step fades out over a spool period."""
    from redyn.control.feedforward import spool_lead
    from redyn.control.march_43 import _hand_over
    from redyn.hydraulics.spool import SpoolDynamics

    t = np.arange(0, 0.3 + 1e-9, 1e-3)
    u_q = -2 - 0.5 * t                                # the quasi-static inputs
    marched = t < 0.1
    u = np.where(marched, u_q + 0.004, u_q)           # the march 4 mV off at its end
    out = _hand_over(t, u, u_q, marched, 0.1)
    assert np.array_equal(out[marched], u[marched]) and np.allclose(out[t > 0.2], u_q[t > 0.2])
    spool = SpoolDynamics(2 * np.pi * 15, 0.7)
    lead = [np.abs(np.diff(spool_lead(spool, t, x) - spool_lead(spool, t, u_q)))[5:-5]
            for x in (u, out)]
    assert lead[0].max() > 0.1                        # the step, led: a blip
    assert lead[1].max() < 0.01                       # faded: none
