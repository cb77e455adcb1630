"""Opening-area functions A(x_v) [m^2] of one metering edge of a spool valve.

direction = +1 for an edge that opens for x_v > 0 (P -> A, B -> T of a 4/3 valve),
-1 for one opening for x_v < 0 (A -> T, P -> B).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from redyn.errors import ModelFileError
from redyn.hydraulics import _validate
from redyn.hydraulics.base import Expr
from redyn.hydraulics.flow_gain import FlowGain


def _check_direction(direction) -> None:
    if direction not in (1, -1):
        raise ModelFileError(f"must be +1 or -1, got {direction!r}", field="direction")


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
        _validate.positive("area_max", self.area_max)
        _validate.require("overlap", self.overlap, lambda x: -1 < x < 1, "in (-1, 1)")
        _check_direction(self.direction)

    def __call__(self, x_v: Expr) -> Expr:
        opening = (self.direction * x_v - self.overlap) / (1 - self.overlap)
        return self.area_max * ca.fmin(ca.fmax(opening, 0), 1)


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
