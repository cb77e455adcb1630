"""A small computer algebra for printing closed-form equations: CasADi SX → canonical sums.

CasADi prints expressions as a graph of shared subexpressions; ``Normalizer`` walks that
graph into the ``Algebra``: a canonical sum of terms ``c · Π atomᵉ · trig``, a polynomial
stored as {(mono, trig): c}, where mono is ((atom id, exponent), ...) and the trigonometric
part is one sin or cos of an integer combination of angles (products are expanded by the
product-to-sum rules, so sin² + cos² collapses to 1). What does not fit (atan2, square roots
and quotients of sums) stays an atom with normalised arguments. ``Evaluator`` gives a
polynomial's numerical value for values of the named atoms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import casadi as ca
import numpy as np

_OPS = {getattr(ca, k): k[3:] for k in dir(ca) if k.startswith("OP_")}
PRUNE = 1e-13          # relative size below which a term is cancellation noise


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


def mono_mul(m1, m2):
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
                mono = mono_mul(m1, m2)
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

    def fork(self) -> Normalizer:
        """A normaliser on the same algebra that knows the names given so far (more names
        given to either stay its own)."""
        other = Normalizer(self.alg)
        other.names, other.memo = dict(self.names), dict(self.names)
        return other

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


# ================================================================================= the numbers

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

