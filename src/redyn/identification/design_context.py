"""What a designed experiment is about, beside its plan: the voltage limit against the
valves' deadbands, the rest state the plan starts from, the circuit it was designed for and
the model's name or file as a command is given it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from redyn.errors import InputError
from redyn.hydraulics.valve_numbers import valve_numbers
from redyn.identification.design_limits import DesignLimits
from redyn.identification.plan import PlanModel
from redyn.mechanics.model import Model
from redyn.plant.system import SystemOptions


def check_voltage(pm: PlanModel, voltage: np.ndarray, limits: DesignLimits) -> None:
    """Every cylinder's voltage limit opens its valve beyond the deadband."""
    pars = dict(zip(pm.system.parameter_names, pm.p_nominal))
    pars.update(valve_numbers(pm.model.mechanism, pars, pm.system.options))
    shut = [(a, pars[f"{a}.deadband"] / pars[f"{a}.valve_gain"])
            for j, a in enumerate(pm.model.actuator_names)
            if voltage[j] <= pars[f"{a}.deadband"] / pars[f"{a}.valve_gain"] * (1 + 1e-9)]
    if shut:
        raise InputError(f"limits: a voltage limit of {limits.voltage:g} V (--voltage) lies "
                         "inside the deadband of " + ", ".join(
                             f"'{a}' (opens beyond {v:.4g} V)" for a, v in shut)
                         + ": no level would move the machine")


def plan_start(pm: PlanModel, planner: PlanModel, lim, margin: float) -> str:
    """The rest state the plan starts from, in words: the model's (within the limits), or,
    when one of its chambers lies outside them, each cylinder's lower chamber raised to a
    back pressure (``PlanModel.hold_with_back_pressure``) and the other from the balance."""
    p_cap, p_rod = pm.rest_pressures()
    lo = lim["pressure_floor"] + margin
    hi = lim["pressure_ceiling"] - margin
    acts = pm.model.actuator_names

    def words(pc, pr):
        return ", ".join(f"{a} {c / 1e6:.3g}/{r / 1e6:.3g} MPa" for a, c, r in zip(acts, pc, pr))
    if np.all((p_cap >= lo) & (p_rod >= lo) & (p_cap <= hi) & (p_rod <= hi)):
        return (f"at rest in static balance, as every command starts (plant/initial_state"
                f".py; cap/rod {words(p_cap, p_rod)})")
    back = np.maximum(p_rod, lo + margin)
    before = words(p_cap, p_rod)
    for plan in {id(pm): pm, id(planner): planner}.values():
        plan.hold_with_back_pressure(back)
    p_cap, p_rod = pm.rest_pressures()
    if not np.all((p_cap >= lo) & (p_rod >= lo) & (p_cap <= hi) & (p_rod <= hi)):
        raise InputError(f"no rest state within the pressure limits: holding the machine "
                         f"needs cap/rod {words(p_cap, p_rod)}, outside "
                         f"{lo / 1e6:.3g}..{hi / 1e6:.3g} MPa (--pressure-floor, "
                         "--pressure-ceiling)")
    return (f"at rest with each lower chamber at a back pressure (cap/rod "
            f"{words(p_cap, p_rod)}): the model's start ({before}) has a chamber outside "
            f"{lo / 1e6:.3g}..{hi / 1e6:.3g} MPa")


def model_reference(model: Model) -> str:
    """The built-in name of the model, or its file: what a command is given."""
    from redyn.io.load import builtin_models, model_path

    source = model.mechanism.source
    if model.name in builtin_models() and source and Path(model_path(model.name)) == Path(source):
        return model.name
    return str(source or model.name)


def circuit_description(model: Model, options: SystemOptions | None) -> str:
    """The valves, spools and supply a design uses, in words."""
    parts = []
    for name, act in model.mechanism.actuators.items():
        h = act.hydraulics
        valve = ("the paper's valve (eq. 32)" if h.valve is None else
                 f"{h.valve.kind} valve")
        order = h.spool_order
        if options is not None and options.spool is not None:
            spool = (f"spool {options.spool.natural_frequency / (2 * math.pi):.3g} Hz, "
                     f"damping {options.spool.damping:.3g}")
        elif order:
            bw = h.valve.values.get("spool_bandwidth")
            spool = (f"{'first' if order == 1 else 'second'}-order spool"
                     + (f" {bw:.3g} Hz" if bw else ""))
        else:
            spool = "no spool dynamics"
        parts.append(f"{name}: {valve}, {spool}")
    supply = model.mechanism.supply
    source = getattr(supply, "source", None)
    pressure = (source.values.get("pressure") if source is not None else
                getattr(supply, "supply_pressure", None))
    kind = (f"{source.kind} supply" if source is not None else "constant supply") + (
        f" {pressure / 1e6:.3g} MPa" if pressure else "")
    fluid = getattr(supply, "fluid", None)
    return "; ".join(parts) + f"; {kind}" + (f"; {fluid.kind} fluid" if fluid else "")
