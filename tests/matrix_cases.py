"""The capability matrix as tests (tests/test_matrix_*.py): the cells of
``matrix_cells`` as pytest parameters, the cells a colleague's branch is fixing marked
xfail (``PENDING``), and ``check``: ok, or refused only where meaningless."""

from __future__ import annotations

import os

from matrix_cells import GROUPS, machines, meaningless, run_cell

#: FMI 3 builds a second FMU per machine (30-90 s of compiling each on two shared cores):
#: CI runs it on these machines, ``REDYN_MATRIX=full`` (and tests/matrix_table.py) on all.
FMI3_IN_CI = ("forging_manipulator", "counterbalance_boom")
FULL = os.environ.get("REDYN_MATRIX") == "full"

#: Cells a colleague's branch is fixing today (issue 22): expected to fail until merged.
#: {(machine or "*", capability): "<branch>: what"}; the integrator removes them.
_UNDER = ("luffing_boom", "rope_crane")
_CONTROL = {
    **{(m, c): "control: closed loops, trim, feedforward of underactuated machines (joint "
       "space)" for m in _UNDER for c in ("closed loop PI", "closed loop model-based",
                                          "closed loop Python", "trim + linearize",
                                          "feedforward")},
    **{("excavator_arm", c): "control: trim finds no operating point at rest (a robust "
       "solve)" for c in ("closed loop PI", "closed loop model-based",
                          "closed loop Python", "trim + linearize")},
    **{("load_sensing_arm", c): "control: the closed loop drops the file's "
       "initial_pressures; trim/feedforward refuse a supply with a state"
       for c in ("closed loop PI", "closed loop model-based", "closed loop Python",
                 "trim + linearize", "feedforward")},
    **{("knuckle_crane", c): "control: PI rings; trim/feedforward refuse pump supplies, "
       "4/3 valves and spools" for c in ("closed loop PI", "closed loop model-based",
                                         "trim + linearize", "feedforward")},
    **{("counterbalance_boom", c): "control: trim/feedforward cannot invert a "
       "counterbalance valve" for c in ("closed loop model-based", "trim + linearize",
                                        "feedforward")},
    **{("double_rod_crane", c): "control: PI oscillates; servo valves and spool dynamics "
       "refused by trim/feedforward" for c in ("closed loop PI", "closed loop model-based",
                                              "trim + linearize", "feedforward")},
    **{("crane_circuit", c): "control: PI/model-based oscillate; trim refuses 4/3 valves"
       for c in ("closed loop PI", "closed loop model-based", "trim + linearize")},
    ("excavator", "closed loop PI"): "control: the fixed PI leaves 4 mm after 0.9 s "
                                     "(gains tuned on the forging manipulator)",
}
_FMU = {(m, c): "fmu: the FMU export knows the paper's circuit only" for m in
        ("knuckle_crane", "load_sensing_arm", "double_rod_crane", "rope_crane",
         "crane_circuit") for c in ("FMU 2 CS", "FMU 2 ME", "FMU 3 CS", "FMU 3 ME")}
_SURFACES = {
    **{(m, "design-experiment"): "surfaces: design-experiment ignores initial_pressures "
       "('has no [experiment]')" for m in ("knuckle_crane", "load_sensing_arm",
                                          "crane_circuit")},
    ("excavator", "design-experiment"): "surfaces: no feasible plan past segment 1 at the "
                                        "default limits",
    **{(m, "design-experiment"): "surfaces: design of underactuated machines" for m in _UNDER},
    ("counterbalance_boom", "workspace"): "surfaces: a one-coordinate machine's working "
                                          "range is a curve: draw it instead of refusing",
}
#: The slewing machine (issue 26, branch spatial): refused with a message naming the swing.
_SLEWING = {
    ("slewing_excavator", "equations"): "spatial: the printer writes planar terms only (no "
                                        "rotation of the slew, no full inertia tensors)",
    **{("slewing_excavator", c): "spatial: the FMU's variable table has no swing drive (its "
       "motor parameters, rad and N m outputs)" for c in ("FMU 2 CS", "FMU 2 ME", "FMU 3 CS",
                                                          "FMU 3 ME")},
}
PENDING: dict[tuple[str, str], str] = {**_CONTROL, **_FMU, **_SURFACES, **_SLEWING}


def pending(name: str, capability: str) -> str | None:
    return PENDING.get((name, capability)) or PENDING.get(("*", capability))


def cases(group: str) -> list:
    """pytest parameters (machine, capability) of a group, the pending ones xfail."""
    import pytest

    out = []
    for name in machines():
        for cap in GROUPS[group]:
            why = pending(name, cap)
            marks = [pytest.mark.xfail(strict=False, reason=why)] if why else []
            if cap.startswith("FMU 3") and name not in FMI3_IN_CI and not FULL:
                marks.append(pytest.mark.skip(reason="FMI 3 of every machine: "
                                              "REDYN_MATRIX=full (the CI time budget)"))
            out.append(pytest.param(name, cap, marks=marks, id=f"{name}-{cap}"))
    return out


def check(name: str, capability: str, work) -> None:
    """The cell as a test: ok, or refused only where meaningless (with a message saying
    why); a wrong result fails with what is wrong."""
    import pytest

    if capability == "MJCF":
        pytest.importorskip("mujoco")
    if capability.startswith("FMU"):
        pytest.importorskip("fmpy")
    status, why = run_cell(name, capability, work)
    if status == "refused":
        assert meaningless(name, capability, why), f"refused: {why}"
    assert status != "broken", why
