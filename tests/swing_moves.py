"""The swing move both swing-drive tests of the feedforward use (the rack,
tests/test_swing_rack.py; the two-cylinder pair, tests/test_swing_twin.py): the slew
accelerated to 0.12 rad/s in 1 s from t = 0.1 s (a C2 start) and held there, the front
held; and its open-loop replay through ``redyn.simulate``."""

from __future__ import annotations

import numpy as np
import pytest

import redyn
from redyn.control.feedforward import feedforward
from redyn.plant.inputs import TableInput


def swing_feedforward(model):
    """(t (N,) s, the feedforward of the move): valve inputs finite, the swing's beyond 1 V."""
    q0 = np.asarray(model.mechanism.experiment.initial_q, float)
    d0 = model.kinematics(q0)[0]
    s = "sat((t-0.1)/1.0, 0, 1)"
    ref = {a: float(v) for a, v in zip(model.actuator_names, d0)}
    ref["swing"] = (f"{float(d0[0])!r} + 0.12*({s}^6 - 3*{s}^5 + 2.5*{s}^4)"
                    " + 0.12*(t - 1.1)*step(t - 1.1)")
    t = np.arange(0, 2.0 + 1e-9, 2e-3)
    res = feedforward(model, ref, t)
    U = np.asarray(res.u)
    assert np.all(np.isfinite(U)) and np.abs(U[:, 0]).max() > 1.0
    return t, res


def assert_replays(model, t, res):
    """Replayed open loop from the feedforward's start, the slew follows: angle and final
    speed to 1 %, the first drive's cap (port A) pressure to 0.2 MPa, no saturation."""
    U = np.asarray(res.u)
    inputs = {a: TableInput(t, U[:, i], f"u_{a}") for i, a in enumerate(model.actuator_names)}
    r = redyn.simulate(model, inputs=inputs, duration=2.0, z0=res.initial_state())
    assert r.q[-1, 0] - r.q[0, 0] == pytest.approx(res.d[-1, 0] - res.d[0, 0], rel=0.01)
    assert r.qdot[-1, 0] == pytest.approx(0.12, rel=0.01)
    k = [int(np.argmin(np.abs(t - x))) for x in r.t]
    assert np.abs(r.p_cap[:, 0] - res.p_cap[k, 0]).max() < 2e5
    assert not [w for w in res.warnings if "exceeds" in w or "saturates" in w]
