"""A short-horizon nonlinear MPC built on redyn's public CasADi model of eq. 33 (the
example of redyn.control.casadi_model), run for a few steps in the closed loop."""

from __future__ import annotations

import casadi as ca
import numpy as np

from redyn.control import simulate_closed_loop, state_space_function, trim
from redyn.control.casadi_model import nominal_parameter_vector
from redyn.plant.compile import Plant, state_scale
from redyn.plant.system import HydraulicSystem

H, STEP = 8, 0.01          # horizon (steps) and MPC period (s)
PRINT = 0


def build_mpc(model, target, u_guess):
    """Opti problem: backward-Euler multiple shooting of the scaled model (stiff: implicit),
    tracking d -> target with a small input penalty; returns solve(x0_scaled) -> u0 (V).
    The decision variables are the valve inputs with the deadband removed, v (V):
    u = v + u_db tanh(v / 0.05 V) — inside the deadband ∂ż/∂u = 0 and a gradient-based
    solver sees nothing (see linearize.py); u_guess is the starting v."""
    f = state_space_function(model, scaled=True)
    p = nominal_parameter_vector(model)
    u_db = np.array([0.15, 0.10]) / 0.1          # deadband / valve gain (V), the model file's

    def valve_input(v):
        return v + u_db * ca.tanh(v / 0.05)

    opti = ca.Opti()
    X, U = opti.variable(8, H + 1), opti.variable(2, H)
    x0 = opti.parameter(8)
    opti.subject_to(X[:, 0] == x0)
    cost = 0
    for k in range(H):
        opti.subject_to(X[:, k + 1] == X[:, k] + STEP * f(X[:, k + 1], valve_input(U[:, k]), p))
        e = X[[0, 4], k + 1] - target
        cost += ca.sumsqr(e / 1e-3) + 1e-3 * ca.sumsqr(U[:, k])       # mm², V²
    opti.subject_to(opti.bounded(-8.5, ca.vec(U), 8.5))
    opti.minimize(cost)
    opti.solver("ipopt", {"print_time": False}, {"print_level": PRINT, "max_iter": 100,
                                                 "hessian_approximation": "limited-memory",
                                                 "tol": 1e-6, "acceptable_tol": 1e-3,
                                                 "acceptable_iter": 3,
                                                 "sb": "yes"})
    guess = {"X": None, "U": None}

    def solve(x_scaled):
        opti.set_value(x0, x_scaled)
        opti.set_initial(X, np.tile(x_scaled[:, None], H + 1) if guess["X"] is None else guess["X"])
        opti.set_initial(U, np.tile(np.asarray(u_guess)[:, None], H) if guess["U"] is None
                         else guess["U"])
        try:
            sol = opti.solve()
        except RuntimeError:      # the smoothed model's kinks stall the last digits: use
            sol = opti.debug      # the last iterate, as a real-time MPC would
        assert sol.stats()["iter_count"] > 0
        guess["X"], guess["U"] = sol.value(X), sol.value(U)
        return np.array(ca.evalf(valve_input(ca.DM(sol.value(U[:, 0]))))).ravel()
    return solve


def test_state_space_function_is_the_simulators(forging):
    s = HydraulicSystem(forging)
    f = state_space_function(forging)
    z = trim(s, [1.30, 1.48]).z + np.r_[0, 0.01, 1e5, 0, 0, -0.01, 0, 2e5]
    u, p = [2.0, -3.0], s.parameter_vector()
    assert np.allclose(np.array(f(z, u, p)).ravel(), np.array(s.rhs(0, z, u, p)).ravel(),
                       rtol=1e-12, atol=1e-9)
    fs = state_space_function(forging, scaled=True)
    sc = state_scale(s)
    assert np.allclose(np.array(fs(z / sc, u, p)).ravel() * sc, np.array(f(z, u, p)).ravel())
    ff = f(ca.MX.sym("z", 8), ca.MX.sym("u", 2), p)       # symbolic calls work too
    assert ff.shape == (8, 1)


def test_mpc_moves_both_cylinders_towards_the_target(forging):
    s = HydraulicSystem(forging)
    plant = Plant(s)
    d0 = np.array([1.30213126, 1.48235376])
    target = d0 + [0.004, -0.004]
    solve = build_mpc(forging, target, [3.0, -3.0])
    sc = plant.scale

    def controller(t, y):
        z = np.ravel(np.column_stack([y.d, y.ddot, y.p_cap, y.p_rod]))
        return solve(z / sc)

    z0 = trim(s, d0).z
    r = simulate_closed_loop(forging, controller, STEP, duration=4 * STEP, z0=z0, plant=plant,
                             output_period=STEP)
    assert r.status == "ok" and len(r.t) == 5
    moved = r.d[-1] - d0
    assert moved[0] > 5e-4 and moved[1] < -5e-4          # towards the target, both
    assert np.all(np.abs(r.d[-1] - target) < np.abs(d0 - target))
