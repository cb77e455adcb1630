"""Sections shared by both forms of the model file: [model], [parameters], the common
fields of [coordinates.NAME], [hydraulics], a cylinder's bodies and hydraulic fields,
its counterbalance valve, and [experiment] (docs/model-format.md)."""

from __future__ import annotations

import math

import numpy as np

from redyn.errors import ExpressionError
from redyn.expr import parse
from redyn.hydraulics.counterbalance import SIDES
from redyn.io.reader import Reader, Table
from redyn.mechanics.mechanism import (
    Coordinate,
    Counterbalance,
    CylinderBody,
    Experiment,
    Hydraulics,
    SupplyParameters,
    admissible,
)

HYDRAULIC_FIELDS = {
    "area_cap": "area", "area_rod": "area", "dead_volume_cap": "volume",
    "dead_volume_rod": "volume", "leakage": "leakage", "coulomb_friction": "force",
    "viscous_friction": "damping", "valve_gain": "gain", "deadband": "ratio",
    "gmax_cap": "area", "gmax_rod": "area",
}


def body(t: Table, mass_key="mass") -> tuple[float, float]:
    """(mass kg > 0, inertia kg m² ≥ 0) of a table."""
    return t.number(mass_key, "mass", positive=True), t.number("inertia", "inertia", nonneg=True)


def head(r: Reader, top: Table) -> tuple[str, str, float]:
    """(name, title, gravity m/s²) of [model]; reads [parameters] into the reader."""
    h = top.table("model")
    name, title = h.string("name"), h.string("title", "")
    if not name.strip():
        raise r.error("must not be empty: the machine's name names its outputs", "model.name")
    gravity = h.number("gravity", "acceleration", default=9.81, positive=True)
    h.done()
    params = top.table("parameters", default={})
    for k in params.data:
        r.parameters[k] = params.number(k, "ratio")
    params.done()
    return name, title, gravity


def coordinate(r: Reader, c: Table, cname: str) -> Coordinate:
    """The common fields of [coordinates.NAME]: reference, range (deg), description."""
    if cname in r.parameters:     # in angle expressions one of the two would win silently
        raise r.error(f"the coordinate '{cname}' has the name of a parameter of [parameters]; "
                      "rename one of them", c.path)
    lo, hi = (c.vector("range", "angle") if c.has("range") else (-math.pi, math.pi))
    ref = c.number("reference", "angle")
    if not lo < hi or not lo <= ref <= hi:
        raise r.error("needs lower < upper with the reference inside", c.key("range"))
    return Coordinate(cname, ref, lo, hi, c.string("description", ""))


def supply(r: Reader, top: Table) -> SupplyParameters | None:
    """[hydraulics], or None without it."""
    if not top.has("hydraulics"):
        return None
    h = top.table("hydraulics")
    poly = h.raw("flow_gain_polynomial", [0.3, 0.5, 0.2])
    if not isinstance(poly, list) or not poly:
        raise r.error("expected a list of polynomial coefficients", h.key("flow_gain_polynomial"))
    coeffs = tuple(r.scalar(c, "ratio", f"{h.key('flow_gain_polynomial')}[{i}]")
                   for i, c in enumerate(poly))
    if abs(sum(coeffs) - 1.0) > 1e-9:
        raise r.error(f"the coefficients must sum to 1 (p(1) = 1), found {sum(coeffs):g}",
                      h.key("flow_gain_polynomial"))
    out = SupplyParameters(
        h.number("supply_pressure", "pressure", positive=True),
        h.number("tank_pressure", "pressure", nonneg=True),
        h.number("compensator_dp", "pressure", positive=True),
        h.number("density", "density", positive=True),
        h.number("bulk_modulus", "pressure", positive=True), coeffs)
    if out.tank_pressure + out.compensator_dp >= out.supply_pressure:
        raise r.error("supply_pressure must exceed tank_pressure + compensator_dp",
                      h.key("supply_pressure"))
    h.done()
    return out


def cylinder_bodies(t: Table) -> tuple[CylinderBody, CylinderBody]:
    """barrel = { mass, com, inertia }, rod = { ... } of a cylinder."""
    parts = []
    for part in ("barrel", "rod"):
        b = t.table(part)
        m, i = body(b)
        parts.append(CylinderBody(m, b.number("com", "length", nonneg=True), i))
        b.done()
    return parts[0], parts[1]


def cylinder_hydraulics(r: Reader, t: Table, sup) -> Hydraulics | None:
    """The hydraulic fields of a cylinder (required when [hydraulics] is present)."""
    if sup is None:
        return None
    v = {}
    for k, dim in HYDRAULIC_FIELDS.items():
        v[k] = t.number(k, dim)
        ok, need = admissible(k)
        if not ok(v[k]):
            raise r.error(f"must be {need}, found {t.data[k]!r}", t.key(k))
    hyd = Hydraulics(**v, counterbalance=counterbalance(t) if t.has("counterbalance")
                     else None)
    if hyd.area_rod >= hyd.area_cap:
        raise r.error("the rod-side area must be smaller than the cap-side area",
                      t.key("area_rod"))
    return hyd


def counterbalance(t: Table) -> Counterbalance:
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


def experiment(r: Reader, top: Table, cnames, actuators) -> Experiment | None:
    """[experiment], or None without it."""
    if not top.has("experiment"):
        return None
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
