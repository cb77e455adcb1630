"""The joint-graph form of the model file: links with their points, the pins that join
them (``[topology] revolute``), cylinders pinned at a base and an eye, and coordinates that
are pin angles (docs/model-format.md). The graph is checked (``mechanics.graph``),
decomposed into driving links, dyads and cylinders (``mechanics.decompose``) and turned
into a ``Mechanism`` (``mechanics.assemble``).
"""

from __future__ import annotations

from redyn.io import sections
from redyn.io.reader import Reader, Table, local_point
from redyn.mechanics.assemble import assemble
from redyn.mechanics.decompose import decompose
from redyn.mechanics.graph import (
    ABSOLUTE,
    GROUND,
    RELATIVE,
    Driver,
    GraphCylinder,
    GraphLink,
    JointGraph,
    Pin,
)
from redyn.mechanics.mechanism import Actuator, Body, Mechanism

LEGACY_LINK_FIELDS = ("joint", "angle")


def _pin_pair(r: Reader, v, field: str) -> tuple[str, str]:
    if not (isinstance(v, list) and len(v) == 2 and all(isinstance(x, str) for x in v)):
        raise r.error(f"expected the two bodies of a pin, [\"ground\" or link, link], found "
                      f"{v!r}", field)
    return v[0], v[1]


def _pins(r: Reader, top: Table) -> tuple[Pin, ...]:
    t = top.table("topology")
    rows = t.raw("revolute")
    if not isinstance(rows, list):
        raise r.error("expected a list of pins [body, point, body, point]", t.key("revolute"))
    pins = []
    for k, row in enumerate(rows):
        field = f"{t.key('revolute')}[{k}]"
        if not (isinstance(row, list) and len(row) == 4 and all(isinstance(x, str) for x in row)):
            raise r.error(f"expected [body, point, body, point], found {row!r}", field)
        pins.append(Pin(*row, field))
    t.done()
    return tuple(pins)


def _links(r: Reader, top: Table) -> dict[str, GraphLink]:
    ltab, links = top.table("links"), {}
    for name in ltab.data:
        t = ltab.table(name)
        for legacy in LEGACY_LINK_FIELDS:
            if t.has(legacy):
                raise r.error(
                    f"'{legacy}' belongs to the legacy form: in the joint-graph form a link "
                    "has only its points and mass properties; write its pins in [topology] "
                    "revolute and its coordinate as a pin angle ([coordinates.NAME] pin, "
                    "angle)", t.key(legacy))
        pts = t.table("points")
        points = {k: local_point(r, pts.raw(k), pts.key(k)) for k in pts.data}
        pts.done()
        mass, inertia = sections.body(t)
        com = local_point(r, t.raw("com"), t.key("com"))
        ref = t.number("reference_angle", "angle") if t.has("reference_angle") else None
        links[name] = GraphLink(name, points, Body(mass, com, inertia), ref)
        t.done()
    ltab.done()
    return links


def read_graph_model(r: Reader, top: Table) -> Mechanism:
    """A Mechanism from a file in the joint-graph form (``top``: its top-level table)."""
    name, title, gravity = sections.head(r, top)
    ptab = top.table("points", default={})
    ground = {k: ptab.vector(k, "length") for k in ptab.data}
    ptab.done()
    links = _links(r, top)
    pins = _pins(r, top)

    ctab = top.table("coordinates")
    if not ctab.data:
        raise r.error("a machine needs at least one coordinate", "coordinates")
    coords, drivers = [], []
    for k, cname in enumerate(ctab.data):
        c = ctab.table(cname)
        a, b = _pin_pair(r, c.raw("pin"), c.key("pin"))
        kind = c.string("angle")
        if kind not in (ABSOLUTE, RELATIVE):
            raise r.error(f"expected \"absolute\" or \"relative\", found {kind!r}", c.key("angle"))
        at = [i for i, p in enumerate(pins) if {p.a, p.b} == {a, b}]
        if not at:
            raise r.error(f"no pin of [topology] revolute joins '{a}' and '{b}'", c.key("pin"))
        drivers.append(Driver(k, at[0], RELATIVE if a != GROUND and kind == RELATIVE
                              else ABSOLUTE, (a, b), c.key("pin")))
        coords.append(sections.coordinate(r, c, cname))
        c.done()
    ctab.done()

    sup = sections.supply(r, top)
    atab = top.table("actuators", default={})
    cyl, raw = [], {}
    for aname in atab.data:
        t = atab.table(aname)
        ends = []
        for end in ("base", "eye"):
            e = t.table(end)
            ends.append((e.string("body"), e.string("point")))
            e.done()
        cyl.append(GraphCylinder(aname, ends[0], ends[1], t.path))
        barrel, rod = sections.cylinder_bodies(t)
        raw[aname] = (t, ends, barrel, rod, sections.cylinder_hydraulics(r, t, sup))

    graph = JointGraph(r.path, ground, links, pins, tuple(cyl), tuple(drivers))
    graph.check()
    for aname, (t, ends, *_) in raw.items():
        if ends[1][0] == GROUND:
            raise r.error("the rod eye must be on a link", t.key("eye"))
    dec = decompose(graph)
    asm = assemble(graph, dec, len(coords))

    actuators = {}
    for aname, (t, (base, eye), barrel, rod, hyd) in raw.items():
        actuators[aname] = Actuator(
            aname, asm.local(*base, graph), eye, barrel, rod,
            t.number("stroke", "length", positive=True),
            t.number("s_min", "length", positive=True), hyd,
            None if base[0] == GROUND else base[0])
        t.done()
    atab.done()
    experiment = sections.experiment(r, top, [c.name for c in coords], actuators)
    top.done()
    return Mechanism(name, title, r.path, gravity, tuple(coords), ground, asm.links,
                     actuators, asm.modules, (), sup, experiment, dict(r.parameters),
                     asm.dyads, graph)
