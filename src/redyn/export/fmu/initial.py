"""The FMU's initial state and the rules between its parameters, as CasADi functions of
the tunable parameters p, for every circuit a model file can describe.

The initial state follows ``HydraulicSystem.experiment_state`` (what ``redyn.simulate``
starts from), in one of two modes fixed by the model file's ``[experiment]``:

* "balance" (``initial_rod_pressure``, and a file without ``[experiment]``): at rest at q,
  the rule of ``plant.initial_state``: the non-holding chamber at the back pressure p_rod,
  the holding one from the static balance A1 P1 − A2 P2 = f, Jᵀ f = G (f by least squares
  for an underactuated machine, whose residual must vanish); a cylinder whose cap would
  fall below P_T + MIN_PRESSURE pulls, and its rod side holds;
* "given" (``initial_pressures``): both chamber pressures and the joint velocities q̇ given.

Spool states start closed and at rest; a supply whose pressure is a state starts at
``p_supply`` if set, else at its pressure with every valve closed (``rest_pressure``).
With n coordinates, m cylinders, n_p parameters:

    initial(q (n,) rad, qdot (n,) rad/s, p_cap (m,) Pa, p_rod (m,) Pa, p_supply Pa, p (n_p,))
        -> z (n_z,), d (m,) m, p_cap (m,) Pa (used), residual, scale (N m),
           highest Pa (the supply's highest pressure), rest Pa (its pressure at rest),
           strokes (3 k,) m: the k cylinders' lengths x, then their strokes' lo, hi
           (``plant.rest.strokes``: a rack's cylinder at x = r ψ + x_0, a two-cylinder
           slew's two at d_k(ψ); k >= 1: 0 in (-inf, inf) on a machine with none)
    margins(p) -> (k,): the rules between parameters (``hydraulics.rules.check_values``;
        a slewing link's inertia tensor positive definite, ``inertial_spatial.check_tensors``,
        by Sylvester's criterion), each satisfied when its margin is > 0 (``strict``) or >= 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from redyn.hydraulics.pump_relief import RELIEF_BAND
from redyn.mechanics.inertial_spatial import link_tensors
from redyn.plant.initial_state import MIN_PRESSURE
from redyn.plant.rest import levers, stroke_label, strokes
from redyn.plant.system import HydraulicSystem

MODES = ("balance", "given")
#: The triangle inequality's tolerance, relative to tr(T) (check_tensors': 1e-9 of the
#: largest moment), so that a body on its edge (a thin plate: I_z = I_x + I_y) starts.
TRIANGLE_TOL = 1e-9


@dataclass(frozen=True)
class Margin:
    """One rule between parameters: ``expr`` (CasADi of p, Pa or N) > 0 (``strict``) or
    >= 0, and the sentence that states it."""

    expr: ca.SX
    strict: bool
    text: str


def initial_mode(system: HydraulicSystem) -> str:
    """"given" if the model file gives both chamber pressures, else "balance"."""
    exp = system.model.mechanism.experiment
    return "given" if exp is not None and exp.initial_pressures is not None else "balance"


def _par(system: HydraulicSystem) -> dict[str, ca.SX]:
    return {k: system.p[i] for i, k in enumerate(system.parameter_names)}


def supply_pressures(system: HydraulicSystem) -> tuple[ca.SX, ca.SX]:
    """(highest, rest): the supply's highest pressure (P_s, the relief's full-flow
    pressure, the cut-off) and its pressure with every valve closed [Pa], of p
    (``Supply.highest_pressure``, ``rest_pressure``)."""
    par, source = _par(system), system.model.mechanism.supply.source
    if source is None or source.kind == "constant":
        ps = par.get("supply_pressure", par.get("supply.pressure"))
        return ps, ps
    if source.kind == "pump_relief":
        ov, w = par["supply.relief_override"], RELIEF_BAND
        full = par["supply.relief_setting"] + ca.if_else(ov >= w / 2, ov + w / 2,
                                                         ca.sqrt(2 * w * ca.fmax(ov, 0)))
        return full, full
    return par["supply.max_pressure"], par["tank_pressure"] + par["supply.margin"]


def margins(system: HydraulicSystem) -> list[Margin]:
    """The rules of ``hydraulics.rules.check_values`` for this circuit, as margins of p."""
    par, mech = _par(system), system.model.mechanism
    pt, out = par["tank_pressure"], []
    if "supply_pressure" in par and "compensator_dp" in par:
        out.append(Margin(par["supply_pressure"] - pt - par["compensator_dp"], True,
                          "supply_pressure must exceed tank_pressure + compensator_dp"))
    for k in ("supply_pressure", "supply.pressure", "supply.relief_setting"):
        if k in par:
            out.append(Margin(par[k] - pt, True, f"{k} must exceed tank_pressure"))
    if "supply.max_pressure" in par:
        out.append(Margin(par["supply.max_pressure"] - pt - par["supply.margin"], True,
                          "supply.max_pressure must exceed tank_pressure + supply.margin"))
    highest = supply_pressures(system)[0]
    for k in ["compensator_dp"] + [f"{a}.valve.compensator_dp" for a in mech.actuators]:
        if k in par:
            out.append(Margin(highest - pt - par[k], True,
                              f"{k} must be below the supply's highest pressure minus "
                              "tank_pressure"))
    for a in mech.actuators:
        if f"{a}.static_friction" in par:
            out.append(Margin(par[f"{a}.static_friction"] - par[f"{a}.coulomb_friction"],
                              False, f"{a}.static_friction must be at least "
                              f"{a}.coulomb_friction"))
    return out + tensor_margins(system)


def tensor_margins(system: HydraulicSystem) -> list[Margin]:
    """A slewing machine's links' inertia tensors T about their com as
    ``inertial_spatial.check_tensors`` requires: positive definite by Sylvester's
    criterion, the leading minors T_xx (kg m^2), T_xx T_yy - T_xy^2 (kg^2 m^4) and det T
    (kg^3 m^6) > 0; and obeying the triangle inequality of the principal moments (each at
    most the sum of the other two: S = tr(T)/2 1 - T positive semidefinite, its seven
    principal minors >= 0, S widened by TRIANGLE_TOL tr(T) as check_tensors' tolerance).
    None on a planar machine (a link's one inertia > 0 is its own parameter's rule)."""
    mech = system.model.mechanism
    if mech.slew is None:
        return []
    out = []
    for prefix, T in link_tensors(mech, _par(system)):
        names = f"{prefix}.inertia, {prefix}.inertia_xx, ... {prefix}.inertia_yz"
        minors = (T[0, 0], T[0, 0] * T[1, 1] - T[0, 1] * T[1, 0], ca.det(T))
        for k, (minor, unit) in enumerate(zip(minors, ("kg m^2", "kg^2 m^4", "kg^3 m^6")), 1):
            out.append(Margin(ca.SX(minor), True,
                              f"the inertia tensor of '{prefix}' ({names}) must be positive "
                              f"definite, as no rigid body's is otherwise: its leading minor "
                              f"{k} of 3 must be > 0 [{unit}]"))
        trace = T[0, 0] + T[1, 1] + T[2, 2]
        S = (0.5 + TRIANGLE_TOL) * trace * ca.SX.eye(3) - T
        for rows in ((0,), (1,), (2,), (0, 1), (0, 2), (1, 2), (0, 1, 2)):
            block = S[list(rows), list(rows)]
            minor = block if len(rows) == 1 else ca.det(block)
            out.append(Margin(ca.SX(minor), False,
                              f"the inertia tensor of '{prefix}' ({names}) must obey the "
                              "triangle inequality (each principal moment at most the sum "
                              "of the other two), as no rigid body's fails it: the principal "
                              f"minor {''.join('xyz'[r] for r in rows)} of tr(T)/2 - T must "
                              "be >= 0"))
    return out


def margins_function(system: HydraulicSystem, name: str) -> ca.Function:
    """margins(p) -> (k,) of ``margins`` (k >= 1: an always-satisfied rule if none)."""
    rules = margins(system) or [Margin(ca.SX(1), True, "")]
    return ca.Function(name, [system.p], [ca.densify(ca.vertcat(*[r.expr for r in rules]))],
                       ["p"], ["margins"])


def initial_function(system: HydraulicSystem, name: str) -> ca.Function:
    """initial(q, qdot, p_cap, p_rod, p_supply, p) of the module docstring."""
    model = system.model
    # (the system's own mechanics where it has one: G on the masses among p)
    sym, n, m = getattr(system, "symbolic", model.symbolic), model.n, model.n_act
    q, qdot = ca.SX.sym("q", n), ca.SX.sym("qdot", n)
    p_cap_in, p_rod, p_supply = ca.SX.sym("p_cap", m), ca.SX.sym("p_rod", m), ca.SX.sym("ps")
    d, J, G = (ca.substitute(e, sym.q, q) for e in (sym.d, sym.J, sym.G))
    if initial_mode(system) == "balance":
        # Jᵀ f = G: exactly for a square J, else by least squares (J Jᵀ) f = J G.
        f = ca.solve(J.T, G) if m == n else ca.solve(ca.mtimes(J, J.T), ca.mtimes(J, G))
        residual = ca.norm_2(ca.mtimes(J.T, f) - G)
        par = _par(system)
        areas = [levers(name, a, d[i], par)           # f = a1 P1 − a2 P2 at d (SX)
                 for i, (name, a) in enumerate(model.mechanism.actuators.items())]
        # the holding chamber from the balance, the other at p_rod (the back pressure); a
        # cap below P_T + MIN_PRESSURE pulls: the rod side holds (plant/initial_state.py)
        # (the drive's levers, plant/rest.py: a rack's r (A1, A2), ...)
        low = par["tank_pressure"] + MIN_PRESSURE
        F = [f[i] for i in range(m)]
        caps, rods = [], []
        for i, (a1, a2) in enumerate(areas):
            cap = (F[i] + a2 * p_rod[i]) / a1
            pull = cap < low
            caps.append(ca.if_else(pull, p_rod[i], cap))
            rods.append(ca.if_else(pull, (a1 * p_rod[i] - F[i]) / a2, p_rod[i]))
        p_cap, p_rod_used = ca.vertcat(*caps), ca.vertcat(*rods)
        qdot_used = ca.DM.zeros(n)
    else:
        p_cap, p_rod_used, residual, qdot_used = p_cap_in, p_rod, ca.SX(0), qdot
    scale = ca.fmax(1, ca.norm_2(G))
    if system.coordinates == "actuator":
        ddot = ca.mtimes(J, qdot_used)
        z = ca.vertcat(*[ca.vertcat(d[i], ddot[i], p_cap[i], p_rod_used[i]) for i in range(m)])
    else:
        z = ca.vertcat(q, qdot_used, *[ca.vertcat(p_cap[i], p_rod_used[i]) for i in range(m)])
    n_tail = system.n_z - z.shape[0]          # spool states (closed, at rest), p_supply
    has_supply = "p_supply" in system.state_names()
    z = ca.vertcat(z, ca.DM.zeros(n_tail - has_supply), *([p_supply] if has_supply else []))
    highest, rest = supply_pressures(system)
    checked = strokes(model.mechanism, [d[i] for i in range(m)], _par(system)) or [
        (None, 0, 0.0, -ca.inf, ca.inf)]
    stroke = ca.vertcat(*[ca.vertcat(*[c[j] for c in checked]) for j in (2, 3, 4)])
    return ca.Function(name, [q, qdot, p_cap_in, p_rod, p_supply, system.p],
                       [ca.densify(x) for x in (z, d, p_cap, residual, scale, highest, rest,
                                                stroke)],
                       ["q", "qdot", "p_cap", "p_rod", "p_supply", "p"],
                       ["z", "d", "p_cap_used", "residual", "scale", "highest", "rest",
                        "strokes"])


def stroke_texts(system: HydraulicSystem) -> list[str]:
    """The words naming each of ``initial``'s strokes (``plant.rest.stroke_label``), in its
    order; one empty text on a machine with none."""
    mech = system.model.mechanism
    d = [0.0] * system.model.n_act
    return [stroke_label(mech, name, k) for name, k, *_ in
            strokes(mech, d, system.values())] or [""]
