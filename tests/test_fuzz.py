"""Property-based fuzzing (Hypothesis) of everything a user writes: measurement files
(cells and lines), expressions and input signals, model files (mutations of the built-in
ones) and command lines. Every outcome is a success or one of redyn's own errors naming
where it went wrong; never another exception, a hang or a NaN.

The surfaces of issue 23 (circuit fields, controller gains and references, sweep specs
and metrics, FMU names and outputs, design limits, comparison tables, drawing options,
command-line sizes, toggles, mid-run failures) are families of cases
(``fuzz_families.py``), each run within a time limit and classified by
``fuzz_harness.classify``: a clean located error or a correct success, never a traceback,
a hang, a silent non-finite number, garbage accepted, an unclear error or noise.
``python tests/fuzz_report.py`` prints the counts per family and class.

CI runs a bounded sample (profile "ci", the first light cases of each family);
``REDYN_FUZZ=long ./test.sh tests/test_fuzz.py`` runs every case and longer samples.
"""

from __future__ import annotations

import math
import os
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import redyn
from redyn.errors import ExpressionError, InputError, MeasurementError, ModelFileError, RedynError
from redyn.expr import parse
from redyn.io.load import model_path
from redyn.plant.inputs import parse_input

from fuzz_families import KNOWN_BAD, families
from fuzz_harness import GOOD, run_case, sample

settings.register_profile("ci", max_examples=60, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("long", max_examples=2000, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("long" if os.environ.get("REDYN_FUZZ") == "long" else "ci")

HEADER = ("t [s], u_lift [V], u_horizontal [V], d_lift [m], d_horizontal [m], "
          "p_cap_lift [Pa], p_rod_lift [Pa], p_cap_horizontal [Pa], p_rod_horizontal [Pa]")
NASTY = ["", " ", "nan", "NaN", "inf", "-inf", "1e999", "1_000", "١٢", "１", "0x10", "1e",
         "--1", "1,5", "1.0.0", "+", ".", "e5", "∞", "\x00", "'1'", "1;2", "true"]


def good_lines(n=12):
    lines = ["# source: fuzz", "# model: forging_manipulator", HEADER]
    for i in range(n):
        lines.append(f"{0.057 * i!r}, -3.8, -2.3, {1.3 + 0.01 * i!r}, {0.9 - 0.01 * i!r}, "
                     "5e6, 2e6, 4e6, 1e6")
    return lines


cells = st.one_of(st.sampled_from(NASTY), st.text(max_size=8),
                  st.floats(allow_nan=True, allow_infinity=True).map(repr))


@st.composite
def mutated_measurement(draw):
    lines = good_lines()
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["cell", "drop", "duplicate", "swap", "junk", "header"]))
        i = draw(st.integers(0, len(lines) - 1))
        if kind == "cell":
            parts = lines[i].split(",")
            j = draw(st.integers(0, len(parts) - 1))
            parts[j] = draw(cells)
            lines[i] = ",".join(parts)
        elif kind == "drop" and len(lines) > 1:
            lines.pop(i)
        elif kind == "duplicate":
            lines.insert(i, lines[i])
        elif kind == "swap":
            k = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[k] = lines[k], lines[i]
        elif kind == "junk":
            lines.insert(i, draw(st.text(max_size=40)))
        else:
            parts = HEADER.split(",")
            parts[draw(st.integers(0, len(parts) - 1))] = draw(st.text(max_size=12))
            lines[2] = ",".join(parts)
    return lines


@given(mutated_measurement())
def test_measurement_files(lines):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp, "run.csv")
        path.write_text("\n".join(lines) + "\n", encoding="utf-8", errors="replace")
        try:
            m = redyn.read_measurement(path)
        except MeasurementError as exc:
            assert str(exc).startswith(str(path)), exc       # located: the file first
            return
        for a in (m.t, m.u, m.d, m.p_cap, m.p_rod):
            assert a is None or np.all(np.isfinite(a))
        assert np.all(np.diff(m.t) > 0)


tokens = st.sampled_from(["t", "pi", "e", "sin", "cos", "exp", "log", "sqrt", "step", "ramp",
                          "sat", "(", ")", ",", "+", "-", "*", "/", "^", "**", "1", "0",
                          "2.5", "1e308", "1e-320", " ", "__import__", "os", ".", "[", "]",
                          "lambda", ":", "'", "x", "tanh", "abs", "min", "max"])


@given(st.lists(tokens, max_size=14).map("".join))
def test_expressions(text):
    try:
        expr = parse(text, names=("t",))
    except ExpressionError as exc:
        assert str(exc)
        return
    try:
        value = expr.evaluate(t=0.7)
    except (ExpressionError, InputError):
        return
    assert np.all(np.isfinite(np.asarray(value, float))), (text, value)


@given(st.one_of(st.lists(tokens, max_size=10).map("".join),
                 st.sampled_from(["table:", "table:/dev/zero", "table:nowhere.csv:u",
                                  "step(1, 2)", "ramp(0, 0, 1, 2)", "step(nan, 1, 2)"])))
def test_input_signals(text):
    try:
        signal = parse_input(text, where="input 'lift'")
    except (InputError, ExpressionError) as exc:
        assert "lift" in str(exc) or "table" in str(exc)
        return
    try:
        u = signal.evaluate(np.linspace(0, 2, 5))
    except (InputError, ExpressionError):
        return
    assert u.shape == (5,)


def _model_text(name):
    return Path(model_path(name)).read_text(encoding="utf-8")


@st.composite
def mutated_model(draw):
    lines = _model_text(draw(st.sampled_from(redyn.builtin_models()))).splitlines()
    for _ in range(draw(st.integers(1, 3))):
        if not lines:
            break
        i = draw(st.integers(0, len(lines) - 1))
        kind = draw(st.sampled_from(["value", "drop", "truncate", "junk"]))
        if kind == "value" and "=" in lines[i]:
            key = lines[i].split("=", 1)[0]
            lines[i] = key + "= " + draw(st.sampled_from(
                ['"1/0"', "nan", "1e300", "-1", "0", '""', "[]", "{}", '"x"', "true",
                 '"sqrt(-1)"', '"1 kg"', "[1e300, 0]", '"pi"']))
        elif kind == "drop":
            lines.pop(i)
        elif kind == "truncate":
            lines = lines[:i]
        else:
            lines.insert(i, draw(st.text(max_size=30)))
    return "\n".join(lines) + "\n"


@settings(max_examples=30 if os.environ.get("REDYN_FUZZ") != "long" else 600)
@given(mutated_model())
def test_model_files(text):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp, "machine.toml")
        path.write_text(text, encoding="utf-8")
        try:
            with warnings.catch_warnings(record=True) as caught:   # a toggle in a range
                warnings.simplefilter("always")                    # the mutation widened
                model = redyn.load_model(str(path))
        except ModelFileError as exc:
            assert str(path) in str(exc), exc                # located: the file named
            return
        except (redyn.SingularConfigurationError, InputError) as exc:
            assert str(exc)
            return
        for w in caught:                 # redyn's own warnings name the file and field
            assert issubclass(w.category, redyn.errors.RedynWarning), w
            assert str(path) in str(w.message) and "field" in str(w.message), w
        q = model.mechanism.q_reference
        d, J, H = model.kinematics(q)
        assert np.all(np.isfinite(d)) and np.all(np.isfinite(J))


commands = st.sampled_from([
    ["model", "list"], ["model", "show"], ["model", "show", "luffing_boom"],
    ["model", "show", "--q", "nan,0"], ["model", "show", "--q", "1,2,3"],
    ["model", "show", "/dev/zero"], ["model", "show", "nowhere.toml"],
    ["simulate", "--duration", "-1"], ["simulate", "--duration", "nan"],
    ["simulate", "--duration", "1e300"], ["simulate", "--output-period", "1e-9"],
    ["simulate", "--input", "lift"], ["simulate", "--input", "nope=1"],
    ["simulate", "--input", "lift=__import__('os')"], ["simulate", "--rtol", "2"],
    ["simulate", "--input", "lift=table:/dev/zero"],
    ["codegen", "--out", "/dev/null/x"], ["validate", "nowhere.csv"],
    ["identify", "/dev/zero"], ["synth", "--seed", "-1", "--out", "/dev/null/x.csv"],
])


@settings(max_examples=40 if os.environ.get("REDYN_FUZZ") != "long" else 400)
@given(commands)
def test_command_lines(argv):
    from redyn.cli import main

    out = tempfile.mkdtemp()
    argv = list(argv) + (["--out", out] if argv[0] == "simulate" else [])
    try:
        code = main(argv)
    except SystemExit as exc:        # argparse's own usage errors: exit 2
        code = exc.code
    assert code in (0, 2), argv


def test_fuzz_profile_is_bounded():
    assert settings().max_examples <= 2000
    assert math.isfinite(settings().max_examples)


@pytest.mark.parametrize("cell", NASTY)
def test_every_nasty_cell_is_refused_with_its_place(tmp_path, cell):
    lines = good_lines()
    parts = lines[5].split(",")
    parts[3] = cell
    lines[5] = ",".join(parts)
    path = tmp_path / "run.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(RedynError, match="line 6"):
        redyn.read_measurement(path)


def _surface_cases():
    """The sampled cases; those in ``KNOWN_BAD`` (none today) as xfails."""
    out = []
    for case in sample(families(), per_family=3):
        marks = ()
        if case.id in KNOWN_BAD:
            marks = pytest.mark.xfail(strict=False,
                                      reason=f"branch {case.owner}: {KNOWN_BAD[case.id]}")
        out.append(pytest.param(case, id=case.id, marks=marks))
    return out


@pytest.mark.parametrize("case", _surface_cases())
def test_surfaces_of_issue_23(case):
    kind, out = run_case(case)
    assert kind in GOOD, (kind, out.text[-600:])
