"""Opening-area functions A(x_v) [m^2] of one metering edge of a spool valve.

direction = +1 for an edge that opens for x_v > 0 (P -> A, B -> T of a 4/3 valve),
-1 for one opening for x_v < 0 (A -> T, P -> B).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import casadi as ca

from redyn.errors import ModelFileError
from redyn.hydraulics import _validate
from redyn.hydraulics.base import Expr
from redyn.hydraulics.flow_gain import FlowGain


def _nonnegative(x: Expr) -> Expr:
    """max(x, 0): a float for a number, else a CasADi expression (a symbolic overlap)."""
    return max(float(x), 0.0) if isinstance(x, numbers.Real) else ca.fmax(x, 0)


def _check_direction(direction) -> None:
    if direction not in (1, -1):
        raise ModelFileError(f"must be +1 or -1, got {direction!r}", field="direction")


def _check_edge(area_max, overlap, direction) -> None:
    """The checks of an edge of area_max [m^2] with overlap [-] in (-1, 1)."""
    _validate.positive("area_max", area_max)
    _validate.require("overlap", overlap, lambda x: -1 < x < 1, "in (-1, 1)")
    _check_direction(direction)


def _edge_fraction(x_v: Expr, overlap, direction) -> Expr:
    """clip((direction x_v - overlap) / (1 - overlap), 0, 1): how far the edge is open."""
    return ca.fmin(ca.fmax((direction * x_v - overlap) / (1 - overlap), 0), 1)


@dataclass(frozen=True)
class LinearOpening:
    """A = area_max clip((direction x_v - overlap) / (1 - overlap), 0, 1) [m^2].

    overlap [-] as a fraction of the full spool stroke: > 0 closes the edge over
    |x_v| <= overlap (closed centre), < 0 leaves it open by underlap at x_v = 0.
    """

    area_max: float  # [m^2]
    overlap: float = 0.0  # [-], in (-1, 1)
    direction: int = 1

    def __post_init__(self):
        _check_edge(self.area_max, self.overlap, self.direction)

    def __call__(self, x_v: Expr) -> Expr:
        return self.area_max * _edge_fraction(x_v, self.overlap, self.direction)

    def opening_point(self) -> Expr:
        """|x_v| [-] at which the edge starts to open (0 when underlapped)."""
        return _nonnegative(self.overlap)


@dataclass(frozen=True)
class PolynomialOpening:
    """A = max(0, direction g(x_v)) [m^2], the FlowGain polynomial with deadband on one side."""

    gain: FlowGain
    direction: int = 1

    def __post_init__(self):
        if not isinstance(self.gain, FlowGain):
            raise ModelFileError(f"must be a FlowGain, got {self.gain!r}", field="gain")
        _check_direction(self.direction)

    def __call__(self, x_v: Expr) -> Expr:
        return ca.fmax(self.direction * self.gain(x_v), 0)


@dataclass(frozen=True)
class PolynomialEdge:
    """A = area_max p(sigma), sigma = clip((direction x_v - overlap) / (1 - overlap), 0, 1)
    [m^2], p(sigma) = c1 sigma + c2 sigma^2 + ... with p(1) = 1: a curved edge that may be
    overlapped (overlap > 0) or underlapped (overlap < 0), unlike PolynomialOpening."""

    area_max: float  # [m^2]
    coefficients: tuple[float, ...] = (1.0,)  # (c1, c2, ...), sum 1
    overlap: float = 0.0  # [-], in (-1, 1)
    direction: int = 1

    def __post_init__(self):
        _check_edge(self.area_max, self.overlap, self.direction)
        FlowGain(1.0, 0.0, tuple(self.coefficients))   # the same checks of p
        object.__setattr__(self, "coefficients", tuple(self.coefficients))

    def __call__(self, x_v: Expr) -> Expr:
        sigma = _edge_fraction(x_v, self.overlap, self.direction)
        p = 0
        for c in reversed(self.coefficients):
            p = (p + c) * sigma
        return self.area_max * p

    def opening_point(self) -> Expr:
        """|x_v| [-] at which the edge starts to open (0 when underlapped)."""
        return _nonnegative(self.overlap)


@dataclass(frozen=True)
class ScaledOpening:
    """factor * opening(x_v): an edge given by its flow gain K(x_v) [m^3/(s Pa^0.5)] seen by
    a valve that multiplies areas by C_d sqrt(2/rho) (factor = 1/(C_d sqrt(2/rho)))."""

    opening: object
    factor: float

    def __call__(self, x_v: Expr) -> Expr:
        return self.factor * self.opening(x_v)

    def opening_point(self) -> Expr:
        """|x_v| [-] at which the edge starts to open."""
        return opening_point(self.opening)


def opening_point(opening) -> Expr:
    """|x_v| [-] at which an opening-area function starts to open: its ``opening_point()``,
    else 0 (an edge open from the centre on, as the critically centred ones)."""
    f = getattr(opening, "opening_point", None)
    return f() if f is not None else 0.0
