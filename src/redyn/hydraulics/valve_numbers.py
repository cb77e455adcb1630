"""The valve gain and the deadband of every cylinder's valve as built, whatever its kind:
for the built-in controllers' deadband compensation and input limits, and the experiment
design's input levels."""

from __future__ import annotations

from redyn.hydraulics import build
from redyn.hydraulics.opening import opening_point
from redyn.hydraulics.valve import PressureCompensatedValve
from redyn.hydraulics.valve_4_3 import ProportionalValve43


def valve_numbers(mech, par, options) -> dict[str, float]:
    """{"<cylinder>.valve_gain": k_v [1/V], "<cylinder>.deadband": x0 [-]} of every valve of
    the Mechanism built on the numbers par (name -> float) with SystemOptions options: a
    compensated valve's deadband, a 4/3 valve's smaller opening point of its meter-in edges
    (P->A, P->B), 0 for a critically centred servo valve."""
    oil = build.fluid(mech.supply, par)
    out = {}
    for name, act in mech.actuators.items():
        v = build.drive(name, act, mech.supply, par, oil, options).valve
        inner = getattr(v, "valve", v)          # a counterbalanced valve: the valve in it
        if isinstance(inner, PressureCompensatedValve):
            x0 = float(inner.gain_cap.deadband)
        elif isinstance(inner, ProportionalValve43):
            x0 = min(opening_point(inner.opening_PA), opening_point(inner.opening_PB))
        else:
            x0 = 0.0
        out[f"{name}.valve_gain"], out[f"{name}.deadband"] = float(v.valve_gain), x0
    return out
