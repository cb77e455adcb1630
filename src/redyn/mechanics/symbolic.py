"""The closed-form model of a machine as CasADi SX expressions: the symbolic side.

``build(mech)`` runs the reduced system dynamic method once on symbols: module dynamics
from influence coefficients, loop closures, the virtual-work merge and the actuator-space
form. The result holds explicit expressions in q, q̇, f (and d, ḋ); ``model.Model`` turns
them into compiled functions. This is the one boundary between symbolic and numeric.

The body parameters may be symbols too: ``build(mech, bodies={"boom": (m, I)}, gravity=g)``
runs the same construction with CasADi SX masses, inertias and gravity (the printed
equations of ``export.latex`` come from there), ``(m, I, com)`` with the centre of mass as
well, and ``payload=(body, m, I, com)`` adds a payload (the run-time inertial parameters of
``plant.system``, the regressor of ``mechanics.regressor``: ``mechanics.inertial``);
without them the model's numbers are used.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import casadi as ca
import numpy as np

from redyn.errors import InputError
from redyn.mechanics.closure import CylinderClosure
from redyn.mechanics.dyad_terms import cylinder_closure, dyad_module
from redyn.mechanics.inertial import frame_shift
from redyn.mechanics.inverse import inverse_position
from redyn.mechanics.inverse_graph import (
    by_graph,
    inverse_position_graph,
    transmission_angles,
)
from redyn.mechanics.kinematics import X_AXIS, TreeKinematics, embed
from redyn.mechanics.mechanism import Mechanism
from redyn.mechanics.modules import BodyMotion, module_dynamics
from redyn.mechanics.placement import Placement
from redyn.mechanics.reduced import ModuleTerms, merge, solve_spd, to_actuator_space

PLANAR_INERTIA = ca.mtimes(X_AXIS, X_AXIS.T)   # inertia about the plane normal, as a tensor


@dataclass(frozen=True)
class SymbolicModel:
    """Explicit expressions of one machine; shapes with n coordinates, m cylinders.

    In q: d (m,), J (m, n), H (m of (n, n)), M (n, n), Cqd (n,), G (n,), qddot (n,).
    In d (fully actuated machines only, else None): q_of_d (n,), D_d, Cd_dd, G_d.
    """

    q: ca.SX
    qdot: ca.SX
    f: ca.SX
    d: ca.SX
    J: ca.SX
    H: list
    M: ca.SX
    Cqd: ca.SX
    G: ca.SX
    qddot: ca.SX
    modules: tuple[ModuleTerms, ...]
    closures: dict
    points: dict
    d_sym: ca.SX
    ddot_sym: ca.SX
    q_of_d: ca.SX | None
    inverse_reason: str
    D_d: ca.SX | None
    Cd_dd: ca.SX | None
    G_d: ca.SX | None
    # {dyad: transmission angle (rad) in q}: 0 at a toggle (mechanics/inverse_graph.py)
    transmission: dict = field(default_factory=dict)
    # the symbolic positions, angles and dyad closures of every body (mechanics/placement.py)
    placement: object | None = None


def body_parameters(mech: Mechanism) -> dict[str, tuple]:
    """(mass kg, inertia kg m²) of every body by name, in the paper's numbering: the links
    in file order, then "<cylinder>.barrel" and "<cylinder>.rod" of each cylinder."""
    out = {name: (link.body.mass, link.body.inertia) for name, link in mech.links.items()}
    for dyad in mech.dyads:
        out.update({b.name: (b.body.mass, b.body.inertia) for b in dyad.bodies})
    for name, act in mech.actuators.items():
        out[f"{name}.barrel"] = (act.barrel.mass, act.barrel.inertia)
        out[f"{name}.rod"] = (act.rod.mass, act.rod.inertia)
    return out


def _com(params, name: str, default):
    """The com of a body from ``params`` ((m, I) keeps the file's, (m, I, com) sets it)."""
    entry = params[name]
    return entry[2] if len(entry) > 2 else default


def _with_payload(name: str, payload, com_of, motion):
    """[BodyMotion] of the payload if it rides on body ``name`` (and is not a numeric 0)."""
    if payload is None or payload[0] != name:
        return []
    _, mass, inertia, com = payload
    if isinstance(mass, (int, float)) and mass == 0 and isinstance(inertia, (int, float)):
        return []
    return [BodyMotion("payload", mass, inertia * PLANAR_INERTIA, motion(com_of(com)))]


def _links_module(mech: Mechanism, tree: TreeKinematics, links, gravity, params, payload=None):
    bodies = []
    for name in links:
        link = mech.links[name]
        mass, inertia = params[name][:2]
        com = embed(tree.point(name, _com(params, name, link.body.com)))
        influence = tree.chain(name).influence
        bodies.append(BodyMotion(name, mass, inertia * PLANAR_INERTIA, influence(com)))
        bodies += _with_payload(name, payload, lambda c, n=name: embed(tree.point(n, c)),
                                influence)
    return module_dynamics(bodies, gravity)


def _cylinder_module(act, cl: CylinderClosure, gravity, params):
    """Barrel (rotating with the axis) and rod (also sliding) on the chain (k)."""
    barrel, rod = f"{act.name}.barrel", f"{act.name}.rod"
    barrel_com = cl.L + _com(params, barrel, act.barrel.com) * cl.u
    rod_com = cl.L + (cl.d - _com(params, rod, act.rod.com)) * cl.u
    (m_b, I_b), (m_r, I_r) = params[barrel][:2], params[rod][:2]
    bodies = [
        BodyMotion(f"{act.name}.barrel", m_b, I_b * PLANAR_INERTIA,
                   cl.chain.influence(barrel_com, link=cl.n_base + 1)),
        BodyMotion(f"{act.name}.rod", m_r, I_r * PLANAR_INERTIA,
                   cl.chain.influence(rod_com, link=cl.n_base + 2)),
    ]
    return module_dynamics(bodies, gravity)



def build(mech: Mechanism, bodies: Mapping[str, tuple] | None = None,
          gravity=None, printable: bool = False, payload=None) -> SymbolicModel:
    """Run the reduced system dynamic method on symbols for the machine ``mech``.

    bodies: {body name: (mass kg, inertia kg m²[, com])} overriding
    ``body_parameters(mech)``, numbers or SX symbols (com: (2,) m in the engine's frame of
    a link or dyad body, a distance m along the axis for a cylinder part); gravity: g
    (m/s², number or SX), default ``mech.gravity``; printable: dyad bodies turned by their
    angles (``Placement``), for printing; payload: (body, mass kg, inertia kg m² about its
    com, com (2,) m in the engine's frame), default the file's ``[payload]``.
    """
    n, m = mech.n, mech.n_act
    q, qdot, f = ca.SX.sym("q", n), ca.SX.sym("qdot", n), ca.SX.sym("f", m)
    params = body_parameters(mech)
    unknown = sorted(set(bodies or {}) - set(params))
    if unknown:
        raise InputError(f"machine '{mech.name}' has no bodies {unknown}; "
                         f"its bodies are {list(params)}")
    params.update(bodies or {})
    if payload is None and mech.payload is not None:
        pl = mech.payload
        payload = (pl.body, pl.mass, 0.0, np.asarray(pl.com, float) - frame_shift(mech, pl.body))
    gravity = ca.DM([0.0, 0.0, -mech.gravity]) if gravity is None else ca.vertcat(0, 0, -gravity)
    place = Placement(mech, q, printable)
    tree = place.tree
    closures = {name: cylinder_closure(place, act) for name, act in mech.actuators.items()}
    dyads = {dy.name: dy for dy in mech.dyads}

    terms = []
    for mod in mech.modules:
        if mod.kind == "links":
            dyn = _links_module(mech, tree, mod.links, gravity, params, payload)
            terms.append(ModuleTerms(mod.name, dyn, ca.SX.eye(n), None))
        elif mod.kind == "dyad":
            dy, cl = dyads[mod.name], place.closures[mod.name]
            terms.append(ModuleTerms(mod.name, dyad_module(place, dy, gravity, params, payload),
                                     cl.J, cl.H, cl.eta))
        else:
            cl = closures[mod.actuator]
            dyn = _cylinder_module(mech.actuators[mod.actuator], cl, gravity, params)
            terms.append(ModuleTerms(mod.name, dyn, cl.J, cl.H, cl.eta))
    M, Cqd, G = merge(terms, qdot, by_body=True)

    # The cylinder lengths are the last module coordinate of each closure.
    names = list(mech.actuators)
    d = ca.vertcat(*[closures[a].d for a in names])
    J = ca.vertcat(*[closures[a].J[-1, :] for a in names])
    H = [closures[a].H[-1] for a in names]
    qddot = ca.cse(solve_spd(M, ca.mtimes(J.T, f) - Cqd - G))

    points = {k: ca.SX(ca.DM(v)) for k, v in mech.points.items()}
    for lname, link in mech.links.items():
        for pname in link.points:
            points[f"{lname}.{pname}"] = tree.named_point(lname, pname)
    for dyad in mech.dyads:
        for body in dyad.bodies:
            for pname in body.points:
                points[f"{body.name}.{pname}"] = place.named_point(body.name, pname)

    d_sym, ddot_sym = ca.SX.sym("d", m), ca.SX.sym("ddot", m)
    # machines of turning links explicit in q only: the law of cosines per coordinate
    # (inverse.py)
    q_of_d, reason = (inverse_position_graph(mech, place, d_sym) if by_graph(mech)
                      else inverse_position(mech, tree, d_sym))
    D_d = Cd_dd = G_d = None
    if q_of_d is not None:
        J_d = ca.substitute(J, q, q_of_d)
        qdot_d = ca.solve(J_d, ddot_sym)
        sub = lambda x: ca.substitute(ca.substitute(x, q, q_of_d), qdot, qdot_d)  # noqa: E731
        D_d, Cd_dd, G_d = to_actuator_space(sub(M), sub(Cqd), sub(G), J_d,
                                            [sub(h) for h in H], qdot_d)
    return SymbolicModel(q, qdot, f, d, J, H, M, Cqd, G, qddot, tuple(terms), closures, points,
                         d_sym, ddot_sym, q_of_d, reason, D_d, Cd_dd, G_d,
                         transmission_angles(mech, place), place)
