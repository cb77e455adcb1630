"""The names of the hydraulic parameters of a Mechanism (the entries of p).

Parameter names are the fields' paths in the file without the leading table: the paper's
circuit keeps its names ("bulk_modulus", "lift.leakage"), a part chosen by kind adds
"fluid.<field>", "supply.<field>" and "<cylinder>.valve.<field>" ("lift.valve.PA.area").
"""

from __future__ import annotations

from redyn.errors import InputError

ACTUATOR_PARAMETERS = ("dead_volume_cap", "dead_volume_rod", "leakage", "coulomb_friction",
                       "viscous_friction", "gmax_cap", "gmax_rod", "valve_gain", "deadband")
CIRCUIT_PARAMETERS = ("bulk_modulus", "supply_pressure", "tank_pressure", "compensator_dp",
                      "density")
# Named "<cylinder>.counterbalance.<field>" for a cylinder with a counterbalance valve.
COUNTERBALANCE_PARAMETERS = ("setting", "pilot_ratio", "area", "opening_band")


def hydraulic_parameters(mech) -> dict[str, float]:
    """The hydraulic parameters of a Mechanism by name, in the order of p."""
    if mech.supply is None or any(a.hydraulics is None for a in mech.actuators.values()):
        raise InputError(f"model '{mech.name}' has no [hydraulics] section: it can be "
                         "analysed but not simulated with its drives")
    sup = mech.supply
    out = {k: float(getattr(sup, k)) for k in CIRCUIT_PARAMETERS
           if getattr(sup, k) is not None}
    for prefix, part in (("fluid", sup.fluid), ("supply", sup.source)):
        if part is not None:
            out.update({f"{prefix}.{k}": float(v) for k, v in part.values.items()})
    for name, act in mech.actuators.items():
        h = act.hydraulics
        out.update({f"{name}.{k}": float(getattr(h, k)) for k in ACTUATOR_PARAMETERS
                    if getattr(h, k) is not None})
        out.update({f"{name}.{k}": float(v) for k, v in h.extra.items()})
        if h.valve is not None:
            out.update({f"{name}.valve.{k}": float(v) for k, v in h.valve.values.items()})
        cb = h.counterbalance
        for k in COUNTERBALANCE_PARAMETERS if cb is not None else ():
            out[f"{name}.counterbalance.{k}"] = float(getattr(cb, k))
    return out


def valve_gain_name(mech, cylinder: str) -> str:
    """The name of cylinder's valve gain k_v [1/V]: "lift.valve_gain" (the paper's valve
    written on the cylinder) or "lift.valve.valve_gain" (a [valve] table, every kind)."""
    h = mech.actuators[cylinder].hydraulics
    return f"{cylinder}.valve_gain" if h.valve is None else f"{cylinder}.valve.valve_gain"
