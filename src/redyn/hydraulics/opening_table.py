"""A metering edge whose opening area is tabulated against the spool position."""

from __future__ import annotations

from dataclasses import dataclass

from redyn.errors import ModelFileError
from redyn.hydraulics.base import Expr
from redyn.hydraulics.opening import _check_direction
from redyn.hydraulics.piecewise import check_table, piecewise_linear


@dataclass(frozen=True)
class TableOpening:
    """A(x_v) [m^2] interpolated linearly in s = direction x_v [-] between the knots
    (positions[k], areas[k]), held at the end values outside; areas >= 0 [m^2].

    The table carries any overlap (zero area up to the position where the edge opens)
    and underlap (a positive area at s = 0)."""

    positions: tuple[float, ...]  # s [-]
    areas: tuple[float, ...]  # [m^2]
    direction: int = 1

    def __post_init__(self):
        object.__setattr__(self, "positions", tuple(float(x) for x in self.positions))
        object.__setattr__(self, "areas", tuple(float(a) for a in self.areas))
        check_table(self.positions, self.areas, "positions")
        if any(a < 0 for a in self.areas):
            raise ModelFileError(f"must not be negative, got {list(self.areas)!r}",
                                 field="areas")
        _check_direction(self.direction)

    def __call__(self, x_v: Expr) -> Expr:
        return piecewise_linear(self.direction * x_v, self.positions, self.areas)

    def opening_point(self) -> float:
        """s [-] at which the area first becomes positive (the last zero knot; 0 if open
        at the centre)."""
        last = 0.0
        for x, a in zip(self.positions, self.areas):
            if a > 0:
                break
            last = x
        return max(last, 0.0)
