"""Checks of component parameters: each raises ModelFileError with ``field`` = the parameter.

A parameter may also be a CasADi symbol (a parameter to identify); symbols pass unchecked.
``HydraulicSystem`` builds its parts on such symbols (the values of the model file are
checked when it is read, and by ``parameter_vector``), so these checks guard the parts a
user builds, e.g. for ``SystemOptions.valve_overrides``.
"""

from __future__ import annotations

import math

import casadi as ca

from redyn.errors import ModelFileError


def number(name: str, value) -> float | None:
    """The float value of a numeric parameter, or None for a CasADi symbol."""
    if isinstance(value, (ca.SX, ca.MX)):
        return None
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ModelFileError(f"must be a number, got {value!r}", field=name) from None
    if not math.isfinite(x):
        raise ModelFileError(f"must be finite, got {value!r}", field=name)
    return x


def require(name: str, value, ok, expected: str) -> None:
    """Raise unless the numeric ``value`` satisfies ``ok``; ``expected`` says what it must be."""
    x = number(name, value)
    if x is not None and not ok(x):
        raise ModelFileError(f"must be {expected}, got {value!r}", field=name)


def positive(name: str, value) -> None:
    require(name, value, lambda x: x > 0, "positive")


def nonnegative(name: str, value) -> None:
    require(name, value, lambda x: x >= 0, "non-negative")


def finite(name: str, value) -> None:
    number(name, value)
