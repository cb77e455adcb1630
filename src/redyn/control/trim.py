"""True operating points: the states and valve inputs that hold the machine still or in
steady motion, so that every state derivative is zero — for every circuit the model file
can describe (any valve kind, spool dynamics of any order, supplies whose pressure is a
state, counterbalance valves) and in both coordinate forms.

A held load needs the valve slightly open (just outside its deadband) to make up for the
leakage C_t (P1 − P2), and that opening fixes the other chamber's pressure through the
meter-out edge. ``trim`` solves ż = 0 for every state but the given positions and
velocities, and for the inputs u (m,):

* actuator coordinates, at lengths d (m,) m moving at ḋ (m,) m/s: the unknowns are the
  chamber pressures, the spool states, the supply pressure and u; the equations d̈ = 0,
  Ṗ = 0, the spool and supply rates (ḋ ≠ 0: the instantaneous steady motion);
* joint coordinates (underactuated machines, a hanging load), at rest: also the
  coordinates q (n,), with d(q) = d as m more equations — the pendulum finds its own
  hanging angle.

The solve is a continuation from the static balance, not one Newton step from a guess:
the start w₀ is the rest state of ``plant.initial_state`` (forces from G_d, the holding
chamber from the balance, the other at the back pressure), the spools at the command,
the supply above the highest holding pressure, and per cylinder the input that balances
its cap chamber's flow (a bisection on Ṗ1 over the valve's range, which finds the side of
the deadband by itself). Then the Newton homotopy H(w, λ) = F(w) − (1 − λ) F(w₀) is
followed from λ = 0 to 1 (SciPy's hybrid Powell at each step, exact CasADi Jacobian,
steps halved on failure); at ḋ ≠ 0, if the direct path fails, a continuation in ḋ from
the point at rest.
"""

from __future__ import annotations

import threading
import weakref
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.optimize import brentq, root

from redyn.control.circuit import valve_numbers
from redyn.errors import InputError
from redyn.plant.compile import state_scale
from redyn.plant.initial_state import BACK_PRESSURE, balance_pressures, static_forces
from redyn.plant.rest import levers
from redyn.plant.system import HydraulicSystem

_LOCAL = threading.local()


def _notes() -> list:
    """What the start found in the way (this thread's call of trim)."""
    return _LOCAL.__dict__.setdefault("notes", [])
#: the largest scaled residual (m/s² / 0.1, MPa/s, ...) accepted at an operating point
TOL = 1e-7


@dataclass(frozen=True)
class OperatingPoint:
    """z (n_z,) state, u (m,) V valve inputs, zdot (n_z,) the derivative there (≈ 0), the
    largest pressure rate (Pa/s) and acceleration (m/s² or rad/s²) left by the solver,
    and how it was found (the path of the solve)."""

    z: np.ndarray
    u: np.ndarray
    zdot: np.ndarray
    max_pressure_rate: float
    max_acceleration: float
    how: str = ""


class _Residual:
    """r(w, c, p) (scaled ż rows, and d(q) − d in joint space) and ∂r/∂w for one system;
    w = the free states (scaled) then u; c = the given values (d, ḋ or d)."""

    def __init__(self, system: HydraulicSystem):
        s, m, n = system, system.n_act, system.model.n
        names = s.state_names()
        scale = state_scale(s)
        if s.coordinates == "actuator":
            given = [k for k in range(4 * m) if k % 4 in (0, 1)]      # d, ḋ
            rows = [k for k in range(s.n_z) if not (k < 4 * m and k % 4 == 0)]
        else:
            given = list(range(n, 2 * n))                               # q̇ (= 0)
            rows = list(range(n, s.n_z))
        free = [k for k in range(s.n_z) if k not in given]
        w = ca.SX.sym("w", len(free) + m)
        c = ca.SX.sym("c", m if s.coordinates == "joint" else 2 * m)
        parts, iw, ic = [], 0, 0
        for k in range(s.n_z):
            if k in free:
                parts.append(w[iw] * scale[k])
                iw += 1
            elif s.coordinates == "actuator":
                parts.append(c[ic])
                ic += 1
            else:
                parts.append(ca.SX(0))
        z = ca.vertcat(*parts)
        u = w[len(free):]
        sub = lambda x: ca.substitute(ca.substitute(ca.substitute(x, s.z, z), s.u, u), s.t, 0)
        r = ca.vertcat(*[sub(s.zdot[k]) / scale[k] for k in rows])
        self.row_names = [f"{names[k]} rate" for k in rows]
        if s.coordinates == "joint":
            r = ca.vertcat(r, sub(s.outputs["d"]) - c)
            self.row_names += [f"d_{a} - given" for a in s.actuator_names]
        self.f = ca.Function("trim", [w, c, s.p], [r, ca.jacobian(r, w)])
        self.free, self.scale, self.names, self.m = free, scale, names, m
        self._pressures = np.array([i for i, k in enumerate(free)
                                    if names[k].startswith(("p_cap", "p_rod", "p_supply"))])

    def valid(self, w) -> bool:
        """Every pressure of w above zero (the orifice laws continue below it)."""
        return bool(np.all(np.asarray(w)[self._pressures] > 0))

    def pack(self, w) -> np.ndarray:
        """The free states (unscaled) of w."""
        return np.asarray(w[:len(self.free)]) * self.scale[self.free]


def _residual(system: HydraulicSystem) -> _Residual:
    cache = _LOCAL.__dict__.setdefault("trim", weakref.WeakKeyDictionary())
    if system not in cache:
        cache[system] = _Residual(system)
    return cache[system]


def trim(system: HydraulicSystem, d, ddot=None, p=None, *, q_guess=None,
         back_pressure: float | None = None, tol: float = TOL) -> OperatingPoint:
    """The operating point at cylinder lengths d (m,) m moving at ḋ (m,) m/s (default at
    rest; joint coordinates: at rest only), parameters p (n_p,; default nominal): every
    state and the valve inputs u (m,) V with ż = 0 (see the module docstring). q_guess
    (n,) rad: where the joint-space solve starts (default the experiment's angles);
    back_pressure (Pa): the non-holding chamber's pressure of the start (default the
    file's initial_rod_pressure or 2 MPa). Raises InputError listing what stands in the
    way when no point exists (a load the supply cannot hold, a motion beyond the valve)."""
    m, model = system.n_act, system.model
    d = _vector(d, m, "d", "m")
    ddot = np.zeros(m) if ddot is None else _vector(ddot, m, "ddot", "m/s")
    p = system.parameter_vector() if p is None else np.asarray(p, float)
    if system.coordinates == "joint" and np.any(ddot != 0):
        raise InputError("trim of a machine in joint coordinates (underactuated: its free "
                         "coordinates swing) finds rest only: give ddot = 0 (or None)")
    exp = model.mechanism.experiment
    if back_pressure is None:
        back_pressure = (exp.initial_rod_pressure if exp is not None
                         and exp.initial_rod_pressure is not None else BACK_PRESSURE)
    res = _residual(system)
    c = np.ravel(np.column_stack([d, ddot])) if system.coordinates == "actuator" else d

    def fun(w):
        r, J = res.f(w, c, p)
        return np.array(r).ravel(), np.array(J)

    del _notes()[:]
    w0 = _start(system, res, d, ddot, p, back_pressure, q_guess)
    notes = sorted(set(_notes()))
    w, how = _continuation(fun, w0, tol, res.valid)
    if w is None and np.any(ddot != 0):      # from the point at rest, along ḋ
        try:
            rest = trim(system, d, None, p, q_guess=q_guess, back_pressure=back_pressure,
                        tol=tol)
        except InputError as exc:
            notes.append(f"no point at rest either ({exc})")
        else:
            w_rest = np.r_[rest.z[res.free] / res.scale[res.free], rest.u]
            w, how = _along_velocity(res, d, ddot, p, w_rest, tol)
    if w is None:
        r, _ = fun(w0)
        raise InputError(_refusal(system, d, ddot, res, np.array(r), notes))
    z = _state(system, res, w, d, ddot)
    u = np.asarray(w[len(res.free):], float).copy()
    _check(system, z, u, p, d, ddot)
    zdot = np.array(system.rhs(0, z, u, p)).ravel()
    names = res.names
    pr = [k for k, nm in enumerate(names) if nm.startswith(("p_cap", "p_rod", "p_supply"))]
    acc = [k for k, nm in enumerate(names) if nm.startswith("ddot") or nm.endswith("_dot")]
    return OperatingPoint(z, u, zdot, float(np.max(np.abs(zdot[pr]))),
                          float(np.max(np.abs(zdot[acc]))), how)


def _vector(x, m: int, what: str, unit: str) -> np.ndarray:
    try:
        v = np.broadcast_to(np.asarray(x, float), (m,)).copy()
    except (TypeError, ValueError):
        raise InputError(f"trim: {what} must be {m} numbers ({unit}), got {x!r}") from None
    if not np.all(np.isfinite(v)):
        raise InputError(f"trim: {what} must be finite ({unit}), got {v}")
    return v


def _start(system, res, d, ddot, p, back, q_guess) -> np.ndarray:
    """w₀: the static balance (see the module docstring)."""
    model, m = system.model, system.n_act
    hi = system._supply(p).highest_pressure()
    if system.coordinates == "actuator":
        model.from_actuator(d, ddot)          # reachable (else SingularConfigurationError)
        _, Cd_dd, G_d = model.actuator_space(d, ddot)
        f = np.asarray(G_d, float) + np.asarray(Cd_dd, float)
        mech = (d, ddot)
    else:
        exp = model.mechanism.experiment
        q = np.asarray(q_guess if q_guess is not None else
                       (exp.initial_q if exp is not None else model.mechanism.q_reference), float)
        f = static_forces(model, q, strict=False, system=system, p=p)   # (hanging angles: trim)
        mech = (q, np.zeros(model.n))
    values = system.values(p)
    p_cap, p_rod, _, bad = balance_pressures(model, f, back, hi, system._supply(p).p_tank,
                                             values, d)
    if bad:
        raise InputError(f"trim: no operating point at d = {np.round(d, 6)} m: the load "
                         f"cannot be held within (0, {hi / 1e6:.4g} MPa]: " + "; ".join(bad)
                         + " — choose other lengths or a higher supply pressure")
    z = system._pack(mech, p_cap, p_rod, p=p)
    names = res.names
    if names[-1] == "p_supply":     # above every holding pressure, as a loaded pump runs
        z[-1] = min(hi, max(z[-1], np.max(np.r_[p_cap, p_rod]) + 1e6))
    nums = valve_numbers(system, p)
    k_v = np.array([nums[f"{a}.valve_gain"] for a in system.actuator_names])
    u = np.zeros(m)
    p_t = system._supply(p).p_tank
    for i, (a, act) in enumerate(model.mechanism.actuators.items()):
        _hold(system, z, u, p, i, a, k_v, names, f[i], levers(a, act, float(d[i]), values),
              p_t, hi)
    _spools(z, u, k_v, names, system.actuator_names)
    return np.r_[z[res.free] / res.scale[res.free], u]


def _hold(system, z, u, p, i, name, k_v, names, f, lever, p_t, hi) -> None:
    """Cylinder i's pressures and input in z, u (in place) with Ṗ1 = Ṗ2 = 0 along its
    force balance A1 P1 − A2 P2 = f: the pressure level by a bracketed root of Ṗ2, the
    input at each level by a bisection on Ṗ1 (``_balance_input``). Kept as they are when
    no level in (P_T, P_hi] balances both."""
    k1, k2 = names.index(f"p_cap_{name}"), names.index(f"p_rod_{name}")
    a1, a2 = lever                   # rest.levers: f = a1 P1 − a2 P2 at d

    def at(p2):
        z[k2], z[k1] = p2, (f + a2 * p2) / a1
        u[i] = _balance_input(system, z, u, p, i, name, k_v, names)
        return _rate(system, z, u, p, k_v, names, k2)

    lo = max(p_t, (a1 * p_t - f) / a2) * (1 + 1e-9) + 1.0
    top = min(hi, (a1 * hi - f) / a2)
    p2_rule = z[k2]
    if top > lo:
        grid = np.linspace(lo, top, 9)
        r = [at(x) for x in grid]
        for j in range(len(grid) - 1):
            if np.isfinite(r[j]) and np.isfinite(r[j + 1]) and r[j] * r[j + 1] <= 0:
                try:
                    brentq(at, grid[j], grid[j + 1], xtol=1.0, rtol=1e-10, maxiter=60)
                except (ValueError, RuntimeError):
                    break
                return
    at(p2_rule)


def _rate(system, z, u, p, k_v, names, k) -> float:
    zz = z.copy()
    _spools(zz, u, k_v, names, system.actuator_names)
    return float(np.array(system.rhs(0, zz, u, p))[k, 0])


def _spools(z, u, k_v, names, actuators) -> None:
    """Spool states at their steady state for u: x_v = k_v u, v_v = 0 (in place)."""
    for i, a in enumerate(actuators):
        if f"x_v_{a}" in names:
            z[names.index(f"x_v_{a}")] = k_v[i] * u[i]
        if f"v_v_{a}" in names:
            z[names.index(f"v_v_{a}")] = 0.0


def _balance_input(system, z, u, p, i, name, k_v, names) -> float:
    """The input of cylinder i (V) with Ṗ1 = 0 at the state z (bisection over ±1/k_v)."""
    k1 = names.index(f"p_cap_{name}")
    u_max = 1 / k_v[i]

    def rate(x):
        uu = u.copy()
        uu[i] = x
        return _rate(system, z, uu, p, k_v, names, k1)

    r_lo, r_hi = rate(-u_max), rate(u_max)
    if not (np.isfinite(r_lo) and np.isfinite(r_hi)) or r_lo > 0 or r_hi < 0:
        _notes().append(f"'{name}' needs more flow than its fully open valve gives "
                      f"(±{u_max:.4g} V) at this motion and these pressures")
        return u_max if r_hi < 0 else -u_max
    try:
        return float(brentq(rate, -u_max, u_max, xtol=1e-12 * u_max, maxiter=100))
    except (ValueError, RuntimeError):
        return 0.0


def _continuation(fun, w0, tol, valid):
    """(w, path) solving fun(w)[0] = 0 from w0: Newton first, then the Newton homotopy
    F(w) − (1 − λ) F(w0) = 0 from λ = 0 to 1; (None, None) when it fails."""
    r0, _ = fun(w0)
    if not np.all(np.isfinite(r0)):
        return None, None
    w = _newton(fun, w0, np.zeros_like(r0), tol, valid)
    if w is not None:
        return w, "Newton from the static balance"
    w, steps = _adaptive_steps(
        lambda target, w: _newton(fun, w, (1 - target) * r0, tol if target == 1 else
                                  max(tol, 1e-6 * np.max(np.abs(r0))), valid),
        w0, 0.05, 1e-5)
    if w is None:
        return None, None
    return w, f"continuation from the static balance ({steps} steps)"


def _adaptive_steps(solve, w, step: float, min_step: float):
    """(w at 1, steps) by adaptive steps of a parameter from 0 to 1, ``solve(target, w)``
    the solution at ``target`` from w or None (then the step is quartered, down to
    ``min_step``; after a success it doubles, at most to 0.5); (None, steps) when it
    stalls or takes more than 200 steps."""
    s, steps = 0.0, 0
    while s < 1 and steps < 200:
        steps += 1
        target = min(1.0, s + step)
        nxt = solve(target, w)
        if nxt is None:
            step /= 4
            if step < min_step:
                return None, steps
            continue
        w, s, step = nxt, target, min(2 * step, 0.5)
    return (w if s >= 1 else None), steps


def _newton(fun, w, offset, tol, valid):
    """hybr on fun(w)[0] − offset from w; the root if ``valid`` (pressures above zero),
    else None."""
    def f(x):
        r, J = fun(x)
        return r - offset, J
    try:
        sol = root(f, w, jac=True, method="hybr", options={"xtol": 1e-13})
    except (ValueError, RuntimeError, np.linalg.LinAlgError):
        return None
    r, _ = f(sol.x)
    ok = np.all(np.isfinite(r)) and np.max(np.abs(r)) < tol and valid(sol.x)
    return sol.x if ok else None


def _along_velocity(res, d, ddot, p, w, tol):
    """Continuation in ḋ from the point at rest (w) to ḋ; (w, path) or (None, None)."""
    def solve(target, w):
        c = np.ravel(np.column_stack([d, target * ddot]))

        def fun(x):
            r, J = res.f(x, c, p)
            return np.array(r).ravel(), np.array(J)

        return _newton(fun, w, 0.0, tol, res.valid)

    w, steps = _adaptive_steps(solve, w, 0.1, 1e-6)
    return (w, f"continuation in ḋ from rest ({steps} steps)") if w is not None else (None, None)


def _state(system, res, w, d, ddot) -> np.ndarray:
    z = np.zeros(system.n_z)
    z[res.free] = res.pack(w)
    if system.coordinates == "actuator":
        m = system.n_act
        z[0:4 * m:4], z[1:4 * m:4] = d, ddot
    return z


def _check(system, z, u, p, d, ddot) -> None:
    """Refuse, all at once, a root outside the valve's range or the supply."""
    hi = system._supply(p).highest_pressure()
    nums = valve_numbers(system, p)
    names, bad = system.state_names(), []
    for i, a in enumerate(system.actuator_names):
        u_max = 1 / nums[f"{a}.valve_gain"]
        if abs(u[i]) > u_max * (1 + 1e-9):
            bad.append(f"'{a}' needs u = {u[i]:.4g} V beyond its valve's ±{u_max:.4g} V")
        for side in ("cap", "rod"):
            x = z[names.index(f"p_{side}_{a}")]
            if not 0 < x <= hi * (1 + 1e-6):
                bad.append(f"'{a}' {side} pressure {x / 1e6:.4g} MPa outside "
                           f"(0, {hi / 1e6:.4g} MPa]")
    if bad:
        raise InputError(f"trim: no operating point at d = {np.round(d, 6)} m, ḋ = {ddot} "
                         "m/s within the valves and the supply: " + "; ".join(bad)
                         + " — ask for a slower motion or other lengths")


def _refusal(system, d, ddot, res, r, notes) -> str:
    worst = np.argsort(-np.abs(r))[:3]
    rows = ", ".join(f"{res.row_names[k]} {r[k]:.3g}" for k in worst if abs(r[k]) > TOL)
    return (f"trim: no operating point at d = {np.round(d, 6)} m, ḋ = {ddot} m/s: "
            + "".join(f"{n}; " for n in notes) + "neither "
            f"Newton's method nor the continuation from the static balance converged "
            f"(largest residuals at the start: {rows or 'none'}); the load or the motion may "
            "exceed the valve or the supply — ask for a slower motion or other lengths")
