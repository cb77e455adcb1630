"""Printing the algebra's polynomials: LaTeX (amsmath or matplotlib mathtext) and plain text.

``Style`` holds the tokens of one output flavour, ``Printer`` renders a polynomial as signed
``Piece``s (the term structure is the same for every style: numbers to 6 significant digits
in LaTeX, full precision in text), and ``split_lines`` breaks a long sum into lines.
``latex_name`` turns a coordinate's name into LaTeX, ``tex_escape`` protects plain text.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from fractions import Fraction

from redyn.export.latex.algebra import Algebra, mono_mul

LATEX_DIGITS = 6
LINE_CHARS = 150   # LaTeX source characters per printed line of a long equation
_TEXT_FN = {"fabs": "abs", "fmin": "min", "fmax": "max"}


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
        # {atom id: the named quantity printed in its place} (``intermediates``), and the
        # atom being defined (printed in full in its own definition)
        self.alias: dict[str, str] = {}
        self.expand: str | None = None
        # {(function atom id, argument index): the named quantity printed for that argument}
        self.arg_alias: dict[tuple[str, int], str] = {}

    def _aliased(self, id: str) -> bool:
        return id in self.alias and id != self.expand

    def _atom_rank(self, id: str):
        a = self.alg.atoms[id]
        return (0 if a.parameter else 1 if a.kind == "sym" else 2, self.order.get(id, 10**6), id)

    def atom(self, id: str, st: Style) -> str:
        if self._aliased(id):
            return self.atom(self.alias[id], st)
        a = self.alg.atoms[id]
        if a.kind == "sym":
            return a.latex if st.tex else a.text
        if a.kind == "func":
            args = ", ".join(self.atom(self.arg_alias[id, i], st) if (id, i) in self.arg_alias
                             else self.poly(p, st) for i, p in enumerate(a.args))
            name = st.fn_name(a.fn)
            if st.tex and a.fn == "pow":
                return f"{st.paren(self.poly(a.args[0], st))}^{{{self.poly(a.args[1], st)}}}"
            return f"{name}{st.paren(args)}" if st.tex else f"{name}({args})"
        return self.poly(a.args[0], st)   # a group: its parentheses come from power()

    def _power(self, id: str, e: Fraction, st: Style) -> str:
        """atom^e for e > 0."""
        a = self.alg.atoms[id]
        body, named = self.atom(id, st), self._aliased(id)
        if a.kind == "group":
            if e == Fraction(1, 2):
                return f"\\sqrt{{{body}}}" if st.tex else f"sqrt({body})"
            if not named:
                body = st.paren(body)
        if e == 1:
            return body
        if st.tex:
            exp = str(e.numerator) if e.denominator == 1 else f"{e.numerator}/{e.denominator}"
            if a.kind == "func" and not named:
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
                    pieces.append(self.term(mono_mul(g, m), t, inner[(m, t)], st, not pieces))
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


# ================================================================================== the names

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


def tex_escape(s: str) -> str:
    """Plain text for a LaTeX document: its special characters escaped."""
    for a, b in (("\\", "\\textbackslash{}"), ("_", "\\_"), ("&", "\\&"), ("%", "\\%"),
                 ("#", "\\#"), ("$", "\\$"), ("{", "\\{"), ("}", "\\}"), ("^", "\\^{}"),
                 ("~", "\\~{}")):
        s = s.replace(a, b)
    return s


# ================================================================================== the lines

def split_lines(pieces: list[Piece], st: Style, width: int = LINE_CHARS) -> list[str]:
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
