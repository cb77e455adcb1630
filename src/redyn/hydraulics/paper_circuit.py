"""Whether a Mechanism's circuit is the paper's: for the exports and commands that know
only the paper's circuit (the FMU, the control layer's inverse models), which refuse the
rest by name."""

from __future__ import annotations


def beyond_the_paper(mech) -> str | None:
    """What of the circuit goes beyond the paper's (a part chosen by kind, a friction kind,
    an initial state other than rest), or None: for exports that know only the paper's."""
    sup, exp = mech.supply, mech.experiment
    if sup.fluid is not None or sup.source is not None:
        return "[hydraulics.fluid]" if sup.fluid is not None else "[hydraulics.supply]"
    for name, act in mech.actuators.items():
        h = act.hydraulics
        if h.valve is not None:
            return f"[actuators.{name}.valve]"
        if h.friction != "coulomb_viscous":
            return f"actuators.{name}.friction = {h.friction!r}"
    if exp is not None and exp.initial_rod_pressure is None:
        return "experiment.initial_pressures"
    return None
