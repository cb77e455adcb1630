"""From a decomposed joint graph to the parts of a ``Mechanism``.

Driving links become explicit ``Link``s: each turns about its pin on its host, its absolute
angle linear in q (a relative coordinate adds to the host's angle). Their frames are moved
to that pin (a link's points and centre of mass are stored relative to its joint, as the
engine's link chains expect); positions in the base frame do not change. RRR dyads become
``Dyad``s whose bodies keep the file's frames; every module of the decomposition becomes a
``Module``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from redyn.mechanics.decompose import Decomposition, DriverStep
from redyn.mechanics.graph import ABSOLUTE, GROUND, JointGraph
from redyn.mechanics.mechanism import Body, Dyad, DyadBody, Link, Module


@dataclass(frozen=True)
class Assembly:
    """links (explicit), dyads (closing order), modules, and shift: the joint point (2,)
    of every explicit link in its file frame (its frame origin in the engine)."""

    links: dict
    dyads: tuple
    modules: tuple
    shift: dict

    def local(self, body: str, point: str, graph: JointGraph) -> np.ndarray:
        """A body point in the body's engine frame (a fixed point for the ground), m."""
        p = graph.local(body, point)
        return p - self.shift[body] if body in self.shift else p


def assemble(graph: JointGraph, dec: Decomposition, n: int) -> Assembly:
    """Links, dyads and modules of the mechanism described by ``graph`` (n coordinates)."""
    links, angle, shift = {}, {}, {}
    for s in dec.steps:
        if not isinstance(s, DriverStep):
            continue
        pin, drv = graph.pins[s.pin], next(d for d in graph.drivers if d.pin == s.pin)
        host_point, _, link_point = pin.other(s.host)
        if s.host != GROUND and s.host not in links:
            raise graph.error(f"the pin of this coordinate is on '{s.host}', which a dyad "
                              "places: a coordinate must be the angle of a pin on the frame "
                              "or on a driving link", drv.field)
        sign = 1.0 if s.link == drv.bodies[1] else -1.0
        if drv.kind == ABSOLUTE and sign < 0:
            raise graph.error(f"an absolute coordinate is the angle of the pin's second body, "
                              f"but '{s.link}' is the one it drives: write the pin as "
                              f"[\"{s.host}\", \"{s.link}\"]", drv.field)
        coeffs = np.zeros(n)
        coeffs[s.coordinate] = sign
        offset = 0.0
        if drv.kind != ABSOLUTE and s.host != GROUND:
            coeffs, offset = coeffs + angle[s.host][0], angle[s.host][1]
        angle[s.link] = (coeffs, offset)
        gl = graph.links[s.link]
        joint = gl.points[link_point]
        shift[s.link] = joint
        origin = (graph.ground[host_point] if s.host == GROUND
                  else graph.links[s.host].points[host_point] - shift[s.host])
        links[s.link] = Link(s.link, None if s.host == GROUND else s.host, np.array(origin),
                             (coeffs, offset), {k: v - joint for k, v in gl.points.items()},
                             Body(gl.body.mass, gl.body.com - joint, gl.body.inertia))
    dyads = []
    for s in dec.dyads:
        (b1, b2), (h1, h2) = s.bodies, s.hosts
        pa, pb, pe = (graph.pins[k] for k in (*s.outer, s.inner))
        a_own, _, a_host = pa.other(b1)
        b_own, _, b_host = pb.other(b2)
        e1, _, e2 = pe.other(b1)
        bodies = tuple(DyadBody(b, graph.links[b].points, graph.links[b].body,
                                graph.links[b].reference_angle) for b in (b1, b2))
        dyads.append(Dyad(s.name, bodies, ((h1, a_host, a_own), (h2, b_host, b_own)),
                          (e1, e2), f"links.{b1}"))
    modules = tuple(Module(name, kind, members if kind != "cylinder" else (),
                           members[0] if kind == "cylinder" else None)
                    for name, kind, members in dec.modules())
    return Assembly(links, tuple(dyads), modules, shift)
