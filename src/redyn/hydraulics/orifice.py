"""Turbulent orifice flow with a laminar core, so the Jacobian stays finite at dp = 0.

signed_sqrt(dp, dp_lam) replaces sign(dp) sqrt(|dp|) [Pa^0.5]:

    |dp| >= dp_lam:  sign(dp) sqrt(|dp|)                       (turbulent, exact)
    |dp| <  dp_lam:  sqrt(dp_lam) r (5 - r^2) / 4,  r = dp/dp_lam   (laminar core)

The cubic is odd, linear at dp = 0 (slope 5/(4 sqrt(dp_lam)), finite) and meets the
square root with equal value and slope at |dp| = dp_lam (C1). Reversed pressure
differences give reversed flow, never NaN.
"""

from __future__ import annotations

import casadi as ca

from redyn.hydraulics import _validate
from redyn.hydraulics.base import Expr


def signed_sqrt(dp: Expr, dp_lam: Expr) -> Expr:
    """sign(dp) sqrt(|dp|) regularized to a laminar law for |dp| < dp_lam [Pa] (C1)."""
    _validate.positive("dp_laminar", dp_lam)
    r = dp / dp_lam
    laminar = ca.sqrt(dp_lam) * r * (5 - r**2) / 4
    # the max keeps the unused turbulent branch (and its derivative) finite at dp = 0,
    # below dp_lam so that it is inactive where the branch is used
    turbulent = ca.sign(dp) * ca.sqrt(ca.fmax(ca.fabs(dp), dp_lam / 2))
    return ca.if_else(ca.fabs(dp) < dp_lam, laminar, turbulent)


def orifice_flow(area: Expr, dp: Expr, density: Expr, dp_lam: Expr) -> Expr:
    """Q = area sqrt(2/rho) signed_sqrt(dp) [m^3/s]; area [m^2] includes C_d, dp [Pa]."""
    return area * ca.sqrt(2 / density) * signed_sqrt(dp, dp_lam)
