"""The initial state of a run, one rule for every command (simulate, closed loops, synth,
design, FMU, sweeps).

In order of precedence:

1. a full state z0 (n_z,) given by the caller;
2. the model file's ``initial_pressures`` (both chambers of every cylinder, with its
   ``initial_velocity`` and ``initial_supply_pressure``): ``HydraulicSystem.experiment_state``;
3. otherwise rest in static balance at q (the experiment's ``initial`` angles, or q given):
   the actuator forces f (m,) from Jᵀ f = G (f = G_d in actuator space), the force F of
   each cylinder holding them (F = f, a rack's f / r) — ``rest.py``, the equilibrium's
   balance too — and per cylinder the *holding* chamber's pressure from A1 P1 − A2 P2 = F
   with the other chamber at the back pressure — the file's ``initial_rod_pressure`` (or
   the caller's), else ``BACK_PRESSURE`` (2 MPa, the paper's rod pressure). A cylinder
   whose cap pressure would come out below the tank pressure plus ``MIN_PRESSURE`` (0.1
   MPa, the cavitation warning's margin; below the tank the valve could not hold it)
   pulls: its cap is set to the back pressure and the rod pressure taken from the balance
   instead. Both chambers must lie in (0, p_hi], p_hi the supply's highest pressure; every
   cylinder that cannot be held is named in one InputError, a cylinder outside its stroke
   in another (a swing motor has none; a rack's cylinder is checked at x = r ψ + x_0).
   Spools start centred, a supply with a state at its pressure with every valve closed
   (or the file's ``initial_supply_pressure``).

``describe`` says in words which rule gave a state (closed-loop results state it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from redyn.errors import InputError
from redyn.plant.rest import check_lengths, levers, static_forces_at
from redyn.plant.system import HydraulicSystem

#: Pa, the non-holding chamber's pressure at rest when the file states none.
BACK_PRESSURE = 2e6
#: Pa, a cap pressure below this (the cavitation warning's margin) makes the rod side hold.
MIN_PRESSURE = 1e5


@dataclass(frozen=True)
class InitialState:
    """z (n_z,) the state; rule: "given" | "file" | "balance"; how: the rule in words;
    pulling: cylinders whose rod side holds the load (rule "balance")."""

    z: np.ndarray
    rule: str
    how: str
    pulling: tuple[str, ...] = ()


def initial_state(system: HydraulicSystem, p=None, *, q=None, z0=None,
                  back_pressure: float | None = None) -> InitialState:
    """The initial state of ``system`` on the parameter vector p (n_p,; default nominal)
    by the rule of the module docstring; q (n,) rad overrides the experiment's angles,
    back_pressure (Pa) its ``initial_rod_pressure`` (and, given, the static balance rule
    replaces the file's ``initial_pressures``)."""
    p = system.parameter_vector() if p is None else np.asarray(p, float)
    if z0 is not None:
        z0 = np.asarray(z0, float)
        if z0.shape != (system.n_z,) or not np.all(np.isfinite(z0)):
            raise InputError(f"z0 must be {system.n_z} finite numbers "
                             f"({', '.join(system.state_names())})")
        return InitialState(z0.copy(), "given", "the given state z0")
    exp = system.model.mechanism.experiment
    if back_pressure is None and exp is not None and exp.initial_pressures is not None:
        return InitialState(system.experiment_state(p, q), "file",
                            "the model file's initial_pressures")
    if q is None:
        if exp is None:
            raise InputError(f"model '{system.model.name}' has no [experiment]: give the "
                             "initial angles q (or the full state z0)")
        q = exp.initial_q
    if back_pressure is None:
        back_pressure = (exp.initial_rod_pressure if exp is not None
                         and exp.initial_rod_pressure is not None else BACK_PRESSURE)
    z, pulling = rest_state(system, q, back_pressure, p)
    if exp is not None and exp.initial_supply_pressure is not None and system.n_z > 0 \
            and system.state_names()[-1] == "p_supply":
        z[-1] = exp.initial_supply_pressure
    how = (f"rest in static balance, the non-holding chambers at "
           f"{np.round(np.asarray(back_pressure, float) / 1e6, 4).tolist()} MPa"
           + (f" (rod side holding: {', '.join(pulling)})" if pulling else ""))
    return InitialState(z, "balance", how, pulling)


def rest_pressures(system: HydraulicSystem, q, back_pressure: float, p=None):
    """(p_cap (m,), p_rod (m,) Pa, pulling: names) holding the machine at rest at q (n,)
    rad by the rule of the module docstring; InputError naming every cylinder that
    cannot be held within (0, p_hi]."""
    model = system.model
    q = np.asarray(q, float)
    if q.shape != (model.n,) or not np.all(np.isfinite(q)):
        raise InputError(f"initial_q must be {model.n} finite angles in rad "
                         f"({', '.join(model.coordinate_names)}), got {q}")
    f = static_forces(model, q, system=system, p=p)
    hi = system._supply(p).highest_pressure()
    back = np.broadcast_to(np.asarray(back_pressure, float), (model.n_act,))
    wrong = [f"the rod pressure of '{a}', {b / 1e6:.4g} MPa" for a, b in
             zip(model.actuator_names, back) if not (np.isfinite(b) and 0 < b <= hi)]
    if wrong:
        raise InputError(f"inconsistent initial state: {'; '.join(wrong)}, must lie in "
                         f"(0, P_s = {hi / 1e6:.4g} MPa] (experiment.initial_rod_pressure)")
    p_cap, p_rod, pulling, bad = balance_pressures(model, f, back, hi,
                                                   system._supply(p).p_tank, system.values(p),
                                                   model.kinematics(q)[0])
    if bad:
        raise InputError(f"inconsistent initial state: the machine cannot be held at rest at q = "
                         f"{np.round(np.degrees(q), 4)} deg within (0, {hi / 1e6:.4g} MPa]: "
                         + "; ".join(bad) + " — give another initial configuration, a "
                         "higher supply pressure or the state z0")
    return p_cap, p_rod, pulling


def balance_pressures(model, f, back_pressure: float, hi: float, p_tank: float, values,
                      d):
    """(p_cap (m,), p_rod (m,) Pa, pulling (names), bad (one text per drive that cannot be
    held)) with a1 P1 − a2 P2 = f, the actuator forces f (m,) (N, a swing drive's N m)
    through the drive's levers (a1, a2) at its coordinates d (m,) (``rest.levers``: a
    cylinder's areas, a rack's r (A1, A2), ...; ``values`` the parameters, None the
    file's), the non-holding side at back_pressure (Pa), both within (0, hi]; a cap below
    p_tank + MIN_PRESSURE (Pa) makes the rod side hold."""
    m = model.n_act
    back = np.broadcast_to(np.asarray(back_pressure, float), (m,))
    f = np.asarray(f, float)
    p_cap, p_rod, pulling, bad = np.empty(m), np.empty(m), [], []
    for i, (name, act) in enumerate(model.mechanism.actuators.items()):
        a1, a2 = levers(name, act, float(d[i]), values)
        p_rod[i] = back[i]
        p_cap[i] = (f[i] + a2 * back[i]) / a1
        if p_cap[i] < p_tank + MIN_PRESSURE:    # the rod side holds: cap at the back pressure
            pulling.append(name)
            p_cap[i] = back[i]
            p_rod[i] = (a1 * back[i] - f[i]) / a2
        if not (0 < p_cap[i] <= hi and 0 < p_rod[i] <= hi):
            unit = "kN" if name in model.mechanism.cylinders else "kN m"
            bad.append(f"'{name}' needs {f[i] / 1e3:.4g} {unit}: cap {p_cap[i] / 1e6:.4g} MPa, "
                       f"rod {p_rod[i] / 1e6:.4g} MPa")
    return p_cap, p_rod, tuple(pulling), bad


def rest_state(system: HydraulicSystem, q, back_pressure: float, p=None):
    """(z (n_z,), pulling) at rest at q with ``rest_pressures``' chamber pressures, its
    cylinders inside their strokes (``rest.check_lengths``)."""
    p_cap, p_rod, pulling = rest_pressures(system, q, back_pressure, p)
    q = np.asarray(q, float)
    qdot = np.zeros(system.model.n)
    d, dd = system.model.to_actuator(q, qdot)
    check_lengths(system.model.mechanism, d, system.values(p))
    mechanics = (d, dd) if system.coordinates == "actuator" else (q, qdot)
    return system._pack(mechanics, p_cap, p_rod, p=p), pulling


def static_forces(model, q, strict: bool = True, system: HydraulicSystem | None = None,
                  p=None) -> np.ndarray:
    """f (m,) N (a swing drive's N m) with Jᵀ f = G at q (n,) rad (least squares,
    ``rest.static_forces_at``), G on the masses of the parameter vector p of ``system``
    where given (else the file's); strict: InputError when the cylinders cannot hold the
    unactuated coordinates there."""
    q = np.asarray(q, float)
    if system is not None:
        return system.static_forces(q, p, strict)[1]
    d, J, _ = model.kinematics(q)
    _, _, G = model.joint_space(q, np.zeros(model.n))
    return static_forces_at(model.mechanism, q, d, J, G, strict)
