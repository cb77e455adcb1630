"""Reading a machine from a TOML model file into a validated ``Mechanism``.

The file format is documented in docs/model-format.md; the built-in machines in
``redyn/models`` are examples. Every problem raises ``ModelFileError`` naming the file and
the dotted field (``actuators.lift.stroke``). Units are converted here and nowhere else.

Two forms: the joint-graph form (a ``[topology]`` table of pins; ``io.graphfile``), and
the legacy form of links with a ``joint`` and an ``angle`` linear in the coordinates, read
here.
"""

from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np

from redyn.io import sections
from redyn.io.graphfile import read_graph_model
from redyn.io.reader import Reader, Table, load_toml, local_point
from redyn.mechanics.mechanism import Actuator, Body, Link, Mechanism, Module


def _linear_angle(r: Reader, v, field: str, coords: list[str]):
    """(coefficients (n,), offset rad) of an absolute link angle linear in q (deg in file)."""
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return np.zeros(len(coords)), r.scalar(v, "angle", field)
    if not isinstance(v, str):
        raise r.error(f"expected an angle expression, found {v!r}", field)
    expr = r.expression(v, field, coords)
    q = ca.SX.sym("q", len(coords))
    values = dict(r.parameters)
    values.update({c: q[i] for i, c in enumerate(coords)})
    e = ca.SX(expr.to_casadi(**values))
    if not ca.is_linear(e, q):
        raise r.error(f"the angle '{v}' must be linear in the coordinates "
                      f"({', '.join(coords)})", field)
    a = np.array(ca.evalf(ca.jacobian(e, q))).ravel()
    b = float(ca.evalf(ca.substitute(e, q, ca.DM.zeros(len(coords)))))
    return a, b * math.pi / 180


def read_model(path: str | Path) -> Mechanism:
    """Parse and validate a model file; raise ModelFileError naming file and field."""
    path = str(path)
    data = load_toml(path)
    r = Reader(path)
    top = Table(r, data, "")
    if "topology" in data:
        return read_graph_model(r, top)

    name, title, gravity = sections.head(r, top)

    ctab = top.table("coordinates")
    if not ctab.data:
        raise r.error("a machine needs at least one coordinate", "coordinates")
    coords = []
    for cname in ctab.data:
        c = ctab.table(cname)
        coords.append(sections.coordinate(r, c, cname))
        c.done()
    ctab.done()
    cnames = [c.name for c in coords]

    ptab = top.table("points", default={})
    points = {k: ptab.vector(k, "length") for k in ptab.data}
    ptab.done()

    # Links: read their own points first, then resolve each joint to a parent's point.
    ltab = top.table("links", default={})
    if not ltab.data:       # a truncated file must not load as an empty machine
        raise r.error("a machine needs at least one link ([links.NAME] tables)", "links")
    raw_links = {}
    for lname in ltab.data:
        t = ltab.table(lname)
        pts = t.table("points", default={})
        local = {k: local_point(r, pts.raw(k), pts.key(k)) for k in pts.data}
        pts.done()
        mass, inertia = sections.body(t)
        com = local_point(r, t.raw("com"), t.key("com"))
        angle = _linear_angle(r, t.raw("angle"), t.key("angle"), cnames)
        raw_links[lname] = (t, t.string("joint"), angle, local, Body(mass, com, inertia))
    links = {}
    for lname, (t, joint, angle, local, body) in raw_links.items():
        parent, origin = _resolve_point(r, joint, t.key("joint"), points, raw_links)
        links[lname] = Link(lname, parent, origin, angle, local, body)
        t.done()
    ltab.done()
    _check_tree(r, links)

    supply = sections.supply(r, top)

    atab = top.table("actuators", default={})
    actuators = {}
    for aname in atab.data:
        t = atab.table(aname)
        barrel_link, pivot = _resolve_point(r, t.string("barrel_pivot"), t.key("barrel_pivot"),
                                            points, raw_links)
        eye_parent, _ = _resolve_point(r, t.string("rod_eye"), t.key("rod_eye"), points, raw_links)
        if eye_parent is None:
            raise r.error("the rod eye must be a point of a link", t.key("rod_eye"))
        eye = (eye_parent, t.string("rod_eye").split(".")[-1])
        barrel, rod = sections.cylinder_bodies(t)
        hyd = sections.cylinder_hydraulics(r, t, supply)
        if barrel_link is not None and barrel_link == eye_parent:
            raise r.error("barrel pivot and rod eye are on the same link: the cylinder "
                          "could never move", t.key("barrel_pivot"))
        actuators[aname] = Actuator(aname, pivot, eye, barrel, rod,
                                    t.number("stroke", "length", positive=True),
                                    t.number("s_min", "length", positive=True), hyd,
                                    barrel_link)
        t.done()
    atab.done()

    modules = _modules(r, top, links, actuators)

    loops = []
    looptab = top.table("loops", default={})
    for lname in looptab.data:
        pair = looptab.raw(lname)
        if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(p, str) for p in pair)):
            raise r.error("expected two point names [\"link.point\", \"link.point\"]",
                          looptab.key(lname))
        for p in pair:
            _resolve_point(r, p, looptab.key(lname), points, raw_links)   # must exist
        loops.append((lname, pair[0], pair[1]))
    looptab.done()

    experiment = sections.experiment(r, top, cnames, actuators)
    top.done()
    return Mechanism(name, title, path, gravity, tuple(coords), points, links, actuators,
                     tuple(modules), tuple(loops), supply, experiment, dict(r.parameters))


def _resolve_point(r: Reader, ref: str, field: str, points, raw_links):
    """(parent link or None, position (2,)) of "P" (fixed) or "link.P" (a link's point)."""
    if ref in points:
        return None, points[ref]
    if "." in ref:
        lname, pname = ref.split(".", 1)
        if lname in raw_links and pname in raw_links[lname][3]:
            return lname, raw_links[lname][3][pname]
    raise r.error(f"unknown point '{ref}' (write a fixed point's name or 'link.point')", field)


def _check_tree(r: Reader, links) -> None:
    for name in links:
        seen, cur = set(), name
        while cur is not None:
            if cur in seen:
                raise r.error("the links' joints form a cycle", f"links.{name}.joint")
            seen.add(cur)
            cur = links[cur].parent


def _modules(r: Reader, top: Table, links, actuators) -> list[Module]:
    """The modules of the reduced system; by default one of links and one per cylinder."""
    if not top.has("modules"):
        mods = [Module("links", "links", tuple(links))] if links else []
        return mods + [Module(a, "cylinder", actuator=a) for a in actuators]
    mtab, mods = top.table("modules"), []
    owner = {"link": {}, "actuator": {}}     # what -> {name: module that holds it}

    def claim(what: str, name: str, known, module: str, field: str) -> None:
        if name not in known:
            raise r.error(f"unknown {what} '{name}'", field)
        if name in owner[what]:
            raise r.error(f"{what} '{name}' is already in module '{owner[what][name]}'", field)
        owner[what][name] = module

    for mname in mtab.data:
        t = mtab.table(mname)
        kind = t.string("kind")
        if kind == "links":
            names = t.raw("links")
            if not isinstance(names, list) or not names:
                raise r.error("expected a non-empty list of link names", t.key("links"))
            for ln in names:
                claim("link", ln, links, mname, t.key("links"))
            mods.append(Module(mname, "links", tuple(names)))
        elif kind == "cylinder":
            a = t.string("actuator")
            claim("actuator", a, actuators, mname, t.key("actuator"))
            mods.append(Module(mname, "cylinder", actuator=a))
        else:
            raise r.error(f"unknown module kind '{kind}' (expected 'links' or 'cylinder')",
                          t.key("kind"))
        t.done()
    mtab.done()
    for what, known in (("link", links), ("actuator", actuators)):
        for name in known:
            if name not in owner[what]:
                raise r.error(f"{what} '{name}' belongs to no module", "modules")
    return mods
