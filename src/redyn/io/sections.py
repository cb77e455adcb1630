"""Sections of the model file beside the joint graph: [model], [parameters], the common
fields of [coordinates.NAME], [hydraulics], a cylinder's bodies and hydraulic fields,
its counterbalance valve, and [experiment] (docs/model-format.md)."""

from __future__ import annotations

import math

import numpy as np

from redyn.errors import ExpressionError
from redyn.expr import parse
from redyn.hydraulics.counterbalance import SIDES
from redyn.io import circuit
from redyn.io.reader import Reader, Table
from redyn.mechanics.mechanism import (
    ANGLE,
    LENGTH,
    Coordinate,
    Counterbalance,
    CylinderBody,
    Experiment,
    Hydraulics,
    SupplyParameters,
    admissible,
)

CYLINDER_KINDS = ("single_rod", "double_rod")
FRICTION_KINDS = ("coulomb_viscous", "stribeck", "viscous")
VALVE_FIELDS = ("valve_gain", "deadband", "gmax_cap", "gmax_rod")
STRIBECK_FIELDS = {"static_friction": "force", "stribeck_velocity": "velocity"}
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


def coordinate(r: Reader, c: Table, cname: str, kind: str = ANGLE) -> Coordinate:
    """The common fields of [coordinates.NAME]: reference, range (deg; m for a slider,
    whose range, its stroke, is required), description."""
    if cname in r.parameters:     # in angle expressions one of the two would win silently
        raise r.error(f"the coordinate '{cname}' has the name of a parameter of [parameters]; "
                      "rename one of them", c.path)
    if kind == LENGTH:
        lo, hi = c.vector("range", "length")
        ref = c.number("reference", "length")
        if not lo < hi:
            raise r.error("a slider's stroke needs lower < upper (m)", c.key("range"))
        if not lo <= ref <= hi:
            raise r.error(f"the reference {ref:.6g} m lies outside the slider's stroke "
                          f"[{lo:.6g}, {hi:.6g}] m", c.key("reference"))
        return Coordinate(cname, ref, lo, hi, c.string("description", ""), LENGTH)
    lo, hi = (c.vector("range", "angle") if c.has("range") else (-math.pi, math.pi))
    ref = c.number("reference", "angle")
    if not lo < hi or not lo <= ref <= hi:
        raise r.error("needs lower < upper with the reference inside", c.key("range"))
    return Coordinate(cname, ref, lo, hi, c.string("description", ""))


def supply(r: Reader, top: Table) -> SupplyParameters | None:
    """[hydraulics], or None without it; its tables fluid and supply (io/circuit.py)."""
    if not top.has("hydraulics"):
        return None
    h = top.table("hydraulics")
    poly = circuit.polynomial(r, h, "flow_gain_polynomial")
    p_s = None if h.has("supply") else h.number("supply_pressure", "pressure", positive=True)
    p_t = h.number("tank_pressure", "pressure", nonneg=True)
    src = circuit.source(r, h, p_t)
    ls = src is not None and src.kind == "load_sensing"
    if ls and h.has("compensator_dp"):
        raise r.error("is not used on a load-sensing supply: every section meters with the "
                      "pump's margin (flow sharing)", h.key("compensator_dp"))
    dp = (h.number("compensator_dp", "pressure", positive=True)
          if h.has("compensator_dp") else None)
    fl = circuit.fluid(r, h, circuit.highest_pressure(src, p_s))
    density = None if fl else h.number("density", "density", positive=True)
    beta = None if fl else h.number("bulk_modulus", "pressure", positive=True)
    out = SupplyParameters(p_s, p_t, dp, density, beta, poly, fl, src)
    if p_s is not None and dp is not None and p_t + dp >= p_s:
        raise r.error("supply_pressure must exceed tank_pressure + compensator_dp",
                      h.key("supply_pressure"))
    if dp is not None:
        circuit.below_supply(r, out, dp, h.key("compensator_dp"))
    h.done()
    return out


def cylinder_bodies(t: Table) -> tuple[CylinderBody, CylinderBody]:
    """barrel = { mass, com, inertia }, rod = { ... } of a cylinder (massless parts allowed)."""
    parts = []
    for part in ("barrel", "rod"):
        b = t.table(part)
        m, i = b.number("mass", "mass", nonneg=True), b.number("inertia", "inertia", nonneg=True)
        axial = b.number("inertia_axial", "inertia", default=0.0, nonneg=True)
        parts.append(CylinderBody(m, b.number("com", "length", nonneg=True), i, axial))
        b.done()
    return parts[0], parts[1]


def cylinder_hydraulics(r: Reader, t: Table, sup) -> Hydraulics | None:
    """The hydraulic fields of a cylinder (required when [hydraulics] is present): its
    cylinder and friction kinds, the paper's valve written on it or a [valve] table."""
    if sup is None:
        return None
    ls = sup.source is not None and sup.source.kind == "load_sensing"
    valve = circuit.valve(r, t, sup)
    kinds = {"cylinder": CYLINDER_KINDS, "friction": FRICTION_KINDS}
    cyl, fric = (t.string(k, default[0]) for k, default in kinds.items())
    for k, allowed in kinds.items():
        if t.data.get(k, allowed[0]) not in allowed:
            raise r.error(f"must be one of {', '.join(repr(x) for x in allowed)}, found "
                          f"{t.data[k]!r}", t.key(k))
    fields = dict(HYDRAULIC_FIELDS)
    if valve is not None:
        for k in VALVE_FIELDS:
            if t.has(k):
                raise r.error("belongs in the cylinder's [valve] table when it has one",
                              t.key(k))
            del fields[k]
    elif sup.compensator_dp is None and not ls:
        raise r.error("missing required field (the paper's valve written on the cylinder "
                      f"'{t.path.split('.')[-1]}' needs it)", "hydraulics.compensator_dp")
    if fric == "viscous":
        if t.has("coulomb_friction"):
            raise r.error("is a field of friction = \"coulomb_viscous\" or \"stribeck\", "
                          "not of \"viscous\"", t.key("coulomb_friction"))
        del fields["coulomb_friction"]
    v = dict.fromkeys(VALVE_FIELDS + ("coulomb_friction",))
    for k, dim in fields.items():
        v[k] = t.number(k, dim)
        ok, need = admissible(k)
        if not ok(v[k]):
            raise r.error(f"must be {need}, found {t.data[k]!r}", t.key(k))
    extra = {}
    for k, dim in STRIBECK_FIELDS.items():
        if fric != "stribeck":
            if t.has(k):
                raise r.error(f"is a field of friction = \"stribeck\", not of {fric!r}",
                              t.key(k))
            continue
        extra[k] = t.number(k, dim, positive=True)
    if fric == "stribeck" and not extra["static_friction"] >= v["coulomb_friction"]:
        raise r.error("the static (breakaway) friction must be at least the Coulomb "
                      f"friction, {v['coulomb_friction']:.6g} N", t.key("static_friction"))
    hyd = Hydraulics(**v, counterbalance=counterbalance(t) if t.has("counterbalance")
                     else None, valve=valve, cylinder=cyl, friction=fric, extra=extra)
    if cyl == "single_rod" and hyd.area_rod >= hyd.area_cap:
        raise r.error("the rod-side area must be smaller than the cap-side area (a "
                      "double-rod cylinder: cylinder = \"double_rod\")", t.key("area_rod"))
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


def experiment(r: Reader, top: Table, coords, actuators) -> Experiment | None:
    """[experiment], or None without it (``coords``: the Coordinates; an initial value in
    deg, or m for a slider, inside its range). First checks what only the whole circuit
    shows (``circuit_checks``): both file forms read the experiment after the cylinders."""
    cnames = [c.name for c in coords]
    kinds = {c.name: c.kind for c in coords}
    circuit_checks(r, top, actuators)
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
    q0 = np.array([init.number(c, "length" if kinds[c] == LENGTH else "angle")
                   for c in cnames])
    for c, v in zip(coords, q0):
        if c.kind == LENGTH and not c.lower - 1e-12 <= v <= c.upper + 1e-12:
            raise r.error(f"{v:.6g} m lies outside the slider's stroke [{c.lower:.6g}, "
                          f"{c.upper:.6g}] m", init.key(c.name))
    init.done()
    duration = t.number("duration", "time", positive=True)
    sample_period = t.number("sample_period", "time", positive=True)
    if t.has("initial_pressures") == t.has("initial_rod_pressure"):
        raise r.error("give exactly one of initial_rod_pressure (at rest, cap pressures from "
                      "the static balance) and initial_pressures (both chambers)",
                      t.key("initial_rod_pressure"))
    pr0 = (t.number("initial_rod_pressure", "pressure", positive=True)
           if t.has("initial_rod_pressure") else None)
    pressures = velocity = None
    if t.has("initial_pressures"):
        ptab = t.table("initial_pressures")
        caps, rods = [], []
        for a in actuators:
            c = ptab.table(a)
            caps.append(c.number("cap", "pressure", positive=True))
            rods.append(c.number("rod", "pressure", positive=True))
            c.done()
        ptab.done()
        pressures = (np.array(caps), np.array(rods))
    if t.has("initial_velocity"):
        if pressures is None:
            raise r.error("a moving initial state needs both chamber pressures "
                          "(initial_pressures)", t.key("initial_velocity"))
        vtab = t.table("initial_velocity")
        velocity = np.array([vtab.number(c, "velocity" if kinds[c] == LENGTH
                                         else "angular_velocity") for c in cnames])
        vtab.done()
    ps0 = None
    if t.has("initial_supply_pressure"):
        kind = top.data.get("hydraulics", {}).get("supply", {}).get("kind", "constant")
        if kind not in ("pump_relief", "load_sensing"):
            raise r.error("only a supply whose pressure is a state (pump_relief, "
                          "load_sensing) starts from a given pressure",
                          t.key("initial_supply_pressure"))
        ps0 = t.number("initial_supply_pressure", "pressure", positive=True)
    exp = Experiment(inputs, duration, sample_period, q0, pr0, pressures, velocity, ps0)
    t.done()
    return exp


def circuit_checks(r: Reader, top: Table, actuators) -> None:
    """Fields of [hydraulics] that no cylinder uses, and cylinder names that would make
    parameter names ambiguous ("fluid.density")."""
    h = top.data.get("hydraulics")
    if not isinstance(h, dict):
        return
    legacy = [a for a, act in actuators.items()
              if act.hydraulics is not None and act.hydraulics.valve is None]
    for k in ("compensator_dp", "flow_gain_polynomial"):
        if k in h and not legacy:
            raise r.error("is not used: every cylinder has its own [valve] table",
                          f"hydraulics.{k}")
    for k in ("fluid", "supply"):
        if k in h and k in actuators:
            raise r.error(f"a cylinder named '{k}' would share its parameter names with "
                          f"[hydraulics.{k}]; rename it", f"actuators.{k}")
