"""The position map d → q of a joint-graph machine, dyad by dyad, in closed form.

With every cylinder taken as a rigid link of its length d_i, a fully actuated machine has
mobility 0 and decomposes (``decompose.inverse_steps``) into RRR dyads only: the boom and
its cylinder between the foot pin and the cylinder's base; the bucket cylinder and the
rocker between their pins on the arm; then the coupler and the bucket. Each dyad is solved
by the law of cosines (``dyad.inner_pin``) with the branch σ of the reference configuration,
read from the forward positions there; the coordinates follow from the bodies' angles,
wrapped to the nearest turn of the reference. The result is an explicit expression q(d).

Every inverse dyad also has a transmission angle at its inner pin, written here in q through
the forward positions (a cylinder's axis against the link it drives, a coupler against its
output link): the toggles of the machine as seen from its cylinders.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from redyn.mechanics.decompose import CYLINDER_LINK, inverse_graph, inverse_steps
from redyn.mechanics.dyad import branch_of, inner_pin, transmission_angle
from redyn.mechanics.graph import ABSOLUTE, GROUND
from redyn.mechanics.kinematics import rot
from redyn.mechanics.mechanism import Mechanism


def _wrap(x):
    return ca.atan2(ca.sin(x), ca.cos(x))


def _forward_point(mech: Mechanism, placement, body: str, point: str):
    """The forward position (SX (2,), in q) of a point of the inverse graph."""
    if body.startswith(CYLINDER_LINK):
        cyl = next(c for c in mech.graph.cylinders if c.name == body[len(CYLINDER_LINK):])
        return placement.named_point(*(cyl.base if point == "base" else cyl.eye))
    return placement.named_point(body, point)


def inverse_dyads(mech: Mechanism, placement):
    """[(step, σ, transmission angle in q)] of the inverse decomposition, or (None, reason)."""
    steps, reason = inverse_steps(mech.graph)
    if steps is None:
        return None, reason
    _, pins = inverse_graph(mech.graph)
    q0 = mech.q_reference
    out = []
    for s in steps:
        b1, (h1, h2) = s.bodies[0], s.hosts
        pa, pb, pe = (pins[k] for k in (*s.outer, s.inner))
        A = _forward_point(mech, placement, h1, _point_on(pa, h1))
        B = _forward_point(mech, placement, h2, _point_on(pb, h2))
        E = _forward_point(mech, placement, b1, _point_on(pe, b1))
        f = ca.Function("abe", [placement.q], [A, B, E])
        sigma = branch_of(*(np.array(v).ravel() for v in f(q0)))
        out.append((s, sigma, transmission_angle(E - A, B - E)))
    return out, ""


def _point_on(pin, body):
    return pin[1] if pin[0] == body else pin[3]


def inverse_position_graph(mech: Mechanism, placement, d: ca.SX):
    """Explicit q(d) (SX (n,)) for the symbolic cylinder lengths d (m,), or (None, reason)."""
    dyads, reason = inverse_dyads(mech, placement)
    if dyads is None:
        return None, reason
    graph = mech.graph
    _, pins = inverse_graph(graph)
    names = [c.name for c in graph.cylinders]
    local = {b: {k: ca.DM(v) for k, v in link.points.items()} for b, link in graph.links.items()}
    for i, name in enumerate(names):
        local[CYLINDER_LINK + name] = {"base": ca.DM([0.0, 0.0]), "eye": ca.vertcat(d[i], 0)}
    angle, origin = {GROUND: ca.SX(0)}, {GROUND: ca.SX.zeros(2)}

    def world(body, point):
        if body == GROUND:
            return ca.SX(ca.DM(graph.ground[point]))
        return origin[body] + rot(angle[body], local[body][point])

    for s, sigma, _ in dyads:
        (b1, b2), (h1, h2) = s.bodies, s.hosts
        pa, pb, pe = (pins[k] for k in (*s.outer, s.inner))
        A, B = world(h1, _point_on(pa, h1)), world(h2, _point_on(pb, h2))
        r1 = local[b1][_point_on(pe, b1)] - local[b1][_point_on(pa, b1)]
        r2 = local[b2][_point_on(pb, b2)] - local[b2][_point_on(pe, b2)]
        E = inner_pin(A, B, ca.norm_2(r1), ca.norm_2(r2), sigma)
        angle[b1] = ca.atan2(E[1] - A[1], E[0] - A[0]) - ca.atan2(r1[1], r1[0])
        angle[b2] = ca.atan2(B[1] - E[1], B[0] - E[0]) - ca.atan2(r2[1], r2[0])
        origin[b1] = A - rot(angle[b1], local[b1][_point_on(pa, b1)])
        origin[b2] = E - rot(angle[b2], local[b2][_point_on(pe, b2)])
    q_ref = mech.q_reference
    q = []
    for drv in graph.drivers:
        first, second = drv.bodies
        value = angle[second] - (angle[first] if drv.kind != ABSOLUTE else 0)
        q.append(q_ref[drv.coordinate] + _wrap(value - q_ref[drv.coordinate]))
    return ca.vertcat(*q), ""


def transmission_angles(mech: Mechanism, placement) -> dict[str, ca.SX]:
    """{name: transmission angle (rad, SX in q)} of every dyad, forward and inverse."""
    out = {"/".join(b.name for b in dy.bodies): placement.transmission[dy.name]
           for dy in mech.dyads}
    if mech.graph is not None:
        dyads, _ = inverse_dyads(mech, placement)
        for s, _, mu in dyads or ():
            label = "/".join(b[len(CYLINDER_LINK):] + " cylinder" if b.startswith(CYLINDER_LINK)
                             else b for b in s.bodies)
            out.setdefault(label, mu)
    return out

