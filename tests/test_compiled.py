"""Compiled code shared across inputs (redyn.native.constants.lift_constants): the numbers of an
expression become parameters, the values stay bit for bit, and a simulation whose inputs
differ only in their numbers reuses the compiled library."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from redyn.native.constants import lift_constants
from redyn.plant.inputs import TableInput, parse_input
from redyn.plant.simulate import Simulator, simulate, valve_inputs
from redyn.plant.system import HydraulicSystem

T, T0 = ca.SX.sym("t"), ca.SX.sym("t0")


def lifted(texts):
    u = ca.vertcat(*[parse_input(s, "u").to_casadi(T + T0) for s in texts])
    expr, c, values = lift_constants(u, ca.vertcat(T, T0))
    return ca.Function("u", [T, T0], [u]), ca.Function("u", [T, T0, c], [expr]), values


@pytest.mark.parametrize("texts", [["-(0.5*sin(pi*t/3)+3.8)", "10*step(t-4)"],
                                   ["step(1, 0, 2)", "ramp(0, 1, 0, 3)"], ["2.5"]])
def test_values_are_unchanged_bit_for_bit(texts):
    plain, with_c, values = lifted(texts)
    assert len(values) > 0
    for t in (0.0, 0.3, 1.7, 4.0, 9.5):
        assert np.array_equal(np.array(plain(t, 0.25)), np.array(with_c(t, 0.25, values)))


def test_one_form_one_function():
    _, a, va = lifted(["-(0.5*sin(pi*t/3)+3.8)", "10*step(t-4)"])
    _, b, vb = lifted(["-(0.6*sin(pi*t/3)+3.7)", "8*step(t-2)"])
    assert a.serialize() == b.serialize() and not np.array_equal(va, vb)
    _, other, _ = lifted(["-(0.5*cos(pi*t/3)+3.8)", "10*step(t-4)"])
    assert other.serialize() != a.serialize()


def test_structural_zeros_stay_in_their_places():
    expr, c, values = lift_constants(ca.vertcat(ca.SX(1, 1), ca.sin(T) + 2.5), T)
    f = ca.Function("f", [T, c], [expr])
    np.testing.assert_array_equal(np.array(f(0.3, values)).ravel(), [0.0, np.sin(0.3) + 2.5])


def test_tables_are_left_alone():
    table = TableInput(np.array([0.0, 1.0, 2.0]), np.array([0.0, -4.0, 1.0]), "test")
    u = table.to_casadi(T)
    expr, c, values = lift_constants(u, T)
    assert c.numel() == 0 and len(values) == 0 and ca.is_equal(expr, ca.densify(u))


def test_simulations_with_other_numbers_reuse_the_library(forging, monkeypatch, tmp_path):
    monkeypatch.setenv("REDYN_CACHE", str(tmp_path))
    system = HydraulicSystem(forging)
    first = Simulator(system, valve_inputs(forging, {"lift": "-4 + 0.5*sin(1.5*t)"}), 1e-6, None)
    again = Simulator(system, valve_inputs(forging, {"lift": "-3 + 0.8*sin(2.5*t)"}), 1e-6, None)
    assert first.compile_seconds > 0 and again.compile_seconds == 0
    a, b = (simulate(forging, duration=1.0, simulator=s) for s in (first, again))
    np.testing.assert_allclose(b.u[:, 0], -3 + 0.8 * np.sin(2.5 * b.t), atol=1e-14)
    assert np.abs(a.d[:, 0] - b.d[:, 0]).max() > 1e-3                 # and it moves so
