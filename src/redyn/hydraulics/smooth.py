"""C1 regularizations of min, max, ramp and step, exact outside a band of given width.

Each is piecewise polynomial, so derivatives are finite everywhere and a Newton iteration
of an implicit integrator sees no jump in the function value.
"""

from __future__ import annotations

import casadi as ca

from redyn.hydraulics.base import Expr


def smooth_min(a: Expr, b: Expr, width: Expr) -> Expr:
    """min(a, b), rounded by a parabola where |a - b| < width; never above min(a, b).

    Inside the band: (a + b)/2 - ((a - b)^2 + width^2) / (4 width), which meets min(a, b)
    with equal value and slope at |a - b| = width.
    """
    gap = a - b
    blend = (a + b) / 2 - (gap**2 + width**2) / (4 * width)
    return ca.if_else(ca.fabs(gap) < width, blend, ca.fmin(a, b))


def smooth_max(a: Expr, b: Expr, width: Expr) -> Expr:
    """max(a, b), rounded like smooth_min; never below max(a, b)."""
    return -smooth_min(-a, -b, width)


def smooth_ramp(x: Expr, width: Expr) -> Expr:
    """max(0, x) with a parabolic corner: 0, x^2/(2 width) on [0, width], x - width/2 beyond."""
    corner = ca.fmin(ca.fmax(x, 0), width)
    return corner**2 / (2 * width) + ca.fmax(x - width, 0)


def smooth_step(x: Expr, width: Expr) -> Expr:
    """Heaviside step rising from 0 at x = 0 to 1 at x = width as 3s^2 - 2s^3 (C1)."""
    s = ca.fmin(ca.fmax(x / width, 0), 1)
    return s**2 * (3 - 2 * s)


def smooth_positive(x: Expr, width: Expr) -> Expr:
    """max(0, x), exact outside [0, width]: 0 below, x above, 2x^2/width - x^3/width^2
    between (C1, increasing, never above max(0, x)); unlike smooth_ramp, no offset."""
    c = ca.fmin(ca.fmax(x, 0), width)
    return ca.if_else(x >= width, x, c**2 * (2 * width - c) / width**2)
