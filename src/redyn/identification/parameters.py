"""The parameters identified by default, their typical sizes and bounds.
"""

from __future__ import annotations

from redyn.mechanics.model import Model

#: The per-cylinder parameters identified by default (paper section V.B): V01, V02, C_t,
#: F_c, β, the ones the synthetic rig perturbs.
DEFAULT_KINDS = ("dead_volume_cap", "dead_volume_rod", "leakage", "coulomb_friction",
             "viscous_friction")


#: Typical magnitudes, used to normalize a parameter whose nominal value is 0.
TYPICAL = {"dead_volume_cap": 1e-3, "dead_volume_rod": 1e-3, "leakage": 1e-13,
           "coulomb_friction": 1e3, "viscous_friction": 1e4, "gmax_cap": 1e-5,
           "gmax_rod": 1e-5, "valve_gain": 0.1, "deadband": 0.1, "bulk_modulus": 1e9,
           "supply_pressure": 1e7, "tank_pressure": 1e5, "compensator_dp": 1e6,
           "density": 1e3}


def parameter_kind(name: str) -> str:
    return name.split(".")[-1]


def default_parameters(model: Model) -> list[str]:
    """V01, V02, C_t, F_c, β of every cylinder: ["lift.dead_volume_cap", ...]."""
    return [f"{a}.{k}" for a in model.actuator_names for k in DEFAULT_KINDS]


def default_bounds(name: str, nominal: float) -> tuple[float, float]:
    """[0.3, 3] × nominal; the leakage [0, 10 × nominal + 1e-13] (it may vanish)."""
    kind = parameter_kind(name)
    typical = TYPICAL.get(kind, 1.0)
    if kind == "leakage":
        return 0.0, 10.0 * nominal + typical
    if nominal == 0:
        return 0.0, 10.0 * typical
    lo, hi = sorted((0.3 * nominal, 3.0 * nominal))
    return lo, hi
