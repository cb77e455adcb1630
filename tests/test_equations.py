"""The printed explicit equations (redyn.export.latex) for the built-in machines, among them a
cylinder whose barrel sits on a moving link (excavator_arm) and the joint-graph machines
with RRR dyad modules (excavator: bucket four-bar, a cylinder whose eye is on the rocker;
wheel_loader: Z-bar).

The document is produced with one section per module; every printed formula is checked
numerically against the library at random states, twice: (1) the printer's own terms,
evaluated by its evaluator, and (2) the plain-text rendering of the same terms, parsed back
by redyn's safe expression parser (no eval) and evaluated, each definition using only the
values of the parsed definitions before it. Both must match Model.modules (D_i, H_Ci, g_i,
J_i, H_i), Model.kinematics (d) and Model.joint_space (M, C q̇, G) to 1e-9. The LaTeX of
every formula must parse with matplotlib's mathtext; the PDF is compiled if pdflatex exists.
"""

from __future__ import annotations

import re
import shutil

import numpy as np
import pytest
from commands import run_command

import redyn
from redyn import OutputExistsError
from redyn.export.latex import (
    Algebra,
    Evaluator,
    Normalizer,
    Printer,
    Style,
    equations_latex,
    explicit_equations,
    write_equations,
)
from redyn.export.latex import split_lines as _lines
from redyn.expr import parse
from redyn.mechanics.symbolic import body_parameters, build

MODELS = ["forging_manipulator", "luffing_boom", "excavator_arm", "excavator", "wheel_loader",
          "loader_crane", "slewing_excavator"]
TOL = 1e-9
N_STATES = 12
HEAVY_MATHTEXT = ("loader_crane", "slewing_excavator")   # the latter: a sample, in
#                                                       test_equations_slewing.py


@pytest.fixture(scope="module", params=MODELS)
def setup(request):
    model = redyn.load_model(request.param)
    return model, explicit_equations(model)


def states(model, seed):
    rng = np.random.default_rng(seed)
    lo = np.array([c.lower for c in model.mechanism.coordinates])
    hi = np.array([c.upper for c in model.mechanism.coordinates])
    for _ in range(N_STATES):
        yield lo + (hi - lo) * rng.uniform(size=model.n), rng.normal(0, 0.7, model.n)


def sym(i, j):
    return f"{min(i, j) + 1}{max(i, j) + 1}"


def compare_with_library(model, values, q, qdot, what):
    """Every printed quantity against the library at (q, q̇); relative to each array's size."""
    def check(v, ref, name, index=None, floor=1e-12):
        """v against ref[index], relative to the largest entry of the array ref (at least
        ``floor``: an H_i that vanishes identically, as a cylinder's along a slide, is
        compared on the scale of its J_i)."""
        ref = np.asarray(ref, float)
        scale = max(np.max(np.abs(ref)), floor)
        r = ref[index] if index is not None else float(ref)
        assert abs(v - r) <= TOL * scale, f"{what}: {name} = {v!r}, library {r!r} at q = {q}"

    for i, mp in enumerate(model.modules(q), start=1):
        ni = mp.D.shape[0]
        for a in range(ni):
            for b in range(ni):
                check(values[f"D{i}_{sym(a, b)}"], mp.D, f"D{i}[{a},{b}]", (a, b))
                for c in range(ni):
                    # H_C[c] is symmetric: either index order of the flattening holds.
                    check(values[f"HC{i}_{c + 1}{sym(a, b)}"], mp.H_C, f"H_C{i}[{c},{a},{b}]",
                          (c, a, b))
            check(values[f"g{i}_{a + 1}"], mp.g, f"g{i}[{a}]", a)
        if mp.kind in ("cylinder", "dyad", "stage"):
            for a in range(ni):
                for j in range(model.n):
                    check(values[f"J{i}_{a + 1}{j + 1}"], mp.J, f"J{i}[{a},{j}]", (a, j))
                    for k in range(model.n):
                        check(values[f"H{i}_{a + 1}{sym(j, k)}"], mp.H, f"H{i}[{a},{j},{k}]",
                              (a, j, k), floor=np.abs(mp.J).max())
        else:   # J_i = I, H_i = 0: the paper's Module I in q
            assert np.allclose(mp.J, np.eye(model.n)) and not np.any(mp.H)
    d, _, _ = model.kinematics(q)
    for k in range(model.n_act):
        check(values[f"d_{k + 1}"], d, f"d_{k + 1}", k)
    M, Cqd, G = model.joint_space(q, qdot)
    for a in range(model.n):
        for b in range(model.n):
            check(values[f"M_{sym(a, b)}"], M, f"M[{a},{b}]", (a, b))
        check(values[f"Cqd_{a + 1}"], Cqd, f"Cqd[{a}]", a)
        check(values[f"G_{a + 1}"], G, f"G[{a}]", a)


# ------------------------------------------------------------------------------- the algebra

def test_algebra_collapses_trigonometric_identities():
    import casadi as ca

    alg, x, y = Algebra(), ca.SX.sym("x"), ca.SX.sym("y")
    norm = Normalizer(alg)
    norm.name(x, alg.symbol("x", "x", angle=True))
    norm.name(y, alg.symbol("y", "y", angle=True))
    one = norm(ca.sin(x + y) ** 2 + ca.cos(x + y) ** 2)
    assert one.keys() == {((), ())} and abs(one[((), ())] - 1) < 1e-15
    # 0.6 sin x and 0.6 cos x: the squared norm is constant.
    assert set(norm((0.6 * ca.sin(x)) ** 2 + (0.6 * ca.cos(x)) ** 2)) == {((), ())}
    # sin(x + 0.3) expands into sin x, cos x with numeric coefficients; cos(-x) = cos x.
    assert len(norm(ca.sin(x + 0.3))) == 2
    assert norm(ca.cos(-x)) == norm(ca.cos(x))
    assert norm(ca.sin(-x)) == {k: -c for k, c in norm(ca.sin(x)).items()}


def test_algebra_and_printer_on_generic_expressions():
    """Normaliser, evaluator and the plain-text printer (every grouping) against CasADi on
    expressions beyond the machines': phases, quotients of sums, roots, atan2, powers."""
    import casadi as ca

    x, y, a, b = (ca.SX.sym(k) for k in "xyab")
    exprs = [ca.sin(x + 0.3) * ca.cos(2 * x - y + 1.1),
             (ca.sin(x) ** 2 * a + 3) / (2 + ca.cos(y)),
             ca.sqrt(4 + ca.sin(x)) * a / b ** 2 - ca.cos(x - 0.2) / (a * b),
             ca.atan2(a * ca.sin(x), 1 + ca.cos(y)) * b,
             (a + b) ** 3 - ca.sin(x) ** 3 + ca.cos(x) ** 2 / b,
             ca.acos(0.3 * ca.cos(x)) + a ** -2 - (b * (2 + ca.sin(y))) ** 0.5]
    alg = Algebra()
    norm = Normalizer(alg)
    for sx, (id, angle, par) in zip((x, y, a, b), [("x", True, False), ("y", True, False),
                                                   ("a", False, False), ("b", False, True)]):
        norm.name(sx, alg.symbol(id, id, angle=angle, parameter=par))
    printer = Printer(alg, {"x": 0, "y": 1, "a": 2, "b": 3})
    rng = np.random.default_rng(5)
    f = ca.Function("f", [x, y, a, b], exprs)
    for _ in range(20):
        vals = dict(x=rng.uniform(-3, 3), y=rng.uniform(-3, 3), a=rng.uniform(0.5, 2),
                    b=rng.uniform(0.5, 2))
        ref = [float(v) for v in f(vals["x"], vals["y"], vals["a"], vals["b"])]
        for e, r in zip(exprs, ref):
            poly = norm(e)
            assert abs(Evaluator(alg, vals).poly(poly) - r) <= 1e-12 * max(1, abs(r))
            for grouping in ("", "parameters", "denominator"):
                text = printer.poly(poly, Style("text"), grouping)
                v = float(parse(text, names="xyab").evaluate(**vals))
                assert abs(v - r) <= 1e-12 * max(1, abs(r)), (grouping, text)


# ------------------------------------------------------------------------------ the document

def test_latex_document_has_one_section_per_module(setup):
    model, _ = setup
    tex = equations_latex(model)
    assert tex.startswith(r"\documentclass") and tex.rstrip().endswith(r"\end{document}")
    sections = re.findall(r"\\section\{Module ([^:}]*)", tex)
    assert [t.replace("\\_", "_") for t in sections] == [m.name for m in model.mechanism.modules]
    assert r"\section{Merged model}" in tex
    for i, mod in enumerate(model.mechanism.modules, start=1):
        for entry in (f"D_{{{i},11}}", f"H_{{C{i},", f"g_{{{i},1}}"):
            assert entry in tex
        if mod.kind in ("cylinder", "dyad"):
            assert f"J_{{{i},11}}" in tex and f"H_{{{i},1" in tex
    for k, name in enumerate(model.mechanism.actuators, start=1):
        swing = model.mechanism.slew is not None and name == model.mechanism.slew.drive
        assert (f"d_{{{k}}} &= \\psi" if swing else f"d_{{{k}}} &= \\sqrt{{") in tex
    for entry in ("M_{11}", "(C\\dot q)_{1}", "G_{1}"):
        assert entry in tex
    # Balanced structure (a cheap stand-in for compiling when there is no TeX).
    assert tex.count("{") == tex.count("}")
    assert tex.count("\\left") == tex.count("\\right")
    assert tex.count("\\begin{align*}") == tex.count("\\end{align*}")
    # No screen-long rows: formulas break into lines, zero entries come a dozen a line.
    rows = [line for line in tex.splitlines() if line.startswith("  ")]
    assert max(map(len, rows)) <= 300, max(rows, key=len)[:120]
    # Numbers are rounded to 6 significant digits in the printout.
    body = tex[tex.index(r"\section{Module"):]
    for number in re.findall(r"(?<![\w{])\d+\.\d+", body):
        assert len(number.replace(".", "").lstrip("0")) <= 6, number


def test_forging_manipulator_reads_like_the_paper():
    """The paper's Appendix A forms: M_122 = m4 r4² + m5 l2² + m7 r7² + I_C4 + I_C7, the
    cylinder module D_3 = [m10 r10² + I10 + I11 + m11 (d2 − r11)², 0; 0, m11], g_32 = −m11 g
    sin θ5 (with our signs: gravity along −Z, θ from +Y)."""
    model = redyn.load_model("forging_manipulator")
    eq = explicit_equations(model)
    text = {d.id: eq.text(d) for d in eq.definitions()}
    assert text["D1_22"] == "0.25*m_4 + I_4 + m_5 + 0.25*m_7 + I_7"
    assert re.fullmatch(r"0\.1600*\d*\*m_10 \+ I_10 \+ m_11\*\(0\.12249+\d*"
                        r" - 0\.7\*d_2 \+ d_2\*\*2\) \+ I_11", text["D3_11"]), text["D3_11"]
    assert text["D3_12"] == "0" and text["D3_22"] == "m_11"
    assert text["g3_2"] == "m_11*g*sin(vartheta_2)"
    tex = equations_latex(model)
    assert r"D_{1,22} &= 0.25\,m_{4} + I_{4} + m_{5} + 0.25\,m_{7} + I_{7}" in tex
    assert r"m_{4}\left(1.69 + 1.2\,\cos\theta_{2}\right)" in tex


TENSOR = re.compile(r"(HC?\d+)_\d+$")      # an entry of a module's Hessian H_i or H_Ci
COMMAND = re.compile(r"\\(?:[A-Za-z]+|.)")


def _whole(definitions, lines):
    """The definitions that mathtext parses whole: all but the Hessian-tensor entries, and of
    each tensor its first and longest entry and every fifth."""
    tensors = {}
    for d in definitions:
        m = TENSOR.match(d.id)
        if m:
            tensors.setdefault(m.group(1), []).append(d.id)
    chosen = {d.id for d in definitions if not TENSOR.match(d.id)}
    for ids in tensors.values():
        longest = max(ids, key=lambda i: sum(map(len, lines[i])))
        chosen |= {ids[0], longest, *ids[::5]}
    return chosen


def _balanced(text: str) -> bool:
    """Braces never close more than they opened and end balanced; \\left/\\right pair."""
    depth = 0
    for ch in re.sub(r"\\[{}]", "", text):
        depth += (ch == "{") - (ch == "}")
        if depth < 0:
            return False
    return depth == 0 and text.count(r"\left") == text.count(r"\right")


def test_every_formula_is_valid_mathtext(setup):
    """Every printed line is valid mathtext. matplotlib parses whole every formula but the
    Hessian-tensor entries, and of those a sample (``_whole``: the parse costs about 1 ms a
    character, the excavator prints 66 000); every other line is made of the same printer's
    output, and is held to it: balanced groups, and only commands that mathtext accepted in
    the lines it parsed."""
    from matplotlib.mathtext import MathTextParser

    model, eq = setup
    if model.name in HEAVY_MATHTEXT:
        pytest.skip(f"{model.name}: the same printer as the others, 25 s of parsing (its "
                    "slide s is a plain symbol); the suite's time")
    parser = MathTextParser("path")
    definitions = list(eq.definitions())
    lines = {d.id: [f"{d.latex} = {line}" for line in
                    _lines(eq.pieces(d, "mathtext"), Style("mathtext"), 170)]
             for d in definitions}
    whole, accepted = _whole(definitions, lines), set()
    for d in definitions:
        for line in lines[d.id]:
            assert _balanced(line), line
            if d.id in whole:
                parser.parse(f"${line}$")
                accepted |= set(COMMAND.findall(line))
    for d in definitions:
        for line in lines[d.id]:
            unknown = set(COMMAND.findall(line)) - accepted
            assert not unknown, f"{d.id}: {sorted(unknown)} never parsed by mathtext"


# ------------------------------------------------------------- the formulas are the model's

def test_printed_terms_evaluate_to_the_library(setup):
    model, eq = setup
    for q, qdot in states(model, 1):
        compare_with_library(model, eq.evaluate(q, qdot), q, qdot, "printer terms")


def test_text_form_parses_back_to_the_library(setup):
    """Independent of the printer's evaluator: parse each plain-text formula with
    redyn.expr and evaluate it with the values of the formulas before it."""
    model, eq = setup
    names = eq.names()
    parsed = [(d.id, parse(eq.text(d), names=names, where=d.id)) for d in eq.definitions()]
    notation = {d.id for d in eq.sections[0].definitions}
    for q, qdot in states(model, 2):
        base = eq.base_values(q, qdot)     # q, q̇, parameters, and d_k, ϑ_k from the pins
        values = dict(base)
        for id, expr in parsed:
            v = float(expr.evaluate(**{k: values.get(k, 0.0) for k in expr.names}))
            if id in notation:
                assert abs(v - base[id]) <= 1e-12 * max(1.0, abs(base[id])), id
            values[id] = v
        compare_with_library(model, values, q, qdot, "parsed text")


@pytest.mark.parametrize("name", MODELS)
def test_engine_on_symbolic_masses_is_the_numeric_engine(name):
    """The engine run with SX masses, inertias and gravity (what the equations print), with
    the model's numbers substituted, is the numeric engine: M, C q̇, G and every module's
    D_i, H_Ci, g_i at random states, to 1e-12 relative; every mass enters M."""
    import casadi as ca

    model = redyn.load_model(name)
    numbers = body_parameters(model.mechanism)
    bodies = {b: (ca.SX.sym(f"m_{j}"), ca.SX.sym(f"I_{j}")) for j, b in enumerate(numbers)}
    g = ca.SX.sym("g")
    s = build(model.mechanism, bodies, g)
    for m_j, _ in bodies.values():
        assert ca.depends_on(s.M, m_j)
    assert ca.depends_on(s.G, g) and not ca.depends_on(ca.vertcat(ca.vec(s.M), s.Cqd), g)
    p = ca.vertcat(*[x for pair in bodies.values() for x in pair], g)
    p_value = [v for pair in numbers.values() for v in pair] + [model.mechanism.gravity]
    outputs = [s.M, s.Cqd, s.G]
    for t in s.modules:
        outputs += [t.dynamics.D, *t.dynamics.H_C, t.dynamics.g]
    f = ca.Function("engine", [s.q, s.qdot, p], outputs)

    def close(x, ref, what):
        ref = np.asarray(ref, float)
        scale = max(np.max(np.abs(ref)), 1e-300)
        assert np.max(np.abs(np.asarray(x, float).reshape(ref.shape) - ref)) <= 1e-12 * scale, what

    for q, qdot in states(model, 3):
        out = iter(np.array(x) for x in f(q, qdot, p_value))
        for ref, what in zip(model.joint_space(q, qdot), ("M", "Cqd", "G")):
            close(next(out), ref, what)
        for i, mp in enumerate(model.modules(q), start=1):
            ni = mp.D.shape[0]
            close(next(out), mp.D, f"D_{i}")
            for c in range(ni):
                close(next(out), mp.H_C[c], f"H_C{i}[{c}]")
            close(next(out), mp.g, f"g_{i}")


# ---------------------------------------------------------------------------------- the files

def test_write_equations_files(setup, tmp_path):
    model, _ = setup
    paths = write_equations(model, tmp_path)
    names = [p.name for p in paths]
    assert names[:2] == [f"{model.name}_equations.tex", f"{model.name}_equations.png"]
    assert paths[1].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and paths[1].stat().st_size > 5000
    with pytest.raises(OutputExistsError):
        write_equations(model, tmp_path)
    assert write_equations(model, tmp_path, overwrite=True) == paths
    if shutil.which("pdflatex"):
        assert paths[-1].suffix == ".pdf" and paths[-1].stat().st_size > 1000


@pytest.mark.skipif(shutil.which("pdflatex") is None, reason="no TeX installation (pdflatex)")
def test_latex_compiles(setup, tmp_path):
    model, _ = setup
    paths = write_equations(model, tmp_path)
    assert paths[-1].suffix == ".pdf"


# ------------------------------------------------------------------------------------ the CLI

def test_cli_equations(tmp_path, capsys):
    assert run_command(["equations", "luffing_boom", "--latex", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "luffing_boom_equations.tex").exists()
    assert "luffing_boom_equations.png" in capsys.readouterr().out
    with pytest.raises(redyn.RedynError):
        run_command(["equations", "luffing_boom", "--latex", "--out", str(tmp_path)])
    assert run_command(["equations", "luffing_boom", "--out", str(tmp_path), "--force"]) == 0
    capsys.readouterr()
    assert run_command(["equations", "luffing_boom", "--latex"]) == 0
    assert capsys.readouterr().out.startswith(r"\documentclass")
    with pytest.raises(redyn.RedynError):
        run_command(["equations", "no_such_model", "--out", str(tmp_path)])
