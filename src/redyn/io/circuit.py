"""The hydraulic circuit of a model file chosen by kind: [hydraulics.fluid],
[hydraulics.supply] and a cylinder's [actuators.NAME.valve] (docs/model-format.md).

Each kind has its own fields and no others: a field of another kind is an error naming
it and the kind it belongs to; an unknown one is a typo (``Table.done``). Values are SI
and checked here; each numeric field becomes a hydraulic parameter named by its path
without the leading table ("fluid.air_fraction", "supply.relief_setting",
"lift.valve.discharge_coefficient", "lift.valve.PA.area").
"""

from __future__ import annotations

import numpy as np

from redyn.errors import ExpressionError, ModelFileError
from redyn.hydraulics.flow_gain import steepest_descent
from redyn.hydraulics.piecewise import check_table
from redyn.hydraulics.rules import highest_pressure as supply_highest
from redyn.io.reader import Reader, Table
from redyn.mechanics.mechanism import Part

FLUID_KINDS = {
    "constant": {"bulk_modulus"},
    "entrained_air": {"bulk_modulus", "air_fraction", "polytropic_exponent",
                      "atmospheric_pressure"},
    "formula": {"law", "pressure_range"},
    "table": {"pressure", "bulk_modulus"},
}
SUPPLY_KINDS = {
    "constant": {"pressure"},
    "pump_relief": {"pump_flow", "relief_setting", "relief_override", "line_volume"},
    "load_sensing": {"margin", "flow_limit", "max_pressure", "line_volume", "regulator_band",
                     "unloading_flow"},
}
SPOOL = {"spool", "spool_bandwidth", "spool_damping"}
VALVE_KINDS = {
    "pressure_compensated": {"valve_gain", "deadband", "gmax_cap", "gmax_rod",
                             "compensator_dp", "flow_gain_polynomial"} | SPOOL,
    "4/3": {"valve_gain", "discharge_coefficient", "PA", "AT", "PB", "BT"} | SPOOL,
    "servo": {"valve_gain", "rated_flow", "rated_pressure_drop", "rated_flow_b"} | SPOOL,
}
EDGES = ("PA", "AT", "PB", "BT")
EDGE_SHAPES = {
    "linear": {"area", "flow_gain", "overlap"},
    "polynomial": {"area", "flow_gain", "overlap", "coefficients"},
    "table": {"x", "area", "flow_gain"},
}
SPOOL_ORDERS = {"none": 0, "first_order": 1, "second_order": 2}


def kind_of(t: Table, kinds: dict, default: str, what: str) -> str:
    """The table's ``kind`` (default ``default``), after rejecting the fields of other
    kinds with an error naming the field and the kind it belongs to."""
    kind = t.string("kind", default)
    if kind not in kinds:
        raise t.reader.error(f"unknown {what} kind {kind!r} (known: "
                             f"{', '.join(repr(k) for k in kinds)})", t.key("kind"))
    foreign(t, kind, kinds, what)
    return kind


def foreign(t: Table, kind: str, kinds: dict, what: str) -> None:
    """Raise for a field of ``t`` that belongs to another kind than ``kind``."""
    for k in t.data:
        if k == "kind" or k in kinds[kind]:
            continue
        owners = [name for name, fields in kinds.items() if k in fields]
        if owners:
            raise t.reader.error(
                f"is a field of the {what} kind{'s' if len(owners) > 1 else ''} "
                f"{', '.join(repr(o) for o in owners)}, not of {kind!r}", t.key(k))


def polynomial(r: Reader, t: Table, key: str) -> tuple[float, ...]:
    """Coefficients c1, c2, ... of p(σ) = c1 σ + c2 σ² + ... with p(1) = 1."""
    poly = t.raw(key, [0.3, 0.5, 0.2])
    if not isinstance(poly, list) or not poly:
        raise r.error("expected a list of polynomial coefficients", t.key(key))
    coeffs = tuple(r.scalar(c, "ratio", f"{t.key(key)}[{i}]") for i, c in enumerate(poly))
    if abs(sum(coeffs) - 1.0) > 1e-9:
        raise r.error(f"the coefficients must sum to 1 (p(1) = 1), found {sum(coeffs):g}",
                      t.key(key))
    sigma, slope = steepest_descent(coeffs)
    if slope < -1e-12:
        raise r.error(f"p(σ) must not decrease on [0, 1] (an opening that closes as the "
                      f"spool opens, or a negative one): p'({sigma:.4g}) = {slope:.4g}",
                      t.key(key))
    return coeffs


def number_list(r: Reader, t: Table, key: str, dimension: str) -> tuple[float, ...]:
    """A list of numbers (or quantities) of one dimension, SI."""
    v = t.raw(key)
    if not isinstance(v, list) or len(v) < 2:
        raise r.error(f"expected a list of at least two values, found {v!r}", t.key(key))
    return tuple(r.scalar(x, dimension, f"{t.key(key)}[{i}]") for i, x in enumerate(v))


def table_pair(r: Reader, t: Table, xkey: str, xdim: str, ykey: str, ydim: str):
    """(xs, ys) of a table written as two lists; xs strictly increasing."""
    xs, ys = number_list(r, t, xkey, xdim), number_list(r, t, ykey, ydim)
    try:
        check_table(xs, ys)
    except ModelFileError as exc:
        raise r.error(exc.reason, t.key(xkey)) from None
    return xs, ys


# -- fluid ---------------------------------------------------------------------------------
def fluid(r: Reader, h: Table, p_max: float) -> Part | None:
    """[hydraulics.fluid], or None; p_max [Pa]: the supply's highest pressure, whose double
    is the default working range [0, 2 p_max] on which a formula law is checked."""
    if not h.has("fluid"):
        return None
    for legacy in ("density", "bulk_modulus"):
        if h.has(legacy):
            raise r.error("is given in [hydraulics.fluid] when that table is present",
                          h.key(legacy))
    t = h.table("fluid")
    kind = kind_of(t, FLUID_KINDS, "constant", "fluid")
    values = {"density": t.number("density", "density", positive=True)}
    data = {}
    if kind in ("constant", "entrained_air"):
        values["bulk_modulus"] = t.number("bulk_modulus", "pressure", positive=True)
    if kind == "entrained_air":
        values["air_fraction"] = t.number("air_fraction", "ratio", nonneg=True)
        if not values["air_fraction"] < 1:
            raise r.error("must lie in [0, 1)", t.key("air_fraction"))
        values["polytropic_exponent"] = t.number("polytropic_exponent", "ratio", default=1.4,
                                                 positive=True)
        data["atmospheric_pressure"] = t.number("atmospheric_pressure", "pressure",
                                                default=1.01325e5, positive=True)
    elif kind == "formula":
        data.update(_law(r, t, p_max))
    elif kind == "table":
        xs, ys = table_pair(r, t, "pressure", "pressure", "bulk_modulus", "pressure")
        if xs[0] < 0:
            raise r.error(f"pressures are absolute and must not be negative, found "
                          f"{xs[0]:.6g} Pa", t.key("pressure"))
        if any(not y > 0 for y in ys):
            raise r.error("every bulk modulus of the table must be positive, found "
                          f"{min(ys):.6g} Pa", t.key("bulk_modulus"))
        data.update(pressures=xs, values=ys)
    t.done()
    return Part(kind, values, data)


def _law(r: Reader, t: Table, p_max: float) -> dict:
    """The formula law and its range, checked finite and > 0 on 401 points of the range."""
    text = t.string("law")
    if "p" in r.parameters:      # the law's variable would clash with it
        raise r.error("is the name of the pressure p of the [hydraulics.fluid] law; rename "
                      "the parameter", "parameters.p")
    law = r.expression(text, t.key("law"), ("p",))
    if t.has("pressure_range"):
        lo, hi = t.vector("pressure_range", "pressure")
        if not (0 <= lo < hi):
            raise r.error("needs 0 <= lower < upper [Pa]", t.key("pressure_range"))
    else:
        lo, hi = 0.0, 2 * p_max
    p = np.linspace(lo, hi, 401)
    try:
        beta = law.evaluate(p=p, **r.parameters)
    except ExpressionError as exc:
        raise r.error(str(exc), t.key("law")) from None
    if not np.all(beta > 0):
        k = int(np.argmax(~(beta > 0)))
        raise r.error(f"gives a non-positive bulk modulus ({beta[k]:.6g} Pa) at p = "
                      f"{p[k] / 1e6:.6g} MPa, inside the working range [{lo / 1e6:.6g}, "
                      f"{hi / 1e6:.6g}] MPa", t.key("law"))
    return {"law": text, "p_min": lo, "p_max": hi, "constants": dict(r.parameters)}


# -- supply --------------------------------------------------------------------------------
def source(r: Reader, h: Table, p_tank: float) -> Part | None:
    """[hydraulics.supply], or None (then [hydraulics] supply_pressure is the supply)."""
    if not h.has("supply"):
        return None
    if h.has("supply_pressure"):
        raise r.error("is given as [hydraulics.supply] pressure when that table is present",
                      h.key("supply_pressure"))
    t = h.table("supply")
    kind = kind_of(t, SUPPLY_KINDS, "constant", "supply")
    v = {}
    if kind == "constant":
        v["pressure"] = t.number("pressure", "pressure", positive=True)
        _above(r, t, "pressure", v["pressure"], p_tank)
    elif kind == "pump_relief":
        v["pump_flow"] = t.number("pump_flow", "flow", positive=True)
        v["relief_setting"] = t.number("relief_setting", "pressure", positive=True)
        _above(r, t, "relief_setting", v["relief_setting"], p_tank)
        v["relief_override"] = t.number("relief_override", "pressure", default=1.0e6,
                                        positive=True)
        v["line_volume"] = t.number("line_volume", "volume", positive=True)
    else:
        v["margin"] = t.number("margin", "pressure", positive=True)
        v["flow_limit"] = t.number("flow_limit", "flow", positive=True)
        v["max_pressure"] = t.number("max_pressure", "pressure", positive=True)
        _above(r, t, "max_pressure", v["max_pressure"], p_tank + v["margin"])
        v["line_volume"] = t.number("line_volume", "volume", positive=True)
        v["regulator_band"] = t.number("regulator_band", "pressure", default=2.0e5,
                                       positive=True)
        v["unloading_flow"] = t.number("unloading_flow", "flow", positive=True,
                                       default=v["flow_limit"] / 10)
    t.done()
    return Part(kind, v)


def _above(r: Reader, t: Table, key: str, value: float, floor: float) -> None:
    if not value > floor:
        raise r.error(f"must exceed {floor / 1e6:.6g} MPa (the tank pressure"
                      f"{' plus the margin' if key == 'max_pressure' else ''}), found "
                      f"{value / 1e6:.6g} MPa", t.key(key))


def highest_pressure(part: Part | None, supply_pressure: float | None) -> float:
    """The supply's highest pressure [Pa] (``hydraulics.rules.highest_pressure``)."""
    return supply_pressure if part is None else supply_highest(part.kind, part.values.get)


def below_supply(r: Reader, sup, dp: float, field: str) -> None:
    """Raise for a compensator pressure difference dp [Pa] the supply cannot give: the
    supply's highest pressure minus the tank pressure must exceed it."""
    hi = highest_pressure(sup.source, sup.supply_pressure)
    if hi is not None and not hi - sup.tank_pressure > dp:
        raise r.error(f"must be below the supply's highest pressure ({hi / 1e6:.6g} MPa) "
                      f"minus the tank pressure ({sup.tank_pressure / 1e6:.6g} MPa), found "
                      f"{dp / 1e6:.6g} MPa", field)


def check_initial_state(mech) -> None:
    """The [experiment]'s pressures against the supply: the chamber pressures and the
    supply line's at most the supply's highest pressure. ModelFileError naming the field."""
    exp, sup = mech.experiment, mech.supply
    if exp is None or sup is None:
        return
    hi = highest_pressure(sup.source, sup.supply_pressure)
    where = "the supply's highest pressure"
    if exp.initial_pressures is not None:
        for side, values in zip(("cap", "rod"), exp.initial_pressures):
            for a, p in zip(mech.actuators, values):
                if p > hi:
                    raise ModelFileError(f"{p / 1e6:.6g} MPa lies above {where}, "
                                         f"{hi / 1e6:.6g} MPa", mech.source,
                                         f"experiment.initial_pressures.{a}.{side}")
    ps = exp.initial_supply_pressure
    if ps is not None and not sup.tank_pressure <= ps <= hi:
        raise ModelFileError(f"{ps / 1e6:.6g} MPa lies outside [tank pressure, {where}] = "
                             f"[{sup.tank_pressure / 1e6:.6g}, {hi / 1e6:.6g}] MPa",
                             mech.source, "experiment.initial_supply_pressure")
    if exp.initial_rod_pressure is not None and exp.initial_rod_pressure > hi:
        raise ModelFileError(f"{exp.initial_rod_pressure / 1e6:.6g} MPa lies above {where}, "
                             f"{hi / 1e6:.6g} MPa", mech.source, "experiment.initial_rod_pressure")


# -- valve ---------------------------------------------------------------------------------
def valve(r: Reader, t: Table, sup) -> Part | None:
    """[actuators.NAME.valve], or None (then the paper's valve is written on the cylinder);
    sup: the SupplyParameters of [hydraulics]."""
    if not t.has("valve"):
        return None
    load_sensing = sup.source is not None and sup.source.kind == "load_sensing"
    v = t.table("valve")
    kind = kind_of(v, VALVE_KINDS, "pressure_compensated", "valve")
    values = {"valve_gain": v.number("valve_gain", "gain", positive=True)}
    data = {}
    if kind == "pressure_compensated":
        values["deadband"] = v.number("deadband", "ratio", default=0.0, nonneg=True)
        if not values["deadband"] < 1:
            raise r.error("must lie in [0, 1)", v.key("deadband"))
        for k in ("gmax_cap", "gmax_rod"):
            values[k] = v.number(k, "area", positive=True)
        if load_sensing and v.has("compensator_dp"):
            raise r.error("is not used on a load-sensing supply: every section meters with "
                          "the pump's margin (flow sharing)", v.key("compensator_dp"))
        if not load_sensing:
            values["compensator_dp"] = v.number("compensator_dp", "pressure", positive=True)
            below_supply(r, sup, values["compensator_dp"], v.key("compensator_dp"))
        data["flow_gain_polynomial"] = polynomial(r, v, "flow_gain_polynomial")
    elif kind == "4/3":
        edges = {e: _edge(r, v, e) for e in EDGES}
        data["edges"] = {e: d for e, (_, d) in edges.items()}
        if any(d["form"] == "area" for d in data["edges"].values()):
            cd = v.number("discharge_coefficient", "ratio", positive=True)
            if not cd <= 1:
                raise r.error(f"must lie in (0, 1], found {cd!r}",
                              v.key("discharge_coefficient"))
            values["discharge_coefficient"] = cd
        elif v.has("discharge_coefficient"):
            raise r.error("is not used: every edge is given by its flow gain",
                          v.key("discharge_coefficient"))
        for e, (vals, _) in edges.items():
            values.update({f"{e}.{k}": x for k, x in vals.items()})
    else:
        values["rated_flow"] = v.number("rated_flow", "flow", positive=True)
        values["rated_pressure_drop"] = v.number("rated_pressure_drop", "pressure",
                                                 positive=True)
        if v.has("rated_flow_b"):
            values["rated_flow_b"] = v.number("rated_flow_b", "flow", positive=True)
    order = _spool(r, v, values)
    data["spool_order"] = order
    v.done()
    return Part(kind, values, data)


def _spool(r: Reader, v: Table, values: dict) -> int:
    name = v.string("spool", "none")
    if name not in SPOOL_ORDERS:
        raise r.error(f"must be one of {', '.join(repr(k) for k in SPOOL_ORDERS)}, found "
                      f"{name!r}", v.key("spool"))
    order = SPOOL_ORDERS[name]
    for k in ("spool_bandwidth", "spool_damping"):
        if v.has(k) and (order == 0 or (order == 1 and k == "spool_damping")):
            owners = '"second_order"' + ('' if k == "spool_damping" else ' or "first_order"')
            raise r.error(f"is a field of spool = {owners}, not of spool = {name!r}",
                          v.key(k))
    if order:
        values["spool_bandwidth"] = v.number("spool_bandwidth", "frequency", positive=True)
    if order == 2:
        values["spool_damping"] = v.number("spool_damping", "ratio", default=0.7,
                                           nonneg=True)
    return order


def _edge(r: Reader, v: Table, name: str) -> tuple[dict, dict]:
    """(values, data) of one metering edge (an inline table of the valve)."""
    e = v.table(name)
    shape = e.string("shape", "linear")
    if shape not in EDGE_SHAPES:
        raise r.error(f"unknown edge shape {shape!r} (known: "
                      f"{', '.join(repr(k) for k in EDGE_SHAPES)})", e.key("shape"))
    foreign(Table(r, {k: x for k, x in e.data.items() if k != "shape"}, e.path), shape,
            EDGE_SHAPES, "edge shape")
    given = [k for k in ("area", "flow_gain") if e.has(k)]
    if len(given) != 1:
        raise r.error("needs exactly one of 'area' (m², with the valve's "
                      "discharge_coefficient) and 'flow_gain' (m³/(s Pa^0.5))",
                      e.key(given[1] if given else "area"))
    form = given[0]
    dim = "area" if form == "area" else "flow_gain"
    values, data = {}, {"shape": shape, "form": form}
    if shape == "table":
        xs, ys = table_pair(r, e, "x", "ratio", form, dim)
        if any(y < 0 for y in ys):
            raise r.error(f"must not be negative, found {min(ys):.6g}", e.key(form))
        if not max(ys) > 0:
            raise r.error("the edge never opens: every value is zero", e.key(form))
        data.update(x=xs, y=ys)
    else:
        values[form] = e.number(form, dim)
        if not values[form] > 0:
            raise r.error(f"must be positive, found {e.data[form]!r}", e.key(form))
        values["overlap"] = e.number("overlap", "ratio", default=0.0)
        if not -1 < values["overlap"] < 1:
            raise r.error("must lie in (-1, 1) (a fraction of the spool stroke; negative: "
                          "underlap)", e.key("overlap"))
        if shape == "polynomial":
            data["coefficients"] = polynomial(r, e, "coefficients")
    e.done()
    return values, data
