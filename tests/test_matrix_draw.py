"""The capability matrix (issue 22), group 'draw': every machine × these capabilities,
each cell a check of the result (tests/matrix_cells.py)."""

from __future__ import annotations

import pytest
from matrix_cases import cases, check


@pytest.mark.parametrize(("machine", "capability"), cases("draw"))
def test_cell(machine, capability, tmp_path):
    check(machine, capability, tmp_path)
