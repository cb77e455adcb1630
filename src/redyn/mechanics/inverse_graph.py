"""The position map d → q of a joint-graph machine, dyad by dyad, in closed form.

With every cylinder taken as a rigid link of its length d_i, a fully actuated machine has
mobility 0 and decomposes (``decompose.inverse_steps``) into dyads: the boom and its
cylinder between the foot pin and the cylinder's base; the bucket cylinder and the rocker
between their pins on the arm; then the coupler and the bucket. Each RRR dyad is solved by
the law of cosines (``dyad.inner_pin``), each RRP dyad by the rod's circle on the slider's
line (``dyad.slide_pin``), with the branch σ of the reference configuration, read from the
forward positions there. Welded links follow their host; the other links explicit in q
(parallelograms, redundant links) follow their parent once the coordinates they turn with
are known. The coordinates follow from the bodies' angles, wrapped to the nearest turn of
the reference; a slider coordinate is the displacement of the stage's point from the guide's
second point, along the guide. The result is an explicit expression q(d).

Every inverse dyad also has a transmission angle at its inner pin, written here in q through
the forward positions (a cylinder's axis against the link it drives, a coupler against its
output link, a rod against the normal of its slider's line): the toggles of the machine as
seen from its cylinders.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from redyn.mechanics.decompose import (
    CYLINDER_LINK,
    DyadStep,
    ExplicitStep,
    WeldStep,
    inverse_graph,
    inverse_steps,
)
from redyn.mechanics.dyad import branch_of, inner_pin, slide_pin, transmission_angle
from redyn.mechanics.graph import ABSOLUTE, GROUND
from redyn.mechanics.kinematics import rot
from redyn.mechanics.mechanism import Mechanism


def by_graph(mech: Mechanism) -> bool:
    """Whether q(d) comes from the inverse decomposition (dyads or a sliding link), rather
    than the law of cosines per coordinate (``inverse.py``, links that only turn)."""
    return bool(mech.dyads) or any(link.slide is not None for link in mech.links.values())


def solves_by_graph(mech: Mechanism) -> bool:
    """Whether the actuators' q(d) is ``inverse_position_actuators``' (the joint graph's
    decomposition, flipped dyad by dyad for the other assemblies) rather than
    ``inverse.inverse_position``'s: ``by_graph``, or a slewing machine (its swing drive's
    d is the slew angle). The one rule of ``symbolic.build`` and ``assemblies.py``."""
    return by_graph(mech) or mech.slew is not None


def _wrap(x):
    return ca.atan2(ca.sin(x), ca.cos(x))


def _point_on(pin, body):
    return pin[1] if pin[0] == body else pin[3]


def driven_links(mech: Mechanism) -> set[str]:
    """The links a coordinate drives (the pin's body whose parent is the other one)."""
    out = set()
    for d in mech.graph.drivers:
        first, second = d.bodies
        link = mech.links.get(second)
        out.add(second if link is not None and (link.parent or GROUND) == first else first)
    return out


def _explicit(mech: Mechanism) -> dict:
    """{link: (parent, coordinates it turns with)} of the explicit links no coordinate drives."""
    driven = driven_links(mech)
    return {k: (link.parent or GROUND, [int(c) for c in np.flatnonzero(link.angle[0])])
            for k, link in mech.links.items() if k not in driven}


def _forward_point(mech: Mechanism, placement, body: str, point: str):
    """The forward position (SX (2,), in q) of a point of the inverse graph."""
    if body.startswith(CYLINDER_LINK):
        cyl = next(c for c in mech.graph.cylinders if c.name == body[len(CYLINDER_LINK):])
        return placement.named_point(*(cyl.base if point == "base" else cyl.eye))
    return placement.named_point(body, point)


def inverse_dyads(mech: Mechanism, placement):
    """([(step, σ, transmission angle in q or None)] of the inverse decomposition, "") or
    (None, reason)."""
    steps, reason = inverse_steps(mech.graph, _explicit(mech))
    if steps is None:
        return None, reason
    _, pins = inverse_graph(mech.graph)
    q0 = mech.q_reference
    out = []
    for s in steps:
        if not isinstance(s, DyadStep):
            out.append((s, 0, None))
            continue
        b1, (h1, h2) = s.bodies[0], s.hosts
        pa, pe = pins[s.outer[0]], pins[s.inner]
        A = _forward_point(mech, placement, h1, _point_on(pa, h1))
        E = _forward_point(mech, placement, b1, _point_on(pe, b1))
        if s.slider is None:
            pb = pins[s.outer[1]]
            B = _forward_point(mech, placement, h2, _point_on(pb, h2))
            f = ca.Function("abe", [placement.q], [A, B, E])
            sigma = branch_of(*(np.array(v).ravel() for v in f(q0)))
            mu = transmission_angle(E - A, B - E)
        else:
            sl = mech.graph.sliders[s.slider]
            G1, G2 = (placement.named_point(sl.guide, p) for p in sl.line)
            t = (G2 - G1) / ca.norm_2(G2 - G1)
            f = ca.Function("aet", [placement.q], [A, E, t])
            A0, E0, t0 = (np.array(v).ravel() for v in f(q0))
            sigma = 1 if float(t0 @ (E0 - A0)) > 0 else -1
            mu = transmission_angle(E - A, ca.vertcat(-t[1], t[0]))
        out.append((s, sigma, mu))
    return out, ""


def inverse_position_actuators(mech: Mechanism, placement, d: ca.SX, flip=frozenset()):
    """``inverse_position_graph`` for the actuators' d (m,) in file order: on a slewing
    machine the swing drive's d is the slew angle (known), the others the cylinders'."""
    if mech.slew is None:
        return inverse_position_graph(mech, placement, d, flip)
    k = list(mech.actuators).index(mech.slew.drive)
    d_cyl = ca.vertcat(*[d[i] for i in range(d.shape[0]) if i != k])
    return inverse_position_graph(mech, placement, d_cyl, flip,
                                  known_q={mech.slew.coordinate: d[k]})


def inverse_position_graph(mech: Mechanism, placement, d: ca.SX, flip=frozenset(),
                           known_q=None):
    """Explicit q(d) (SX (n,)) for the symbolic cylinder lengths d (m,), or (None, reason);
    the dyads of the steps numbered in ``flip`` on the branch other than the reference's;
    ``known_q``: {coordinate index: SX} given otherwise (a slewing base's angle)."""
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
    q_ref = mech.q_reference
    q: dict[int, ca.SX] = dict(known_q or {})

    def world(body, point):
        if body == GROUND:
            return ca.SX(ca.DM(graph.ground[point]))
        return origin[body] + rot(angle[body], local[body][point])

    def joint_of(link):
        """(a point name of ``link`` at its joint, the joint's file-frame position)."""
        pts = mech.links[link].points
        k = next(k for k, v in pts.items() if not np.any(v))
        return k, graph.links[link].points[k]

    def known():
        for drv in graph.drivers:
            first, second = drv.bodies
            if drv.coordinate not in q and drv.slides and first in angle and second in angle:
                sl = graph.sliders[drv.pin]
                G1, G2 = (world(first, p) for p in sl.line)
                t = (G2 - G1) / ca.norm_2(G2 - G1)
                q[drv.coordinate] = ca.dot(world(second, sl.point) - G2, t)
            elif drv.coordinate not in q and first in angle and second in angle:
                value = angle[second] - (angle[first] if drv.kind != ABSOLUTE else 0)
                c = drv.coordinate
                q[c] = q_ref[c] + _wrap(value - q_ref[c])

    for k, (s, sigma, _) in enumerate(dyads):
        sigma = -sigma if k in flip else sigma
        if isinstance(s, WeldStep):
            w = graph.welds[s.weld]
            hp, link, own = w.other(s.host)
            angle[link] = angle[s.host]
            origin[link] = world(s.host, hp) - rot(angle[link], local[link][own])
        elif isinstance(s, ExplicitStep):
            lk = mech.links[s.link]
            coeffs, offset = lk.angle
            angle[s.link] = offset + sum((float(coeffs[c]) * q[c] for c in np.flatnonzero(coeffs)),
                                         ca.SX(0))
            parent = lk.parent or GROUND
            if parent == GROUND:
                J = ca.SX(ca.DM(lk.origin))
            else:
                jp, _ = joint_of(parent)
                J = world(parent, jp) + rot(angle[parent], ca.DM(lk.origin))
            _, own = joint_of(s.link)
            origin[s.link] = J - rot(angle[s.link], ca.DM(own))
        elif isinstance(s, DyadStep):
            _place(s, sigma, pins, local, angle, origin, world, graph)
        known()
    return ca.vertcat(*[q[c] for c in range(mech.n)]), ""


def _place(s, sigma, pins, local, angle, origin, world, graph) -> None:
    """Angles and origins of the two bodies of one inverse dyad."""
    (b1, b2), (h1, h2) = s.bodies, s.hosts
    pa, pe = pins[s.outer[0]], pins[s.inner]
    A = world(h1, _point_on(pa, h1))
    r1 = local[b1][_point_on(pe, b1)] - local[b1][_point_on(pa, b1)]
    if s.slider is None:
        pb = pins[s.outer[1]]
        B = world(h2, _point_on(pb, h2))
        r2 = local[b2][_point_on(pb, b2)] - local[b2][_point_on(pe, b2)]
        E = inner_pin(A, B, ca.norm_2(r1), ca.norm_2(r2), sigma)
        angle[b2] = ca.atan2(B[1] - E[1], B[0] - E[0]) - ca.atan2(r2[1], r2[0])
    else:
        sl = graph.sliders[s.slider]
        G1, G2 = (world(h2, p) for p in sl.line)
        t = (G2 - G1) / ca.norm_2(G2 - G1)
        angle[b2] = ca.atan2(t[1], t[0])
        P0 = G1 + rot(angle[b2], local[b2][_point_on(pe, b2)] - local[b2][sl.point])
        E, _, _ = slide_pin(A, P0, t, ca.norm_2(r1), sigma)
    angle[b1] = ca.atan2(E[1] - A[1], E[0] - A[0]) - ca.atan2(r1[1], r1[0])
    origin[b1] = A - rot(angle[b1], local[b1][_point_on(pa, b1)])
    origin[b2] = E - rot(angle[b2], local[b2][_point_on(pe, b2)])


def transmission_angles(mech: Mechanism, placement) -> dict[str, ca.SX]:
    """{name: transmission angle (rad, SX in q)} of every dyad, forward and inverse."""
    out = {"/".join(b.name for b in dy.bodies): placement.transmission[dy.name]
           for dy in mech.dyads if dy.name in placement.transmission}
    if by_graph(mech):
        dyads, _ = inverse_dyads(mech, placement)
        for s, _, mu in dyads or ():
            if mu is None:
                continue
            label = "/".join(b[len(CYLINDER_LINK):] + " cylinder" if b.startswith(CYLINDER_LINK)
                             else b for b in s.bodies)
            out.setdefault(label, mu)
    return out
