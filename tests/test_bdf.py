"""redyn's native BDF integrator (bdf.c through integrator.NativeBDF), against SciPy's BDF
(which it ports), exact solutions, CVODES, and its failure modes."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from redyn.native.bdf import NativeBDF

T, X2, X4, P1 = ca.SX.sym("t"), ca.SX.sym("x", 2), ca.SX.sym("x", 4), ca.SX.sym("p", 1)


def numpy_pair(f: ca.Function, p):
    """(fun, jac) of f(t, x, p) at fixed p, for scipy.integrate.solve_ivp."""
    t, x, ps = ca.SX.sym("t"), ca.SX.sym("x", f.numel_in(1)), ca.SX.sym("p", f.numel_in(2))
    jac = ca.Function("j", [t, x, ps], [ca.jacobian(f(t, x, ps), x)])
    return (lambda t, y: np.array(f(t, y, p)).ravel(), lambda t, y: np.array(jac(t, y, p)))


@pytest.fixture(scope="module")
def van_der_pol():
    """Van der Pol, stiffness mu = p: relaxation oscillations with sharp transitions."""
    return NativeBDF(ca.Function("vdp", [T, X2, P1],
                                 [ca.vertcat(X2[1], P1[0] * (1 - X2[0] ** 2) * X2[1] - X2[0])]))


# A linear stiff system with a slow, a fast (-1000) and an oscillatory mode, rotated so
# that every state sees every mode; its exact solution is expm(A t) y0.
_Q = np.linalg.qr(np.random.default_rng(0).normal(size=(4, 4)))[0]
A_LIN = _Q @ np.array([[-1.0, 0, 0, 0], [0, -1000.0, 0, 0], [0, 0, -1, 10], [0, 0, -10, -1]]) @ _Q.T
Y0_LIN = np.array([1.0, 2.0, -1.0, 0.5])


@pytest.fixture(scope="module")
def linear():
    return NativeBDF(ca.Function("lin", [T, X4, P1], [ca.mtimes(ca.DM(A_LIN), X4) * P1[0]]))


def test_same_steps_as_scipy_bdf(van_der_pol):
    """With SciPy's Newton tolerance the C port takes SciPy's steps: the same counts of
    evaluations and factorizations, the same solution."""
    mu = np.array([100.0])
    t_eval = np.linspace(0, 200, 401)
    fun, jac = numpy_pair(van_der_pol.function, mu)
    ref = solve_ivp(fun, (0, 200), [2.0, 0.0], method="BDF", rtol=1e-6, atol=1e-8, jac=jac,
                    t_eval=t_eval)
    sol = van_der_pol.solve([2.0, 0.0], mu, t_eval, rtol=1e-6, atol=1e-8, newton_tol=None)
    assert sol.success and ref.success
    assert (sol.stats["nfev"], sol.stats["njev"], sol.stats["nlu"]) == (ref.nfev, ref.njev, ref.nlu)
    np.testing.assert_allclose(sol.x, ref.y.T, rtol=0, atol=1e-7)


def test_same_steps_as_scipy_bdf_with_pivoting(linear):
    """n = 4 with row interchanges in the LU: still SciPy's steps and values."""
    t_eval = np.linspace(0.1, 5, 50)
    fun, jac = numpy_pair(linear.function, np.array([1.0]))
    ref = solve_ivp(fun, (0, 5), Y0_LIN, method="BDF", rtol=1e-6, atol=1e-6, jac=jac,
                    t_eval=t_eval)
    sol = linear.solve(Y0_LIN, [1.0], t_eval, rtol=1e-6, atol=1e-6, newton_tol=None)
    assert (sol.stats["nfev"], sol.stats["njev"], sol.stats["nlu"]) == (ref.nfev, ref.njev, ref.nlu)
    np.testing.assert_allclose(sol.x, ref.y.T, rtol=0, atol=1e-12)


@pytest.mark.parametrize("rtol", [1e-4, 1e-6, 1e-8])
def test_linear_system_converges_to_the_exact_solution(linear, rtol):
    """Global error against expm(A t) y0 shrinks with the tolerance, within the factor of
    SciPy's own integrator (measured here: ≤ 2 × SciPy's error, ≤ 200 rtol)."""
    t_eval = np.linspace(0.1, 5, 50)
    exact = np.array([expm(A_LIN * t) @ Y0_LIN for t in t_eval])
    sol = linear.solve(Y0_LIN, [1.0], t_eval, rtol=rtol, atol=rtol)
    scipy_like = linear.solve(Y0_LIN, [1.0], t_eval, rtol=rtol, atol=rtol, newton_tol=None)
    err, err_ref = np.abs(sol.x - exact).max(), np.abs(scipy_like.x - exact).max()
    assert err <= 200 * rtol
    assert err <= 2.0 * err_ref
    # the default's looser Newton tolerance never costs evaluations
    assert sol.stats["nfev"] <= scipy_like.stats["nfev"]


def test_van_der_pol_against_a_tight_reference(van_der_pol):
    mu = np.array([10.0])
    t_eval = np.linspace(0, 30, 301)
    fun, jac = numpy_pair(van_der_pol.function, mu)
    ref = solve_ivp(fun, (0, 30), [2.0, 0.0], method="Radau", rtol=1e-12, atol=1e-12, jac=jac,
                    t_eval=t_eval)
    errors = []
    for rtol in (1e-5, 1e-7, 1e-9):
        sol = van_der_pol.solve([2.0, 0.0], mu, t_eval, rtol=rtol, atol=rtol)
        scipy_like = van_der_pol.solve([2.0, 0.0], mu, t_eval, rtol=rtol, atol=rtol,
                                       newton_tol=None)
        assert sol.success
        errors.append(np.abs(sol.x - ref.y.T).max())
        assert errors[-1] <= 3 * np.abs(scipy_like.x - ref.y.T).max()
    assert errors[0] > 10 * errors[1] > 100 * errors[2]


def test_outputs_do_not_change_the_steps(linear):
    """Steps depend only on the final time; the outputs are interpolated, so a coarse and
    a fine grid give the same values at their common times (to rounding)."""
    fine, coarse = np.linspace(0.05, 5, 100), np.linspace(0.5, 5, 10)
    a = linear.solve(Y0_LIN, [1.0], fine, rtol=1e-7, atol=1e-7)
    b = linear.solve(Y0_LIN, [1.0], coarse, rtol=1e-7, atol=1e-7)
    assert a.stats["steps"] == b.stats["steps"]
    np.testing.assert_allclose(a.x[9::10], b.x, rtol=0, atol=1e-14)
    # and the interpolant between steps is as accurate as the steps themselves
    exact = np.array([expm(A_LIN * t) @ Y0_LIN for t in fine])
    assert np.abs(a.x - exact).max() < 1e-4


def test_t0_and_outputs_at_the_start(linear):
    sol = linear.solve(Y0_LIN, [1.0], [2.0, 2.0, 3.0], t0=2.0)
    np.testing.assert_array_equal(sol.x[0], Y0_LIN)
    np.testing.assert_array_equal(sol.x[1], Y0_LIN)
    np.testing.assert_allclose(sol.x[2], expm(A_LIN) @ Y0_LIN, atol=1e-4)


def test_blow_up_stops_with_the_partial_solution():
    """y' = y², y(0) = 1 blows up at t = 1: the run stops there, keeping what it had."""
    x1 = ca.SX.sym("x", 1)
    bdf = NativeBDF(ca.Function("blowup", [T, x1, P1], [x1 ** 2 * P1[0]]))
    t_eval = np.linspace(0.1, 2.0, 20)
    sol = bdf.solve([1.0], [1.0], t_eval, rtol=1e-6, atol=1e-6)
    assert not sol.success
    assert 0.9 < sol.stats["t"] <= 1.0
    assert len(sol.x) == 9                                  # t = 0.1 ... 0.9
    np.testing.assert_allclose(sol.x[:, 0], 1 / (1 - t_eval[:9]), rtol=1e-3)


def test_failures_are_named(linear):
    assert linear.solve(Y0_LIN, [1.0], [1.0, 0.5]).status == "invalid input"
    assert linear.solve(Y0_LIN * np.nan, [1.0], [1.0]).status == "invalid input"
    assert linear.solve(Y0_LIN, [np.nan], [1.0]).status.startswith("the right-hand side")
    few = linear.solve(Y0_LIN, [1.0], [5.0], max_steps=5)
    assert few.status == "too many steps" and few.stats["steps"] == 5 and len(few.x) == 0
    with pytest.raises(ValueError):
        linear.solve(Y0_LIN[:3], [1.0], [1.0])


def test_non_finite_region_is_not_entered():
    """f is NaN beyond t = 1 (sqrt of a negative number): the Newton iterations there fail,
    the step shrinks and the run stops at t = 1 instead of returning NaN."""
    x1 = ca.SX.sym("x", 1)
    bdf = NativeBDF(ca.Function("edge", [T, x1, P1], [ca.sqrt(P1[0] - T) + 0 * x1]))
    sol = bdf.solve([0.0], [1.0], [0.5, 2.0], rtol=1e-6, atol=1e-6)
    assert sol.status == "the step size fell below its minimum"
    assert np.isfinite(sol.x).all() and len(sol.x) == 1
    assert 0.99 < sol.stats["t"] <= 1.0


def test_a_stale_jacobian_is_found_out():
    """The stiffness drops by 1e6 at t = 1 (f = -lambda(t) (x - cos t)): the Jacobian
    kept from the stiff phase must be caught by the Newton rate test and refreshed, not
    trusted; the solution after the drop follows the exact one."""
    x1 = ca.SX.sym("x", 1)
    lam = ca.if_else(T < 1, 1e6, 1.0)
    bdf = NativeBDF(ca.Function("drop", [T, x1, P1], [-lam * (x1 - ca.cos(T))]))
    t_eval = np.linspace(0.05, 5, 100)
    fun = lambda t, y: -(1e6 if t < 1 else 1.0) * (y - np.cos(t))  # noqa: E731
    ref = solve_ivp(fun, (0, 5), [1.0], method="Radau", rtol=1e-12, atol=1e-12, t_eval=t_eval,
                    max_step=0.01)
    sol = bdf.solve([1.0], [0.0], t_eval, rtol=1e-5, atol=1e-5)
    assert sol.success and sol.stats["njev"] > 1
    assert np.abs(sol.x[:, 0] - ref.y[0]).max() < 1e-3


def test_one_state_at_high_order():
    """n = 1 < order + 1: the step-change arithmetic needs no more room than n (the
    workspace of one state, which the address sanitizer once caught overrun)."""
    x1 = ca.SX.sym("x", 1)
    bdf = NativeBDF(ca.Function("decay", [T, x1, P1], [-P1[0] * x1]))
    t_eval = np.linspace(0.1, 10, 50)
    sol = bdf.solve([1.0], [1.0], t_eval, rtol=1e-10, atol=1e-12)
    assert sol.success and sol.stats["order"] == 5
    np.testing.assert_allclose(sol.x[:, 0], np.exp(-t_eval), rtol=1e-6, atol=1e-10)


def test_concurrent_calls_do_not_share_memory(linear):
    """ctypes releases the GIL during a solve: threads really run at once, each on its
    own stack, and give the results of sequential calls."""
    import threading

    t_eval = np.linspace(0.1, 5, 50)
    gains = [0.5, 1.0, 1.5, 2.0]
    alone = [linear.solve(Y0_LIN, [g], t_eval, rtol=1e-8, atol=1e-8).x for g in gains]
    together = [None] * len(gains)

    def work(i):
        for _ in range(20):
            together[i] = linear.solve(Y0_LIN, [gains[i]], t_eval, rtol=1e-8, atol=1e-8).x

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(gains))]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for a, b in zip(alone, together):
        np.testing.assert_array_equal(a, b)
