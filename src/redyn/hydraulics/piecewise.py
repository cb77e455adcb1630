"""Piecewise-linear interpolation of a table as a CasADi expression (for edge areas and
bulk-modulus tables): exact at the knots, held constant beyond the first and last one,
built of ramps only, so that it generates plain C code."""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise

import casadi as ca

from redyn.errors import ModelFileError
from redyn.hydraulics.base import Expr


def check_table(xs: Sequence[float], ys: Sequence[float], field: str = "table") -> None:
    """Raise ModelFileError unless xs, ys are of equal length >= 2, xs strictly increasing."""
    if len(xs) != len(ys) or len(xs) < 2:
        raise ModelFileError(f"needs two lists of equal length >= 2, got {len(xs)} and "
                             f"{len(ys)} values", field=field)
    if any(not b > a for a, b in pairwise(xs)):
        raise ModelFileError(f"the positions must increase strictly, got {list(xs)!r}",
                             field=field)


def piecewise_linear(x: Expr, xs: Sequence[float], ys: Sequence[float]) -> Expr:
    """y(x) interpolated linearly between the knots (xs[k], ys[k]); y(xs[0]) below the
    first knot and y(xs[-1]) above the last."""
    xc = ca.fmin(ca.fmax(x, xs[0]), xs[-1])
    slopes = [(ys[k + 1] - ys[k]) / (xs[k + 1] - xs[k]) for k in range(len(xs) - 1)]
    y = ys[0] + slopes[0] * (xc - xs[0])
    for k in range(1, len(slopes)):
        y += (slopes[k] - slopes[k - 1]) * ca.fmax(xc - xs[k], 0)
    return y
