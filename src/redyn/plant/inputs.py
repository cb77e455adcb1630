"""Valve input signals u(t), in volts, as functions of time t in seconds.

Each signal evaluates numerically (``evaluate``, NumPy arrays of any shape) and builds
into a CasADi expression (``to_casadi``) that agrees with it. ``parse_input`` reads the
command-line form of a signal.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path

import casadi
import numpy as np

from redyn.errors import ExpressionError, InputError
from redyn.expr import Expression, evaluate_constant, parse
from redyn.io.files import read_text
from redyn.io.measurement import UNITS
from redyn.io.units import UNITS as MODEL_UNITS, strict_float


class Input(ABC):
    """A valve input signal u(t) [V] of time t [s]."""

    @abstractmethod
    def evaluate(self, t: np.ndarray) -> np.ndarray:
        """u [V] at the times ``t`` [s]: a float array of the shape of ``t``."""

    @abstractmethod
    def to_casadi(self, t: casadi.SX) -> casadi.SX:
        """u [V] as a CasADi expression of the scalar symbol ``t`` [s] (SX, or MX)."""

    @abstractmethod
    def describe(self) -> str:
        """A one-line human description."""


def evaluate_until(inputs, t: np.ndarray) -> tuple[np.ndarray, str]:
    """(U (k, m) V, reason) of the m ``inputs`` at the leading k samples of t (N,) s at
    which every one is finite: k = N and reason "" when all are; else the first failing
    signal's error (the time named), found by bisection on the prefixes of t."""
    t = np.asarray(t, float)
    columns, reason, k = [], "", len(t)
    for inp in inputs:
        try:
            columns.append(inp.evaluate(t[:k]))
            continue
        except (ExpressionError, InputError) as exc:
            reason = str(exc)
        lo, hi = 0, k - 1            # t[:lo + 1] ... fails at hi + 1: the first bad sample
        while lo < hi:
            mid = (lo + hi) // 2
            try:
                inp.evaluate(t[:mid + 1])
                lo = mid + 1
            except (ExpressionError, InputError) as exc:
                hi, reason = mid, str(exc)
        k = lo
        columns = [c[:k] for c in columns] + [inp.evaluate(t[:k])]
    return np.column_stack(columns) if columns else np.zeros((k, 0)), reason


def _finite(value, label: str) -> float:
    """``value`` as a finite float, or InputError naming ``label``."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if not math.isfinite(number):
        raise InputError(f"{label} must be a finite number, got {value!r}")
    return number


@dataclass(frozen=True)
class ExpressionInput(Input):
    """u(t) [V] given by an expression of t [s]."""

    expr: Expression

    def __post_init__(self):
        if not self.expr.names <= {"t"}:
            raise InputError(f"input '{self.expr.text}' may only use the name t, "
                             f"not {', '.join(sorted(self.expr.names - {'t'}))}")

    @classmethod
    def parse(cls, text: str, where: str | None = None) -> ExpressionInput:
        """Parse an expression of t; ExpressionError naming ``where`` if it is invalid."""
        return cls(parse(text, ("t",), where))

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        return self.expr.evaluate(t=t)

    def to_casadi(self, t: casadi.SX) -> casadi.SX:
        return self.expr.to_casadi(t=t)

    def describe(self) -> str:
        return f"u(t) = {self.expr.text} V"


@dataclass(frozen=True)
class StepInput(Input):
    """u = ``before`` [V] until ``t_step`` [s], ``after`` [V] from then on."""

    t_step: float
    before: float
    after: float

    def __post_init__(self):
        for name in ("t_step", "before", "after"):
            object.__setattr__(self, name, _finite(getattr(self, name), f"step input: {name}"))

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        return np.where(np.asarray(t, dtype=float) >= self.t_step, self.after, self.before)

    def to_casadi(self, t: casadi.SX) -> casadi.SX:
        return casadi.if_else(t >= self.t_step, self.after, self.before)

    def describe(self) -> str:
        return f"step at t = {self.t_step:g} s from {self.before:g} V to {self.after:g} V"


@dataclass(frozen=True)
class RampInput(Input):
    """u = ``start`` [V] until ``t_start`` [s], linear to ``end`` [V] at ``t_end`` [s],
    then constant."""

    t_start: float
    t_end: float
    start: float
    end: float

    def __post_init__(self):
        for name in ("t_start", "t_end", "start", "end"):
            object.__setattr__(self, name, _finite(getattr(self, name), f"ramp input: {name}"))
        if self.t_end <= self.t_start:
            raise InputError(f"ramp input: t_end ({self.t_end:g} s) must be later than "
                             f"t_start ({self.t_start:g} s)")

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return np.asarray(np.interp(t, [self.t_start, self.t_end], [self.start, self.end]))

    def to_casadi(self, t: casadi.SX) -> casadi.SX:
        progress = casadi.fmin(casadi.fmax((t - self.t_start) / (self.t_end - self.t_start),
                                           0), 1)
        return self.start + (self.end - self.start) * progress

    def describe(self) -> str:
        return (f"ramp from {self.start:g} V at t = {self.t_start:g} s "
                f"to {self.end:g} V at t = {self.t_end:g} s")


# A header cell: a name, optionally followed by a unit in brackets: "t [s]", "u (V)".
_HEADER = re.compile(r"^(?P<name>.*?)\s*(?:[\[(]\s*(?P<unit>[^\])]*?)\s*[\])])?$")
_TIME_NAMES = ("t", "time")
# The units of measurement files, or none (then s and V).
_TIME_UNITS = {None: 1.0, **UNITS["time"]}
_VALUE_UNITS = {None: 1.0, **UNITS["voltage"]}
#: What a table's value column may hold, and its units: a valve input (V, the measurement
#: files'), a reference length (m) or angle (a swing's, rad), a cylinder force (N) or a
#: joint torque (N m) (the model files', io/units.py).
QUANTITIES = {"voltage": UNITS["voltage"],
              **{k: MODEL_UNITS[k] for k in ("length", "angle", "force", "torque")}}


@dataclass(frozen=True, eq=False)
class TableInput(Input):
    """u [V] interpolated linearly in a table of times ``t`` [s] and values ``u`` [V],
    both 1-D of the same length (at least 2), held constant outside the table.

    ``source`` names the origin in messages. Equality is identity (the fields are arrays).
    """

    t: np.ndarray
    u: np.ndarray
    source: str

    def __post_init__(self):
        t, u = (np.array(x, dtype=float) for x in (self.t, self.u))
        if t.ndim != 1 or t.shape != u.shape or len(t) < 2:
            raise InputError(f"{self.source}: a table needs 1-D t and u of the same length, "
                             f"at least 2; got shapes {t.shape} and {u.shape}")
        if not (np.isfinite(t).all() and np.isfinite(u).all()):
            row = int(np.argmin(np.isfinite(t) & np.isfinite(u)))
            raise InputError(f"{self.source}: point {row} (from 0) is not finite "
                             f"(t = {t[row]}, u = {u[row]})")
        if not (np.diff(t) > 0).all():
            row = int(np.argmin(np.diff(t) > 0)) + 1
            raise InputError(f"{self.source}: times must increase strictly, but point {row} "
                             f"(from 0) has t = {t[row]:.10g} s after {t[row - 1]:.10g} s")
        t.setflags(write=False)
        u.setflags(write=False)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "u", u)

    @classmethod
    def from_csv(cls, path: str | os.PathLike, column: str | None = None,
                 quantity: str = "voltage") -> TableInput:
        """Read a table from a CSV file with a header line.

        The time column is named ``t`` or ``time`` (unit s or ms, as in ``t [s]``); the
        value column is ``column`` (its name, with or without the unit) or else the only
        other one (unit V or mV; of ``quantity``, one of ``QUANTITIES``, its units in
        io/units.py, converted to SI). Commas, semicolons or tabs separate cells; blank lines
        and lines starting with ``#`` are skipped. Raises InputError naming the file,
        line and column of a defect.
        """
        path = str(path)
        text = read_text(path, InputError, "table file")

        # The header is the first line that is neither blank nor a comment; its first
        # separator character decides how cells are separated.
        first = next((line for line in text.splitlines()
                      if line.strip() and not line.lstrip().startswith("#")), None)
        if first is None:
            raise InputError(f"{path}: the table file is empty; expected a header like "
                             "'t [s], u [V]' and rows of numbers")
        delimiter = next((d for d in ",;\t" if d in first), ",")
        reader = csv.reader(io.StringIO(text), delimiter=delimiter)
        rows = ((reader.line_num, row) for row in reader
                if any(cell.strip() for cell in row) and not row[0].lstrip().startswith("#"))

        header_line, header = next(rows)
        header = [cell.strip() for cell in header]
        time_index, value_index = _table_columns(path, header_line, header, column)
        scales = [_unit_scale(path, header_line, header, i, units)
                  for i, units in ((time_index, _TIME_UNITS),
                                   (value_index, {None: 1.0, **QUANTITIES[quantity]}))]

        times, values = [], []
        previous_line = header_line
        for line, row in rows:
            where = f"{path}, line {line}"
            if len(row) != len(header):
                raise InputError(f"{where}: {len(row)} cells, but the header on line "
                                 f"{header_line} has {len(header)}")
            t, u = (_cell(where, header, i, row[i]) * scale
                    for i, scale in zip((time_index, value_index), scales))
            if times and t <= times[-1]:
                raise InputError(f"{where}, column {time_index + 1} ('{header[time_index]}'): "
                                 f"time {t:.10g} s does not increase after {times[-1]:.10g} s on "
                                 f"line {previous_line}")
            times.append(t)
            values.append(u)
            previous_line = line
        if len(times) < 2:
            raise InputError(f"{path}: a table needs at least 2 data rows, found "
                             f"{len(times)} after the header on line {header_line}")
        return cls(np.array(times), np.array(values),
                   f"{path} (column '{header[value_index]}')")

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        return np.asarray(np.interp(np.asarray(t, dtype=float), self.t, self.u))

    def to_casadi(self, t: casadi.SX) -> casadi.SX:
        # A linear interpolant extrapolates, so clamp t to the table to hold its ends.
        table = casadi.interpolant("u_table", "linear", [self.t], self.u)
        return table(casadi.fmin(casadi.fmax(t, self.t[0]), self.t[-1]))

    def describe(self) -> str:
        return (f"table {self.source}: {len(self.t)} points from t = {self.t[0]:g} s "
                f"to {self.t[-1]:g} s, held constant outside")


def _table_columns(path: str, line: int, header: list[str],
                   column: str | None) -> tuple[int, int]:
    """Indices of the time column and the value column in the header cells."""
    where = f"{path}, line {line}"
    names = [_HEADER.match(cell).group("name") for cell in header]
    times = [i for i, name in enumerate(names) if name.lower() in _TIME_NAMES]
    if len(times) != 1:
        problem = "no time column" if not times else "several time columns"
        raise InputError(f"{where}: {problem}; expected one header named 't' or 'time' "
                         f"(e.g. 't [s]'), found {', '.join(map(repr, header))}")
    time_index = times[0]
    others = [i for i in range(len(header)) if i != time_index]
    if column is not None:
        chosen = [i for i in others if column in (header[i], names[i])]
        if not chosen:
            raise InputError(f"{where}: no value column '{column}'; the value columns are "
                             f"{', '.join(repr(header[i]) for i in others) or 'none'}")
        return time_index, chosen[0]
    if len(others) != 1:
        problem = ("no value column" if not others else
                   f"several value columns ({', '.join(repr(header[i]) for i in others)}); "
                   "choose one, as in table:file.csv:column")
        raise InputError(f"{where}: {problem}")
    return time_index, others[0]


def _unit_scale(path: str, line: int, header: list[str], index: int,
                units: dict[str | None, float]) -> float:
    """The factor that converts the column's unit to s or V."""
    unit = _HEADER.match(header[index]).group("unit")
    if unit not in units:
        raise InputError(f"{path}, line {line}, column {index + 1} ('{header[index]}'): "
                         f"unit '{unit}' not supported; use "
                         f"{' or '.join(u for u in units if u)}")
    return units[unit]


def _cell(where: str, header: list[str], index: int, cell: str) -> float:
    """The number in one cell, or InputError naming the line and column."""
    where = f"{where}, column {index + 1} ('{header[index]}')"
    text = cell.strip()
    if not text:
        raise InputError(f"{where}: empty cell; expected a number")
    try:
        number = strict_float(text)
    except ValueError:
        raise InputError(f"{where}: cannot read {text!r} as a number") from None
    if math.isnan(number):
        raise InputError(f"{where}: the value is NaN; expected a number")
    if not math.isfinite(number):
        raise InputError(f"{where}: {text!r} is not a finite number")
    return number


_SPEC_FORMS = ("an expression of t such as '-(0.5*sin(pi*t/3)+3.8)', "
               "'step(t0, before, after)', 'ramp(t0, t1, a, b)', "
               "'table:file.csv' or 'table:file.csv:column'")


def _call_arguments(text: str, name: str) -> list[str] | None:
    """The stripped argument texts if ``text`` is exactly one call ``name(...)``, else
    None."""
    match = re.match(rf"{name}\s*\(", text)
    if match is None:
        return None
    args, depth, start = [], 1, match.end()
    for i in range(match.end(), len(text)):
        if text[i] == "(":
            depth += 1
        elif text[i] == ")":
            depth -= 1
        if depth == 1 and text[i] == ",":
            args.append(text[start:i].strip())
            start = i + 1
        if depth == 0:
            return [*args, text[start:i].strip()] if i == len(text) - 1 else None
    return None


def _constants(args: list[str], labels: tuple[str, ...], form: str,
               where: str) -> list[float]:
    return [evaluate_constant(arg, f"{where}, {label} of {form}")
            for arg, label in zip(args, labels)]


def as_input(value, where: str, quantity: str = "voltage") -> Input:
    """``value`` as an Input: an Input itself, a number (a constant) or an expression text
    (``parse_input``); anything else, a bool among them, is an InputError naming ``where``
    (e.g. "input 'lift'")."""
    if isinstance(value, bool):              # True is an int to Python, not a voltage
        raise InputError(f"{where} must be an expression, a number or an Input, not {value!r}")
    if isinstance(value, (int, float)):
        value = repr(float(value))
    if isinstance(value, str):
        value = parse_input(value, where=where, quantity=quantity)
    if not isinstance(value, Input):
        raise InputError(f"{where} must be an expression, a number or an Input")
    return value


def parse_input(spec: str, where: str, quantity: str = "voltage") -> Input:
    """An input from its command-line ``spec``; ``where`` names it in messages.

    The forms: an expression of t; ``step(t0, before, after)`` (a call of the
    expression function ``step`` with one argument stays an expression);
    ``ramp(t0, t1, a, b)``; ``table:path.csv`` or ``table:path.csv:column`` (a path
    that exists as a file is taken whole, else the part after its last ':' is the
    column; its values of ``quantity``, V by default). Arguments of step and ramp are
    constant expressions (``2*pi``). Raises InputError or ExpressionError.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise InputError(f"{where}: empty input; expected {_SPEC_FORMS}")
    try:
        return _parse_spec(spec.strip(), where, quantity)
    except InputError as err:
        raise InputError(f"{where}: {err}") from None


def _parse_spec(text: str, where: str, quantity: str = "voltage") -> Input:
    """parse_input for a stripped, non-empty spec; InputErrors without ``where``."""
    if text.startswith("table:"):
        target = text.removeprefix("table:")
        path, column = target, None
        if ":" in target and not Path(target).is_file():
            path, column = target.rsplit(":", 1)
        if not path:
            raise InputError(f"'{text}' names no file; expected table:file.csv "
                             "or table:file.csv:column")
        return TableInput.from_csv(path, column or None, quantity)
    if re.match(r"ramp\s*\(", text):
        args = _call_arguments(text, "ramp")
        if args is None or len(args) != 4:
            raise InputError(f"'{text}' is not a ramp; expected ramp(t0, t1, a, b) with "
                             "t0 < t1 in s and the values a, b in V")
        return RampInput(*_constants(args, ("t0", "t1", "a", "b"), "ramp(t0, t1, a, b)",
                                     where))
    args = _call_arguments(text, "step")
    if args is not None and len(args) not in (1, 3):
        raise InputError(f"'{text}': step takes 3 arguments, step(t0, before, after), "
                         "or 1, the Heaviside step step(x) of an expression of t")
    if args is not None and len(args) == 3:
        return StepInput(*_constants(args, ("t0", "before", "after"),
                                     "step(t0, before, after)", where))
    return ExpressionInput.parse(text, where)
