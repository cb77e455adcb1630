"""The joint-graph form of the model file: links with their points, the joints that join
them (``[topology]``: ``revolute`` pins, ``prismatic`` sliders, ``weld``s, ``redundant``
links), cylinders pinned at a base and an eye, coordinates that are pin angles, and an
optional ``[modules]`` partition (docs/model-format.md). The graph is checked
(``mechanics.graph``), decomposed into driving links, dyads and cylinders
(``mechanics.decompose``) and turned into a ``Mechanism`` (``mechanics.assemble``).
"""

from __future__ import annotations

from redyn.io import sections, spatial, swing_drive
from redyn.io.payload import read_payload
from redyn.io.reader import Reader, Table, local_point
from redyn.mechanics.assemble import assemble
from redyn.mechanics.decompose import decompose
from redyn.io.slidefile import along, check_stroke, slide_driver
from redyn.mechanics.graph import (
    ABSOLUTE,
    GROUND,
    RELATIVE,
    Driver,
    GraphCylinder,
    GraphLink,
    JointGraph,
    Pin,
    Slider,
)
from redyn.mechanics.mechanism import LENGTH, Actuator, Body, Mechanism
from redyn.mechanics.partition import ForcedModule, together

LEGACY_LINK_FIELDS = ("joint", "angle")


def _strings(v, size: int) -> bool:
    return isinstance(v, list) and len(v) == size and all(isinstance(x, str) for x in v)


def _pin_pair(r: Reader, v, field: str) -> tuple[str, str]:
    if not _strings(v, 2):
        raise r.error(f"expected the two bodies of a pin, [\"ground\" or link, link], found "
                      f"{v!r}", field)
    return v[0], v[1]


def _joints(r: Reader, t: Table, key: str) -> tuple[Pin, ...]:
    """The rows [body, point, body, point] of ``[topology] key`` (none if absent)."""
    rows = t.raw(key, [])
    if not isinstance(rows, list):
        raise r.error("expected a list of [body, point, body, point]", t.key(key))
    out = []
    for k, row in enumerate(rows):
        field = f"{t.key(key)}[{k}]"
        if not _strings(row, 4):
            raise r.error(f"expected [body, point, body, point], found {row!r}", field)
        out.append(Pin(*row, field))
    return tuple(out)


def _sliders(r: Reader, t: Table) -> tuple[Slider, ...]:
    rows = t.raw("prismatic", [])
    if not isinstance(rows, list):
        raise r.error("expected a list of { guide = [body, point, point], slider = [body, "
                      "point] }", t.key("prismatic"))
    out = []
    for k, row in enumerate(rows):
        s = Table(r, row, f"{t.key('prismatic')}[{k}]")
        guide, slider = s.raw("guide"), s.raw("slider")
        if not _strings(guide, 3):
            raise r.error(f"expected [guide body, point, point] (the line the slider runs "
                          f"on), found {guide!r}", s.key("guide"))
        if not _strings(slider, 2):
            raise r.error(f"expected [slider body, point], found {slider!r}", s.key("slider"))
        length = s.number("length", "length", positive=True) if s.has("length") else None
        s.done()
        out.append(Slider(guide[0], (guide[1], guide[2]), slider[0], slider[1], s.path,
                          length))
    return tuple(out)


def _redundant(r: Reader, t: Table) -> tuple[tuple[str, str], ...]:
    names = t.raw("redundant", [])
    if not (isinstance(names, list) and all(isinstance(x, str) for x in names)):
        raise r.error("expected a list of link names", t.key("redundant"))
    return tuple((x, f"{t.key('redundant')}[{k}]") for k, x in enumerate(names))


def _links(r: Reader, top: Table, carriage: str | None = None) -> dict[str, GraphLink]:
    ltab, links = top.table("links", default={}), {}
    if not ltab.data:       # a truncated file must not load as an empty machine
        raise r.error("a machine needs at least one link ([links.NAME] tables)", "links")
    for name in ltab.data:
        if name == carriage:          # read by io.spatial
            ltab.raw(name)
            continue
        t = ltab.table(name)
        for legacy in LEGACY_LINK_FIELDS:
            if t.has(legacy):
                raise r.error(
                    f"'{legacy}' belongs to the legacy form: in the joint-graph form a link "
                    "has only its points and mass properties; write its pins in [topology] "
                    "revolute and its coordinate as a pin angle ([coordinates.NAME] pin, "
                    "angle)", t.key(legacy))
        pts = t.table("points")
        for k in pts.data:
            v = pts.data[k]
            if isinstance(v, list) and len(v) == 3:
                raise r.error(f"a link's points lie in its plane, [x, y], found {v!r}: 3-D "
                              "points belong to the carriage of a slewing base ([slew], "
                              "[front_plane]); a centre of mass may be [x, y, z]", pts.key(k))
        points = {k: local_point(r, pts.raw(k), pts.key(k)) for k in pts.data}
        pts.done()
        mass = t.number("mass", "mass", positive=True)
        inertia, inertia3 = spatial.planar_inertia(r, t)
        com, lateral = spatial.planar_com(r, t)
        ref = t.number("reference_angle", "angle") if t.has("reference_angle") else None
        links[name] = GraphLink(name, points, Body(mass, com, inertia, lateral, inertia3), ref)
        t.done()
    ltab.done()
    return links


def _modules(r: Reader, top: Table, links, actuators) -> tuple[ForcedModule, ...] | None:
    """``[modules.NAME]`` with ``links = [...]`` or ``actuator = "..."``, or None."""
    if not top.has("modules"):
        return None
    mtab, out, owner = top.table("modules"), [], {}
    for mname in mtab.data:
        t = mtab.table(mname)
        if t.has("kind"):
            raise r.error("not needed in the joint-graph form: a module lists its links "
                          "(links = [...]) or names its cylinder (actuator = \"...\")",
                          t.key("kind"))
        if t.has("links") == t.has("actuator"):
            raise r.error("a module has either links = [...] (links explicit in q, or the "
                          "two bodies of a dyad) or actuator = \"NAME\"", t.path)
        if t.has("links"):
            names = t.raw("links")
            if not (isinstance(names, list) and names and all(isinstance(x, str) for x in names)):
                raise r.error("expected a non-empty list of link names", t.key("links"))
            items, known, what = names, links, "link"
        else:
            items, known, what = [t.string("actuator")], actuators, "actuator"
        field = t.key("links" if what == "link" else "actuator")
        for x in items:
            if x not in known:
                raise r.error(f"unknown {what} '{x}' (known: {', '.join(known)})", field)
            if (what, x) in owner:
                raise r.error(f"{what} '{x}' is already in module '{owner[what, x]}': each "
                              f"{what} belongs to one module", field)
            owner[what, x] = mname
        out.append(ForcedModule(mname, tuple(names) if what == "link" else (),
                                items[0] if what == "actuator" else None, t.path))
        t.done()
    mtab.done()
    for what, known in (("link", links), ("actuator", actuators)):
        for x in known:
            if (what, x) not in owner:
                raise r.error(f"{what} '{x}' belongs to no module: with [modules], every link "
                              "and every cylinder is in one", "modules")
    return tuple(out)


def read_graph_model(r: Reader, top: Table) -> Mechanism:
    """A Mechanism from a file in the joint-graph form (``top``: its top-level table)."""
    name, title, gravity = sections.head(r, top)
    cdata = top.data.get("coordinates")
    cnames = list(cdata) if isinstance(cdata, dict) else []
    slewing = spatial.slew(r, top, top.data.get("links"), cnames)
    sl, carriage = (slewing[0], slewing[0].carriage) if slewing else (None, None)
    if sl is not None and top.has("points"):
        raise r.error("a slewing machine's fixed points are the carriage's points "
                      f"([links.{carriage}] points, 3-D)", "points")
    ptab = top.table("points", default={})
    for k, v in ptab.data.items():
        if isinstance(v, list) and len(v) == 3:
            raise r.error(f"a fixed point of a planar machine is [Y, Z], found {v!r}: 3-D "
                          "points belong to a slewing machine ([slew], [front_plane] and its "
                          "carriage's points)", ptab.key(k))
    ground = {k: ptab.vector(k, "length") for k in ptab.data}
    ptab.done()
    links = _links(r, top, carriage)
    payload = read_payload(r, top, links, slewing=sl is not None)
    ttab = top.table("topology")
    if not isinstance(ttab.raw("revolute"), list):
        raise r.error("expected a list of pins [body, point, body, point]", ttab.key("revolute"))
    pins, welds = _joints(r, ttab, "revolute"), _joints(r, ttab, "weld")
    sliders, redundant = _sliders(r, ttab), _redundant(r, ttab)
    ttab.done()
    used = {}                 # {carriage point the front uses: field}
    if sl is not None:        # the carriage is the front's frame
        pins, welds = spatial.on_carriage(r, sl, pins, used), spatial.on_carriage(
            r, sl, welds, used)
        sliders = spatial.sliders_on_carriage(r, sl, sliders, used)

    ctab = top.table("coordinates")
    if not ctab.data:
        raise r.error("a machine needs at least one coordinate", "coordinates")
    coords, drivers = [], []
    for k, cname in enumerate(ctab.data):
        c = ctab.table(cname)
        if sl is not None and k == sl.coordinate:      # the slew angle: no pin of the front
            if c.has("pin") or c.has("slider"):
                raise r.error("the slew angle is the coordinate of [slew]: it is no pin "
                              "angle or slider of the front", c.key("pin" if c.has("pin")
                                                                    else "slider"))
            coords.append(sections.coordinate(r, c, cname))
            c.done()
            continue
        if c.has("slider"):
            drivers.append(slide_driver(r, c, k, sliders))
            coords.append(sections.coordinate(r, c, cname, LENGTH))
            c.done()
            continue
        a, b = _pin_pair(r, c.raw("pin"), c.key("pin"))
        if sl is not None:
            a, b = (GROUND if x == carriage else x for x in (a, b))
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
    cyl, raw, drives = [], {}, {}
    swings = []
    for aname in atab.data:
        t = atab.table(aname)
        if t.has("kind"):
            if sl is None:
                raise r.error("a swing drive turns a slewing base: add [slew] and "
                              "[front_plane]", t.key("kind"))
            swings.append((aname, swing_drive.swing(r, t, sup, sl)))
            raw[aname] = None
            continue
        ends = []
        for end in ("base", "eye"):
            e = t.table(end)
            ends.append(spatial.end(r, e, sl, used))
            e.done()
        cyl.append(GraphCylinder(aname, ends[0], ends[1], t.path))
        barrel, rod = sections.cylinder_bodies(t)
        if t.has("along"):
            drives[aname] = t.string("along")
        raw[aname] = (t, ends, barrel, rod, sections.cylinder_hydraulics(r, t, sup))
    forced = _modules(r, top, links, {k: v for k, v in raw.items() if v is not None})
    if sl is not None:
        sl, drive = spatial.with_drive(r, sl, swings, coords)
        ground = spatial.front_points(r, sl, slewing[1], used)
    graph = JointGraph(r.path, ground, links, pins, tuple(cyl), tuple(drivers), welds,
                       sliders, redundant)
    graph.check()
    for drv in drivers:
        if drv.slides:
            check_stroke(r, sliders[drv.pin], coords[drv.coordinate], graph.local)
    for c in cyl:
        if c.name in drives:
            along(r, graph, c, drives[c.name], f"{c.field}.along", coords)
    for aname, (t, ends, *_) in ((k, v) for k, v in raw.items() if v is not None):
        if ends[1][0] == GROUND:
            raise r.error("the rod eye must be on a link", t.key("eye"))
    dec = decompose(graph, together(forced))
    q_ref = [c.reference for c in coords]
    asm = assemble(graph, dec, len(coords), q_ref, forced)

    placed = set(asm.links) | {b.name for dy in asm.dyads for b in dy.bodies}
    if payload is not None and payload.body not in placed:
        raise r.error(f"the payload's body '{payload.body}' is not a moving body of the "
                      f"machine (the moving bodies are {', '.join(sorted(placed))})",
                      "payload.body")
    actuators = {}
    for aname, entry in raw.items():
        if entry is None:
            actuators[aname] = drive
            continue
        t, (base, eye), barrel, rod, hyd = entry
        actuators[aname] = Actuator(
            aname, asm.local(*base, graph), eye, barrel, rod,
            t.number("stroke", "length", positive=True),
            t.number("s_min", "length", positive=True), hyd,
            None if base[0] == GROUND else base[0])
        t.done()
    atab.done()
    experiment = sections.experiment(r, top, coords, actuators)
    top.done()
    return Mechanism(name, title, r.path, gravity, tuple(coords), ground, asm.links,
                     actuators, asm.modules, asm.loops, sup, experiment, dict(r.parameters),
                     asm.dyads, graph, asm.loop_fields, payload, sl)
