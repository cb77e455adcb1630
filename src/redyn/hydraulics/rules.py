"""Rules between hydraulic parameters (name -> float, as ``names.hydraulic_parameters``),
checked whenever a parameter vector is made (``HydraulicSystem.parameter_vector``)."""

from __future__ import annotations

from redyn.errors import InputError
from redyn.hydraulics.pump_relief import PumpReliefSupply


def check_values(mech, values) -> None:
    """Raise InputError when values (name -> float) break a rule between parameters."""
    pt = values["tank_pressure"]
    if ("supply_pressure" in values and "compensator_dp" in values
            and values["supply_pressure"] <= pt + values["compensator_dp"]):
        raise InputError(
            "supply_pressure must exceed tank_pressure + compensator_dp, got "
            f"{values['supply_pressure']:.6g} Pa <= {pt:.6g} + "
            f"{values['compensator_dp']:.6g} Pa")
    floor = {"supply_pressure": pt, "supply.pressure": pt, "supply.relief_setting": pt,
             "supply.max_pressure": pt + values.get("supply.margin", 0.0)}
    for k, lo in floor.items():
        if k in values and not values[k] > lo:
            raise InputError(f"{k} must exceed {lo:.6g} Pa (tank pressure"
                             f"{' + margin' if k.endswith('max_pressure') else ''}), got "
                             f"{values[k]:.6g} Pa")
    ps = highest_supply_pressure(mech.supply, values)
    for k in ["compensator_dp"] + [f"{a}.valve.compensator_dp" for a in mech.actuators]:
        dp = values.get(k)
        if dp is not None and ps is not None and not ps > pt + dp:
            raise InputError(f"{k} must be below the supply's highest pressure "
                             f"({ps:.6g} Pa) minus the tank pressure ({pt:.6g} Pa), got "
                             f"{dp:.6g} Pa")
    for name in mech.actuators:
        fs = values.get(f"{name}.static_friction")
        if fs is not None and fs < values[f"{name}.coulomb_friction"]:
            raise InputError(f"{name}.static_friction must be at least {name}.coulomb_friction,"
                             f" got {fs:.6g} N < {values[f'{name}.coulomb_friction']:.6g} N")


def highest_pressure(kind: str, field) -> float | None:
    """The highest pressure [Pa] a supply of ``kind`` reaches, from field(name) -> its
    value: the constant P_s, the relief's full-flow pressure (pump_relief) or the cut-off
    (load_sensing)."""
    if kind == "pump_relief":
        return PumpReliefSupply(field("pump_flow"), field("relief_setting"),
                                field("relief_override"), field("line_volume"),
                                0.0).highest_pressure()
    return field("pressure") if kind == "constant" else field("max_pressure")


def highest_supply_pressure(sup, values) -> float | None:
    """``highest_pressure`` of the supply ``sup`` with the parameter values (name -> float)."""
    ps = values.get("supply_pressure", values.get("supply.pressure"))
    if ps is not None or sup.source is None:
        return ps
    return highest_pressure(sup.source.kind, lambda k: values.get(f"supply.{k}"))
