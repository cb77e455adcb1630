"""The printed equations of the slewing excavator (issue 26) against the independent spatial
oracle (tests/oracle_spatial.py: absolute coordinates, Newton–Euler per body, Lagrange
multipliers; it imports nothing of redyn).

The plain-text form of every printed formula is parsed back by redyn's safe expression
parser and evaluated in order, each definition from the values of those before it (as
tests/test_equations.py does against the library); the printed M, C q̇, G, the actuator
lengths d and the rows of J (d_1 = ψ for the swing drive, the cylinder modules' last J row
for the cylinders) must equal the oracle's to 1e-9 relative at 25 random states with swing
rates up to 3 rad/s, and at a pure swing, whose centrifugal loads on the front the printed
C q̇ must carry. tests/test_equations.py runs its planar checks (document, mathtext, the
printer's own evaluation against the library, the files) on the slewing machine too.
"""

from __future__ import annotations

import numpy as np
import pytest
from oracle_spatial import SlewingExcavator, slewing_excavator
from test_slewing import _states

import redyn
from redyn.export.latex import Style, equations_latex, explicit_equations
from redyn.export.latex import split_lines as _lines
from redyn.expr import parse

TOL = 1e-9


@pytest.fixture(scope="module")
def printed():
    """(model, equations, parsed [(id, expression)] in the document's order)."""
    model = redyn.load_model("slewing_excavator")
    eq = explicit_equations(model)
    names = eq.names()
    return model, eq, [(d.id, parse(eq.text(d), names=names, where=d.id))
                       for d in eq.definitions()]


def _values(eq, parsed, q, qd, parameters=None) -> dict:
    """Every printed quantity at (q, q̇), from its parsed text (q, q̇, the parameters and
    the named kinematics ϑ_k, φ_r from the pins as inputs, as in test_equations);
    ``parameters`` overrides the parameters' values."""
    values = {**eq.base_values(q, qd), **(parameters or {})}
    for id, expr in parsed:
        values[id] = float(expr.evaluate(**{k: values.get(k, 0.0) for k in expr.names}))
    return values


def _terms(model, v) -> tuple:
    """(M (n, n), C q̇ (n,), G (n,), d (m,), J (m, n)) assembled from the printed values."""
    n, mech = model.n, model.mechanism
    M = np.array([[v[f"M_{min(a, b) + 1}{max(a, b) + 1}"] for b in range(n)] for a in range(n)])
    Cqd = np.array([v[f"Cqd_{a + 1}"] for a in range(n)])
    G = np.array([v[f"G_{a + 1}"] for a in range(n)])
    d = np.array([v[f"d_{k + 1}"] for k in range(model.n_act)])
    J = np.zeros((model.n_act, n))
    J[list(mech.actuators).index(mech.slew.drive), mech.slew.coordinate] = 1.0
    modules = model.modules(np.zeros(n))
    for i, mod in enumerate(mech.modules, start=1):
        if mod.kind == "cylinder":
            last = modules[i - 1].D.shape[0]
            J[list(mech.actuators).index(mod.actuator)] = [v.get(f"J{i}_{last}{j + 1}", 0.0)
                                                           for j in range(n)]
    return M, Cqd, G, d, J


def _close(x, ref, what, q):
    err = np.linalg.norm(np.asarray(x) - ref) / np.linalg.norm(ref)
    assert err <= TOL, f"{what}: relative error {err:.3g} at q = {q}"
    return err


def test_printed_formulas_are_the_spatial_oracle(printed):
    model, eq, parsed = printed
    oracle, worst = slewing_excavator(), 0.0
    for q, qd, _ in _states():
        M, Cqd, G, d, J = _terms(model, _values(eq, parsed, q, qd))
        M_o, C_o, G_o, J_o = oracle.terms(q, qd)
        for x, ref, what in ((M, M_o, "M"), (Cqd, C_o, "C qdot"), (G, G_o, "G"),
                             (J, J_o, "J"), (d, oracle.lengths(q), "d")):
            worst = max(worst, _close(x, ref, what, q))
    assert worst > 0


def test_pure_swing_loads_the_front(printed):
    """At a pure swing (q̇ = [ψ̇, 0, 0, 0]) the front feels the centrifugal loads
    −½ ∂M_ψψ/∂θ ψ̇² (the oracle's); the swing inertia M_ψψ varies with the front's pose."""
    model, eq, parsed = printed
    oracle = slewing_excavator()
    q = np.radians([30.0, 20.0, -80.0, -50.0])
    qd = np.array([2.5, 0.0, 0.0, 0.0])
    M, Cqd, *_ = _terms(model, _values(eq, parsed, q, qd))
    _, C_o, *_ = oracle.terms(q, qd)
    _close(Cqd, C_o, "C qdot", q)
    assert np.min(np.abs(Cqd[1:])) > 1e-3 * np.abs(Cqd).max()   # every front joint loaded
    q_other = q + np.radians([0, 25, 40, 30])
    M_other, *_ = _terms(model, _values(eq, parsed, q_other, qd))
    _close(M_other, oracle.terms(q_other, qd)[0], "M", q_other)
    assert abs(M_other[0, 0] - M[0, 0]) > 0.05 * M[0, 0]     # the swing inertia M_ψψ(θ)
    text = {d.id: eq.text(d) for d in eq.definitions()}
    assert "theta1" in text["D1_11"] and "psi" not in text["D1_11"]
    assert "Ixy_1*sin(2.0*theta1)" in text["D1_11"]       # the boom's tensor about the axis
    assert not any("psi" in text[f"G_{a}"] for a in range(1, 5))   # vertical axis: no ψ


ENTRY = {"Ixx": (0, 0), "Iyy": (1, 1), "Ixy": (0, 1), "Ixz": (0, 2), "Iyz": (1, 2),
         "I": (2, 2)}


def test_printed_tensor_parameters_are_the_oracle_s(printed):
    """The full tensors print as parameters I_j,ab (and I_j = I_j,zz): with every tensor
    entry of the front's links and the carriage changed (by up to 20 %, still a rigid
    body's), the printed M, C q̇ at those values are the oracle's with those tensors."""
    model, eq, parsed = printed
    oracle = SlewingExcavator()          # its own: slewing_excavator() is shared (cached)
    rng = np.random.default_rng(8)
    new, seen = {}, set()
    for id, (value, _, body) in eq.parameters.items():
        head = id.split("_")[0]
        if head in ENTRY and body in oracle.link:
            new[id] = value * rng.uniform(0.9, 1.1) if head != "I" else value * 1.2
            a, b = ENTRY[head]
            T = oracle.link[body]["inertia"] = [list(r) for r in oracle.link[body]["inertia"]]
            T[a][b] = T[b][a] = new[id]
            seen.add(head)
    assert seen == set(ENTRY)
    assert {"Ixz_1", "Iyz_1"} <= set(eq.names())
    for q, qd, _ in _states(5, seed=3):
        M, Cqd, *_ = _terms(model, _values(eq, parsed, q, qd, new))
        M_o, C_o, *_ = oracle.terms(q, qd)
        _close(M, M_o, "M", q)
        _close(Cqd, C_o, "C qdot", q)
        M_file, *_ = _terms(model, _values(eq, parsed, q, qd))
        assert np.abs(M_file - M).max() > 1e-3 * np.abs(M).max()     # the change shows


def test_document_states_the_slew(printed):
    model, eq, _ = printed
    tex = equations_latex(model, eq)
    assert r"R_k(\psi) = \cos \psi\, I" in tex and "$d_{1} = \\psi$" in tex
    assert r"the module coordinates are $[\psi, q_{2}]$" in tex
    assert r"Swing drive \texttt{swing}: hydraulic motor" in tex
    assert "Cylinder \\texttt{swing}" not in tex


def test_new_terms_are_valid_mathtext(printed):
    """The formulas with the slewing machine's own terms parse with matplotlib's mathtext:
    the swing inertia and couplings in the tensor parameters (row ψ of D_1), the swing
    drive's d_1 = ψ, a carried cylinder module's D_2 and the merged row ψ (the whole
    document's 160 000 characters are the planar printer's, checked in test_equations)."""
    from matplotlib.mathtext import MathTextParser

    _, eq, _ = printed
    parser = MathTextParser("path")
    chosen = {"d_1", "D1_11", "D1_12", "D1_13", "D2_11", "M_11", "M_12", "Cqd_1", "G_1"}
    found = set()
    for d in eq.definitions():
        if d.id in chosen:
            found.add(d.id)
            for line in _lines(eq.pieces(d, "mathtext"), Style("mathtext"), 170):
                parser.parse(f"${d.latex} = {line}$")
    assert found == chosen
    for id in eq.parameters:
        parser.parse(f"${eq.alg.atoms[id].latex}$")
