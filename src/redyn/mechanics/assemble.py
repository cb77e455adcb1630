"""From a decomposed joint graph to the parts of a ``Mechanism``.

Links explicit in q become ``Link``s, each turning about a joint on its parent with an
absolute angle linear in q: driving links (a relative coordinate adds to the host's
angle), sliding links (a telescopic stage: the host's angle and that of the guide's line,
its joint point the slider's, moving along the line by the coordinate), welded links (the
host's angle), and the bodies of dyads and redundant links whose
angles turn out linear (``parallel``: parallelograms). Their frames are moved to that
joint (a link's points and centre of mass are stored relative to its joint, as the
engine's link chains expect); positions in the base frame do not change. Where such a
body closes a loop, the two coinciding points become a loop, checked across the working
range. The other dyads become ``Dyad``s whose bodies keep the file's frames. A body driven
by a coordinate on a body a dyad places (a slider on it, or a relative pin), or welded to
one, becomes a ``stage.Stage`` among the dyads, in closing order, in a module of its own. The modules
follow (``partition``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from redyn.mechanics import parallel
from redyn.mechanics.branch import check_rrr_reach, rrr_branch
from redyn.mechanics.decompose import (
    CylinderStep,
    Decomposition,
    DriverStep,
    DyadStep,
    RedundantStep,
    SlideStep,
    WeldStep,
)
from redyn.mechanics.dyad import inner_pin_numeric
from redyn.mechanics.graph import ABSOLUTE, GROUND, JointGraph
from redyn.mechanics.mechanism import Dyad, DyadBody, Link, Slide
from redyn.mechanics.partition import default_modules, forced_modules
from redyn.mechanics.stage import PRISMATIC_STAGE, REVOLUTE_STAGE, WELDED_STAGE, Stage


@dataclass(frozen=True)
class Assembly:
    """links (explicit, file order), dyads (closing order), modules, shift: the joint
    point (2,) of every explicit link in its file frame (its frame origin in the engine),
    loops ((name, "link.P", "link.P"), ...) and loop_fields {name: field}."""

    links: dict
    dyads: tuple
    modules: tuple
    shift: dict
    loops: tuple = ()
    loop_fields: dict | None = None

    def local(self, body: str, point: str, graph: JointGraph) -> np.ndarray:
        """A body point in the body's engine frame (a fixed point for the ground), m."""
        p = graph.local(body, point)
        return p - self.shift[body] if body in self.shift else p


class _Builder:
    def __init__(self, graph: JointGraph, n: int):
        self.graph, self.n = graph, n
        self.links, self.shift, self.loops, self.fields = {}, {}, [], {}
        self.q0 = np.array([0.0] * n)

    def explicit(self, body: str) -> bool:
        return body == GROUND or body in self.links

    def engine_point(self, body: str, point: str) -> np.ndarray:
        p = self.graph.local(body, point)
        return p - self.shift[body] if body in self.shift else p

    def groups(self, body: str, point: str) -> dict | None:
        """The point's terms (``parallel.point_groups``), None if it rides on a slide."""
        return parallel.point_groups(self.links, self.n, body, self.engine_point(body, point))

    def add(self, name: str, host: str, host_point: str, own_point: str, angle,
            slide: Slide | None = None) -> None:
        """The explicit link ``name`` turning about its point ``own_point``, pinned (or
        welded) at ``host_point`` of ``host``, at the absolute angle (coeffs, offset); with
        ``slide``, that point slides from ``host_point`` along the slide's axis."""
        gl = self.graph.links[name]
        joint = gl.points[own_point]
        origin = (self.graph.ground[host_point] if host == GROUND
                  else self.engine_point(host, host_point))
        self.shift[name] = joint
        self.links[name] = Link(name, None if host == GROUND else host, np.array(origin),
                                (np.asarray(angle[0], float), float(angle[1])),
                                {k: v - joint for k, v in gl.points.items()},
                                replace(gl.body, com=gl.body.com - joint), slide)

    def loop(self, a: str, pa: str, b: str, pb: str, field: str) -> None:
        name = f"{a}-{b}"
        self.loops.append((name, f"{a}.{pa}", f"{b}.{pb}"))
        self.fields[name] = field

    def angle(self, body: str):
        if body == GROUND:
            return np.zeros(self.n), 0.0
        return self.links[body].angle

    # -- the steps ---------------------------------------------------------------------
    def driver(self, s: DriverStep) -> Stage | None:
        graph = self.graph
        pin, drv = graph.pins[s.pin], next(
            d for d in graph.drivers if d.pin == s.pin and not d.slides)
        host_point, _, link_point = pin.other(s.host)
        sign = 1.0 if s.link == drv.bodies[1] else -1.0
        if not self.explicit(s.host):
            return self.stage_on(s.host, s.link, drv, sign)
        if drv.kind == ABSOLUTE and sign < 0:
            raise graph.error(f"an absolute coordinate is the angle of the pin's second body, "
                              f"but '{s.link}' is the one it drives: write the pin as "
                              f"[\"{s.host}\", \"{s.link}\"]", drv.field)
        coeffs = np.zeros(self.n)
        coeffs[s.coordinate] = sign
        offset = 0.0
        if drv.kind != ABSOLUTE and s.host != GROUND:
            coeffs, offset = coeffs + self.angle(s.host)[0], self.angle(s.host)[1]
        self.add(s.link, s.host, host_point, link_point, (coeffs, offset))

    def slide(self, s: SlideStep) -> Stage | None:
        """A telescopic stage: its point runs on the guide's line G1 → G2, its x axis along
        it, displaced by the coordinate from G2."""
        graph = self.graph
        sl, drv = graph.sliders[s.slider], next(d for d in graph.drivers
                                                if d.slides and d.pin == s.slider)
        if not self.explicit(s.host):
            return self.stage_on(s.host, s.link, drv, 1.0)
        g1, g2 = (graph.local(s.host, p) for p in sl.line)
        axis = (g2 - g1) / float(np.linalg.norm(g2 - g1))
        coeffs, offset = self.angle(s.host)
        unit = np.zeros(self.n)
        unit[s.coordinate] = 1.0
        self.add(s.link, s.host, sl.line[1], sl.point,
                 (coeffs, offset + float(np.arctan2(axis[1], axis[0]))), Slide(axis, unit))

    def stage_on(self, host: str, link: str, drv, sign: float) -> Stage:
        """``link`` driven by ``drv`` on ``host``, a body a dyad (or a stage) places: a
        Stage (mechanics/stage.py), its frame the file's."""
        graph = self.graph
        gl = graph.links[link]
        body = (DyadBody(link, gl.points, gl.body, gl.reference_angle),)
        if drv.slides:
            sl = graph.sliders[drv.pin]
            return Stage(f"{link}_slide", body, host, PRISMATIC_STAGE, sl.line[1], sl.point,
                         drv.coordinate, drv.field, sl.line)
        if drv.kind == ABSOLUTE:
            raise graph.error(f"the pin of this coordinate is on '{host}', which a dyad "
                              "places: an absolute angle there is not supported (its joint "
                              "angle would be non-linear in q); make it relative, the angle "
                              f"of '{link}' to '{host}'", f"{drv.field[:-len('.pin')]}.angle"
                              if drv.field.endswith(".pin") else drv.field)
        if sign < 0:
            raise graph.error(f"this coordinate turns '{link}' on '{host}', which a dyad "
                              f"places: write the pin as [\"{host}\", \"{link}\"] (the "
                              "angle of the body it drives relative to its host)", drv.field)
        pin = graph.pins[drv.pin]
        host_point, _, own = pin.other(host)
        return Stage(f"{link}_pin", body, host, REVOLUTE_STAGE, host_point, own, drv.coordinate,
                     drv.field)

    def weld(self, s: WeldStep) -> Stage | None:
        """A welded link: its point at the host's, its frame turned as the host's; on a body
        a dyad places, a Stage without a joint of its own (WELDED_STAGE)."""
        w = self.graph.welds[s.weld]
        host_point, _, own = w.other(s.host)
        if not self.explicit(s.host):
            gl = self.graph.links[s.link]
            return Stage(f"{s.link}_weld", (DyadBody(s.link, gl.points, gl.body),), s.host,
                         WELDED_STAGE, host_point, own, -1, w.field)
        self.add(s.link, s.host, host_point, own, self.angle(s.host))

    def redundant(self, s: RedundantStep) -> None:
        graph = self.graph
        field = dict(graph.redundant)[s.link]
        (p1, h1, hp1), (p2, h2, hp2) = (graph.pins[k].other(s.link) for k in s.pins)
        if h1 == GROUND and h2 == GROUND:
            raise graph.error(f"'{s.link}' is pinned to the frame twice: it cannot move", field)
        if h2 == GROUND:          # hang it on the frame, close it on a link
            (p1, h1, hp1), (p2, h2, hp2) = (p2, h2, hp2), (p1, h1, hp1)
        for h in (h1, h2):
            if not self.explicit(h):
                raise graph.error(f"'{s.link}' is redundant but joins '{h}', which a dyad "
                                  "places (its angle is not linear in q): a redundant link "
                                  "duplicates a side of a parallelogram of links explicit "
                                  "in q", field)
        own = graph.links[s.link].points
        r = own[p2] - own[p1]
        G2, G1 = self.groups(h2, hp2), self.groups(h1, hp1)
        if G1 is None or G2 is None:
            raise graph.error(f"'{s.link}' is redundant but joins a body that slides on a "
                              "guide: a redundant link duplicates a side of a parallelogram "
                              "of links that only turn", field)
        W = parallel.difference(G2, G1, _tol(r))
        ang = parallel.redundant_angle(W, r, _tol(r))
        if ang is None:
            raise graph.error(f"'{s.link}' would lock the mechanism: the distance of its pins "
                              f"on {h1} and {h2} changes with q, so it does not duplicate a "
                              "side of a parallelogram (over-constrained)", field)
        self.add(s.link, h1, hp1, p1, (ang.coeffs, ang.offset))
        self.loop(s.link, p2, h2, hp2, graph.pins[s.pins[1]].field)

    def dyad(self, s: DyadStep, name: str):
        """An explicit pair of links (a parallelogram), or the Dyad."""
        graph = self.graph
        (b1, b2), (h1, h2) = s.bodies, s.hosts
        bodies = tuple(DyadBody(b, graph.links[b].points, graph.links[b].body,
                                graph.links[b].reference_angle) for b in (b1, b2))
        e1, _, e2 = graph.pins[s.inner].other(b1)
        a_own, _, a_host = graph.pins[s.outer[0]].other(b1)
        if s.slider is not None:
            sl = graph.sliders[s.slider]
            return Dyad(name, bodies, ((h1, a_host, a_own), (h2, sl.line[0], sl.point)),
                        (e1, e2), f"links.{b1}", sl.line)
        b_own, _, b_host = graph.pins[s.outer[1]].other(b2)
        dyad = Dyad(name, bodies, ((h1, a_host, a_own), (h2, b_host, b_own)), (e1, e2),
                    f"links.{b1}")
        if not (self.explicit(h1) and self.explicit(h2)):
            return dyad
        p1, p2 = graph.links[b1].points, graph.links[b2].points
        r1, r2 = p1[e1] - p1[a_own], p2[b_own] - p2[e2]
        a, b = float(np.linalg.norm(r1)), float(np.linalg.norm(r2))
        A, B = self.groups(h1, a_host), self.groups(h2, b_host)
        if A is None or B is None:      # on a sliding link: its angles are not linear in q
            return dyad
        A0, B0 = parallel.value(A, self.q0), parallel.value(B, self.q0)
        check_rrr_reach(graph.source, dyad.field, bodies, A0, B0, a, b)
        W = parallel.difference(B, A, _tol(r1, r2))
        found = parallel.linear_assemblies(W, a, b, r1, r2, A0, B0, self.q0, _tol(r1, r2))
        if any(bd.reference_angle is not None for bd in bodies) or len(found) != 1:
            note = (" (it is not a parallelogram: its opposite sides are not equal)"
                    if len(W) == 2 and not found else "")
            sigma = rrr_branch(graph.source, dyad.field, bodies, A0, B0, a, b, r1, r2, note)
            E = inner_pin_numeric(A0, B0, a, b, sigma)
            found = [f for f in found if np.linalg.norm(f[2] - E) < 1e-9 * (1 + a + b)]
            if not found:
                return dyad
        ang1, ang2, _ = found[0]
        self.add(b1, h1, a_host, a_own, (ang1.coeffs, ang1.offset))
        self.add(b2, h2, b_host, b_own, (ang2.coeffs, ang2.offset))
        self.loop(b1, e1, b2, e2, graph.pins[s.inner].field)
        return None


def _tol(*vectors) -> float:
    """Rounding tolerance (m) for lengths of the size of ``vectors``."""
    return 1e-9 * (1.0 + sum(float(np.linalg.norm(v)) for v in vectors))


def assemble(graph: JointGraph, dec: Decomposition, n: int, q0, forced=None) -> Assembly:
    """Links, dyads, loops and modules of the mechanism described by ``graph`` (n
    coordinates, reference configuration q0 (n,) rad); ``forced``: the file's
    ``[modules]`` (partition.ForcedModule), or None."""
    bld = _Builder(graph, n)
    bld.q0 = np.asarray(q0, float)
    home = {link: m.name for m in forced or () for link in m.links}
    dyads, closing = [], []
    for s in dec.steps:
        if isinstance(s, (DriverStep, SlideStep, WeldStep)):
            stage = (bld.driver(s) if isinstance(s, DriverStep) else
                     bld.slide(s) if isinstance(s, SlideStep) else bld.weld(s))
            if stage is not None:
                stage = replace(stage, name=home.get(stage.bodies[0].name, stage.name))
                dyads.append(stage)
                closing.append((stage.name, "stage", (stage.bodies[0].name,)))
        elif isinstance(s, RedundantStep):
            bld.redundant(s)
        elif isinstance(s, DyadStep):
            dyad = bld.dyad(s, home.get(s.bodies[0], s.name))
            if dyad is not None:
                dyads.append(dyad)
                closing.append((dyad.name, "dyad", s.bodies))
        elif isinstance(s, CylinderStep):
            closing.append((s.name, "cylinder", (s.name,)))
    links = {k: bld.links[k] for k in graph.links if k in bld.links}
    if forced is None:
        modules = default_modules(list(links), closing)
    else:
        of = {b.name: tuple(x.name for x in dy.bodies) for dy in dyads for b in dy.bodies}
        modules = forced_modules(graph.source, forced, set(links), of)
    return Assembly(links, tuple(dyads), modules, bld.shift, tuple(bld.loops), bld.fields)
