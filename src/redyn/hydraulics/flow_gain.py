"""Polynomial flow gain with deadband of the pressure-compensated valve (eq. 27, 32)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from redyn.errors import ModelFileError
from redyn.hydraulics import _validate
from redyn.hydraulics.base import Expr


@dataclass(frozen=True)
class FlowGain:
    """g(x_v) = sign(x_v) gmax p(sigma) [m^2] of normalized spool position x_v [-].

    sigma = clip((|x_v| - x0) / (1 - x0), 0, 1): zero inside the deadband |x_v| <= x0,
    one at |x_v| >= 1; p(sigma) = c1 sigma + c2 sigma^2 + ..., with p(1) = 1 so that
    g(+-1) = +-gmax. gmax [m^2] is discharge coefficient times full opening area.
    """

    gmax: float  # [m^2]
    deadband: float = 0.0  # x0 [-], in [0, 1)
    coefficients: tuple[float, ...] = (0.3, 0.5, 0.2)  # (c1, c2, ...), sum 1

    def __post_init__(self):
        _validate.positive("gmax", self.gmax)
        _validate.require("deadband", self.deadband, lambda x: 0 <= x < 1, "in [0, 1)")
        coefficients = tuple(self.coefficients)
        if not coefficients:
            raise ModelFileError("must hold at least one coefficient", field="coefficients")
        values = [_validate.number("coefficients", c) for c in coefficients]
        if None not in values and not math.isclose(sum(values), 1.0, rel_tol=1e-9):
            raise ModelFileError(f"must sum to 1 (p(1) = 1 makes g(1) = gmax), got "
                                 f"{coefficients!r} summing to {sum(values)!r}",
                                 field="coefficients")
        if None not in values:
            sigma, slope = steepest_descent(values)
            if slope < -1e-12:
                raise ModelFileError(f"p(sigma) must not decrease on [0, 1] (else an opening "
                                     f"closes as the spool opens, or is negative): "
                                     f"p'({sigma:.4g}) = {slope:.4g} for {coefficients!r}",
                                     field="coefficients")
        object.__setattr__(self, "coefficients", coefficients)

    def __call__(self, x_v: Expr) -> Expr:
        """g(x_v) [m^2], odd in x_v."""
        sigma = (ca.fabs(x_v) - self.deadband) / (1 - self.deadband)
        sigma = ca.fmin(ca.fmax(sigma, 0), 1)
        # Horner: p = (((c_n sigma + c_{n-1}) sigma + ...) + c1) sigma
        p = 0
        for c in reversed(self.coefficients):
            p = (p + c) * sigma
        return ca.sign(x_v) * self.gmax * p


def steepest_descent(coeffs) -> tuple[float, float]:
    """(sigma, p'(sigma)) where the slope of p(sigma) = c1 sigma + c2 sigma^2 + ... is least
    on [0, 1]: at an end or at a real root of p'' inside. p(0) = 0, so p' >= 0 there means
    p >= 0 and non-decreasing on [0, 1]."""
    dp = np.polynomial.Polynomial([(k + 1) * float(c) for k, c in enumerate(coeffs)])
    candidates = [0.0, 1.0] + [float(x.real) for x in dp.deriv().roots()
                               if abs(x.imag) < 1e-12 and 0 < x.real < 1]
    values = [float(dp(x)) for x in candidates]
    k = int(np.argmin(values))
    return candidates[k], values[k]
