"""Reading TOML model files: tables that remember their dotted path and the keys used,
and values converted to SI (numbers, "<number> <unit>" strings, expressions of the file's
parameters). Every problem raises ``ModelFileError`` naming the file and the field."""

from __future__ import annotations

import difflib
import math
import tomllib
from typing import Any

import numpy as np

from redyn.errors import ExpressionError, ModelFileError
from redyn.expr import parse
from redyn.io.files import read_text
from redyn.io.units import default_scale, split_quantity, to_si

MAX_LENGTH = 1e4                  # m: no machine spans 10 km
MAX_MAGNITUDE = 1e30              # SI: beyond any quantity of a machine (Pa, N, kg, m^3/(s Pa))
MAX_MODEL_BYTES = 4 * 1024**2    # a model file is a few kB; 4 MiB leaves room for tables


def load_toml(path: str) -> dict:
    """The parsed TOML file; a ModelFileError if it cannot be read or parsed."""
    text = read_text(path, ModelFileError, "model file", limit=MAX_MODEL_BYTES)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelFileError(f"not valid TOML ({exc})", path) from None
    except RecursionError:
        raise ModelFileError("not a model file: arrays or tables nested too deeply",
                             path) from None


class Table:
    """One TOML table being read: remembers its dotted path and which keys were used."""

    def __init__(self, reader: "Reader", data: Any, path: str):
        self.reader, self.path = reader, path
        if not isinstance(data, dict):
            raise reader.error(f"expected a table, found {type(data).__name__}", path)
        self.data, self.used = data, set()

    def key(self, k: str) -> str:
        return f"{self.path}.{k}" if self.path else k

    def has(self, k: str) -> bool:
        return k in self.data

    def raw(self, k: str, default=...):
        if k not in self.data:
            if default is ...:
                near = difflib.get_close_matches(k, [x for x in self.data if x not in self.used], 1)
                hint = f" (found '{near[0]}': a typo?)" if near else ""
                raise self.reader.error(f"missing required field{hint}", self.key(k))
            return default
        self.used.add(k)
        return self.data[k]

    def table(self, k: str, default=...) -> "Table":
        return Table(self.reader, self.raw(k, {} if default is not ... else ...), self.key(k))

    def string(self, k: str, default=...) -> str:
        v = self.raw(k, default)
        if not isinstance(v, str):
            raise self.reader.error(f"expected a string, found {v!r}", self.key(k))
        return v

    def number(self, k: str, dimension: str, default=..., positive=False, nonneg=False):
        v = self.raw(k, default)
        x = self.reader.scalar(v, dimension, self.key(k))
        if positive and not x > 0:
            raise self.reader.error(f"must be positive, found {v!r}", self.key(k))
        if nonneg and not x >= 0:
            raise self.reader.error(f"must not be negative, found {v!r}", self.key(k))
        return x

    def vector(self, k: str, dimension: str, size: int = 2) -> np.ndarray:
        v = self.raw(k)
        return self.reader.vector(v, dimension, self.key(k), size)

    def done(self) -> None:
        """Reject any key that was not read: a typo must not pass silently."""
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise self.reader.error("unknown field", self.key(unknown[0]))


class Reader:
    """Converts values of one file, with the file's parameters available to expressions."""

    def __init__(self, path: str):
        self.path = path
        self.parameters: dict[str, float] = {}

    def error(self, message: str, field: str | None) -> ModelFileError:
        return ModelFileError(message, self.path, field)

    def expression(self, text: str, field: str, names=()):
        try:
            return parse(text, names=tuple(self.parameters) + tuple(names))
        except ExpressionError as exc:
            raise self.error(str(exc), field) from None

    def scalar(self, v, dimension: str, field: str) -> float:
        """A number, "<number> <unit>" or an expression of the parameters, in SI."""
        if isinstance(v, bool) or not isinstance(v, (int, float, str)):
            raise self.error(f"expected a number, found {v!r}", field)
        q = split_quantity(v) if isinstance(v, str) else None
        if q is not None:
            try:
                x = to_si(q[0], q[1], dimension)
            except ValueError as exc:
                raise self.error(str(exc), field) from None
        else:
            if isinstance(v, str):
                try:
                    v = float(self.expression(v, field).evaluate(**self.parameters))
                except ExpressionError as exc:       # "1/0": not finite
                    raise self.error(str(exc), field) from None
            x = float(v) * default_scale(dimension)
        if not math.isfinite(x):
            raise self.error(f"must be finite, found {v!r}", field)
        if dimension == "length" and abs(x) > MAX_LENGTH:
            raise self.error(f"{x:.6g} m is beyond the {MAX_LENGTH:g} m any machine spans", field)
        if abs(x) > MAX_MAGNITUDE:      # (its products would overflow in the equations)
            raise self.error(f"{x:.6g} (SI) is beyond the {MAX_MAGNITUDE:g} any quantity of a "
                             f"machine reaches, found {v!r}", field)
        return x

    def vector(self, v, dimension: str, field: str, size: int = 2) -> np.ndarray:
        if not isinstance(v, list) or len(v) != size:
            raise self.error(f"expected a list of {size} numbers, found {v!r}", field)
        return np.array([self.scalar(x, dimension, f"{field}[{i}]") for i, x in enumerate(v)])


def local_point(r: Reader, v, field: str) -> np.ndarray:
    """A point in a link frame: [x, y] (m) or { r = length, angle = deg }."""
    if isinstance(v, dict):
        t = Table(r, v, field)
        rho = t.number("r", "length")
        ang = t.number("angle", "angle", default=0.0)
        t.done()
        return np.array([rho * math.cos(ang), rho * math.sin(ang)])
    return r.vector(v, "length", field)
