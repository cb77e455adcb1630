"""trig.polar: sines and cosines of constructed angles rewritten as algebra are the same
functions (numerically, against CasADi's own evaluation of the original) with fewer
transcendental calls in their C."""

import re

import casadi as ca
import numpy as np
import pytest

import redyn
from redyn.native.cache import c_source
from redyn.native.trig import polar
from redyn.plant.reuse import plant

TRIG = ("sin", "cos", "tan", "atan2", "acos", "asin")


def _calls(f: ca.Function) -> dict:
    text = c_source([f], "trig_count")
    return {k: len(re.findall(rf"\b{k}\(", text)) for k in TRIG}


def test_every_rule_against_the_original():
    x = ca.SX.sym("x", 3)
    a = ca.atan2(x[1], x[0])
    b = ca.acos(x[2] / 4)
    c = ca.asin(x[0] / 5)
    e = ca.vertcat(ca.sin(a), ca.cos(a), ca.tan(a), ca.sin(b), ca.cos(b), ca.sin(c), ca.cos(c),
                   ca.sin(a + b - 0.3), ca.cos(-(a - c) + 1.2), ca.sin(2 * (b + c)),
                   ca.cos(a + x[0]),              # an angle of a plain variable: left as it is
                   a * ca.sin(a) + b)             # the angles themselves stay
    f = ca.Function("f", [x], [e])
    g = polar(f)
    assert _calls(g)["atan2"] == 1 and _calls(g)["acos"] == 1      # a and b used as angles
    assert _calls(g)["sin"] == 0 and _calls(g)["cos"] == 1 and _calls(g)["tan"] == 0
    rng = np.random.default_rng(0)
    for _ in range(200):
        v = rng.uniform(-3, 3, 3)
        want, got = np.array(f(v)).ravel(), np.array(g(v)).ravel()
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-14)


def test_functions_without_such_terms_come_back_unchanged():
    x = ca.SX.sym("x", 2)
    f = ca.Function("f", [x], [ca.sin(x[0]) + ca.atan2(x[1], x[0])])
    assert polar(f) is f
    mx = ca.MX.sym("x", 2)
    h = ca.Function("h", [mx], [ca.sin(ca.atan2(mx[1], mx[0]))])
    assert polar(h) is h                                  # (not an SX function)


@pytest.mark.parametrize("name", ["forging_manipulator", "excavator", "wheel_loader"])
def test_held_right_hand_sides_of_the_built_in_machines(name):
    """Each machine's integrated right-hand side: no trigonometric call left, the values
    those of the original to 1e-12 of its size at states around the experiment's."""
    pl = plant(redyn.load_model(name))
    f, s = pl.held_ode, pl.system
    g = polar(f)
    assert sum(_calls(g).values()) == 0 < sum(_calls(f).values())
    p = s.parameter_vector()
    x0 = s.experiment_state(p) / pl.scale
    rng = np.random.default_rng(1)
    for _ in range(40):
        x = x0 * (1 + 0.01 * rng.standard_normal(len(x0)))
        pu = np.r_[p, rng.uniform(-2, 2, s.u.numel())]
        want, got = np.array(f(0, x, pu)).ravel(), np.array(g(0, x, pu)).ravel()
        assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()


def test_functions_with_call_nodes_come_back_unchanged():
    """A table's lookup is a call node inside the SX function: polar leaves it whole."""
    x = ca.SX.sym("x")
    table = ca.interpolant("table", "linear", [[0.0, 1.0, 2.0]], [0.0, 2.0, 1.0])
    f = ca.Function("f", [x], [ca.sin(ca.atan2(table(x), 1.0))])
    assert polar(f) is f


def test_undefined_angles_stay_not_finite():
    """acos/asin outside [-1, 1] are NaN before and after; atan2(0, 0), a direction that
    does not exist, becomes NaN (the integrator then says so) instead of cos 1, sin 0."""
    x = ca.SX.sym("x", 2)
    f = ca.Function("f", [x], [ca.vertcat(ca.cos(ca.acos(x[0])), ca.sin(ca.asin(x[0])),
                                          ca.sin(ca.acos(x[0])), ca.cos(ca.atan2(x[1], x[0])))])
    g = polar(f)
    for v in (1.5, -2.0, np.inf):
        assert np.isnan(np.array(g([v, 1.0])).ravel()[:3]).all()
        assert np.isnan(np.array(f([v, 1.0])).ravel()[:3]).all()
    assert not np.isfinite(np.array(g([0.0, 0.0])).ravel()[3])
    np.testing.assert_allclose(np.array(g([1.0, -1.0])).ravel(),
                               np.array(f([1.0, -1.0])).ravel(), rtol=1e-15, atol=1e-15)
