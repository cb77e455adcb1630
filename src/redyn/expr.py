"""Safe parsing and evaluation of user-supplied scalar expressions.

User text is never handed to ``eval``: a small recursive-descent parser turns it into a
tree of the nodes below, which is then evaluated with NumPy or built into CasADi.

Grammar, loosest binding first::

    expression := term (("+" | "-") term)*
    term       := unary (("*" | "/") unary)*
    unary      := ("+" | "-") unary | power
    power      := atom (("^" | "**") unary)?
    atom       := number | name | function "(" expression ("," expression)* ")"
                | "(" expression ")"

So ``^`` and ``**`` both mean power and associate to the right (``2^3^2 == 512``), and
power binds tighter than a unary sign, as in mathematics and Python: ``-2^2 == -4``,
while ``2^-1 == 0.5`` is allowed. Numbers are decimal, optionally with an exponent
(``1e-3``). The names are those the caller allows (``t`` by default) and the constants
``pi`` and ``e``; the functions are those in :data:`FUNCTIONS`.
"""

from __future__ import annotations

import keyword
import math
import operator
import re
from dataclasses import dataclass, field
from functools import reduce
from typing import Callable, Iterable

import casadi
import numpy as np

from redyn.errors import ExpressionError

MAX_LENGTH = 10_000
"""Longest accepted expression text, in characters."""

MAX_DEPTH = 50
"""Deepest accepted nesting of parentheses, calls, signs and powers."""

CONSTANTS = {"pi": math.pi, "e": math.e}


@dataclass(frozen=True)
class AllowedFunction:
    """An allowed function: its call signature for messages, arity and implementations."""

    signature: str
    min_args: int
    max_args: int | None  # None: any number from min_args on
    numpy: Callable
    casadi: Callable


def _one(signature: str, numpy_impl: Callable, casadi_impl: Callable) -> AllowedFunction:
    return AllowedFunction(signature, 1, 1, numpy_impl, casadi_impl)


FUNCTIONS: dict[str, AllowedFunction] = {
    "sin": _one("sin(x)", np.sin, casadi.sin),
    "cos": _one("cos(x)", np.cos, casadi.cos),
    "tan": _one("tan(x)", np.tan, casadi.tan),
    "asin": _one("asin(x)", np.arcsin, casadi.asin),
    "acos": _one("acos(x)", np.arccos, casadi.acos),
    "atan": _one("atan(x)", np.arctan, casadi.atan),
    "atan2": AllowedFunction("atan2(y, x)", 2, 2, np.arctan2, casadi.atan2),
    "sinh": _one("sinh(x)", np.sinh, casadi.sinh),
    "cosh": _one("cosh(x)", np.cosh, casadi.cosh),
    "tanh": _one("tanh(x)", np.tanh, casadi.tanh),
    "exp": _one("exp(x)", np.exp, casadi.exp),
    "log": _one("log(x)", np.log, casadi.log),
    "log10": _one("log10(x)", np.log10, casadi.log10),
    "sqrt": _one("sqrt(x)", np.sqrt, casadi.sqrt),
    "abs": _one("abs(x)", np.abs, casadi.fabs),
    "min": AllowedFunction("min(a, b, ...)", 2, None,
                           lambda *args: reduce(np.minimum, args),
                           lambda *args: reduce(casadi.fmin, args)),
    "max": AllowedFunction("max(a, b, ...)", 2, None,
                           lambda *args: reduce(np.maximum, args),
                           lambda *args: reduce(casadi.fmax, args)),
    "sign": _one("sign(x)", np.sign, casadi.sign),
    "floor": _one("floor(x)", np.floor, casadi.floor),
    # Heaviside step, 1 from x = 0 on.
    "step": _one("step(x)",
                 lambda x: np.where(x >= 0, 1.0, 0.0),
                 lambda x: casadi.if_else(x >= 0, 1, 0)),
    # x clamped to [lo, hi].
    "sat": AllowedFunction("sat(x, lo, hi)", 3, 3,
                           lambda x, lo, hi: np.minimum(np.maximum(x, lo), hi),
                           lambda x, lo, hi: casadi.fmin(casadi.fmax(x, lo), hi)),
}
"""The allowed functions by name."""

_BINARY = {"+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv}


# --- The tree -------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class Number:
    value: float


@dataclass(frozen=True, slots=True)
class Name:
    name: str


@dataclass(frozen=True, slots=True)
class Negate:
    operand: Node


@dataclass(frozen=True, slots=True)
class Power:
    base: Node
    exponent: Node


@dataclass(frozen=True, slots=True)
class Chain:
    """``first op1 x1 op2 x2 ...`` evaluated left to right; ops are + - * /.

    A flat chain rather than nested pairs keeps long sums shallow.
    """

    first: Node
    rest: tuple[tuple[str, Node], ...]


@dataclass(frozen=True, slots=True)
class Call:
    function: str
    args: tuple[Node, ...]


Node = Number | Name | Negate | Power | Chain | Call


def _free_names(node: Node) -> frozenset[str]:
    match node:
        case Name(name):
            return frozenset((name,))
        case Negate(operand):
            return _free_names(operand)
        case Power(base, exponent):
            return _free_names(base) | _free_names(exponent)
        case Chain(first, rest):
            return _free_names(first).union(*(_free_names(x) for _, x in rest))
        case Call(_, args):
            return frozenset().union(*(_free_names(a) for a in args))
    return frozenset()


def _compute(node: Node, leaves: dict, number: Callable, backend: str):
    """Fold the tree: names from ``leaves``, numbers through ``number``, functions from
    the ``backend`` ("numpy" or "casadi") implementation; arithmetic by operators."""
    def walk(node: Node):
        match node:
            case Number(value):
                return number(value)
            case Name(name):
                return leaves[name]
            case Negate(operand):
                return -walk(operand)
            case Power(base, exponent):
                return walk(base) ** walk(exponent)
            case Chain(first, rest):
                value = walk(first)
                for op, operand in rest:
                    value = _BINARY[op](value, walk(operand))
                return value
            case Call(function, args):
                return getattr(FUNCTIONS[function], backend)(*(walk(a) for a in args))
    return walk(node)


# --- Expressions ----------------------------------------------------------------------

def _shorten(text: str, width: int = 60) -> str:
    flat = " ".join(text.split())
    return flat if len(flat) <= width else flat[:width - 3] + "..."


@dataclass(frozen=True)
class Expression:
    """A parsed scalar expression; equal when the texts are equal.

    ``text`` is what the user wrote, ``tree`` its parse, ``where`` names its origin in
    messages (e.g. ``"input 'u_lift'"``), ``names`` the free names it uses.
    """

    text: str
    tree: Node = field(repr=False, compare=False)
    where: str | None = field(default=None, compare=False)
    names: frozenset[str] = field(init=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "names", _free_names(self.tree))

    def __str__(self) -> str:
        return self.text

    def _fail(self, problem: str) -> ExpressionError:
        prefix = f"{self.where}: " if self.where else ""
        return ExpressionError(f"{prefix}expression '{_shorten(self.text)}' {problem}")

    def _require(self, given: Iterable[str]) -> None:
        missing = self.names.difference(given)
        if missing:
            raise self._fail(f"needs a value for {', '.join(sorted(missing))}")

    def evaluate(self, **values) -> np.ndarray:
        """The value for the given names (floats or arrays), broadcast with NumPy.

        The result is a float array of the broadcast shape of all ``values`` — even for a
        constant expression. Values not used by the expression only contribute their
        shape. Raises ExpressionError for a missing value or a non-finite result.
        """
        self._require(values)
        try:
            arrays = {name: np.asarray(v, dtype=float) for name, v in values.items()}
            shape = np.broadcast_shapes(*(a.shape for a in arrays.values()))
        except (TypeError, ValueError) as err:
            raise self._fail(f"cannot be evaluated for these values: {err}") from None
        # Domain errors (log(-1), 1/0) become nan or inf, reported below with their place.
        with np.errstate(all="ignore"):
            result = _compute(self.tree, arrays, np.float64, "numpy")
        result = np.array(np.broadcast_to(result, shape), dtype=float)
        bad = ~np.isfinite(result)
        if bad.any():
            index = np.unravel_index(np.argmax(bad), shape)
            at = ", ".join(f"{name} = {np.broadcast_to(a, shape)[index]:.6g}"
                           for name, a in arrays.items())
            raise self._fail(f"is not finite ({result[index]})" + (f" at {at}" if at else ""))
        return result

    def to_casadi(self, **symbols):
        """The expression built from CasADi symbols (SX or MX; floats are allowed too).

        The result is MX if any symbol is MX, SX otherwise — a constant expression too.
        """
        self._require(symbols)
        kind = casadi.MX if any(isinstance(s, casadi.MX) for s in symbols.values()) else casadi.SX
        leaves = {name: kind(s) for name, s in symbols.items()}
        return _compute(self.tree, leaves, kind, "casadi")


# --- Tokens ---------------------------------------------------------------------------

_TOKEN = re.compile(r"""
    (?P<space>\s+)
  | (?P<number>(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)
  | (?P<name>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<op>\*\*|[-+*/^(),])
""", re.VERBOSE)

_NUMBER_TAIL = re.compile(r"[\w.]+")

_FORBIDDEN = {
    ".": "attribute access ('.') is not allowed",
    "'": "strings are not allowed",
    '"': "strings are not allowed",
    "[": "subscripts and lists are not allowed",
    "]": "subscripts and lists are not allowed",
    "{": "sets and dictionaries are not allowed",
    "}": "sets and dictionaries are not allowed",
    "=": "'=' is not allowed: no assignments, keyword arguments or comparisons",
    "<": "comparisons are not supported",
    ">": "comparisons are not supported",
    "!": "comparisons are not supported",
    ":": "':' is not allowed: no lambdas, slices or annotations",
}


@dataclass(frozen=True, slots=True)
class _Token:
    kind: str  # "number", "name", "op", "end", or "bad" (then text is the message)
    text: str
    column: int  # 1-based

    def describe(self) -> str:
        return {"end": "the end of the expression", "number": f"the number {self.text}",
                "name": f"the name '{self.text}'"}.get(self.kind, f"'{self.text}'")


def _tokenize(text: str) -> list[_Token]:
    """Split ``text`` into tokens; a character that cannot start one becomes a "bad"
    token, reported only when the parser reaches it, so errors come in reading order."""
    tokens, i = [], 0
    while i < len(text):
        match = _TOKEN.match(text, i)
        if match is None:
            char = text[i]
            problem = _FORBIDDEN.get(char) or (
                f"operator '{char}' is not supported; use + - * / ^" if char in "%@&|~"
                else f"unexpected character {char!r}")
            tokens.append(_Token("bad", problem, i + 1))
            i += 1
            continue
        kind, word, column = match.lastgroup, match.group(), i + 1
        i = match.end()
        if kind == "number" and (tail := _NUMBER_TAIL.match(text, i)):
            # "2pi", "1e", "1.2.3": a number running straight into letters, digits or dots.
            word, i = word + tail.group(), tail.end()
            kind, word = "bad", (f"malformed number '{word}'; numbers look like 2, 0.5 or "
                                 "1e-3, and a product needs '*', as in 2*pi")
        elif kind == "number" and not math.isfinite(float(word)):
            kind, word = "bad", f"number '{word}' is out of range"
        elif kind == "name" and keyword.iskeyword(word):
            kind, word = "bad", (f"'{word}' is a Python keyword; only arithmetic and "
                                 "function calls are allowed")
        if kind != "space":
            tokens.append(_Token(kind, word, column))
    tokens.append(_Token("end", "", len(text) + 1))
    return tokens


# --- Parsing --------------------------------------------------------------------------

_CONTEXT = 72  # characters of the text shown around the problem


def _pointer(text: str, column: int) -> str:
    """Two indented lines: the text (or a window of it) and a caret under ``column``."""
    flat = re.sub(r"\s", " ", text)  # one space per whitespace character keeps columns
    start = min(max(column - 1 - _CONTEXT // 2, 0), max(len(flat) - _CONTEXT, 0))
    lead = "..." if start > 0 else ""
    tail = "..." if start + _CONTEXT < len(flat) else ""
    caret = " " * (len(lead) + column - 1 - start) + "^"
    return f"    {lead}{flat[start:start + _CONTEXT]}{tail}\n    {caret}"


def _syntax_error(text: str, where: str | None, problem: str, column: int) -> ExpressionError:
    return ExpressionError(f"{where or 'expression'}, column {column}: {problem}\n"
                           + _pointer(text, column))


class _Parser:
    """Recursive descent over the token list, one method per grammar rule."""

    def __init__(self, text: str, names: frozenset[str], where: str | None):
        self.text, self.names, self.where = text, names, where
        self.tokens = _tokenize(text)
        self.position = 0
        self.depth = 0

    def error(self, problem: str, column: int) -> ExpressionError:
        return _syntax_error(self.text, self.where, problem, column)

    def peek(self) -> _Token:
        token = self.tokens[self.position]
        if token.kind == "bad":
            raise self.error(token.text, token.column)
        return token

    def next(self) -> _Token:
        token = self.peek()
        self.position += 1
        return token

    def at(self, *ops: str) -> bool:
        token = self.peek()
        return token.kind == "op" and token.text in ops

    def parse(self) -> Node:
        tree = self.expression()
        token = self.peek()
        if token.kind != "end":
            problem = ("unmatched ')'" if token.text == ")" else
                       f"expected an operator (+ - * / ^) or the end, found {token.describe()}")
            raise self.error(problem, token.column)
        return tree

    def expression(self) -> Node:
        return self.chain(self.term, "+", "-")

    def term(self) -> Node:
        return self.chain(self.unary, "*", "/")

    def chain(self, operand: Callable[[], Node], *ops: str) -> Node:
        first, rest = operand(), []
        while self.at(*ops):
            rest.append((self.next().text, operand()))
        return Chain(first, tuple(rest)) if rest else first

    def unary(self) -> Node:
        # Every level of nesting passes through here, so this bounds the recursion.
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise self.error(f"nested too deeply (more than {MAX_DEPTH} levels)",
                             self.peek().column)
        if self.at("+", "-"):
            sign = self.next().text
            operand = self.unary()
            node = Negate(operand) if sign == "-" else operand
        else:
            node = self.power()
        self.depth -= 1
        return node

    def power(self) -> Node:
        base = self.atom()
        if self.at("^", "**"):
            self.next()
            return Power(base, self.unary())
        return base

    def atom(self) -> Node:
        token = self.next()
        if token.kind == "number":
            return Number(float(token.text))
        if token.kind == "op" and token.text == "(":
            inner = self.expression()
            self.expect(")", f"to close the '(' at column {token.column}")
            return inner
        if token.kind == "name":
            if self.at("("):
                return self.call(token)
            return self.name(token)
        raise self.error("expected a number, a name, a function call or '(', found "
                         + token.describe(), token.column)

    def name(self, token: _Token) -> Node:
        if token.text in self.names:
            return Name(token.text)
        if token.text in CONSTANTS:
            return Number(CONSTANTS[token.text])
        if token.text in FUNCTIONS:
            raise self.error(f"function '{token.text}' must be called, as in "
                             f"{FUNCTIONS[token.text].signature}", token.column)
        allowed = ", ".join([*sorted(self.names), *CONSTANTS])
        raise self.error(f"unknown name '{token.text}'; the names allowed here are {allowed}",
                         token.column)

    def call(self, token: _Token) -> Node:
        function = FUNCTIONS.get(token.text)
        if function is None:
            problem = (f"'{token.text}' is not a function" if token.text in self.names
                       or token.text in CONSTANTS else f"unknown function '{token.text}'")
            raise self.error(f"{problem}; the functions are {', '.join(sorted(FUNCTIONS))}",
                             token.column)
        opening = self.next()
        args = []
        if not self.at(")"):
            args.append(self.expression())
            while self.at(","):
                self.next()
                args.append(self.expression())
        self.expect(")", f"or ',' in the call of {token.text} (opened at column "
                         f"{opening.column})")
        low, high = function.min_args, function.max_args
        if len(args) < low or (high is not None and len(args) > high):
            count = (f"at least {low}" if high is None else str(low))
            raise self.error(f"{token.text}() takes {count} argument{'s' * (low > 1)}, as in "
                             f"{function.signature}; got {len(args)}", token.column)
        return Call(token.text, tuple(args))

    def expect(self, op: str, purpose: str) -> None:
        token = self.peek()
        if not (token.kind == "op" and token.text == op):
            raise self.error(f"expected '{op}' {purpose}, found {token.describe()}",
                             token.column)
        self.next()


def parse(text: str, names: Iterable[str] = ("t",), where: str | None = None) -> Expression:
    """Parse ``text`` into an Expression over the free ``names``.

    ``where`` names the origin in error messages, e.g. ``"input 'u_lift'"`` or
    ``"arm.toml, field 'x'"``. Raises ExpressionError naming ``where``, the column and
    what was expected, with the text and a caret under the problem.
    """
    names = frozenset(names)
    clashes = sorted(n for n in names if n in CONSTANTS or n in FUNCTIONS
                     or not n.isidentifier() or keyword.iskeyword(n))
    if clashes:
        raise ExpressionError(f"cannot use {', '.join(clashes)} as variable names: "
                              "not identifiers, or taken by constants or functions")
    label = where or "expression"
    if not isinstance(text, str):
        raise ExpressionError(f"{label}: expected the text of an expression, "
                              f"got {type(text).__name__} {text!r}")
    if len(text) > MAX_LENGTH:
        raise _syntax_error(text, where, f"expression too long ({len(text)} characters, "
                            f"at most {MAX_LENGTH})", MAX_LENGTH + 1)
    if not text.strip():
        raise ExpressionError(f"{label}: empty expression; expected a number, a name, "
                              "a function call or '('")
    return Expression(text, _Parser(text, names, where).parse(), where)


def evaluate_constant(text: str | float, where: str | None = None) -> float:
    """The value of an expression without names, e.g. ``"0.6*pi"``; a number passes
    through (checked finite). Raises ExpressionError."""
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        if not math.isfinite(text):
            raise ExpressionError(f"{where or 'constant'}: {text} is not a finite number")
        return float(text)
    return float(parse(text, names=(), where=where).evaluate())
