"""``redyn equations`` of a machine with a payload of some mass (tests/data/palletizer.toml,
200 kg on the upper arm): the payload's mass is a symbol m_P in the parameter table and the
formulas (it was folded into bare numbers, "D_1,11 = 512 + ...", that no table explained),
and the printed terms still evaluate to the library, at the file's mass and at another."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_equations import compare_with_library, states

import redyn
from redyn.export.latex import equations_latex, explicit_equations

FILE = Path(__file__).parent / "data" / "palletizer.toml"


@pytest.fixture(scope="module")
def palletizer():
    model = redyn.load_model(FILE)
    return model, explicit_equations(model)


def test_the_payload_is_a_named_parameter(palletizer):
    model, eq = palletizer
    assert eq.parameters["m_P"] == (200.0, "kg", "payload on upper at T")
    tex = equations_latex(model, eq)
    assert r"$m_{P}$ & payload on upper at T & 200 & kg" in tex
    assert "512" not in tex and "m_{P}" in tex.split(r"\section")[1]


def test_the_printed_terms_with_the_payload_are_the_librarys(palletizer, tmp_path):
    model, eq = palletizer
    for q, qdot in list(states(model, 3))[:4]:
        compare_with_library(model, eq.evaluate(q, qdot), q, qdot, "payload")
    heavy = tmp_path / "heavy.toml"
    heavy.write_text(FILE.read_text().replace('point = "T"\nmass = 200.0',
                                              'point = "T"\nmass = 500.0', 1))
    other = redyn.load_model(heavy)
    for q, qdot in list(states(model, 4))[:3]:
        values = eq.evaluate(q, qdot, values={"m_P": 500.0})
        M, _, G = other.joint_space(q, qdot)
        assert np.allclose([values["M_11"], values["M_12"], values["M_22"]],
                           [M[0, 0], M[0, 1], M[1, 1]], rtol=1e-10, atol=1e-9)
        assert np.allclose([values["G_1"], values["G_2"]], G, rtol=1e-10)
