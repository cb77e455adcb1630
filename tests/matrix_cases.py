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

#: Cells that fail for now (xfail, not strict), with the reason:
#: {(machine or "*", capability): "why"}.
PENDING: dict[tuple[str, str], str] = {
    ("double_rod_crane", "closed loop PI"): "the tuned PI hunts at rest, 1.6 mm peak to peak "
                                            "from t = 2 s (a P-loop limit cycle: also with "
                                            "ki = 0 and no deadband jump, and before issue "
                                            "27; the 1.5 s window hid it)",
}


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
