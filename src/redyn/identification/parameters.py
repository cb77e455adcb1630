"""The parameters identified by default, their typical sizes and bounds.
"""

from __future__ import annotations

import numpy as np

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
           "density": 1e3, "static_friction": 1e3, "stribeck_velocity": 1e-2,
           "discharge_coefficient": 0.6, "area": 1e-5, "flow_gain": 1e-7, "overlap": 0.05,
           "rated_flow": 1e-3, "rated_flow_b": 1e-3, "rated_pressure_drop": 7e6,
           "spool_bandwidth": 20.0, "spool_damping": 0.7, "air_fraction": 0.01,
           "polytropic_exponent": 1.4, "pressure": 1e7, "pump_flow": 1e-3,
           "relief_setting": 1e7, "relief_override": 1e6, "line_volume": 1e-3, "margin": 2e6,
           "flow_limit": 1e-3, "max_pressure": 2e7, "regulator_band": 2e5,
           # inertial parameters (mechanics/inertial.py): a payload of a tonne, a metre
           "mass": 1e3, "inertia": 1e2, "com": 1.0, "com_x": 1.0, "com_y": 1.0,
           "com_z": 1.0, "inertia_axial": 1.0,
           **{f"inertia_{k}": 1e2 for k in ("xx", "yy", "xy", "xz", "yz")}}

#: Inertial kinds that are signed positions: bounds nominal ± COM_RANGE (m).
COM_KINDS = ("com", "com_x", "com_y", "com_z")
COM_RANGE = 0.5


def parameter_kind(name: str) -> str:
    return name.split(".")[-1]


def default_parameters(model: Model) -> list[str]:
    """V01, V02, C_t, F_c, β of every cylinder: ["lift.dead_volume_cap", ...] (those the
    model has: a cylinder with viscous friction has no F_c)."""
    from redyn.plant.system import nominal_parameters

    known = nominal_parameters(model)
    return [f"{a}.{k}" for a in model.actuator_names for k in DEFAULT_KINDS
            if f"{a}.{k}" in known]


#: Bounds a parameter kind can never leave (mechanics.mechanism.admissible), closed:
#: the fitted value must stay admissible.
LIMITS = {"discharge_coefficient": (0.0, 1.0), "air_fraction": (0.0, 0.99),
          "deadband": (0.0, 0.99), "overlap": (-0.99, 0.99)}


def default_bounds(name: str, nominal: float) -> tuple[float, float]:
    """[0.3, 3] × nominal (an overlap: nominal ± 0.1; a com: nominal ± 0.5 m; a zero
    nominal, a payload's mass: [0, 10 × typical]), within the kind's limits (a discharge
    coefficient at most 1); the leakage [0, 10 × nominal + 1e-13] (it may vanish)."""
    kind = parameter_kind(name)
    typical = TYPICAL.get(kind, 1.0)
    if kind == "leakage":
        return 0.0, 10.0 * nominal + typical
    if kind == "overlap":
        lo, hi = nominal - 0.1, nominal + 0.1
    elif kind in COM_KINDS:
        lo, hi = nominal - COM_RANGE, nominal + COM_RANGE
    elif kind in ("inertia_xy", "inertia_xz", "inertia_yz"):     # signed tensor entries
        lo, hi = nominal - 3.0 * max(abs(nominal), typical), nominal + 3.0 * max(
            abs(nominal), typical)
    elif nominal == 0:
        lo, hi = 0.0, 10.0 * typical
    else:
        lo, hi = sorted((0.3 * nominal, 3.0 * nominal))
    low, high = LIMITS.get(kind, (-np.inf, np.inf))
    return max(lo, low), min(hi, high)
