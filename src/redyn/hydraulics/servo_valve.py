"""A four-way servo (or servo-proportional) valve given by its rated flow at rated pressure
drop, critically centred, with the spool position saturating at |x_v| = 1.

The rated flow Q_N passes at full opening when the valve as a whole drops dP_N, i.e.
dP_N/2 over each of the two metering edges in series with the load (the datasheet
convention, e.g. 70 bar for 35 bar per edge), so each edge has the flow gain
K = Q_N / sqrt(dP_N/2) [m^3/(s Pa^0.5)] and, with s = clip(x_v, -1, 1), x_v = k_v u:

    Q_PA = K_A max(s, 0) r(P_s - P1),   Q_AT = K_A max(-s, 0) r(P1 - P_T)
    Q_PB = K_B max(-s, 0) r(P_s - P2),  Q_BT = K_B max(s, 0) r(P2 - P_T)
    q_a = Q_PA - Q_AT,   q_b = Q_PB - Q_BT,   q_P = Q_PA + Q_PB            [m^3/s]

r = orifice.signed_sqrt (reversed differences reverse the flow; laminar core below
dp_laminar). K_B uses rated_flow_b (a valve with unequal A and B flows, for an asymmetric
cylinder), by default Q_N.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from redyn.hydraulics import _validate
from redyn.hydraulics.base import Expr
from redyn.hydraulics.load_sensing import load_signal
from redyn.hydraulics.orifice import signed_sqrt


@dataclass(frozen=True)
class ServoValve:
    """valve_gain k_v [1/V]; rated_flow Q_N [m^3/s] (port A; rated_flow_b for port B, None:
    the same); rated_pressure_drop dP_N [Pa] over the whole valve; dp_laminar [Pa]."""

    valve_gain: float  # k_v [1/V]
    rated_flow: float  # Q_N [m^3/s]
    rated_pressure_drop: float  # dP_N [Pa]
    rated_flow_b: float | None = None  # [m^3/s]
    dp_laminar: float = 1.0e5  # [Pa]

    def __post_init__(self):
        for name in ("valve_gain", "rated_flow", "rated_pressure_drop", "dp_laminar"):
            _validate.positive(name, getattr(self, name))
        if self.rated_flow_b is not None:
            _validate.positive("rated_flow_b", self.rated_flow_b)

    def flow_gains(self) -> tuple[Expr, Expr]:
        """(K_A, K_B) [m^3/(s Pa^0.5)] of one metering edge of port A and of port B."""
        root = ca.sqrt(self.rated_pressure_drop / 2)
        q_b = self.rated_flow if self.rated_flow_b is None else self.rated_flow_b
        return self.rated_flow / root, q_b / root

    def flows(self, u: Expr, p1: Expr, p2: Expr, p_supply: Expr,
              p_tank: Expr) -> tuple[Expr, Expr]:
        """(q_a, q_b) [m^3/s] into cap and rod chamber for input u [V], pressures [Pa]."""
        return self.spool_flows(self.valve_gain * u, p1, p2, p_supply, p_tank)

    def spool_flows(self, x_v: Expr, p1: Expr, p2: Expr, p_supply: Expr,
                    p_tank: Expr) -> tuple[Expr, Expr]:
        """(q_a, q_b) [m^3/s] for normalized spool position x_v [-]."""
        q_a, q_b, _ = self.port_flows(x_v, p1, p2, p_supply, p_tank)
        return q_a, q_b

    def port_flows(self, x_v: Expr, p1: Expr, p2: Expr, p_supply: Expr, p_tank: Expr,
                   p_ls: Expr | None = None) -> tuple[Expr, Expr, Expr]:
        """(q_a, q_b, q_P) [m^3/s]; p_ls is not used (no compensator)."""
        k_a, k_b = self.flow_gains()
        s = ca.fmin(ca.fmax(x_v, -1), 1)
        out, back = ca.fmax(s, 0), ca.fmax(-s, 0)
        r = lambda dp: signed_sqrt(dp, self.dp_laminar)
        q_pa, q_at = k_a * out * r(p_supply - p1), k_a * back * r(p1 - p_tank)
        q_pb, q_bt = k_b * back * r(p_supply - p2), k_b * out * r(p2 - p_tank)
        return q_pa - q_at, q_pb - q_bt, q_pa + q_pb

    def load_pressure(self, x_v: Expr, p1: Expr, p2: Expr, p_tank: Expr) -> Expr:
        """The pressure [Pa] this valve sends to the LS line (load_sensing.load_signal)."""
        return load_signal(x_v, p1, p2, p_tank)
