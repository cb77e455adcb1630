"""The engine's pieces for dyads: the cylinder closure when a cylinder's eye or barrel is on a
dyad body, and the module dynamics D_i, H_Ci, g_i of an RRR dyad module in its coordinates
q_k = [q_pre, φ_1, φ_2] (DESIGN.md 2 and 3b)."""

from __future__ import annotations

import casadi as ca

from redyn.mechanics.closure import CylinderClosure, close_cylinder
from redyn.mechanics.dyad import close_cylinder_on
from redyn.mechanics.kinematics import X_AXIS, embed
from redyn.mechanics.modules import BodyMotion, ModuleDynamics, module_dynamics
from redyn.mechanics.placement import Placement
from redyn.mechanics.plane import split_com, tensor

PLANAR_INERTIA = ca.mtimes(X_AXIS, X_AXIS.T)


def cylinder_closure(place: Placement, act) -> CylinderClosure:
    """Eq. 22-26 for one cylinder: through the link chains when both its ends are on
    explicit links (or the frame), else through the chain of the dyad body it sits on."""
    mech, tree = place.mech, place.tree
    link, point = act.rod_eye
    L = (ca.SX(ca.DM(act.barrel_pivot)) if act.barrel_link is None
         else place.point(act.barrel_link, act.barrel_pivot))
    E = place.named_point(link, point)
    explicit = link in mech.links and (act.barrel_link is None or act.barrel_link in mech.links)
    if explicit:
        base = tree.chain(act.barrel_link) if act.barrel_link is not None else None
        return close_cylinder(L, E, tree.chain(link), base)
    base = place.carrier[act.barrel_link] if act.barrel_link is not None else None
    return close_cylinder_on(L, E, base, place.carrier[link].influence_q(embed(E)), mech.n)


def _is_zero_payload(mass, inertia) -> bool:
    """True for a payload that is a numeric 0 (left out of the bodies)."""
    return isinstance(mass, (int, float)) and mass == 0 and isinstance(inertia, (int, float))


def dyad_module(place: Placement, dyad, gravity, params, payload=None,
                plane=None) -> ModuleDynamics:
    """D_k, H_Ck, g_k of the dyad's two bodies on its chain (k), with the payload
    (body, mass, inertia, com) if it rides on one of them; params: {body: (mass, inertia[,
    com])}. On a slewing machine (``plane``: plane.SlewPlane) in 3-D on the carried chain,
    coordinates [ψ, q_k]: a body's (and the payload's) com may be (3,) with its lateral
    offset, its inertia a tensor (3, 3) (mechanics/inertial_spatial.py)."""
    bodies = []
    for body in dyad.bodies:
        entry = params[body.name]
        mass, inertia = entry[:2]
        carrier = place.carrier[body.name]
        c_pl, lateral = split_com(entry[2] if len(entry) > 2 else body.body.com,
                                  body.body.lateral)
        com = place.point(body.name, c_pl)
        loads = [(body.name, mass, inertia, com, body.body, lateral)]
        if payload is not None and payload[0] == body.name:
            _, pm, pi, pc = payload
            if not _is_zero_payload(pm, pi):
                c_p, lat_p = split_com(pc, 0.0)
                loads.append(("payload", pm, pi, place.point(body.name, c_p), None, lat_p))
        for name, m, inertia_c, c_pl, data, lateral in loads:
            if plane is not None:
                c, s = place.turn.get(body.name) or (ca.cos(place.angle[body.name]),
                                                     ca.sin(place.angle[body.name]))
                bodies.append(plane.body(name, m, tensor(data, inertia_c),
                                         plane.planar(c_pl, lateral),
                                         plane.carried(carrier), c, s))
                continue
            bodies.append(BodyMotion(name, m, inertia_c * PLANAR_INERTIA,
                                     carrier.chain.influence(embed(c_pl), link=carrier.link)))
    return module_dynamics(bodies, gravity)
