"""Tests of the safe expression parser: values, precedence, CasADi agreement, rejections."""

import builtins
import math

import casadi
import numpy as np
import pytest

from redyn.errors import ExpressionError
from redyn.expr import MAX_DEPTH, MAX_LENGTH, Expression, evaluate_constant, parse

T = np.linspace(0.0, 6.0, 61)


def casadi_values(expr: Expression, t: np.ndarray, kind=casadi.SX) -> np.ndarray:
    """Evaluate ``expr.to_casadi`` at every element of the 1-D array ``t``."""
    symbol = kind.sym("t")
    f = casadi.Function("f", [symbol], [expr.to_casadi(t=symbol)])
    return np.asarray(f.map(len(t))(t.reshape(1, -1))).ravel()


# --- Values ---------------------------------------------------------------------------

def test_paper_inputs_match_numpy_written_by_hand():
    u1 = parse("-(0.5*sin(pi*t/3) + 3.8)", where="input 'u1'")
    u2 = parse("-(0.35*sin(pi*t/3) + 2.3)", where="input 'u2'")
    np.testing.assert_allclose(u1.evaluate(t=T), -(0.5 * np.sin(np.pi * T / 3) + 3.8),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(u2.evaluate(t=T), -(0.35 * np.sin(np.pi * T / 3) + 2.3),
                               rtol=0, atol=1e-15)
    assert u1.names == {"t"}


@pytest.mark.parametrize("text, value", [
    ("2^3^2", 512.0),          # power associates to the right
    ("2**3**2", 512.0),
    ("(2^3)^2", 64.0),
    ("-2^2", -4.0),            # power binds tighter than unary minus
    ("(-2)^2", 4.0),
    ("2^-1", 0.5),             # the exponent may carry a sign
    ("-2**-2", -0.25),
    ("2*3^2", 18.0),
    ("1-2-3", -4.0),           # + - * / associate to the left
    ("8/4/2", 1.0),
    ("2+3*4", 14.0),
    ("(2+3)*4", 20.0),
    ("-3*-2", 6.0),
    ("+-+1", -1.0),
    ("1e-3", 1e-3),
    ("2.5E+2", 250.0),
    (".5", 0.5),
    ("3.", 3.0),
    ("pi", math.pi),
    ("e", math.e),
    ("  1 +\n 2\t", 3.0),
])
def test_precedence_associativity_and_numbers(text, value):
    assert evaluate_constant(text) == pytest.approx(value, rel=1e-15)


# Each function against NumPy on t in (0.1, 0.9), inside every domain.
X = np.linspace(0.1, 0.9, 17)
FUNCTION_CASES = [
    ("sin(t)", np.sin(X)),
    ("cos(t)", np.cos(X)),
    ("tan(t)", np.tan(X)),
    ("asin(t)", np.arcsin(X)),
    ("acos(t)", np.arccos(X)),
    ("atan(t)", np.arctan(X)),
    ("atan2(t, 0.5 - t)", np.arctan2(X, 0.5 - X)),
    ("sinh(t)", np.sinh(X)),
    ("cosh(t)", np.cosh(X)),
    ("tanh(t)", np.tanh(X)),
    ("exp(t)", np.exp(X)),
    ("log(t)", np.log(X)),
    ("log10(t)", np.log10(X)),
    ("sqrt(t)", np.sqrt(X)),
    ("abs(t - 0.5)", np.abs(X - 0.5)),
    ("min(t, 0.5)", np.minimum(X, 0.5)),
    ("min(t, 0.6, 1 - t)", np.minimum(np.minimum(X, 0.6), 1 - X)),
    ("max(t, 0.5)", np.maximum(X, 0.5)),
    ("max(t, 0.3, 1 - t)", np.maximum(np.maximum(X, 0.3), 1 - X)),
    ("sign(t - 0.5)", np.sign(X - 0.5)),
    ("floor(10*t)", np.floor(10 * X)),
    ("step(t - 0.5)", (X >= 0.5).astype(float)),
    ("sat(t, 0.3, 0.7)", np.clip(X, 0.3, 0.7)),
]


@pytest.mark.parametrize("text, expected", FUNCTION_CASES, ids=[c[0] for c in FUNCTION_CASES])
def test_every_function_matches_numpy(text, expected):
    np.testing.assert_allclose(parse(text).evaluate(t=X), expected, rtol=1e-14, atol=1e-15)


def test_step_is_one_at_zero_and_sign_is_zero_at_zero():
    assert evaluate_constant("step(0)") == 1.0
    assert evaluate_constant("step(-1e-300)") == 0.0
    assert evaluate_constant("sign(0)") == 0.0


@pytest.mark.parametrize("text", [c[0] for c in FUNCTION_CASES] + [
    "-(0.5*sin(pi*t/3) + 3.8)",
    "-(0.35*sin(pi*t/3) + 2.3)",
    "2^t^0.5 - t**2/3 + e^-t",
    "sat(3*sin(t), -1, 1) * step(t - 0.2) + max(t, 0.4, cos(t))",
    "-t^2",
    "7",
])
def test_casadi_agrees_with_numpy_on_random_t(text):
    t = np.random.default_rng(1).uniform(0.1, 0.9, 50)
    expr = parse(text)
    np.testing.assert_allclose(casadi_values(expr, t), expr.evaluate(t=t),
                               rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(casadi_values(expr, t, casadi.MX), expr.evaluate(t=t),
                               rtol=1e-13, atol=1e-14)


def test_to_casadi_types_and_derivatives():
    t = casadi.SX.sym("t")
    assert isinstance(parse("sin(t)").to_casadi(t=t), casadi.SX)
    assert isinstance(parse("3").to_casadi(t=t), casadi.SX)
    assert isinstance(parse("3").to_casadi(t=casadi.MX.sym("t")), casadi.MX)
    derivative = casadi.Function("d", [t], [casadi.jacobian(parse("sin(t)^2").to_casadi(t=t), t)])
    assert float(derivative(0.3)) == pytest.approx(2 * math.sin(0.3) * math.cos(0.3))


def test_evaluate_broadcasts_and_keeps_shapes():
    expr = parse("a*t + b", names=("t", "a", "b"))
    assert expr.names == {"t", "a", "b"}
    out = expr.evaluate(t=np.arange(3.0), a=np.array([[1.0], [2.0]]), b=1)
    np.testing.assert_array_equal(out, [[1, 2, 3], [1, 3, 5]])
    # A constant is broadcast to the shape of the inputs, and is a float array.
    constant = parse("2*pi").evaluate(t=np.zeros((2, 3)))
    assert constant.shape == (2, 3) and constant.dtype == float
    assert parse("t").evaluate(t=1).shape == ()
    assert parse("t^-1").evaluate(t=np.array([2, 4])).tolist() == [0.5, 0.25]  # ints too
    assert parse("1").names == set()


def test_evaluate_requires_every_name():
    with pytest.raises(ExpressionError, match=r"'a\*t' needs a value for a"):
        parse("a*t", names=("t", "a")).evaluate(t=1.0)
    with pytest.raises(ExpressionError, match="cannot be evaluated"):
        parse("t").evaluate(t=np.zeros(2), s=np.zeros(3))


@pytest.mark.parametrize("text, t, offending", [
    ("log(t - 1)", [2.0, 0.0, 0.5], "(nan) at t = 0"),
    ("log(t - 0.5)", [2.0, 0.5, 0.0], "(-inf) at t = 0.5"),
    ("1/(t - 2)", [1.0, 1.5, 2.0, 3.0], "(inf) at t = 2"),
    ("sqrt(1 - t)", [0.0, 1.5, 2.0], "(nan) at t = 1.5"),
])
def test_non_finite_results_name_expression_and_first_offending_time(text, t, offending):
    with pytest.raises(ExpressionError) as info:
        parse(text, where="input 'u'").evaluate(t=np.array(t))
    message = str(info.value)
    assert message.startswith(f"input 'u': expression '{text}' is not finite")
    assert offending in message


def test_evaluate_constant():
    assert evaluate_constant("0.6*pi") == pytest.approx(0.6 * math.pi)
    assert isinstance(evaluate_constant("1"), float)
    assert evaluate_constant(2) == 2.0 and evaluate_constant(0.5) == 0.5
    with pytest.raises(ExpressionError, match=r"arm.toml, field 'x', column 5: unknown name 't'"):
        evaluate_constant("0.6*t", where="arm.toml, field 'x'")
    with pytest.raises(ExpressionError, match="not a finite number"):
        evaluate_constant(math.inf, where="arm.toml, field 'x'")
    with pytest.raises(ExpressionError, match="not finite"):
        evaluate_constant("log(0) + 1")
    with pytest.raises(ExpressionError, match="got list"):
        evaluate_constant([1])


def test_expressions_compare_by_text():
    assert parse("t+1") == parse("t+1", where="elsewhere")
    assert parse("t+1") != parse("1+t")
    assert len({parse("t"), parse("t")}) == 1
    assert str(parse("2*t")) == "2*t"


def test_parsing_and_evaluating_never_evals_user_text(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("eval/exec/compile called")

    for name in ("eval", "exec", "compile"):
        monkeypatch.setattr(builtins, name, refuse)
    expr = parse("sat(sin(t)^2, 0, 0.5) + max(t, 1)")
    expr.evaluate(t=T)
    expr.to_casadi(t=casadi.SX.sym("t"))


# --- Rejections -----------------------------------------------------------------------

@pytest.mark.parametrize("text, column, problem", [
    ("__import__('os')", 1, "unknown function '__import__'"),
    ("os.system('x')", 3, "attribute access"),
    ("t.__class__", 2, "attribute access"),
    ("(lambda: 1)()", 2, "'lambda' is a Python keyword"),
    ("[1][0]", 1, "subscripts"),
    ('"abc"', 1, "strings are not allowed"),
    ("'abc'", 1, "strings are not allowed"),
    ("open('f')", 1, "unknown function 'open'"),
    ("t if t else 1", 3, "'if' is a Python keyword"),
    ("x + 1", 1, "unknown name 'x'; the names allowed here are t, pi, e"),
    ("2*pie", 3, "unknown name 'pie'"),
    ("foo(t)", 1, "unknown function 'foo'"),
    ("t(2)", 1, "'t' is not a function"),
    ("sin + 1", 1, "function 'sin' must be called, as in sin(x)"),
    ("sin(t, 2)", 1, "sin() takes 1 argument, as in sin(x); got 2"),
    ("atan2(t)", 1, "atan2() takes 2 arguments, as in atan2(y, x); got 1"),
    ("sat(t, 1)", 1, "sat() takes 3 arguments, as in sat(x, lo, hi); got 2"),
    ("min(t)", 1, "min() takes at least 2 arguments"),
    ("cos()", 1, "cos() takes 1 argument"),
    ("sat(t, lo=1, hi=2)", 10, "keyword arguments"),
    ("t == 1", 3, "'=' is not allowed"),
    ("t < 1", 3, "comparisons are not supported"),
    ("t % 2", 3, "operator '%' is not supported"),
    ("2pi", 1, "malformed number '2pi'"),
    ("1.2.3", 1, "malformed number '1.2.3'"),
    ("1e", 1, "malformed number '1e'"),
    ("1e999", 1, "out of range"),
    ("t t", 3, "expected an operator (+ - * / ^) or the end, found the name 't'"),
    ("1 2", 3, "found the number 2"),
    ("(t", 3, "expected ')' to close the '(' at column 1, found the end of the expression"),
    ("t)", 2, "unmatched ')'"),
    ("sin(t", 6, "expected ')' or ',' in the call of sin"),
    ("t +", 4, "expected a number, a name, a function call or '(', found the end"),
    ("max(1,)", 7, "found ')'"),
    ("* t", 1, "found '*'"),
    ("t // 2", 4, "found '/'"),
    ("µ", 1, "unexpected character 'µ'"),
])
def test_rejections_name_where_column_and_text(text, column, problem):
    with pytest.raises(ExpressionError) as info:
        parse(text, where="input 'u_lift'")
    message = str(info.value)
    assert message.startswith(f"input 'u_lift', column {column}: ")
    assert problem in message
    # The text follows with a caret under the column.
    head, shown, caret = message.split("\n")
    assert shown == "    " + text
    assert caret == " " * (3 + column) + "^"


def test_rejects_empty_text_and_non_strings():
    for text in ("", "   \n"):
        with pytest.raises(ExpressionError, match="model.toml, field 'g': empty expression"):
            parse(text, where="model.toml, field 'g'")
    with pytest.raises(ExpressionError, match="expected the text of an expression, got float"):
        parse(1.5)


def test_rejects_excessive_length_with_position():
    text = "+".join(["t"] * (MAX_LENGTH // 2 + 1))
    with pytest.raises(ExpressionError, match=rf"column {MAX_LENGTH + 1}: expression too long"):
        parse(text)
    assert parse(text[:MAX_LENGTH - 1]).evaluate(t=1.0) == MAX_LENGTH // 2  # long but flat


@pytest.mark.parametrize("opening, closing", [("(", ")"), ("sin(", ")"), ("-", ""),
                                              ("1^", "")])
def test_rejects_deep_nesting_with_position(opening, closing):
    shallow = opening * (MAX_DEPTH - 1) + "t" + closing * (MAX_DEPTH - 1)
    parse(shallow).evaluate(t=0.5)
    deep = opening * (MAX_DEPTH + 50) + "t" + closing * (MAX_DEPTH + 50)
    with pytest.raises(ExpressionError, match=r"column \d+: nested too deeply") as info:
        parse(deep)
    assert "^" in str(info.value).splitlines()[-1]


def test_long_text_is_shown_as_a_window_around_the_problem():
    text = "t + " * 40 + "x" + " + t" * 40
    with pytest.raises(ExpressionError) as info:
        parse(text)
    _, shown, caret = str(info.value).split("\n")
    assert shown.startswith("    ...") and shown.endswith("...")
    assert shown[caret.index("^")] == "x"


def test_variable_names_cannot_shadow_constants_or_functions():
    for names in (("t", "pi"), ("e",), ("sin",), ("not a name",), ("lambda",)):
        with pytest.raises(ExpressionError, match="cannot use"):
            parse("1", names=names)
