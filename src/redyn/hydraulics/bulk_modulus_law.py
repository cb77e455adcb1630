"""Pressure-dependent bulk modulus laws written in a model file: a formula of p or a table.

A formula is evaluated at p clamped to [p_min, p_max] [Pa], the working pressure range on
which the model file's law was checked to be positive, so that a chamber near its
cavitation floor (or above the range) never sees the law outside it (no NaN, no negative
modulus); a table is held at its end values.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import casadi as ca

from redyn.errors import ModelFileError
from redyn.expr import Expression
from redyn.hydraulics import _validate
from redyn.hydraulics.base import Expr
from redyn.hydraulics.piecewise import check_table, piecewise_linear


@dataclass(frozen=True)
class FormulaBulkModulus:
    """beta_e(p) [Pa] = law(p), an expression of the absolute pressure p [Pa] (redyn.expr:
    never eval), with ``constants`` (name -> value) for its other names; p clamped to
    [p_min, p_max] [Pa]."""

    law: Expression
    p_min: float = 0.0  # [Pa]
    p_max: float = float("inf")  # [Pa]
    constants: Mapping[str, float] = field(default_factory=dict, compare=False)

    def __post_init__(self):
        if not isinstance(self.law, Expression):
            raise ModelFileError(f"must be an expression of p, got {self.law!r}", field="law")
        _validate.finite("p_min", self.p_min)
        if not self.p_max > self.p_min:
            raise ModelFileError(f"must exceed p_min = {self.p_min!r}, got {self.p_max!r}",
                                 field="p_max")
        missing = self.law.names - {"p"} - set(self.constants)
        if missing:
            raise ModelFileError(f"the law '{self.law.text}' uses unknown names "
                                 f"{', '.join(sorted(missing))}", field="law")

    def __call__(self, p: Expr) -> Expr:
        values = {k: v for k, v in self.constants.items() if k in self.law.names}
        p = ca.fmax(p, self.p_min)
        if self.p_max < float("inf"):
            p = ca.fmin(p, self.p_max)
        return self.law.to_casadi(p=p, **values)


@dataclass(frozen=True)
class TableBulkModulus:
    """beta_e(p) [Pa] interpolated linearly between (pressures[k], values[k]) [Pa], held at
    the end values outside the table; every value > 0."""

    pressures: tuple[float, ...]  # [Pa]
    values: tuple[float, ...]  # [Pa]

    def __post_init__(self):
        object.__setattr__(self, "pressures", tuple(float(x) for x in self.pressures))
        object.__setattr__(self, "values", tuple(float(x) for x in self.values))
        check_table(self.pressures, self.values, "pressures")
        if any(not v > 0 for v in self.values):
            raise ModelFileError(f"must be positive, got {list(self.values)!r}",
                                 field="values")

    def __call__(self, p: Expr) -> Expr:
        return piecewise_linear(p, self.pressures, self.values)
