"""The explicit equations of a machine as a LaTeX document (the paper's Appendices A-C).

``equations_latex(model)`` prints, for every module, D_i, H_Ci and g_i (paper eq. 2, 8),
for the cylinder modules also J_i and H_i (eq. 9-10, 22-26), and the merged model M, C q̇,
G (eq. 12) in terms of those. ``write_equations(model, out_dir)`` writes the .tex file, a PNG
of the key equations (matplotlib mathtext) and, if ``pdflatex`` is installed, the PDF.

The masses m_j, inertias I_j of the bodies and gravity g are named symbols; the geometry of
the machine enters as numbers. The module dynamics are rebuilt here on those symbols with
the engine's own pieces (influence coefficients, ``module_dynamics``), the cylinder modules
in their own coordinates q_i = [ϑ_k, d_k] as in the paper — or, for a cylinder whose barrel
is pinned to a moving link, q_i = [q, ϑ̄_k, d_k] (ϑ̄_k: the axis angle relative to that link)
on the closure's chain (k), the link's joints followed by the R-P pair. The closures' J_i,
H_i are the engine's, with the cylinder lengths d_k recognised as named quantities.

CasADi prints expressions as a graph of shared subexpressions; here a small normaliser walks
that graph into a canonical sum of terms ``c · Π atomᵉ · trig`` where the trigonometric part
is one sin or cos of an integer combination of angles (products are expanded by the
product-to-sum rules, so sin² + cos² collapses to 1). What does not fit (atan2, square
roots and quotients of sums) stays an atom with normalised arguments. The same terms are
printed as LaTeX (numbers to 6 significant digits), as plain text (full precision), and can
be evaluated numerically: ``explicit_equations(model).evaluate(q, qdot)``.
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import casadi as ca
import numpy as np

from redyn.errors import RedynError, refuse_existing
from redyn.mechanics.kinematics import X_AXIS, LinkChain, TreeKinematics, embed
from redyn.mechanics.model import Model
from redyn.mechanics.modules import BodyMotion, module_dynamics
from redyn.mechanics.screw import PRISMATIC, REVOLUTE, ScrewJoint
from redyn.mechanics.symbolic import PLANAR_INERTIA

_OPS = {getattr(ca, k): k[3:] for k in dir(ca) if k.startswith("OP_")}
PRUNE = 1e-13          # relative size below which a term is cancellation noise
LATEX_DIGITS = 6


# =============================================================================== the algebra

@dataclass(frozen=True)
class Atom:
    """A factor of a term that is not a number or a trigonometric function of angles.

    kind: "sym" (a named quantity: q_i, q̇_i, d_k, m_j, a module entry ...), "func"
    (fn(args): atan2, acos, sin of a non-linear argument ...) or "group" (a sum that can
    only be raised to a power: a denominator, a square root).
    """

    id: str
    kind: str
    latex: str = ""
    text: str = ""
    fn: str = ""
    args: tuple = ()
    angle: bool = False        # an angle that may appear inside sin/cos
    parameter: bool = False    # a named machine parameter (grouped first when printing)


def _canon_freq(freq: dict):
    """(frequency tuple, sign): sorted non-zero coefficients, first one positive."""
    items = tuple(sorted((k, round(v, 12)) for k, v in freq.items() if round(v, 12) != 0))
    if items and items[0][1] < 0:
        return tuple((k, -v) for k, v in items), -1
    return items, 1


def _trig_term(kind: str, freq: dict, c: float):
    """[(trig, coefficient)] of c·sin/cos(freq·x) in canonical form."""
    f, sign = _canon_freq(freq)
    if not f:
        return [((), c)] if kind == "c" else []
    if kind == "s":
        c *= sign
    return [((kind, f), c)]


def _combine(f1, f2, s: int) -> dict:
    out = dict(f1)
    for k, v in f2:
        out[k] = out.get(k, 0.0) + s * v
    return out


def _trig_mul(t1, t2):
    """The product of two trigonometric parts as [(trig, factor)] (product to sum)."""
    if not t1:
        return [(t2, 1.0)]
    if not t2:
        return [(t1, 1.0)]
    (k1, f1), (k2, f2) = t1, t2
    dif, tot = _combine(f1, f2, -1), _combine(f1, f2, +1)
    if k1 == "c" and k2 == "c":
        return _trig_term("c", dif, 0.5) + _trig_term("c", tot, 0.5)
    if k1 == "s" and k2 == "s":
        return _trig_term("c", dif, 0.5) + _trig_term("c", tot, -0.5)
    if k1 == "s":
        return _trig_term("s", tot, 0.5) + _trig_term("s", dif, 0.5)
    return _trig_term("s", tot, 0.5) + _trig_term("s", dif, -0.5)


def _mono_mul(m1, m2):
    out = dict(m1)
    for a, e in m2:
        out[a] = out.get(a, 0) + e
    return tuple(sorted((a, e) for a, e in out.items() if e != 0))


def _num_key(c: float) -> str:
    return f"{c:.15g}"


class Algebra:
    """Polynomials over atoms with trigonometric parts, as {(mono, trig): coefficient}."""

    def __init__(self):
        self.atoms: dict[str, Atom] = {}
        self.relations: list[tuple[str, dict]] = []   # (atom d, N): d² = N

    # -- atoms ---------------------------------------------------------------------------
    def symbol(self, id: str, latex: str, angle=False, parameter=False) -> dict:
        if id not in self.atoms:
            self.atoms[id] = Atom(id, "sym", latex, id, angle=angle, parameter=parameter)
        return self.atom_poly(id)

    @staticmethod
    def atom_poly(id: str, e=1) -> dict:
        return {(((id, Fraction(e)),), ()): 1.0}

    def key(self, p: dict) -> str:
        return " + ".join(f"{_num_key(c)}*{m}*{t}" for (m, t), c in sorted(p.items(), key=str))

    def func(self, fn: str, args) -> dict:
        id = f"{fn}({'; '.join(self.key(a) for a in args)})"
        if id not in self.atoms:
            self.atoms[id] = Atom(id, "func", fn=fn, args=tuple(args))
        return self.atom_poly(id)

    def group(self, p: dict, e) -> dict:
        id = f"({self.key(p)})"
        if id not in self.atoms:
            self.atoms[id] = Atom(id, "group", args=(p,))
        return self.atom_poly(id, e)

    # -- arithmetic ----------------------------------------------------------------------
    @staticmethod
    def const(c: float) -> dict:
        return {((), ()): float(c)} if c != 0 else {}

    @staticmethod
    def prune(p: dict) -> dict:
        if not p:
            return p
        big = max(abs(c) for c in p.values())
        return {k: c for k, c in p.items() if abs(c) > PRUNE * big}

    def add(self, a: dict, b: dict, s: float = 1.0) -> dict:
        out = dict(a)
        for k, c in b.items():
            out[k] = out.get(k, 0.0) + s * c
        return self.prune({k: c for k, c in out.items() if c != 0})

    @staticmethod
    def scale(a: dict, s: float) -> dict:
        return {k: c * s for k, c in a.items()} if s != 0 else {}

    def mul(self, a: dict, b: dict) -> dict:
        out: dict = {}
        for (m1, t1), c1 in a.items():
            for (m2, t2), c2 in b.items():
                mono = _mono_mul(m1, m2)
                for t, f in _trig_mul(t1, t2):
                    k = (mono, t)
                    out[k] = out.get(k, 0.0) + c1 * c2 * f
        out = self.prune({k: c for k, c in out.items() if c != 0})
        return self._expand_groups(out)

    def _expand_groups(self, p: dict) -> dict:
        """Multiply out groups raised to positive integer powers."""
        todo = [k for k in p if any(self.atoms[a].kind == "group" and e.denominator == 1
                                    and e > 0 for a, e in k[0])]
        if not todo:
            return p
        out = {k: c for k, c in p.items() if k not in todo}
        for k in todo:
            mono, trig = k
            rest = {((tuple(ae for ae in mono if not (self.atoms[ae[0]].kind == "group" and
                                                    ae[1].denominator == 1 and ae[1] > 0)),
                      trig)): p[k]}
            for a, e in mono:
                if self.atoms[a].kind == "group" and e.denominator == 1 and e > 0:
                    for _ in range(int(e)):
                        rest = self.mul(rest, self.atoms[a].args[0])
            out = self.add(out, rest)
        return out

    def power_int(self, a: dict, k: int) -> dict:
        out = self.const(1.0)
        for _ in range(k):
            out = self.mul(out, a)
        return out

    def _monomial_inverse(self, b: dict):
        """1/b if b is c·Π atomᵉ, else None."""
        if len(b) != 1:
            return None
        (mono, trig), c = next(iter(b.items()))
        if trig:
            return None
        return {(tuple((a, -e) for a, e in mono), ()): 1.0 / c}

    def _common_mono(self, b: dict):
        monos = [dict(m) for m, _ in b]
        atoms = set().union(*monos)
        common = {a: min(m.get(a, 0) for m in monos) for a in atoms}
        return tuple(sorted((a, e) for a, e in common.items() if e != 0))

    def _recognise(self, b: dict):
        """α·d² if b = α N for a relation d² = N (e.g. |E − L|² = d²), else None."""
        for atom, N in self.relations:
            if set(b) != set(N) and self.prune(b).keys() != N.keys():
                continue
            ref = max(N, key=lambda k: abs(N[k]))
            alpha = b.get(ref, 0.0) / N[ref]
            big = max(abs(c) for c in b.values())
            if alpha != 0 and all(abs(b.get(k, 0.0) - alpha * N.get(k, 0.0)) <= 1e-10 * big
                                  for k in set(b) | set(N)):
                return {(((atom, Fraction(2)),), ()): alpha}
        return None

    def _leading(self, b: dict) -> float:
        return b[min(b, key=str)]

    def div(self, a: dict, b: dict) -> dict:
        if not b:
            return self.func("div", [a, b])
        inv = self._monomial_inverse(b)
        if inv is None:
            m0 = self._common_mono(b)
            m0_inv = {(tuple((x, -e) for x, e in m0), ()): 1.0}
            rest = self.mul(b, m0_inv) if m0 else b
            rec = self._recognise(rest)
            if rec is not None:
                inv = self.mul(m0_inv, self._monomial_inverse(rec))
            else:
                lead = self._leading(rest)
                inv = self.mul(m0_inv, self.scale(self.group(self.scale(rest, 1 / lead), -1),
                                                  1 / lead))
        return self.mul(a, inv)

    def sqrt(self, b: dict) -> dict:
        if not b:
            return {}
        if len(b) == 1:
            (mono, trig), c = next(iter(b.items()))
            if not trig and c > 0 and all(self.atoms[a].kind != "sym" or e % 2 == 0
                                          or self._positive(a) for a, e in mono):
                return {(tuple((a, e / 2) for a, e in mono), ()): math.sqrt(c)}
        rec = self._recognise(b)
        if rec is not None and next(iter(rec.values())) > 0:
            ((mono, _), alpha), = rec.items()
            return {(((mono[0][0], Fraction(1)),), ()): math.sqrt(alpha)}
        return self.group(b, Fraction(1, 2))

    def _positive(self, id: str) -> bool:
        a = self.atoms[id]
        return a.parameter or any(r == id for r, _ in self.relations)

    def power(self, b: dict, e: float) -> dict:
        fe = Fraction(e).limit_denominator(1000)
        if abs(float(fe) - e) > 1e-15:
            return self.func("pow", [b, self.const(e)])
        if fe.denominator == 1:
            k = int(fe)
            if k >= 0:
                return self.power_int(b, k)
            return self.div(self.const(1), self.power_int(b, -k))
        if fe == Fraction(1, 2):
            return self.sqrt(b)
        if len(b) == 1:
            (mono, trig), c = next(iter(b.items()))
            if not trig and c > 0:
                return {(tuple((a, x * fe) for a, x in mono), ()): c ** float(fe)}
        return self.group(b, fe)

    def trig(self, kind: str, p: dict) -> dict:
        """sin or cos of p: expanded if p is linear in angles, an atom otherwise."""
        freq, c0 = {}, 0.0
        for (mono, trig), c in p.items():
            if trig:
                break
            if not mono:
                c0 += c
            elif len(mono) == 1 and mono[0][1] == 1 and self.atoms[mono[0][0]].angle:
                freq[mono[0][0]] = freq.get(mono[0][0], 0.0) + c
            else:
                break
        else:
            cs, sn = math.cos(c0), math.sin(c0)
            if kind == "s":   # sin(f + c0) = cos c0 sin f + sin c0 cos f
                parts = _trig_term("s", freq, cs) + _trig_term("c", freq, sn)
            else:             # cos(f + c0) = cos c0 cos f − sin c0 sin f
                parts = _trig_term("c", freq, cs) + _trig_term("s", freq, -sn)
            out: dict = {}
            for t, c in parts:
                out[((), t)] = out.get(((), t), 0.0) + c
            return self.prune({k: c for k, c in out.items() if c != 0})
        return self.func("sin" if kind == "s" else "cos", [p])


# ================================================================ CasADi SX graph → algebra

class Normalizer:
    """Walks SX expressions into the algebra; ``names`` maps SX nodes to named atoms."""

    def __init__(self, alg: Algebra):
        self.alg = alg
        # Keyed by node address; the node itself is kept so that the address stays unique.
        self.names: dict[int, tuple] = {}
        self.memo: dict[int, tuple] = {}

    def name(self, sx, poly: dict) -> None:
        """Print the node ``sx`` (an SX scalar) as ``poly`` (a named atom)."""
        self.names[sx.element_hash()] = self.memo[sx.element_hash()] = (sx, poly)

    def __call__(self, sx) -> dict:
        sx = ca.SX(sx)
        if sx.numel() != 1:
            raise ValueError("normalise one scalar at a time")
        if sx.nnz() == 0:
            return {}
        stack = [(sx, False)]
        while stack:
            node, ready = stack.pop()
            h = node.element_hash()
            if h in self.memo:
                continue
            if h in self.names:
                self.memo[h] = self.names[h]
            elif node.is_constant():
                self.memo[h] = (node, self.alg.const(float(node)))
            elif node.is_symbolic():
                raise ValueError(f"symbol '{node.name()}' has no name in the equations")
            elif not ready:
                stack.append((node, True))
                stack += [(node.dep(i), False) for i in range(node.n_dep())]
            else:
                args = [self.memo[node.dep(i).element_hash()][1] for i in range(node.n_dep())]
                self.memo[h] = (node, self._op(node, args))
        return self.memo[sx.element_hash()][1]

    def _op(self, node, a) -> dict:
        alg, op = self.alg, _OPS.get(node.op(), str(node.op()))
        if op == "ADD":
            return alg.add(a[0], a[1])
        if op == "SUB":
            return alg.add(a[0], a[1], -1.0)
        if op == "NEG":
            return alg.scale(a[0], -1.0)
        if op == "TWICE":
            return alg.scale(a[0], 2.0)
        if op == "MUL":
            return alg.mul(a[0], a[1])
        if op == "SQ":
            return alg.mul(a[0], a[0])
        if op == "DIV":
            return alg.div(a[0], a[1])
        if op == "INV":
            return alg.div(alg.const(1.0), a[0])
        if op == "SQRT":
            return alg.sqrt(a[0])
        if op in ("SIN", "COS"):
            return alg.trig(op[0].lower(), a[0])
        if op in ("POW", "CONSTPOW"):
            e = node.dep(1)
            if e.is_constant():
                return alg.power(a[0], float(e))
            return alg.func("pow", a)
        if op == "HYPOT":
            return alg.sqrt(alg.add(alg.mul(a[0], a[0]), alg.mul(a[1], a[1])))
        if op in _FUNCS:
            return alg.func(op.lower(), a)
        raise ValueError(f"operation {op} is not supported by the equation printer")


_FUNCS = {"TAN", "ATAN2", "ACOS", "ASIN", "ATAN", "EXP", "LOG", "FABS", "SIGN", "TANH", "SINH",
          "COSH", "FMIN", "FMAX"}
_MATH = {"sin": math.sin, "cos": math.cos, "tan": math.tan, "atan2": math.atan2,
         "acos": math.acos, "asin": math.asin, "atan": math.atan, "exp": math.exp,
         "log": math.log, "fabs": abs, "sign": lambda x: float(np.sign(x)), "tanh": math.tanh,
         "sinh": math.sinh, "cosh": math.cosh, "fmin": min, "fmax": max,
         "pow": math.pow, "div": lambda a, b: a / b}
_TEXT_FN = {"fabs": "abs", "fmin": "min", "fmax": "max"}


# ====================================================================== printing, evaluating

@dataclass
class Style:
    """Tokens of one output flavour: LaTeX (amsmath or matplotlib mathtext) or plain text."""

    kind: str                                   # "latex", "mathtext", "text"

    @property
    def tex(self) -> bool:
        return self.kind != "text"

    def num(self, c: float) -> str:
        if not self.tex:
            return repr(float(c))
        s = f"{c:.{LATEX_DIGITS}g}"
        if "e" in s:
            mant, exp = s.split("e")
            return f"{mant} \\times 10^{{{int(exp)}}}"
        return s

    def fn_name(self, fn: str) -> str:
        if not self.tex:
            return _TEXT_FN.get(fn, fn)
        if fn in ("sin", "cos", "tan", "exp", "log", "tanh", "sinh", "cosh"):
            return f"\\{fn}"
        name = {"acos": "arccos", "asin": "arcsin", "atan": "arctan"}.get(fn)
        if name:
            return f"\\{name}"
        name = {"fabs": "abs", "fmin": "min", "fmax": "max"}.get(fn, fn)
        return f"\\operatorname{{{name}}}" if self.kind == "latex" else f"\\mathrm{{{name}}}"

    def paren(self, s: str) -> str:
        return f"\\left({s}\\right)" if self.tex else f"({s})"

    def times(self) -> str:
        return "\\," if self.tex else "*"


class Printer:
    """Renders algebra polynomials; the term structure is the same for every style."""

    def __init__(self, alg: Algebra, order: dict[str, int]):
        self.alg, self.order = alg, order

    def _atom_rank(self, id: str):
        a = self.alg.atoms[id]
        return (0 if a.parameter else 1 if a.kind == "sym" else 2, self.order.get(id, 10**6), id)

    def atom(self, id: str, st: Style) -> str:
        a = self.alg.atoms[id]
        if a.kind == "sym":
            return a.latex if st.tex else a.text
        if a.kind == "func":
            args = ", ".join(self.poly(p, st) for p in a.args)
            name = st.fn_name(a.fn)
            if st.tex and a.fn == "pow":
                return f"{st.paren(self.poly(a.args[0], st))}^{{{self.poly(a.args[1], st)}}}"
            return f"{name}{st.paren(args)}" if st.tex else f"{name}({args})"
        return self.poly(a.args[0], st)   # a group: its parentheses come from power()

    def _power(self, id: str, e: Fraction, st: Style) -> str:
        """atom^e for e > 0."""
        a = self.alg.atoms[id]
        body = self.atom(id, st)
        if a.kind == "group":
            if e == Fraction(1, 2):
                return f"\\sqrt{{{body}}}" if st.tex else f"sqrt({body})"
            body = st.paren(body)
        if e == 1:
            return body
        if st.tex:
            exp = str(e.numerator) if e.denominator == 1 else f"{e.numerator}/{e.denominator}"
            if a.kind == "func":
                body = st.paren(body)
            return f"{body}^{{{exp}}}"
        exp = str(e.numerator) if e.denominator == 1 else f"({e.numerator}/{e.denominator})"
        return f"{body}**{exp}"

    def _trig(self, trig, st: Style) -> str:
        kind, freq = trig
        parts = []
        for i, (var, c) in enumerate(freq):
            name = self.atom(var, st)
            mag = abs(c)
            coef = "" if mag == 1 else (st.num(mag) + ("" if st.tex else "*"))
            sign = "-" if c < 0 else ("+" if i else "")
            parts.append(f"{sign} {coef}{name}".strip() if st.tex else f"{sign}{coef}{name}")
        arg = " ".join(parts) if st.tex else "".join(parts)
        fn = ("\\sin" if kind == "s" else "\\cos") if st.tex else ("sin" if kind == "s" else "cos")
        if st.tex and len(freq) == 1 and abs(freq[0][1]) == 1:
            return f"{fn}{arg}" if arg[0] == "\\" else f"{fn} {arg}"
        return f"{fn}{st.paren(arg)}" if st.tex else f"{fn}({arg})"

    def _factors(self, mono, trig, st: Style):
        num, den = [], []
        for a, e in sorted(mono, key=lambda ae: self._atom_rank(ae[0])):
            (num if e > 0 else den).append(self._power(a, abs(e), st))
        if trig:
            num.insert(len([1 for a, e in mono if e > 0 and self.alg.atoms[a].kind == "sym"]),
                       self._trig(trig, st))
        return num, den

    def term(self, mono, trig, c: float, st: Style, first: bool) -> "Piece":
        """One term c · Π atomᵉ · trig as a signed piece."""
        num, den = self._factors(mono, trig, st)
        neg = c < 0
        mag = abs(c)
        sep = st.times()
        if st.tex:
            coef = "" if (mag == 1 and (num or den)) else st.num(mag)
            numerator = sep.join(x for x in [coef] + num if x) or "1"
            body = f"\\frac{{{numerator}}}{{{sep.join(den)}}}" if den else numerator
        else:
            coef = "" if (mag == 1 and (num or den)) else st.num(mag)
            body = "*".join(x for x in [coef] + num if x) or "1"
            for d in den:
                body += f"/{d}" if not d.startswith("(") and "*" not in d else f"/({d})"
        return Piece(neg, first, body)

    def _sort_key(self, k):
        mono, trig = k
        deg = sum(float(e) for _, e in mono)
        return (tuple(self._atom_rank(a) for a, _ in mono), deg, tuple(float(e) for _, e in mono),
                trig and (trig[0], trig[1]))

    def _factor_text(self, mono, st: Style) -> str:
        """A monomial as a factor: m_4 g, or \\frac{m_4}{I_2} (text: (m_4/(I_2)))."""
        ordered = sorted(mono, key=lambda ae: self._atom_rank(ae[0]))
        num = st.times().join(self._power(a, e, st) for a, e in ordered if e > 0)
        den = st.times().join(self._power(a, -e, st) for a, e in ordered if e < 0)
        if not den:
            return num
        if st.tex:
            return f"\\frac{{{num or 1}}}{{{den}}}"
        return f"({num or 1}/({den}))"

    def units(self, p: dict, st: Style, grouping: str = "") -> list["Piece"]:
        """The polynomial as signed pieces, for line breaking. ``grouping``: "parameters"
        factors the named parameters out of their terms (m_4 (1.69 + 1.2 cos θ_2)),
        "denominator" the common denominators (1/d² (…)), "" neither."""
        p = self.alg.prune(p)
        if not p:
            return [Piece(False, True, "0")]
        groups: dict = {}
        for (mono, trig), c in p.items():
            if grouping == "parameters":
                out_ = tuple(ae for ae in mono if self.alg.atoms[ae[0]].parameter)
            elif grouping == "denominator":
                out_ = tuple(ae for ae in mono if ae[1] < 0)
            else:
                out_ = ()
            rest = tuple(ae for ae in mono if ae not in out_)
            groups.setdefault(out_, {})[(rest, trig)] = c
        pieces = []
        order = sorted(groups, key=lambda g: (len(g), [self._atom_rank(a) for a, _ in g]))
        for g in order:
            inner = groups[g]
            keys = sorted(inner, key=self._sort_key)
            if not g or len(inner) == 1:
                for m, t in keys:
                    pieces.append(self.term(_mono_mul(g, m), t, inner[(m, t)], st, not pieces))
                continue
            sign = -1.0 if inner[keys[0]] < 0 else 1.0
            sub = [self.term(m, t, sign * inner[(m, t)], st, i == 0)
                   for i, (m, t) in enumerate(keys)]
            lead = (sign < 0, not pieces)
            if grouping == "parameters":
                pieces.append(Piece(*lead, prefix=self._factor_text(g, st), inner=sub))
            elif st.tex:
                den = self._factor_text(tuple((a, -e) for a, e in g), st)   # e < 0 in g
                if len(sub) <= 3:
                    body = "".join(x.flat(st) for x in sub)
                    pieces.append(Piece(*lead, f"\\frac{{{body}}}{{{den}}}"))
                else:
                    pieces.append(Piece(*lead, prefix=f"\\frac{{1}}{{{den}}}", inner=sub))
            else:
                den = self._factor_text(tuple((a, -e) for a, e in g), st)
                pieces.append(Piece(*lead, prefix="", inner=sub, suffix=f"/({den})"))
        return pieces

    def poly(self, p: dict, st: Style, grouping: str = "") -> str:
        return "".join(x.flat(st) for x in self.units(p, st, grouping))


@dataclass
class Piece:
    """One summand: a term ``body``, or ``prefix (inner) suffix`` (breakable at inner)."""

    neg: bool
    first: bool
    body: str = ""
    prefix: str = ""
    inner: list | None = None
    suffix: str = ""

    def core(self, st: Style) -> str:
        if self.inner is None:
            return self.body
        prefix = self.prefix + ("*" if self.prefix and not st.tex else "")
        return f"{prefix}{st.paren(''.join(x.flat(st) for x in self.inner))}{self.suffix}"

    def flat(self, st: Style) -> str:
        return self.signed(self.core(st))

    def signed(self, core: str) -> str:
        if self.first:
            return f"-{core}" if self.neg else core
        return f" - {core}" if self.neg else f" + {core}"


class Evaluator:
    """Numerical value of algebra polynomials for given values of the named atoms."""

    def __init__(self, alg: Algebra, values: dict[str, float]):
        self.alg, self.values = alg, dict(values)

    def atom(self, id: str) -> float:
        if id in self.values:
            return self.values[id]
        a = self.alg.atoms[id]
        if a.kind == "sym":
            raise KeyError(f"no value for '{id}'")
        args = [self.poly(p) for p in a.args]
        v = _MATH[a.fn](*args) if a.kind == "func" else args[0]
        self.values[id] = v
        return v

    def poly(self, p: dict) -> float:
        total = 0.0
        for (mono, trig), c in p.items():
            v = c
            for a, e in mono:
                x = self.atom(a)
                v *= x ** int(e) if e.denominator == 1 else x ** float(e)
            if trig:
                kind, freq = trig
                arg = sum(k * self.atom(var) for var, k in freq)
                v *= math.sin(arg) if kind == "s" else math.cos(arg)
            total += v
        return total


# ============================================================================= the equations

GREEK = {"alpha", "beta", "gamma", "delta", "epsilon", "zeta", "eta", "theta", "iota", "kappa",
         "lambda", "mu", "nu", "xi", "pi", "rho", "sigma", "tau", "upsilon", "phi", "chi",
         "psi", "omega", "vartheta", "varphi"}


def latex_name(name: str, dot: bool = False) -> str:
    """'theta1' → \\theta_{1}; 'x_v' → \\mathrm{x\\_v}; dot: \\dot{\\theta}_{1}."""
    m = re.fullmatch(r"([A-Za-z]+?)_?(\d+)", name)
    head, sub = (m.group(1), m.group(2)) if m else (name, "")
    if head in GREEK:
        head = f"\\{head}"
    elif len(head) > 1:
        head = f"\\mathrm{{{head.replace('_', chr(92) + '_')}}}"
    if dot:
        head = f"\\dot{{{head}}}"
    return f"{head}_{{{sub}}}" if sub else head


def _tex_escape(s: str) -> str:
    for a, b in (("\\", "\\textbackslash{}"), ("_", "\\_"), ("&", "\\&"), ("%", "\\%"),
                 ("#", "\\#"), ("$", "\\$"), ("{", "\\{"), ("}", "\\}"), ("^", "\\^{}"),
                 ("~", "\\~{}")):
        s = s.replace(a, b)
    return s


@dataclass
class Definition:
    """One printed equation: ``lhs = poly``; ``id`` names its value for later equations."""

    id: str
    latex: str
    poly: dict
    grouping: str = ""        # how to print: "parameters", "denominator" or ""


@dataclass
class Section:
    title: str
    intro: str
    definitions: list[Definition] = field(default_factory=list)
    kind: str = ""            # "module", "merged", "notation"


class ExplicitEquations:
    """The explicit equations of a machine: sections of definitions over named atoms."""

    def __init__(self, model: Model):
        self.model = model
        self.alg = Algebra()
        self.norm = Normalizer(self.alg)
        self.order: dict[str, int] = {}
        self.sections: list[Section] = []
        self.parameters: dict[str, tuple[float, str, str]] = {}   # id -> (value, unit, body)
        self._build()
        self.printer = Printer(self.alg, self.order)

    # -- naming --------------------------------------------------------------------------
    def _sym(self, id: str, latex: str, sx=None, angle=False, parameter=False) -> dict:
        p = self.alg.symbol(id, latex, angle=angle, parameter=parameter)
        self.order.setdefault(id, len(self.order))
        if sx is not None:
            for e in ([sx] if sx.numel() == 1 else [sx[i] for i in range(sx.numel())]):
                self.norm.name(e, p)
        return p

    def _named(self, id: str, latex: str, angle=False, parameter=False):
        """A fresh SX symbol printed as the named atom ``id``."""
        x = ca.SX.sym(id)
        self._sym(id, latex, x, angle=angle, parameter=parameter)
        return x

    def _define(self, section: Section, id: str, latex: str, sx, grouping="") -> dict:
        poly = self.norm(sx)
        section.definitions.append(Definition(id, latex, poly, grouping))
        return poly

    # -- building ------------------------------------------------------------------------
    def _build(self) -> None:
        model, mech, s = self.model, self.model.mechanism, self.model.symbolic
        coords = model.coordinate_names
        for i, c in enumerate(coords):
            self._sym(_ident(c), latex_name(c), s.q[i], angle=True)
        for i, c in enumerate(coords):
            self._sym(f"{_ident(c)}_dot", latex_name(c, dot=True), s.qdot[i])
        # Body parameters, numbered as the paper does: the links in file order, then the
        # barrel and rod of each cylinder.
        masses = {}
        bodies = [(name, link.body.mass, link.body.inertia) for name, link in mech.links.items()]
        for name, act in mech.actuators.items():
            bodies += [(f"{name}.barrel", act.barrel.mass, act.barrel.inertia),
                       (f"{name}.rod", act.rod.mass, act.rod.inertia)]
        for j, (name, mass, inertia) in enumerate(bodies, start=1):
            m_j = ca.SX.sym(f"m_{j}")
            I_j = ca.SX.sym(f"I_{j}")
            for sx, id, latex, v, u in ((m_j, f"m_{j}", f"m_{{{j}}}", mass, "kg"),
                                        (I_j, f"I_{j}", f"I_{{{j}}}", inertia, "kg m^2")):
                self._sym(id, latex, sx, parameter=True)
                self.parameters[id] = (float(v), u, name)
            masses[name] = (m_j, I_j)
        g = self._named("g", "g", parameter=True)
        self.parameters["g"] = (mech.gravity, "m/s^2", "gravity")
        gravity = ca.vertcat(0, 0, -g)

        # Cylinder lengths and angles: named quantities d_k, ϑ_k with their definitions.
        notation = Section("Notation and kinematics", "", kind="notation")
        self.sections.append(notation)
        self.cylinders = {}
        for k, (name, act) in enumerate(mech.actuators.items(), start=1):
            cl = s.closures[name]
            d_def, th_def = self.norm(cl.d), self.norm(cl.theta)
            N = self.norm(cl.d.dep(0)) if cl.d.is_op(ca.OP_SQRT) else None
            notation.definitions += [Definition(f"d_{k}", f"d_{{{k}}}", d_def),
                                     Definition(f"vartheta_{k}", f"\\vartheta_{{{k}}}", th_def)]
            d_sym = self._named(f"d_{k}", f"d_{{{k}}}")
            th_sym = self._named(f"vartheta_{k}", f"\\vartheta_{{{k}}}", angle=True)
            self.norm.name(cl.d, self.alg.atom_poly(f"d_{k}"))
            self.norm.name(cl.theta, self.alg.atom_poly(f"vartheta_{k}"))
            if N is not None:
                self.alg.relations.append((f"d_{k}", N))
            self.cylinders[name] = (k, d_sym, th_sym)

        closures = [s.closures[name] for name in mech.actuators]
        self._cylinder_values = ca.Function("cylinders", [s.q], [
            ca.vertcat(*[cl.d for cl in closures]), ca.vertcat(*[cl.theta for cl in closures])])
        tree = TreeKinematics(mech, s.q)
        merged_terms = []
        for i, (term, mod) in enumerate(zip(s.modules, mech.modules), start=1):
            if mod.kind == "links":
                dyn_bodies = []
                for name in mod.links:
                    link = mech.links[name]
                    com = embed(tree.point(name, link.body.com))
                    m_j, I_j = masses[name]
                    dyn_bodies.append(BodyMotion(name, m_j, I_j * PLANAR_INERTIA,
                                                 tree.chain(name).influence(com)))
                dyn = module_dynamics(dyn_bodies, gravity)
                coords_i = [latex_name(c) for c in coords]
                sec = Section(f"Module {mod.name}: links " + ", ".join(mod.links),
                              "The module is explicit in the coordinates $q$: "
                              "$q_{%d} = q$, $J_{%d} = I$, $H_{%d} = 0$." % (i, i, i),
                              kind="module")
                J, H = None, None
            else:
                act = mech.actuators[mod.actuator]
                k, d_sym, th_sym = self.cylinders[mod.actuator]
                mb, Ib = masses[f"{mod.actuator}.barrel"]
                mr, Ir = masses[f"{mod.actuator}.rod"]
                closure = (f"the closure at the rod eye gives $\\dot q_{{{i}}} = J_{{{i}}} "
                           f"\\dot q$ and $\\ddot q_{{{i}}} = J_{{{i}}} \\ddot q + \\dot q^T "
                           f"H_{{{i}}} \\dot q$ (eq. 9-10, 22-26).")
                # The closure's chain (k) — the joints of the barrel's link, if any, then R at
                # the barrel pivot L and P along the axis u — over its module coordinates, as
                # the engine's cylinder module, with u = (0, cos ϑ_k, sin ϑ_k) and d = d_k.
                cl = s.closures[mod.actuator]
                u = ca.vertcat(0, ca.cos(th_sym), ca.sin(th_sym))
                chain = LinkChain((*cl.chain.joints[:cl.n_base], ScrewJoint(REVOLUTE, X_AXIS, cl.L),
                                   ScrewJoint(PRISMATIC, u, cl.L)), cl.chain.A)
                dyn = module_dynamics([
                    BodyMotion("barrel", mb, Ib * PLANAR_INERTIA,
                               chain.influence(cl.L + act.barrel.com * u, link=cl.n_base + 1)),
                    BodyMotion("rod", mr, Ir * PLANAR_INERTIA,
                               chain.influence(cl.L + (d_sym - act.rod.com) * u,
                                               link=cl.n_base + 2))],
                    gravity)
                if act.barrel_link is None:
                    coords_i = [f"\\vartheta_{{{k}}}", f"d_{{{k}}}"]
                    intro = (f"The R-P chain of cylinder {_tex_escape(mod.actuator)} from its "
                             f"barrel pivot, in its own coordinates "
                             f"$q_{{{i}}} = [\\vartheta_{{{k}}}, d_{{{k}}}]^T$ (angle of the "
                             f"cylinder axis and pin-to-pin length); " + closure)
                else:
                    rel = f"\\bar{{\\vartheta}}_{{{k}}}"
                    coords_i = [None] * model.n + [rel, f"d_{{{k}}}"]
                    host = _tex_escape(act.barrel_link)
                    a, b = mech.links[act.barrel_link].angle
                    q_i = ", ".join([latex_name(c) for c in coords] + [rel, f"d_{{{k}}}"])
                    intro = (f"The barrel of cylinder {_tex_escape(mod.actuator)} is pinned to "
                             f"the moving link {host}, so its chain is the joints of link "
                             f"{host} followed by the R-P pair at the barrel pivot; the module "
                             f"coordinates are $q_{{{i}}} = [{q_i}]^T$, with "
                             f"${rel} = \\vartheta_{{{k}}} - \\alpha_{{\\mathrm{{{host}}}}}$ "
                             f"the axis angle relative to {host} (absolute angle "
                             f"$\\alpha_{{\\mathrm{{{host}}}}} = {_angle_latex(a, b, coords)}$) "
                             f"and $d_{{{k}}}$ the pin-to-pin length. The entries are written "
                             f"in $q$ and the absolute $\\vartheta_{{{k}}}$, $d_{{{k}}}$. The "
                             f"first {model.n} module coordinates are $q$ itself: $J_{{{i}}} = "
                             f"[I; J_{{\\vartheta d}}]$, $H_{{{i},c}} = 0$ for $c \\le "
                             f"{model.n}$; " + closure)
                sec = Section(f"Module {mod.name}: cylinder {mod.actuator}", intro,
                              kind="module")
                J, H = term.J, term.H
            self.sections.append(sec)
            merged_terms.append(self._module_equations(sec, i, dyn, J, H, coords_i))
        self._merged(merged_terms)

    def _entry(self, sec: Section, id: str, latex: str, sx, grouping: str):
        """Print ``id = sx``; return the symbol that stands for it later (0 if it is 0)."""
        if not self.alg.prune(self._define(sec, id, latex, sx, grouping)):
            return 0
        return self._named(id, latex)

    def _module_equations(self, sec, i, dyn, J, H, coords_i):
        """Print D_i, H_Ci, g_i (and J_i, H_i); returns the entry symbols for the merge."""
        ni = dyn.D.shape[0]
        n = self.model.n
        Ds = self._symmetric(sec, f"D{i}_", f"D_{{{i},", dyn.D, "parameters")
        HCs = [self._symmetric(sec, f"HC{i}_{c + 1}", f"H_{{C{i},{c + 1}", dyn.H_C[c],
                               "parameters") for c in range(ni)]
        gs = ca.SX(ni, 1)
        for a in range(ni):
            gs[a] = self._entry(sec, f"g{i}_{a + 1}", f"g_{{{i},{a + 1}}}", dyn.g[a], "parameters")
        if J is None:
            return (i, Ds, HCs, gs, None, None, coords_i)
        Js = ca.SX(ni, n)
        for a in range(ni):
            for j in range(n):
                id, lx = f"J{i}_{a + 1}{j + 1}", f"J_{{{i},{a + 1}{j + 1}}}"
                Js[a, j] = self._entry(sec, id, lx, J[a, j], "denominator")
        Hs = [self._symmetric(sec, f"H{i}_{c + 1}", f"H_{{{i},{c + 1}", H[c], "denominator")
              for c in range(ni)]
        return (i, Ds, HCs, gs, Js, Hs, coords_i)

    def _symmetric(self, sec: Section, id_head: str, latex_head: str, X, grouping: str):
        """Print the upper triangle of the symmetric matrix X, entry (a, b) as
        ``<id_head>ab`` (LaTeX ``<latex_head>ab}``); returns the matrix of entry symbols."""
        size = X.shape[0]
        S = ca.SX(size, size)
        for a in range(size):
            for b in range(a, size):
                S[a, b] = S[b, a] = self._entry(sec, f"{id_head}{a + 1}{b + 1}",
                                                f"{latex_head}{a + 1}{b + 1}}}", X[a, b], grouping)
        return S

    def _merged(self, terms) -> None:
        s, n = self.model.symbolic, self.model.n
        sec = Section("Merged model", "By virtual work (eq. 5-6, 11-12): $M = \\sum_i J_i^T D_i "
                      "J_i$, $C\\dot q = \\sum_i J_i^T \\beta_i$ and $G = \\sum_i J_i^T g_i$, "
                      "with the module rates $\\dot q_i = J_i \\dot q$, the terms "
                      "$\\eta_i = \\dot q^T H_i \\dot q$ and the module velocity terms "
                      "$\\beta_i = D_i \\eta_i + \\dot q_i^T H_{Ci} \\dot q_i$.", kind="merged")
        qdot = s.qdot
        M, Cqd, G = ca.SX(n, n), ca.SX(n, 1), ca.SX(n, 1)
        for i, Ds, HCs, gs, Js, Hs, coords_i in terms:
            ni = Ds.shape[0]
            if Js is None:
                qd_i, eta = qdot, None
                Jm = ca.SX.eye(n)
            else:
                Jm = Js
                qd_i = ca.SX(ni, 1)
                for a in range(ni):
                    if coords_i[a] is None:      # a module coordinate that is q_a itself
                        qd_i[a] = qdot[a]
                        continue
                    head, _, sub = coords_i[a].partition("_")
                    lx = f"\\dot{{{head}}}_{sub}" if sub else f"\\dot{{{head}}}"
                    qd_i[a] = self._entry(sec, f"qd{i}_{a + 1}", lx, ca.mtimes(Js[a, :], qdot),
                                          "")
                eta = ca.SX(ni, 1)
                for a in range(ni):
                    lx = f"\\eta_{{{i},{a + 1}}}"
                    eta[a] = self._entry(sec, f"eta{i}_{a + 1}", lx,
                                         ca.mtimes([qdot.T, Hs[a], qdot]), "")
            beta = ca.SX(ni, 1)
            for a in range(ni):
                b = ca.mtimes([qd_i.T, HCs[a], qd_i])
                if eta is not None:
                    b = b + ca.mtimes(Ds[a, :], eta)
                lx = f"\\beta_{{{i},{a + 1}}}"
                beta[a] = self._entry(sec, f"beta{i}_{a + 1}", lx, b, "")
            M += ca.mtimes([Jm.T, Ds, Jm])
            Cqd += ca.mtimes(Jm.T, beta)
            G += ca.mtimes(Jm.T, gs)
        for a in range(n):
            for b in range(a, n):
                self._define(sec, f"M_{a + 1}{b + 1}", f"M_{{{a + 1}{b + 1}}}", M[a, b])
        for a in range(n):
            self._define(sec, f"Cqd_{a + 1}", f"(C\\dot q)_{{{a + 1}}}", Cqd[a])
        for a in range(n):
            self._define(sec, f"G_{a + 1}", f"G_{{{a + 1}}}", G[a])
        self.sections.append(sec)

    # -- numbers -------------------------------------------------------------------------
    def base_values(self, q, qdot=None) -> dict[str, float]:
        """Values of the named base quantities at (q, q̇): coordinates, rates, parameters and
        the cylinder lengths and angles (the closures' d and θ)."""
        model = self.model
        q = np.asarray(q, float)
        qdot = np.zeros(model.n) if qdot is None else np.asarray(qdot, float)
        vals = {k: v for k, (v, _, _) in self.parameters.items()}
        for i, c in enumerate(model.coordinate_names):
            vals[_ident(c)] = float(q[i])
            vals[f"{_ident(c)}_dot"] = float(qdot[i])
        d, theta = (np.array(x).ravel() for x in self._cylinder_values(q))
        for k, _, _ in self.cylinders.values():
            vals[f"d_{k}"], vals[f"vartheta_{k}"] = float(d[k - 1]), float(theta[k - 1])
        return vals

    def evaluate(self, q, qdot=None, values: dict | None = None) -> dict[str, float]:
        """Every definition's value at (q, q̇), each computed from its printed terms, in order,
        with the named quantities it uses (``values`` overrides the base values)."""
        base = self.base_values(q, qdot)
        base.update(values or {})
        out = {}
        defined_before = {d.id for d in self.sections[0].definitions}
        for sec in self.sections:
            for d in sec.definitions:
                ev = Evaluator(self.alg, {**base, **{k: v for k, v in out.items()
                                                     if k not in defined_before}})
                out[d.id] = ev.poly(d.poly)
        return out

    def definitions(self) -> list[Definition]:
        return [d for sec in self.sections for d in sec.definitions]

    def text(self, definition: Definition) -> str:
        """The right-hand side as a plain expression, full precision (for checking)."""
        return self.printer.poly(definition.poly, Style("text"), definition.grouping)

    def names(self) -> list[str]:
        """Every name that the plain-text expressions use."""
        return [a.id for a in self.alg.atoms.values() if a.kind == "sym"]

    def pieces(self, definition: Definition, style: str = "latex") -> list[Piece]:
        return self.printer.units(definition.poly, Style(style), definition.grouping)

    def latex(self, definition: Definition, style: str = "latex") -> str:
        """The right-hand side as LaTeX on one line."""
        return self.printer.poly(definition.poly, Style(style), definition.grouping)


_RESERVED = re.compile(r"(e|pi|t|g|(m|I|d|vartheta)_\d+|(D|HC|J|H|qd|eta|beta|M|Cqd|G)\d*_\d+)$")


def _ident(name: str) -> str:
    """A coordinate's name as an identifier that no other quantity of the equations uses."""
    out = re.sub(r"\W", "_", name)
    if not out or out[0].isdigit() or _RESERVED.match(out) or out.endswith("_dot"):
        out = f"q_{out}"
    return out


def _angle_latex(a, b: float, coords) -> str:
    """A link's absolute angle a·q + b (b in rad) as LaTeX."""
    terms = [(float(x), latex_name(c)) for c, x in zip(coords, a) if x != 0]
    if b or not terms:
        terms.append((float(b), ""))
    out = ""
    for j, (x, name) in enumerate(terms):
        mag = f"{abs(x):.{LATEX_DIGITS}g}" if (abs(x) != 1 or not name) else ""
        body = f"{mag}\\,{name}" if (mag and name) else mag + name
        out += ("-" if x < 0 else "") + body if j == 0 else f" {'-' if x < 0 else '+'} {body}"
    return out


def explicit_equations(model: Model) -> ExplicitEquations:
    """The explicit equations of ``model`` (printable, evaluable)."""
    return ExplicitEquations(model)


# ================================================================================ the document

LINE_CHARS = 150   # LaTeX source characters per printed line of a long equation


def _lines(pieces: list[Piece], st: Style, width: int = LINE_CHARS) -> list[str]:
    """Break a sum into lines of about ``width`` characters; a long factored group is
    broken inside its parentheses (\\left( … \\right. / \\left. … \\right))."""
    lines = [""]

    def add(text: str) -> None:
        if lines[-1].strip() and len(lines[-1]) + len(text) > width:
            lines.append(text.lstrip())
        else:
            lines[-1] += text

    for p in pieces:
        flat = p.flat(st)
        if p.inner is None or len(flat) <= width:
            add(flat)
            continue
        add(p.signed(p.prefix + "\\left("))
        for x in p.inner:
            t = x.flat(st)
            if len(lines[-1]) + len(t) > width:
                lines[-1] += "\\right."
                lines.append("\\left." + t.lstrip())
            else:
                lines[-1] += t
        lines[-1] += "\\right)" + p.suffix
    return lines


def _family(d: Definition) -> str:
    """D2_11 → 'D2': the entries of one matrix are printed together."""
    return d.id.split("_")[0] if d.id[0] not in "dv" else d.id


def _align(eq: ExplicitEquations, definitions: list[Definition]) -> str:
    """One align* of the definitions; the zero entries together on one line at the end."""
    rows, zeros = [], []
    for d in definitions:
        if not eq.alg.prune(d.poly):
            zeros.append(d.latex)
            continue
        lines = _lines(eq.pieces(d), Style("latex"))
        rows.append(f"  {d.latex} &= {lines[0]}")
        rows += [f"  &\\quad {x}" for x in lines[1:]]
    if zeros:
        rows.append(f"  {' = '.join(zeros)} &= 0")
    return "\\begin{align*}\n" + " \\\\\n".join(rows) + "\n\\end{align*}"


def _aligns(eq: ExplicitEquations, definitions: list[Definition]) -> list[str]:
    out, run = [], []
    for d in definitions:
        if run and _family(run[-1]) != _family(d):
            out.append(_align(eq, run))
            run = []
        run.append(d)
    if run:
        out.append(_align(eq, run))
    return out


def _unit_tex(unit: str) -> str:
    return re.sub(r"\^(-?\d+)", r"$^{\1}$", unit.replace(" ", "\\,"))


def equations_latex(model: Model, eq: ExplicitEquations | None = None) -> str:
    """A LaTeX document (amsmath) of the explicit equations of ``model`` (``eq``: those
    equations, if already built)."""
    eq = eq or explicit_equations(model)
    mech = model.mechanism
    out = [r"\documentclass[10pt]{article}",
           r"\usepackage[a4paper,margin=1.6cm]{geometry}",
           r"\usepackage{amsmath,amssymb}",
           r"\allowdisplaybreaks",
           r"\setlength{\parindent}{0pt}",
           f"\\title{{Explicit reduced dynamic model: {_tex_escape(mech.title)}}}",
           r"\author{generated by redyn}", r"\date{}",
           r"\begin{document}", r"\maketitle",
           "This document lists the closed-form equations of model \\texttt{"
           + _tex_escape(model.name) + "} in the form of Zhang, Ding and Deng (2020), "
           "Appendices A--C: module dynamics $D_i \\ddot q_i + \\dot q_i^T H_{Ci} \\dot q_i + "
           "g_i = S_i$, kinematic maps $J_i$, $H_i$ and the merged model "
           "$M \\ddot q + C \\dot q + G = J^T f$. SI units, angles in rad. Numbers are "
           f"rounded to {LATEX_DIGITS} significant digits. Symmetric entries are given once "
           "($D_{i,ab} = D_{i,ba}$, $H_{Ci,cab} = H_{Ci,cba}$, $H_{i,cab} = H_{i,cba}$); "
           "$\\dot q_i^T H_{Ci} \\dot q_i$ is the vector with entries "
           "$\\sum_{a,b} H_{Ci,cab}\\, \\dot q_{i,a} \\dot q_{i,b}$."]
    # Notation: coordinates, parameters, kinematics.
    out.append(r"\section{Notation and kinematics}")
    rows = [f"${latex_name(c.name)}$ & {_tex_escape(c.description)} \\\\"
            for c in mech.coordinates]
    out += ["Coordinates $q$ (rad):\n", r"\begin{tabular}{ll}", *rows, r"\end{tabular}", ""]
    rows = []
    for id, (v, unit, body) in eq.parameters.items():
        rows.append(f"${eq.alg.atoms[id].latex}$ & {_tex_escape(body)} & {v:.6g} & "
                    f"{_unit_tex(unit)} \\\\")
    out += ["Parameters (bodies numbered as in the paper: links in order, then barrel and rod "
            "of each cylinder; $m_j$ mass, $I_j$ moment of inertia about the centre of mass):\n",
            r"\begin{tabular}{llrl}", r"symbol & body & value & unit \\ \hline", *rows,
            r"\end{tabular}", ""]
    out.append("Cylinder $k$ has pin-to-pin length $d_k$ and axis angle $\\vartheta_k$ "
               "(from $+Y$), functions of $q$ through the position of its rod eye (and of "
               "its barrel pivot, if that sits on a link):")
    out += _aligns(eq, eq.sections[0].definitions)
    for sec in eq.sections[1:]:
        out.append(f"\\section{{{_tex_escape(sec.title)}}}")
        out.append(sec.intro)
        out += _aligns(eq, sec.definitions)
    out.append(r"\end{document}")
    return "\n".join(out) + "\n"


def key_equations_png(model: Model, path, eq: ExplicitEquations | None = None) -> Path:
    """A PNG (matplotlib mathtext) of the key equations: D_1 and g_1 of the first module
    (for a links module in q, its share of M and G)."""
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    eq = eq or explicit_equations(model)
    i, sec = next((k, s) for k, s in enumerate(eq.sections) if s.kind == "module")
    title = (f"{model.name}: Module {model.mechanism.modules[i - 1].name}, D and g "
             "(masses m, inertias I, gravity g; SI units)")
    math_lines = []
    for d in sec.definitions:
        if not d.id.startswith(("D", "g")) or not eq.alg.prune(d.poly):
            continue
        pieces = _lines(eq.pieces(d, "mathtext"), Style("mathtext"), 170)
        math_lines.append(f"${d.latex} = {pieces[0]}$")
        math_lines += [f"$\\quad {p}$" for p in pieces[1:]]
    step = 0.42
    height = step * (len(math_lines) + 2)
    fig = plt.figure(figsize=(12, height))
    fig.text(0.01, 1 - 0.25 / height, title, fontsize=11, va="top")
    for k, line in enumerate(math_lines):
        fig.text(0.01, 1 - (0.75 + step * k) / height, line, fontsize=11, va="top")
    path = Path(path)
    fig.savefig(path, dpi=130, bbox_inches="tight", pad_inches=0.15)
    plt.close(fig)
    return path


def write_equations(model: Model, out_dir, overwrite: bool = False) -> list[Path]:
    """Write <model>_equations.tex, .png and (if pdflatex exists) .pdf into ``out_dir``."""
    out = Path(out_dir)
    tex = out / f"{model.name}_equations.tex"
    png = tex.with_suffix(".png")
    pdf = tex.with_suffix(".pdf")
    latex = shutil.which("pdflatex")
    refuse_existing([tex, png] + ([pdf] if latex else []), overwrite)
    out.mkdir(parents=True, exist_ok=True)
    eq = explicit_equations(model)
    text = equations_latex(model, eq)
    tex.write_text(text)
    paths = [tex, key_equations_png(model, png, eq)]
    if latex:
        with tempfile.TemporaryDirectory() as tmp:
            src = Path(tmp, tex.name)
            src.write_text(text)
            proc = subprocess.run([latex, "-interaction=nonstopmode", "-halt-on-error",
                                   src.name], cwd=tmp, capture_output=True, text=True,
                                  timeout=300)
            if proc.returncode != 0:
                raise RedynError(f"pdflatex failed on {tex}: " + proc.stdout[-800:])
            shutil.copyfile(src.with_suffix(".pdf"), pdf)
        paths.append(pdf)
    return paths
