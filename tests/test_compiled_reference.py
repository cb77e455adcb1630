"""The closed loop's preparation in compiled code / NumPy (issue 27, point 1): the
compensated valve's feedforward march in C (native/march.c) against its Python loop, the
reference expressions by NumPy (control/vectorized.py) against CasADi's map, the inverse
dynamics looped in C against the virtual machine."""

import importlib

import casadi as ca
import numpy as np
import pytest

import redyn
from redyn.control import feedforward
from redyn.control.trajectory import trajectory
from redyn.control.valve_inverse import march_compensated
from redyn.control.vectorized import vectorized
from redyn.native import march as native_march

ff_module = importlib.import_module("redyn.control.feedforward")
REF = {"lift": "1.30213126 - 0.02*(1-cos(pi*t/2))",
       "horizontal": "1.48235376 + 0.03*(1-cos(pi*t/1.5))"}


@pytest.fixture(scope="module")
def forging():
    return redyn.load_model("forging_manipulator")


def test_march_in_c_is_the_python_march_bit_for_bit(forging, monkeypatch):
    assert native_march.available()
    calls = []
    original = native_march.march

    def spy(*a):
        calls.append(1)
        return original(*a)

    import redyn.control.valve_inverse as vi
    monkeypatch.setattr(vi, "native_march", spy)
    a = feedforward(forging, REF, duration=3.0)
    assert calls                                   # the compiled march ran
    monkeypatch.setattr(vi, "march_compensated",
                        lambda *x, **k: march_compensated(*x, compiled=False))
    monkeypatch.setattr(ff_module, "march_compensated",
                        lambda *x, **k: march_compensated(*x, compiled=False))
    b = feedforward(forging, REF, duration=3.0)
    for key in ("u", "p_cap", "p_rod", "q_a", "q_b"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key
    assert np.ptp(a.u[:, 0]) > 0.05                # (a motion, not a hold)


def test_vectorized_expressions_match_casadi():
    t = ca.SX.sym("t")
    exprs = [1.3 - 0.02 * (1 - ca.cos(ca.pi * t / 2)), ca.if_else(t < 1, t ** 2, ca.sqrt(t)),
             ca.fmin(ca.fmax(t - 0.5, 0), 1) ** 3 + ca.atan2(t, 2) + ca.exp(-t) * ca.tanh(t),
             ca.fabs(ca.sin(t)) * ca.sign(t - 2) + ca.floor(3 * t) / 7]
    ts = np.linspace(-0.5, 4.0, 901)
    for e in exprs:
        f = ca.Function("f", [t], [e, ca.jacobian(e, t), ca.SX(0.25), ca.SX(1, 1)])
        g = vectorized(f)
        assert g is not None
        got = g(ts)
        want = [np.array(o).ravel() for o in f.map(len(ts))(ts[None, :])]
        assert len(got) == 4
        for x, y in zip(got, want):
            np.testing.assert_allclose(x, y, rtol=1e-15, atol=1e-300)
    assert vectorized(ca.Function("g", [ca.MX.sym("x")], [ca.MX(1)])) is None   # (MX: not read)


def test_trajectory_and_inverse_dynamics_against_the_virtual_machine(forging):
    tr = trajectory(forging, REF)
    ts = np.arange(2001) * 1e-3
    d, dd, ddd, _ = tr.evaluate(ts)
    for j, piece in enumerate(tr.pieces):
        out = [np.array(o).ravel() for o in piece.map(len(ts))(ts[None, :])]
        for k, arr in enumerate((d, dd, ddd)):
            np.testing.assert_allclose(arr[:, j], out[k], rtol=1e-14, atol=1e-16)
    from redyn.plant.system import HydraulicSystem
    system = HydraulicSystem(forging)
    p = system.parameter_vector()
    f, native = ff_module._inverse_dynamics(system)
    assert native is not None
    got = ff_module._forces(system, p, d, dd, ddd)
    want = np.array(f.map(len(ts))(d.T, dd.T, ddd.T, ca.repmat(ca.DM(p), 1, len(ts)))).T
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-6)
