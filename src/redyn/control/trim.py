"""True operating points: the chamber pressures and valve inputs that hold the machine still
or in steady motion, so that every state derivative is zero.

``HydraulicSystem.equilibrium`` sets the rod pressures by hand and the cap pressures from
the static balance, with the valves closed: the leakage C_t (P1 − P2) then drains the cap
chamber at tens of kPa/s. A held load needs the valve slightly open (just outside its
deadband) to make up for the leakage — and with a pressure-compensated valve that also
fixes the rod pressure: the meter-out edge opens with the meter-in edge, so
√(P2 − P_T) = (g1/g2) √ΔP. ``trim`` solves, per cylinder i, for (P1_i, P2_i, u_i):

    d̈_i = 0,   Ṗ1_i = 0,   Ṗ2_i = 0          at the given d (m,) and ḋ (m,)

by Newton's method (SciPy's hybrid Powell) with the exact Jacobian of the symbolic model.
At ḋ ≠ 0 this is the instantaneous steady motion (constant velocity and pressures at this
length), the usual point to linearize a moving machine about.
"""

from __future__ import annotations

import threading
import weakref
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.optimize import root

from redyn.control.circuit import control_circuit, refuse_valve
from redyn.errors import InputError
from redyn.hydraulics.valve import PressureCompensatedValve
from redyn.plant.system import HydraulicSystem

_LOCAL = threading.local()
MPA = 1e6


@dataclass(frozen=True)
class OperatingPoint:
    """z (n_z,) state, u (m,) V valve inputs, zdot (n_z,) the derivative there (≈ 0), and
    the largest pressure rate (Pa/s) and acceleration (m/s²) left by the solver."""

    z: np.ndarray
    u: np.ndarray
    zdot: np.ndarray
    max_pressure_rate: float
    max_acceleration: float


def _residual(system: HydraulicSystem) -> ca.Function:
    """r(w, d, ḋ, p) and ∂r/∂w with w = [P1/MPa, P2/MPa, u] per cylinder and
    r = [d̈, Ṗ1/MPa, Ṗ2/MPa] per cylinder."""
    cache = _LOCAL.__dict__.setdefault("trim", weakref.WeakKeyDictionary())
    if system not in cache:
        s, m = system, system.n_act
        w, d, dd = ca.SX.sym("w", 3 * m), ca.SX.sym("d", m), ca.SX.sym("ddot", m)
        rows = []
        for i in range(m):
            rows += [d[i], dd[i], MPA * w[3 * i], MPA * w[3 * i + 1]]
        z = ca.vertcat(*rows)
        u = ca.vertcat(*[w[3 * i + 2] for i in range(m)])
        F = ca.substitute(ca.substitute(ca.substitute(s.zdot, s.z, z), s.u, u), s.t, 0)
        r = ca.vertcat(*[ca.vertcat(F[4 * i + 1], F[4 * i + 2] / MPA, F[4 * i + 3] / MPA)
                         for i in range(m)])
        cache[system] = ca.Function("trim", [w, d, dd, s.p], [r, ca.jacobian(r, w)])
    return cache[system]


def trim(system: HydraulicSystem, d, ddot=None, p=None, *, p_rod_guess: float = 2e6,
         tol: float = 1e-10) -> OperatingPoint:
    """The operating point at cylinder lengths d (m,) m moving at ḋ (m,) m/s (default
    at rest): chamber pressures and valve inputs with ż = 0 (see the module docstring).
    Actuator coordinates, no spool dynamics. Raises InputError when no point exists (the
    load cannot be held within the supply, or the motion needs more than the valve)."""
    if system.coordinates != "actuator" or system.options.spool is not None:
        raise InputError("trim works on the actuator-space system without spool dynamics")
    m = system.n_act
    d = np.broadcast_to(np.asarray(d, float), (m,)).copy()
    ddot = np.zeros(m) if ddot is None else np.broadcast_to(np.asarray(ddot, float), (m,)).copy()
    p = system.parameter_vector() if p is None else np.asarray(p, float)
    pars = dict(zip(system.parameter_names, p))
    circuit = trimmable(system, p)
    mech = system.model.mechanism
    _, _, G_d = system.model.actuator_space(d, ddot)
    w0 = np.concatenate([_guess(pars, name, act.hydraulics, circuit, G_d[i], ddot[i],
                                p_rod_guess, system.options.coulomb_smoothing)
                         for i, (name, act) in enumerate(mech.actuators.items())])
    f = _residual(system)

    def fun(w):
        r, J = f(w, d, ddot, p)
        return np.array(r).ravel(), np.array(J)

    sol = root(fun, w0, jac=True, method="hybr", options={"xtol": 1e-13})
    r, _ = fun(sol.x)
    if not (np.all(np.isfinite(r)) and np.max(np.abs(r)) < tol * 1e3):
        raise InputError(f"no operating point at d = {np.round(d, 6)} m, ḋ = {ddot} m/s: "
                         f"{sol.message.strip()} (largest residual {np.max(np.abs(r)):.3g}); "
                         "the load or the motion may exceed the valve or the supply")
    w = sol.x
    z = np.ravel(np.column_stack([d, ddot, w[0::3] * MPA, w[1::3] * MPA]))
    u = w[2::3].copy()
    zdot = np.array(system.rhs(0, z, u, p)).ravel()
    return OperatingPoint(z, u, zdot, float(np.max(np.abs(np.r_[zdot[2::4], zdot[3::4]]))),
                          float(np.max(np.abs(zdot[1::4]))))


def trimmable(system: HydraulicSystem, p):
    """The ControlCircuit of system on p if trim handles it: a constant supply, no spool
    dynamics, pressure-compensated valves; else InputError naming what it does not."""
    circuit = control_circuit(system, p, "trim")
    for name, drive in circuit.drives.items():
        if drive.spool_order:
            raise InputError(f"trim works without spool dynamics; the valve of '{name}' has "
                             f"a spool of order {drive.spool_order} "
                             f"([actuators.{name}.valve] spool)")
        refuse_valve("trim", name, drive.valve, (PressureCompensatedValve,))
    return circuit


def _guess(pars, name, h, circuit, g_d, v, p_rod, smoothing) -> np.ndarray:
    """[P1/MPa, P2/MPa, u] of the pressure-compensated valve's steady flows: the meter-in
    edge passes the piston's displacement flow at ΔP, the meter-out edge (same opening)
    sets the other pressure, the force balance the first (friction included)."""
    valve = circuit.drives[name].valve
    k = np.sqrt(2 / valve.density)
    dp, pt, x0 = valve.compensator_dp, circuit.p_tank, valve.gain_cap.deadband
    poly = valve.gain_cap.coefficients
    f = circuit.drives[name].with_friction(
        g_d, v, pars.get(f"{name}.coulomb_friction", 0.0), pars[f"{name}.viscous_friction"],
        1e-3 if circuit.drives[name].friction_kind != "stribeck" else smoothing)
    g1max, g2max = valve.gain_cap.gmax, valve.gain_rod.gmax
    leak = pars[f"{name}.leakage"] * 3e6
    if v >= 0:      # meter-in at the cap (leakage made up at rest), meter-out from the rod
        level = (h.area_cap * v + leak) / (g1max * k * np.sqrt(dp))
        sigma = _sigma(poly, level, name)
        g2 = g2max * max(_poly(poly, sigma), 1e-12)
        p2 = pt + ((h.area_rod * v + leak) / (g2 * k)) ** 2 if v > 0 else pt + (g1max / g2max) ** 2 * dp
        p1 = (f + h.area_rod * p2) / h.area_cap
        if v == 0 and p1 < p2:
            p2 = p_rod
            p1 = (f + h.area_rod * p2) / h.area_cap
    else:           # meter-in at the rod, meter-out from the cap
        level = h.area_rod * -v / (g2max * k * np.sqrt(dp))
        sigma = _sigma(poly, level, name)
        g1 = g1max * max(_poly(poly, sigma), 1e-12)
        p1 = pt + (h.area_cap * -v / (g1 * k)) ** 2
        p2 = (h.area_cap * p1 - f) / h.area_rod
    x_v = np.sign(v if v else 1.0) * (x0 + (1 - x0) * sigma)
    if v == 0 and p1 < p2:
        x_v = -x_v
    return np.array([p1 / MPA, p2 / MPA, x_v / valve.valve_gain])


def _poly(c, sigma: float) -> float:
    return float(sum(ck * sigma ** (k + 1) for k, ck in enumerate(c)))


def _sigma(c, level: float, name: str = "") -> float:
    """σ in [0, 1] with p(σ) = level, by bisection (p increases); beyond full opening
    raises InputError."""
    if level > 1:
        raise InputError(f"the steady motion of '{name}' needs {level:.3g} times the flow of "
                         "its fully open valve at the compensator pressure difference")
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if _poly(c, mid) < level else (lo, mid)
    return (lo + hi) / 2
