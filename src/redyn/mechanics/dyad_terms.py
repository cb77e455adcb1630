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
from redyn.mechanics.plane import tensor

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


def dyad_module(place: Placement, dyad, gravity, params, plane=None) -> ModuleDynamics:
    """D_k, H_Ck, g_k of the dyad's two bodies on its chain (k); on a slewing machine
    (``plane``: plane.SlewPlane) in 3-D on the carried chain, coordinates [ψ, q_k]."""
    bodies = []
    for body in dyad.bodies:
        mass, inertia = params[body.name]
        carrier = place.carrier[body.name]
        com = place.point(body.name, body.body.com)
        if plane is not None:
            c, s = place.turn.get(body.name) or (ca.cos(place.angle[body.name]),
                                                 ca.sin(place.angle[body.name]))
            bodies.append(plane.body(body.name, mass, tensor(body.body, inertia),
                                     plane.planar(com, body.body.lateral),
                                     plane.carried(carrier), c, s))
            continue
        bodies.append(BodyMotion(body.name, mass, inertia * PLANAR_INERTIA,
                                 carrier.chain.influence(embed(com), link=carrier.link)))
    return module_dynamics(bodies, gravity)
