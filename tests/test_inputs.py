"""Tests of valve input signals: values, CasADi agreement, CSV tables and their defects."""

import re

import casadi
import numpy as np
import pytest

from redyn.errors import ExpressionError, InputError
from redyn.expr import parse
from redyn.plant.inputs import (
    ExpressionInput,
    Input,
    RampInput,
    StepInput,
    TableInput,
    parse_input,
)

T = np.linspace(0.0, 6.0, 61)


def casadi_values(signal: Input, t: np.ndarray, kind=casadi.SX) -> np.ndarray:
    """Evaluate ``signal.to_casadi`` at every element of the 1-D array ``t``."""
    symbol = kind.sym("t")
    f = casadi.Function("f", [symbol], [signal.to_casadi(symbol)])
    return np.asarray(f.map(len(t))(t.reshape(1, -1))).ravel()


def assert_casadi_agrees(signal: Input, low=-2.0, high=8.0):
    t = np.sort(np.random.default_rng(7).uniform(low, high, 200))
    for kind in (casadi.SX, casadi.MX):
        np.testing.assert_allclose(casadi_values(signal, t, kind), signal.evaluate(t),
                                   rtol=1e-13, atol=1e-13)


def write(tmp_path, text, name="u.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


# --- Expressions, steps and ramps -----------------------------------------------------

def test_paper_inputs():
    u1 = ExpressionInput.parse("-(0.5*sin(pi*t/3) + 3.8)", "input 'u1'")
    u2 = parse_input("-(0.35*sin(pi*t/3) + 2.3)", "input 'u2'")
    assert isinstance(u2, ExpressionInput)
    np.testing.assert_allclose(u1.evaluate(T), -(0.5 * np.sin(np.pi * T / 3) + 3.8),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(u2.evaluate(T), -(0.35 * np.sin(np.pi * T / 3) + 2.3),
                               rtol=0, atol=1e-15)
    assert_casadi_agrees(u1)
    assert_casadi_agrees(u2)
    assert u1.describe() == "u(t) = -(0.5*sin(pi*t/3) + 3.8) V"


def test_expression_input_shapes_and_names():
    constant = ExpressionInput.parse("-3.8")
    assert constant.evaluate(T).shape == T.shape
    assert constant.evaluate(0.5).shape == ()
    assert_casadi_agrees(constant)
    with pytest.raises(InputError, match="may only use the name t, not a"):
        ExpressionInput(parse("a*t", names=("t", "a")))
    with pytest.raises(ExpressionError, match="input 'u', column 1: unknown name 'x'"):
        ExpressionInput.parse("x", "input 'u'")


def test_step_values():
    step = StepInput(1.0, -2.0, 3.0)
    np.testing.assert_array_equal(step.evaluate(np.array([-1.0, 0.999, 1.0, 5.0])),
                                  [-2.0, -2.0, 3.0, 3.0])
    assert step.evaluate(1.0) == 3.0
    assert_casadi_agrees(step)
    assert step.describe() == "step at t = 1 s from -2 V to 3 V"
    assert step == StepInput(1, -2, 3)
    with pytest.raises(InputError, match="step input: after must be a finite number"):
        StepInput(1.0, 0.0, float("nan"))


def test_ramp_values_and_constant_outside():
    ramp = RampInput(1.0, 3.0, -1.0, 3.0)
    np.testing.assert_allclose(ramp.evaluate(np.array([-5.0, 1.0, 1.5, 2.0, 3.0, 9.0])),
                               [-1.0, -1.0, 0.0, 1.0, 3.0, 3.0])
    assert ramp.evaluate(2.0).shape == ()
    assert_casadi_agrees(ramp)
    assert ramp.describe() == "ramp from -1 V at t = 1 s to 3 V at t = 3 s"
    with pytest.raises(InputError, match=r"t_end \(1 s\) must be later than t_start \(1 s\)"):
        RampInput(1.0, 1.0, 0.0, 1.0)
    with pytest.raises(InputError, match="ramp input: t_start must be a finite number"):
        RampInput("soon", 1.0, 0.0, 1.0)


# --- Tables ---------------------------------------------------------------------------

def test_table_interpolates_and_holds_its_ends(tmp_path):
    path = write(tmp_path, "t [s],u [V]\n0,1\n1,3\n3,-1\n")
    table = TableInput.from_csv(path)
    np.testing.assert_allclose(table.evaluate(np.array([-1.0, 0.0, 0.5, 1.0, 2.0, 3.0, 7.0])),
                               [1.0, 1.0, 2.0, 3.0, 1.0, -1.0, -1.0])
    assert table.evaluate(0.5).shape == ()
    assert_casadi_agrees(table)
    assert table.source == f"{path} (column 'u [V]')"
    assert table.describe().endswith("3 points from t = 0 s to 3 s, held constant outside")


def test_table_casadi_derivative_is_the_slope(tmp_path):
    table = TableInput(np.array([0.0, 1.0, 3.0]), np.array([1.0, 3.0, -1.0]), "test")
    t = casadi.SX.sym("t")
    slope = casadi.Function("s", [t], [casadi.jacobian(table.to_casadi(t), t)])
    assert [float(slope(x)) for x in (-1.0, 0.5, 2.0, 4.0)] == [0.0, 2.0, -2.0, 0.0]


def test_table_formats(tmp_path):
    text = ("# measured valve signals\n"
            "\n"
            "time (ms); u_tilt [mV]; u_lift [V]\n"
            "0; 100; 1\n"
            "500; 200; 2\n"
            "# a comment inside\n"
            "1000; 300; 4\n")
    path = write(tmp_path, text)
    lift = TableInput.from_csv(path, "u_lift")
    np.testing.assert_allclose(lift.t, [0.0, 0.5, 1.0])
    np.testing.assert_allclose(lift.u, [1.0, 2.0, 4.0])
    tilt = TableInput.from_csv(path, "u_tilt [mV]")
    np.testing.assert_allclose(tilt.u, [0.1, 0.2, 0.3])
    tabbed = TableInput.from_csv(write(tmp_path, "t\tu\n0\t1\n2\t5\n", "tab.tsv"))
    assert tabbed.evaluate(1.0) == 3.0


def test_table_arrays_are_read_only_copies():
    t = np.array([0.0, 1.0])
    table = TableInput(t, [0.0, 2.0], "test")
    t[1] = 5.0
    assert table.t[1] == 1.0
    with pytest.raises(ValueError):
        table.u[0] = 1.0


@pytest.mark.parametrize("t, u, problem", [
    ([0.0, 1.0, 1.0], [0.0, 1.0, 2.0], "times must increase strictly, but point 2"),
    ([0.0], [1.0], "at least 2"),
    ([0.0, 1.0], [1.0], "same length"),
    ([0.0, 1.0], [1.0, np.nan], "point 1 (from 0) is not finite"),
])
def test_table_constructor_rejects_bad_arrays(t, u, problem):
    with pytest.raises(InputError, match="^my table: .*" + re.escape(problem)):
        TableInput(np.array(t), np.array(u), "my table")


@pytest.mark.parametrize("text, column, location, problem", [
    ("t,u\n0,1\n1,abc\n", None, "line 3, column 2 ('u')", "cannot read 'abc' as a number"),
    ("t,u\n0,1\n1,\n", None, "line 3, column 2 ('u')", "empty cell"),
    ("t [s],u\n0,1\nsoon,2\n", None, "line 3, column 1 ('t [s]')", "cannot read 'soon'"),
    ("t,u\n0,1\n1,2\n1,3\n", None, "line 4, column 1 ('t')",
     "time 1 s does not increase after 1 s on line 3"),
    ("t,u\n0,1\n2,2\n\n1,3\n", None, "line 5, column 1 ('t')", "on line 3"),
    ("t,u\n0,1\n", None, "", "at least 2 data rows, found 1 after the header on line 1"),
    ("t,u\n", None, "", "at least 2 data rows, found 0"),
    ("t,u\n0,1\n1,nan\n", None, "line 3, column 2 ('u')", "NaN"),
    ("t,u\n0,1\n1,inf\n", None, "line 3, column 2 ('u')", "'inf' is not a finite number"),
    ("t,u\n0,1\n1,2,3\n", None, "line 3", "3 cells, but the header on line 1 has 2"),
    ("t,u\n0,1\n1\n", None, "line 3", "1 cells, but the header"),
    ("t,a,b\n0,1,2\n1,2,3\n", "c", "line 1",
     "no value column 'c'; the value columns are 'a', 'b'"),
    ("t,a,b\n0,1,2\n1,2,3\n", None, "line 1", "several value columns ('a', 'b')"),
    ("t,a\n0,1\n1,2\n", "t", "line 1", "no value column 't'"),
    ("x,u\n0,1\n1,2\n", None, "line 1", "no time column"),
    ("# header follows\nt,time,u\n0,1\n", None, "line 2", "several time columns"),
    ("t\n0\n1\n", None, "line 1", "no value column"),
    ("t [min],u\n0,1\n1,2\n", None, "line 1, column 1 ('t [min]')",
     "unit 'min' not supported; use s or ms"),
    ("t,u [A]\n0,1\n1,2\n", None, "line 1, column 2 ('u [A]')", "use V or mV"),
    ("", None, "", "the table file is empty"),
    ("# only a comment\n\n", None, "", "the table file is empty"),
])
def test_table_defects_name_file_and_line(tmp_path, text, column, location, problem):
    path = write(tmp_path, text, "bad.csv")
    with pytest.raises(InputError) as info:
        TableInput.from_csv(path, column)
    message = str(info.value)
    assert message.startswith(f"{path}, {location}: " if location else f"{path}: ")
    assert problem in message


def test_table_file_errors(tmp_path):
    with pytest.raises(InputError, match=r"missing\.csv: table file not found"):
        TableInput.from_csv(tmp_path / "missing.csv")
    with pytest.raises(InputError, match="cannot read the table file"):
        TableInput.from_csv(tmp_path)
    binary = tmp_path / "binary.csv"
    binary.write_bytes(b"t,u\n0,\xff\n")
    with pytest.raises(InputError, match=r"binary\.csv: not a UTF-8 text file"):
        TableInput.from_csv(binary)


# --- Command-line specs ---------------------------------------------------------------

def test_parse_input_forms(tmp_path):
    assert parse_input("step(1, 0, -3)", "input 'u'") == StepInput(1.0, 0.0, -3.0)
    assert parse_input(" ramp(0, 2*pi, 0, -3) ", "input 'u'") == RampInput(0, 2 * np.pi, 0, -3)
    assert parse_input("step(t - 1)", "input 'u'").evaluate(2.0) == 1.0  # Heaviside
    assert isinstance(parse_input("step(t) + step(t - 1)", "input 'u'"), ExpressionInput)
    path = write(tmp_path, "t [s],u_lift [V],u_tilt [V]\n0,1,2\n1,3,4\n")
    lift = parse_input(f"table:{path}:u_lift", "input 'u'")
    assert isinstance(lift, TableInput) and lift.evaluate(0.5) == 2.0
    assert parse_input(f"table:{path}:u_tilt [V]", "input 'u'").evaluate(0.5) == 3.0
    single = write(tmp_path, "t,u\n0,1\n1,3\n", "with:colon.csv")
    assert parse_input(f"table:{single}", "input 'u'").evaluate(0.5) == 2.0


@pytest.mark.parametrize("spec, error, message", [
    ("", InputError, "input 'u': empty input; expected an expression of t"),
    ("  ", InputError, "input 'u': empty input"),
    ("ramp(0, 1)", InputError, "input 'u': 'ramp(0, 1)' is not a ramp; expected ramp(t0, t1"),
    ("ramp(0, 1, 2, 3", InputError, "input 'u': 'ramp(0, 1, 2, 3' is not a ramp"),
    ("ramp(1, 0, 0, 1)", InputError, "input 'u': ramp input: t_end (0 s) must be later"),
    ("step(1, 2)", InputError, "input 'u': 'step(1, 2)': step takes 3 arguments"),
    ("step(t, 0, 1)", ExpressionError, "input 'u', t0 of step(t0, before, after), column 1: "
                                       "unknown name 't'"),
    ("ramp(0, 1, 0, foo)", ExpressionError, "input 'u', b of ramp(t0, t1, a, b), column 1"),
    ("table:", InputError, "input 'u': 'table:' names no file"),
    ("table:nowhere.csv", InputError, "input 'u': nowhere.csv: table file not found"),
    ("table:nowhere.csv:u", InputError, "input 'u': nowhere.csv: table file not found"),
    ("sine(t)", ExpressionError, "input 'u', column 1: unknown function 'sine'"),
    ("3 V", ExpressionError, "input 'u', column 3: expected an operator"),
])
def test_parse_input_errors(spec, error, message):
    with pytest.raises(error) as info:
        parse_input(spec, "input 'u'")
    assert str(info.value).startswith(message)
