"""The cavitation floor of a volume of oil (a chamber, a supply line).

Near vapour pressure the oil cannot be stretched: gas and vapour fill the extra volume.
The bulk modulus seen by a net OUTflow q < 0 is scaled by phi(s), s = (p - p_floor)/band:

    phi = 1 for s >= 1,  1 - (1 - s)^2 on [0, 1],  2 s for s < 0     (C1)
    p' = beta_e/V (max(q, 0) + phi min(q, 0))

so a volume drained hard approaches p_floor exponentially and never crosses it; inflow
always compresses with the full beta_e. Above p_floor + band this is plain continuity.
"""

from __future__ import annotations

import casadi as ca

from redyn.hydraulics.base import Expr


def stretchable(q: Expr, p: Expr, p_floor: Expr, band: Expr) -> Expr:
    """Net inflow q [m^3/s] with its outflow part faded out towards p_floor [Pa]."""
    s = (p - p_floor) / band
    below_one = ca.fmin(s, 1)
    phi = ca.if_else(s < 0, 2 * s, 1 - (1 - below_one) ** 2)
    return ca.fmax(q, 0) + phi * ca.fmin(q, 0)
