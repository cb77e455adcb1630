"""The small interfaces behind which hydraulic parts are interchangeable.

All methods take and return CasADi expressions (SX, MX) or floats, one scalar per actuator.
"""

from __future__ import annotations

from typing import Protocol, Union, runtime_checkable

import casadi as ca

Expr = Union[ca.SX, ca.MX, float]


@runtime_checkable
class Valve(Protocol):
    """A valve maps its input and the port pressures to the flows into the two chambers.

    Convention: q_a flows INTO chamber 1 (cap, port A), q_b INTO chamber 2 (rod, port B),
    both in m^3/s; the spool position is x_v = valve_gain * u (normalized, 1 = fully open).
    """

    valve_gain: float  # k_v [1/V]

    def flows(self, u: Expr, p1: Expr, p2: Expr, p_supply: Expr,
              p_tank: Expr) -> tuple[Expr, Expr]:
        """(q_a, q_b) [m^3/s] for input voltage u [V] and pressures [Pa]."""

    def spool_flows(self, x_v: Expr, p1: Expr, p2: Expr, p_supply: Expr,
                    p_tank: Expr) -> tuple[Expr, Expr]:
        """(q_a, q_b) [m^3/s] for spool position x_v [-] (when spool dynamics are modelled)."""


@runtime_checkable
class BulkModulus(Protocol):
    """Effective bulk modulus beta_e(p) [Pa] as a function of the chamber pressure p [Pa]."""

    def __call__(self, p: Expr) -> Expr: ...


@runtime_checkable
class Opening(Protocol):
    """Opening area A(x_v) [m^2] of one metering edge, >= 0, for spool position x_v [-]."""

    def __call__(self, x_v: Expr) -> Expr: ...
