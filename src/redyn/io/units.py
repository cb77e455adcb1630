"""Units at the boundary: what a model file may write, converted once to SI.

A field has a dimension. Its value is a plain number in the field's default unit (SI, but
degrees for angles), an expression of the file's parameters in that same unit, or a string
"<number> <unit>" such as "125 mm", "60 deg" or "16 MPa".
"""

from __future__ import annotations

import math
import re

UNITS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
    "angle": {"deg": math.pi / 180, "rad": 1.0},
    "mass": {"kg": 1.0, "t": 1e3},
    "inertia": {"kg m^2": 1.0, "kg*m^2": 1.0, "kg m2": 1.0},
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "GPa": 1e9, "bar": 1e5},
    "area": {"m^2": 1.0, "m2": 1.0, "cm^2": 1e-4, "mm^2": 1e-6},
    "volume": {"m^3": 1.0, "m3": 1.0, "L": 1e-3, "l": 1e-3, "cm^3": 1e-6},
    "leakage": {"m^3/(s Pa)": 1.0, "m^3/(s*Pa)": 1.0, "L/(min bar)": 1e-3 / 60 / 1e5},
    "force": {"N": 1.0, "kN": 1e3},
    "torque": {"N m": 1.0, "N*m": 1.0, "kN m": 1e3, "kN*m": 1e3},
    "rotary_damping": {"N m s/rad": 1.0, "N*m*s/rad": 1.0, "kN m s/rad": 1e3},
    "damping": {"N s/m": 1.0, "N*s/m": 1.0, "kN s/m": 1e3},
    "time": {"s": 1.0, "ms": 1e-3},
    "density": {"kg/m^3": 1.0},
    "acceleration": {"m/s^2": 1.0},
    "gain": {"1/V": 1.0},
    "ratio": {"": 1.0},
    "flow": {"m^3/s": 1.0, "L/min": 1e-3 / 60, "l/min": 1e-3 / 60, "L/s": 1e-3},
    "flow_gain": {"m^3/(s Pa^0.5)": 1.0},
    "frequency": {"Hz": 1.0},
    "velocity": {"m/s": 1.0, "mm/s": 1e-3},
    "angular_velocity": {"deg/s": math.pi / 180, "rad/s": 1.0},
}

_QUANTITY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([^\d\s].*?)\s*$")


def default_scale(dimension: str) -> float:
    """Factor from a bare number of this dimension to SI (π/180 for angles and angular
    velocities, which the file writes in degrees, else 1)."""
    if dimension == "angular_velocity":
        return UNITS[dimension]["deg/s"]
    return UNITS[dimension]["deg"] if dimension == "angle" else 1.0


def split_quantity(text: str):
    """(125.0, "mm") for "125 mm" when the unit is one redyn knows, else None."""
    m = _QUANTITY.match(text)
    if not m:
        return None
    unit = m.group(2)  # never empty: the pattern needs a character after the number
    if any(unit in table for table in UNITS.values()):
        return float(m.group(1)), unit
    return None


def to_si(value: float, unit: str, dimension: str) -> float:
    """Convert value in unit to SI; ValueError naming both dimensions on a mismatch."""
    table = UNITS[dimension]
    if unit in table:
        return value * table[unit]
    found = next((d for d, t in UNITS.items() if unit in t), None)
    allowed = ", ".join(u for u in table if u) or "no unit"
    raise ValueError(f"unit '{unit}' is {_a(found or 'unknown unit')}, expected "
                     f"{_a(dimension)} ({allowed})")


def _a(word: str) -> str:
    """'a word' or 'an word', by its first letter."""
    return f"a{'n' if word[0] in 'aeiou' else ''} {word}"


_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:nan|inf|infinity)",
                     re.IGNORECASE | re.ASCII)


def strict_float(text: str) -> float:
    """A number written as a data file writes one: ASCII digits, an optional sign, point and
    exponent (and nan/inf, for the caller to refuse). Python's ``float`` also reads
    ``1_000``, Arabic-Indic ``١٢`` and full-width ``１``; a measurement must not. Raises
    ValueError."""
    text = text.strip()
    if not _NUMBER.fullmatch(text):
        raise ValueError(f"not a number: {text!r}")
    return float(text)
