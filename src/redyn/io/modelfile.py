"""Reading a machine from a TOML model file into a validated ``Mechanism``.

The file format is documented in docs/model-format.md; the built-in machines in
``redyn/models`` are examples. Every problem raises ``ModelFileError`` naming the file and
the dotted field (``actuators.lift.stroke``). Units are converted here and nowhere else.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from redyn.errors import ExpressionError, ModelFileError
from redyn.expr import parse
from redyn.hydraulics.counterbalance import SIDES
from redyn.io.units import default_scale, split_quantity, to_si
from redyn.mechanics.mechanism import (
    Actuator,
    Body,
    Coordinate,
    Counterbalance,
    CylinderBody,
    Experiment,
    Hydraulics,
    Link,
    Mechanism,
    Module,
    SupplyParameters,
    admissible,
)

HYDRAULIC_FIELDS = {
    "area_cap": "area", "area_rod": "area", "dead_volume_cap": "volume",
    "dead_volume_rod": "volume", "leakage": "leakage", "coulomb_friction": "force",
    "viscous_friction": "damping", "valve_gain": "gain", "deadband": "ratio",
    "gmax_cap": "area", "gmax_rod": "area",
}
class Table:
    """One TOML table being read: remembers its dotted path and which keys were used."""

    def __init__(self, reader: "Reader", data: Any, path: str):
        self.reader, self.path = reader, path
        if not isinstance(data, dict):
            raise reader.error(f"expected a table, found {type(data).__name__}", path)
        self.data, self.used = data, set()

    def key(self, k: str) -> str:
        return f"{self.path}.{k}" if self.path else k

    def has(self, k: str) -> bool:
        return k in self.data

    def raw(self, k: str, default=...):
        if k not in self.data:
            if default is ...:
                near = difflib.get_close_matches(k, [x for x in self.data if x not in self.used], 1)
                hint = f" (found '{near[0]}': a typo?)" if near else ""
                raise self.reader.error(f"missing required field{hint}", self.key(k))
            return default
        self.used.add(k)
        return self.data[k]

    def table(self, k: str, default=...) -> "Table":
        return Table(self.reader, self.raw(k, {} if default is not ... else ...), self.key(k))

    def string(self, k: str, default=...) -> str:
        v = self.raw(k, default)
        if not isinstance(v, str):
            raise self.reader.error(f"expected a string, found {v!r}", self.key(k))
        return v

    def number(self, k: str, dimension: str, default=..., positive=False, nonneg=False):
        v = self.raw(k, default)
        x = self.reader.scalar(v, dimension, self.key(k))
        if positive and not x > 0:
            raise self.reader.error(f"must be positive, found {v!r}", self.key(k))
        if nonneg and not x >= 0:
            raise self.reader.error(f"must not be negative, found {v!r}", self.key(k))
        return x

    def vector(self, k: str, dimension: str, size: int = 2) -> np.ndarray:
        v = self.raw(k)
        return self.reader.vector(v, dimension, self.key(k), size)

    def done(self) -> None:
        """Reject any key that was not read: a typo must not pass silently."""
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise self.reader.error("unknown field", self.key(unknown[0]))


class Reader:
    """Converts values of one file, with the file's parameters available to expressions."""

    def __init__(self, path: str):
        self.path = path
        self.parameters: dict[str, float] = {}

    def error(self, message: str, field: str | None) -> ModelFileError:
        return ModelFileError(message, self.path, field)

    def expression(self, text: str, field: str, names=()):
        try:
            return parse(text, names=tuple(self.parameters) + tuple(names))
        except ExpressionError as exc:
            raise self.error(str(exc), field) from None

    def scalar(self, v, dimension: str, field: str) -> float:
        """A number, "<number> <unit>" or an expression of the parameters, in SI."""
        if isinstance(v, bool) or not isinstance(v, (int, float, str)):
            raise self.error(f"expected a number, found {v!r}", field)
        if isinstance(v, str):
            q = split_quantity(v)
            if q is not None:
                try:
                    return to_si(q[0], q[1], dimension)
                except ValueError as exc:
                    raise self.error(str(exc), field) from None
            v = float(self.expression(v, field).evaluate(**self.parameters))
        x = float(v) * default_scale(dimension)
        if not math.isfinite(x):
            raise self.error(f"must be finite, found {v!r}", field)
        return x

    def vector(self, v, dimension: str, field: str, size: int = 2) -> np.ndarray:
        if not isinstance(v, list) or len(v) != size:
            raise self.error(f"expected a list of {size} numbers, found {v!r}", field)
        return np.array([self.scalar(x, dimension, f"{field}[{i}]") for i, x in enumerate(v)])


def _local_point(r: Reader, v, field: str) -> np.ndarray:
    """A point in a link frame: [x, y] (m) or { r = length, angle = deg }."""
    if isinstance(v, dict):
        t = Table(r, v, field)
        rho = t.number("r", "length")
        ang = t.number("angle", "angle", default=0.0)
        t.done()
        return np.array([rho * math.cos(ang), rho * math.sin(ang)])
    return r.vector(v, "length", field)


def _linear_angle(r: Reader, v, field: str, coords: list[str]):
    """(coefficients (n,), offset rad) of an absolute link angle linear in q (deg in file)."""
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return np.zeros(len(coords)), float(v) * math.pi / 180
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


def _body(t: Table, mass_key="mass") -> tuple[float, float]:
    return t.number(mass_key, "mass", positive=True), t.number("inertia", "inertia", nonneg=True)


def read_model(path: str | Path) -> Mechanism:
    """Parse and validate a model file; raise ModelFileError naming file and field."""
    path = str(path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ModelFileError("no such model file", path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelFileError(f"cannot read the file ({exc})", path) from None
    except tomllib.TOMLDecodeError as exc:
        raise ModelFileError(f"not valid TOML ({exc})", path) from None
    r = Reader(path)
    top = Table(r, data, "")

    head = top.table("model")
    name, title = head.string("name"), head.string("title", "")
    gravity = head.number("gravity", "acceleration", default=9.81, positive=True)
    head.done()

    params = top.table("parameters", default={})
    for k in params.data:
        r.parameters[k] = params.number(k, "ratio")
    params.done()

    ctab = top.table("coordinates")
    if not ctab.data:
        raise r.error("a machine needs at least one coordinate", "coordinates")
    coords = []
    for cname in ctab.data:
        c = ctab.table(cname)
        lo, hi = (c.vector("range", "angle") if c.has("range") else (-math.pi, math.pi))
        ref = c.number("reference", "angle")
        if not lo < hi or not lo <= ref <= hi:
            raise r.error("needs lower < upper with the reference inside", c.key("range"))
        coords.append(Coordinate(cname, ref, lo, hi, c.string("description", "")))
        c.done()
    ctab.done()
    cnames = [c.name for c in coords]

    ptab = top.table("points", default={})
    points = {k: ptab.vector(k, "length") for k in ptab.data}
    ptab.done()

    # Links: read their own points first, then resolve each joint to a parent's point.
    ltab = top.table("links", default={})
    raw_links = {}
    for lname in ltab.data:
        t = ltab.table(lname)
        pts = t.table("points", default={})
        local = {k: _local_point(r, pts.raw(k), pts.key(k)) for k in pts.data}
        pts.done()
        mass, inertia = _body(t)
        com = _local_point(r, t.raw("com"), t.key("com"))
        angle = _linear_angle(r, t.raw("angle"), t.key("angle"), cnames)
        raw_links[lname] = (t, t.string("joint"), angle, local, Body(mass, com, inertia))
    links = {}
    for lname, (t, joint, angle, local, body) in raw_links.items():
        parent, origin = _resolve_point(r, joint, t.key("joint"), points, raw_links)
        links[lname] = Link(lname, parent, origin, angle, local, body)
        t.done()
    ltab.done()
    _check_tree(r, links)

    supply = None
    if top.has("hydraulics"):
        h = top.table("hydraulics")
        poly = h.raw("flow_gain_polynomial", [0.3, 0.5, 0.2])
        if not isinstance(poly, list) or not poly:
            raise r.error("expected a list of polynomial coefficients", h.key("flow_gain_polynomial"))
        coeffs = tuple(r.scalar(c, "ratio", f"{h.key('flow_gain_polynomial')}[{i}]")
                       for i, c in enumerate(poly))
        if abs(sum(coeffs) - 1.0) > 1e-9:
            raise r.error(f"the coefficients must sum to 1 (p(1) = 1), found {sum(coeffs):g}",
                          h.key("flow_gain_polynomial"))
        supply = SupplyParameters(
            h.number("supply_pressure", "pressure", positive=True),
            h.number("tank_pressure", "pressure", nonneg=True),
            h.number("compensator_dp", "pressure", positive=True),
            h.number("density", "density", positive=True),
            h.number("bulk_modulus", "pressure", positive=True), coeffs)
        if supply.tank_pressure + supply.compensator_dp >= supply.supply_pressure:
            raise r.error("supply_pressure must exceed tank_pressure + compensator_dp",
                          h.key("supply_pressure"))
        h.done()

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
        parts = []
        for part in ("barrel", "rod"):
            b = t.table(part)
            m, i = _body(b)
            parts.append(CylinderBody(m, b.number("com", "length", nonneg=True), i))
            b.done()
        hyd = None
        if supply is not None:
            v = {}
            for k, dim in HYDRAULIC_FIELDS.items():
                v[k] = t.number(k, dim)
                ok, need = admissible(k)
                if not ok(v[k]):
                    raise r.error(f"must be {need}, found {t.data[k]!r}", t.key(k))
            hyd = Hydraulics(**v, counterbalance=_counterbalance(t) if t.has("counterbalance")
                             else None)
            if hyd.area_rod >= hyd.area_cap:
                raise r.error("the rod-side area must be smaller than the cap-side area",
                              t.key("area_rod"))
        if barrel_link is not None and barrel_link == eye_parent:
            raise r.error("barrel pivot and rod eye are on the same link: the cylinder "
                          "could never move", t.key("barrel_pivot"))
        actuators[aname] = Actuator(aname, pivot, eye, parts[0], parts[1],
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

    experiment = _experiment(r, top, cnames, actuators) if top.has("experiment") else None
    top.done()
    return Mechanism(name, title, path, gravity, tuple(coords), points, links, actuators,
                     tuple(modules), tuple(loops), supply, experiment, dict(r.parameters))


def _counterbalance(t: Table) -> Counterbalance:
    """[actuators.<name>.counterbalance]: side, setting, pilot_ratio, area, opening_band."""
    cb = t.table("counterbalance")
    side = cb.string("side")
    if side not in SIDES:
        raise cb.reader.error(f"must be \"cap\" or \"rod\" (the chamber that holds the load), "
                              f"found {side!r}", cb.key("side"))
    out = Counterbalance(side, cb.number("setting", "pressure", positive=True),
                         cb.number("pilot_ratio", "ratio", positive=True),
                         cb.number("area", "area", positive=True),
                         cb.number("opening_band", "pressure", default=2.0e6, positive=True))
    cb.done()
    return out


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


def _experiment(r: Reader, top: Table, cnames, actuators) -> Experiment:
    t = top.table("experiment")
    itab = t.table("inputs")
    inputs = {}
    for a in itab.data:
        if a not in actuators:
            raise r.error(f"unknown actuator '{a}'", itab.key(a))
        text = itab.string(a)
        try:
            parse(text, names=("t",), where=itab.key(a))
        except ExpressionError as exc:
            raise r.error(str(exc), itab.key(a)) from None
        inputs[a] = text
    itab.done()
    init = t.table("initial")
    q0 = np.array([init.number(c, "angle") for c in cnames])
    init.done()
    exp = Experiment(inputs, t.number("duration", "time", positive=True),
                     t.number("sample_period", "time", positive=True), q0,
                     t.number("initial_rod_pressure", "pressure", positive=True))
    t.done()
    return exp
