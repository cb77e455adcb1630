"""The feedforward of a swing motor with mechanical efficiency η ≠ 1 (refused before: "is
inverted with an ideal mechanical efficiency only"). τ = η a Δp and the flows a ψ̇
(hydraulics/swing_motor.py), so the inverse is the ideal motor on τ / η. Independent
path: the inputs replayed open loop through redyn.simulate at the same η follow the swing
and the simulated pressure difference is the feedforward's (η a Δp = τ: with η ignored
it would be 18 % off)."""

from __future__ import annotations

import numpy as np
import pytest

import redyn
from redyn.control.feedforward import feedforward
from redyn.plant.inputs import TableInput

pytestmark = pytest.mark.usefixtures("shared_cache")   # tests/conftest.py

ETA = {"swing.efficiency": 0.85}
SWING = 0.05                         # rad, over 1.6 s from t = 0.1 s (quintic: smooth
T = 2.0                              # torques, ~6 MPa)


@pytest.fixture(scope="module")
def replay():
    m = redyn.load_model("slewing_excavator")
    assert "swing.efficiency" in redyn.HydraulicSystem(m).parameter_names
    d0 = m.kinematics(np.asarray(m.mechanism.experiment.initial_q, float))[0]
    start = {a: float(x) for a, x in zip(m.actuator_names, d0)}
    s = "sat((t-0.1)/1.6, 0, 1)"
    ref = {**start, "swing": f"{start['swing']!r} + {SWING}*(10*{s}^3 - 15*{s}^4 + 6*{s}^5)"}
    t = np.arange(0, T + 1e-9, 1e-3)
    ff = feedforward(m, ref, t, parameters=ETA)
    inputs = {a: TableInput(t, ff.u[:, i], f"u_{a}") for i, a in enumerate(m.actuator_names)}
    r = redyn.simulate(m, inputs=inputs, duration=T, parameters=ETA, output_period=0.01)
    return m, t, ff, r


def test_feedforward_with_motor_efficiency_follows_the_swing(replay):
    """Over the swing's acceleration (t < 0.85 s; in the deceleration the valve closes
    into the brake's release band and the brake stops the swing early, η = 1 alike):
    within 3 % of the swing (η ignored: 5 %)."""
    m, t, ff, r = replay
    i = list(m.actuator_names).index("swing")
    assert np.isfinite(ff.u).all() and np.median(ff.u[200:800, i]) > 0
    ref = np.interp(r.t, t, ff.d[:, i])
    w = r.t < 0.85
    assert r.d[w, i][-1] - r.d[0, i] > 0.4 * SWING
    assert np.max(np.abs(r.d[w, i] - ref[w])) < 0.03 * SWING


def test_feedforward_pressures_carry_the_efficiency(replay):
    """η a Δp = τ: the simulated Δp is the feedforward's (η ignored: 18 % low)."""
    m, t, ff, r = replay
    i = list(m.actuator_names).index("swing")
    w = (r.t > 0.2) & (r.t < 0.85)
    dp_sim = (r.p_cap - r.p_rod)[w, i]
    dp_ff = np.interp(r.t[w], t, ff.p_cap[:, i] - ff.p_rod[:, i])
    scale = np.max(np.abs(dp_ff))
    assert scale > 1e6
    assert np.mean(dp_sim) / np.mean(dp_ff) == pytest.approx(1.0, abs=0.03)
    assert np.max(np.abs(dp_sim - dp_ff)) < 0.12 * scale
