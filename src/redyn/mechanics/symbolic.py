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
    inverse_position_actuators,
    solves_by_graph,
    transmission_angles,
)
from redyn.mechanics.kinematics import X_AXIS, BodyChain, TreeKinematics, embed
from redyn.mechanics.mechanism import Mechanism
from redyn.mechanics.modules import BodyMotion, module_dynamics
from redyn.mechanics.placement import Placement
from redyn.mechanics.plane import SlewPlane, half_turn, is_tensor, split_com, tensor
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
    # {name: (3,) in the 3-D base frame} of every point (``points`` carried into 3-D)
    positions: dict = field(default_factory=dict)


def body_parameters(mech: Mechanism) -> dict[str, tuple]:
    """(mass kg, inertia kg m²) of every body by name, in the paper's numbering: the links
    in file order, then "<cylinder>.barrel" and "<cylinder>.rod" of each cylinder."""
    out = {name: (link.body.mass, link.body.inertia) for name, link in mech.links.items()}
    for dyad in mech.dyads:
        out.update({b.name: (b.body.mass, b.body.inertia) for b in dyad.bodies})
    if mech.slew is not None:
        out[mech.slew.carriage] = (mech.slew.body.mass, float(mech.slew.body.inertia[2][2]))
    for name, act in mech.cylinders.items():
        out[f"{name}.barrel"] = (act.barrel.mass, act.barrel.inertia)
        out[f"{name}.rod"] = (act.rod.mass, act.rod.inertia)
    return out


def _com(params, name: str, default):
    """The com of a body from ``params`` ((m, I) keeps the file's, (m, I, com) sets it)."""
    entry = params[name]
    return entry[2] if len(entry) > 2 else default


def _payload_on(name: str, payload):
    """(mass, inertia, com) of the payload if it rides on body ``name`` (and is not a
    numeric 0), else None."""
    if payload is None or payload[0] != name:
        return None
    _, mass, inertia, com = payload
    if isinstance(mass, (int, float)) and mass == 0 and isinstance(inertia, (int, float)):
        return None
    return mass, inertia, com


def _links_module(mech: Mechanism, tree: TreeKinematics, links, gravity, params,
                  payload=None, plane=None, carriage=False):
    """The explicit links (J_i = I) with the payload on one of them; on a slewing machine
    in 3-D, with the carriage (coms (3,) and tensors (3, 3) where ``params`` give them)."""
    bodies = []
    for name in links:
        link = mech.links[name]
        mass, inertia = params[name][:2]
        c_pl, lateral = split_com(_com(params, name, link.body.com), link.body.lateral)
        com = tree.point(name, c_pl)
        chain = tree.chain(name)
        loads = [(name, mass, inertia, com, link.body, lateral)]
        carried = _payload_on(name, payload)
        if carried is not None:
            c_p, lat_p = split_com(carried[2], 0.0)
            loads.append(("payload", carried[0], carried[1], tree.point(name, c_p), None,
                          lat_p))
        for body, m, inertia_c, c_pl, data, lateral in loads:
            if plane is not None:
                angle = tree.angle[name]
                bodies.append(plane.body(body, m, tensor(data, inertia_c),
                                         plane.planar(c_pl, lateral),
                                         plane.carried(BodyChain(chain, len(chain.joints))),
                                         ca.cos(angle), ca.sin(angle)))
                continue
            bodies.append(BodyMotion(body, m, inertia_c * PLANAR_INERTIA,
                                     chain.influence(embed(c_pl))))
    if carriage:
        entry = params[mech.slew.carriage]
        mass, inertia = entry[:2]
        if is_tensor(inertia):
            I_U = tensor(None, inertia)
        else:
            I_U = ca.SX(ca.DM(mech.slew.body.inertia))
            I_U[2, 2] = inertia
        bodies.append(plane.carriage_body(mass, I_U, entry[2] if len(entry) > 2 else None))
    return module_dynamics(bodies, gravity)


def _cylinder_module(act, cl: CylinderClosure, gravity, params, plane=None):
    """Barrel (rotating with the axis) and rod (also sliding) on the chain (k); on a
    slewing machine on the carried chain, coordinates [ψ, q_k]. Returns the module's
    dynamics and its (J, H, η)."""
    barrel, rod = f"{act.name}.barrel", f"{act.name}.rod"
    barrel_com = cl.L + _com(params, barrel, act.barrel.com) * cl.u
    rod_com = cl.L + (cl.d - _com(params, rod, act.rod.com)) * cl.u
    (m_b, I_b), (m_r, I_r) = params[barrel][:2], params[rod][:2]
    if plane is None:
        bodies = [
            BodyMotion(barrel, m_b, I_b * PLANAR_INERTIA,
                       cl.chain.influence(barrel_com, link=cl.n_base + 1)),
            BodyMotion(rod, m_r, I_r * PLANAR_INERTIA,
                       cl.chain.influence(rod_com, link=cl.n_base + 2)),
        ]
        return module_dynamics(bodies, gravity), (cl.J, cl.H, cl.eta)
    bodies, u = [], cl.u
    perp = ca.vertcat(0, -u[2], u[1])            # the axis turned +90° in the plane
    for k, (name, part) in enumerate(((barrel, act.barrel), (rod, act.rod))):
        m, I = params[name][:2]
        a, b, c = _part_com(_com(params, name, part.com))
        # the barrel's frame: origin at its pin, x along u; the rod's: origin at the eye,
        # x towards the barrel (turned by π in the plane); z = n for both
        sign, origin = (1, cl.L) if k == 0 else (-1, cl.L + cl.d * u)
        com = origin + sign * (a * u + b * perp) + c * X_AXIS
        I3 = tensor(None, I) if is_tensor(I) else ca.diag(ca.vertcat(part.inertia_axial, I, I))
        bc = plane.carried(BodyChain(cl.chain, cl.n_base + 1 + k, cl.J, cl.H, cl.eta))
        bodies.append((name, m, I3, plane.point(com), bc))
    # Barrel and rod turn together (ω, α the same: the rod's joint slides), so their
    # rotational terms are those of one tensor, I_b + R_π I_r R_πᵀ in the barrel's frame
    # (the rod's frame is turned by π); the rod keeps its mass and com (half the angular
    # terms of the module, the same numbers in another sum).
    (n_b, m_b, I_b, c_b, bc_b), (n_r, m_r, I_r, c_r, bc) = bodies
    bodies = [plane.body(n_b, m_b, I_b + half_turn(I_r), c_b, bc_b, u[1], u[2]),
              plane.body(n_r, m_r, ca.SX.zeros(3, 3), c_r, bc, -u[1], -u[2])]
    return module_dynamics(bodies, gravity), (bc.J, bc.H, bc.eta)


def _part_com(com) -> tuple:
    """(along the axis, across it in the plane, along n) of a cylinder part's com: a
    distance along the axis, or three (the spatial regressor's general com)."""
    if isinstance(com, (ca.SX, ca.DM)) and com.shape[0] == 3 or (
            isinstance(com, (tuple, list, np.ndarray)) and len(com) == 3):
        return com[0], com[1], com[2]
    return com, 0, 0


def _swing_row(mech: Mechanism, q: ca.SX):
    """(d, J row, H) of the swing drive: d = ψ, J = e_ψ, H = 0."""
    n, k = mech.n, mech.slew.coordinate
    row = ca.SX.zeros(1, n)
    row[0, k] = 1
    return q[k], row, ca.SX.zeros(n, n)


def _points(mech: Mechanism, place: Placement) -> dict:
    """{name: position (2,)} in the plane of the fixed points and every "body.point"."""
    points = {k: ca.SX(ca.DM(v)) for k, v in mech.points.items()}
    for lname, link in mech.links.items():
        for pname in link.points:
            points[f"{lname}.{pname}"] = place.tree.named_point(lname, pname)
    for dyad in mech.dyads:
        for body in dyad.bodies:
            for pname in body.points:
                points[f"{body.name}.{pname}"] = place.named_point(body.name, pname)
    return points


def _positions(mech: Mechanism, points: dict, plane) -> dict:
    """{name: position (3,)} in the 3-D base frame: the plane's points carried by the slew
    and the carriage's own points ("carriage.P"); a planar machine's (0, Y, Z)."""
    if plane is None:
        return {k: embed(v) for k, v in points.items()}
    out = {f"{mech.slew.carriage}.{k}": plane.carriage_point(v)
           for k, v in mech.slew.points.items()}
    out.update({k: plane.planar(v) for k, v in points.items()})
    return out


def file_payload(mech: Mechanism, mass=None) -> tuple:
    """``build``'s payload argument for the file's ``[payload]``: (body, mass (the file's,
    or ``mass``: a number or an SX symbol), 0, com in the engine's frame)."""
    pl = mech.payload
    com = np.asarray(pl.com, float) - frame_shift(mech, pl.body)
    return (pl.body, pl.mass if mass is None else mass, 0.0,
            com if mech.slew is None else (*com, pl.lateral))   # 3-D: its lateral z


def build(mech: Mechanism, bodies: Mapping[str, tuple] | None = None,
          gravity=None, printable: bool = False, payload=None) -> SymbolicModel:
    """Run the reduced system dynamic method on symbols for the machine ``mech``.

    bodies: {body name: (mass kg, inertia kg m²[, com])} overriding
    ``body_parameters(mech)``, numbers or SX symbols (com: (2,) m in the engine's frame of
    a link or dyad body, a distance m along the axis for a cylinder part; on a slewing
    machine also a tensor (3, 3) about the com for the inertia, a com (3,) with the lateral
    offset, the carriage's in U, a part's (along, across, n): mechanics/inertial_spatial.py);
    gravity: g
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
        payload = file_payload(mech)
    gravity = ca.DM([0.0, 0.0, -mech.gravity]) if gravity is None else ca.vertcat(0, 0, -gravity)
    place = Placement(mech, q, printable)
    tree = place.tree
    # the dynamics of a slewing machine in its front plane's frame at O (no ψ but in gravity)
    plane = SlewPlane(mech.slew, q, carriage_frame=True) if mech.slew is not None else None
    if plane is not None:
        gravity = plane.gravity(gravity)
    closures = {name: cylinder_closure(place, act) for name, act in mech.cylinders.items()}
    dyads = {dy.name: dy for dy in mech.dyads}

    terms, carriage = [], plane is not None
    for mod in mech.modules:
        if mod.kind == "links":
            dyn = _links_module(mech, tree, mod.links, gravity, params, payload, plane,
                                carriage)
            terms.append(ModuleTerms(mod.name, dyn, ca.SX.eye(n), None))
            carriage = False
        elif mod.kind in ("dyad", "stage"):
            dy = dyads[mod.name]
            carrier = (place.carrier[dy.bodies[0].name] if mod.kind == "stage"
                       else place.closures[mod.name].carrier(1))
            maps = (carrier if plane is None else plane.carried(carrier))
            maps = (maps.J, maps.H, maps.eta)
            terms.append(ModuleTerms(mod.name, dyad_module(place, dy, gravity, params,
                                                           payload, plane), *maps))
        else:
            dyn, maps = _cylinder_module(mech.actuators[mod.actuator], closures[mod.actuator],
                                         gravity, params, plane)
            terms.append(ModuleTerms(mod.name, dyn, *maps))
    if carriage:              # no module of explicit links: the carriage alone
        dyn = _links_module(mech, tree, (), gravity, params, None, plane, True)
        terms.append(ModuleTerms(mech.slew.carriage, dyn, ca.SX.eye(n), None))
    M, Cqd, G = merge(terms, qdot, by_body=True)

    # The cylinder lengths are the last module coordinate of each closure; the swing
    # drive's is the slew angle.
    rows = [_swing_row(mech, q) if a not in closures else
            (closures[a].d, closures[a].J[-1, :], closures[a].H[-1]) for a in mech.actuators]
    d = ca.vertcat(*[r[0] for r in rows])
    J = ca.vertcat(*[r[1] for r in rows])
    H = [r[2] for r in rows]
    qddot = ca.cse(solve_spd(M, ca.mtimes(J.T, f) - Cqd - G))

    points = _points(mech, place)
    d_sym, ddot_sym = ca.SX.sym("d", m), ca.SX.sym("ddot", m)
    # machines of turning links explicit in q only: the law of cosines per coordinate
    # (inverse.py); the others the joint graph's (solves_by_graph, also the rule of the
    # other assemblies, assemblies.py); a slewing machine's slew angle is its swing drive's d
    q_of_d, reason = (inverse_position_actuators(mech, place, d_sym)
                      if solves_by_graph(mech)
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
                         transmission_angles(mech, place), place,
                         _positions(mech, points, None if plane is None else
                                    SlewPlane(mech.slew, q)))
