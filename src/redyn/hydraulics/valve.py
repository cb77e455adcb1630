"""The paper's pressure-compensated proportional valve (eq. 27-29, 32).

Conventions: x_v = k_v u (eq. 32), normalized spool position. q_a flows INTO chamber 1
(cap, port A), q_b INTO chamber 2 (rod, port B), in m^3/s; the paper's Q1 = q_a and its
Q2 = -q_b (Q2 is the flow OUT of the rod chamber in eq. 27 and 30).

    x_v >= 0:  q_a =  g1(x_v) sqrt(2/rho) sqrt(P_m - P1),  P_m - P1 = dP      (P -> A)
               q_b = -g2(x_v) sqrt(2/rho) sqrt(P2 - P_T)                      (B -> T)
    x_v <  0:  q_a =  g1(x_v) sqrt(2/rho) sqrt(P1 - P_T)                      (A -> T)
               q_b = -g2(x_v) sqrt(2/rho) sqrt(P_m - P2),  P_m - P2 = dP      (P -> B)

g1, g2 carry the sign of x_v, so both branches vanish in the deadband and the switch
at x_v = 0 is continuous. Beyond the paper:

- compensator saturation: the compensator can raise P_m no higher than P_s, so the
  meter-in edge sees min(dP, P_s - P_load), rounded by smooth_min over saturation_band;
- reversed pressure differences (P_load > P_s, P2 < P_T) reverse the flow through the
  signed root of orifice.signed_sqrt, laminar below dp_laminar: never NaN, finite Jacobian;
- on a load-sensing supply (``port_flows`` with p_ls) the valve is post-compensated
  (LUDV): every meter-in edge sees p_s - p_LS, the same for all sections, so that a
  saturated pump shares its flow (load_sensing.py), bounded by the section's own
  p_s - P_load and never below 0 (``ls_drop``); compensator_dp is then unused.

The flow drawn from the supply line is the meter-in flow (q_a extending, q_b retracting).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from redyn.errors import ModelFileError
from redyn.hydraulics import _validate
from redyn.hydraulics.base import Expr
from redyn.hydraulics.flow_gain import FlowGain
from redyn.hydraulics.load_sensing import load_signal
from redyn.hydraulics.orifice import orifice_flow
from redyn.hydraulics.smooth import smooth_min, smooth_positive


@dataclass(frozen=True)
class PressureCompensatedValve:
    """Pressure-compensated proportional flow-control valve; flows(u, ...) -> (q_a, q_b).

    gain_cap, gain_rod: g1, g2 [m^2] metering chamber 1 and 2; valve_gain k_v [1/V];
    compensator_dp dP [Pa]; density rho [kg/m^3]; dp_laminar [Pa] of the laminar core;
    saturation_band [Pa] over which the compensator saturation is rounded.
    """

    gain_cap: FlowGain  # g1
    gain_rod: FlowGain  # g2
    valve_gain: float  # k_v [1/V]
    compensator_dp: float  # dP [Pa]
    density: float  # rho [kg/m^3]
    dp_laminar: float = 1.0e5  # [Pa]
    saturation_band: float = 1.0e5  # [Pa]

    def __post_init__(self):
        for name in ("gain_cap", "gain_rod"):
            if not isinstance(getattr(self, name), FlowGain):
                raise ModelFileError(
                    f"must be a FlowGain, got {getattr(self, name)!r}", field=name)
        for name in ("valve_gain", "compensator_dp", "density", "dp_laminar",
                     "saturation_band"):
            _validate.positive(name, getattr(self, name))

    def flows(self, u: Expr, p1: Expr, p2: Expr, p_supply: Expr,
              p_tank: Expr) -> tuple[Expr, Expr]:
        """(q_a, q_b) [m^3/s] into cap and rod chamber for input u [V], pressures [Pa]."""
        return self.spool_flows(self.valve_gain * u, p1, p2, p_supply, p_tank)

    def spool_flows(self, x_v: Expr, p1: Expr, p2: Expr, p_supply: Expr,
                    p_tank: Expr) -> tuple[Expr, Expr]:
        """(q_a, q_b) [m^3/s] for normalized spool position x_v [-]."""
        g1, g2 = self.gain_cap(x_v), self.gain_rod(x_v)
        # the compensator holds P_m - P_load = dP while the supply allows it (eq. 29)
        meter_in_cap = smooth_min(self.compensator_dp, p_supply - p1, self.saturation_band)
        meter_in_rod = smooth_min(self.compensator_dp, p_supply - p2, self.saturation_band)
        extending = x_v >= 0
        q_a = ca.if_else(extending, self._orifice(g1, meter_in_cap),
                         self._orifice(g1, p1 - p_tank))
        q_b = ca.if_else(extending, -self._orifice(g2, p2 - p_tank),
                         -self._orifice(g2, meter_in_rod))
        return q_a, q_b

    def port_flows(self, x_v: Expr, p1: Expr, p2: Expr, p_supply: Expr, p_tank: Expr,
                   p_ls: Expr | None = None) -> tuple[Expr, Expr, Expr]:
        """(q_a, q_b, q_P) [m^3/s]: spool_flows and the flow drawn from the supply; with the
        load-sensing pressure p_ls [Pa], each meter-in edge sees ``ls_drop``."""
        if p_ls is None:
            q_a, q_b = self.spool_flows(x_v, p1, p2, p_supply, p_tank)
        else:
            g1, g2 = self.gain_cap(x_v), self.gain_rod(x_v)
            extending = x_v >= 0
            q_a = ca.if_else(extending, self._orifice(g1, self.ls_drop(p_supply, p_ls, p1)),
                             self._orifice(g1, p1 - p_tank))
            q_b = ca.if_else(extending, -self._orifice(g2, p2 - p_tank),
                             -self._orifice(g2, self.ls_drop(p_supply, p_ls, p2)))
        return q_a, q_b, ca.if_else(x_v >= 0, q_a, q_b)

    def ls_drop(self, p_supply: Expr, p_ls: Expr, p_port: Expr) -> Expr:
        """The drop [Pa] over a meter-in edge on a load-sensing supply (post-compensated):
        p_s - p_LS for every section, bounded by the section's own p_s - P_port
        (smooth_min over saturation_band: oil never flows uphill into the supply line) and
        never negative (smooth_positive: when p_s < p_LS the compensators close)."""
        drop = smooth_min(p_supply - p_ls, p_supply - p_port, self.saturation_band)
        return smooth_positive(drop, self.saturation_band)

    def load_pressure(self, x_v: Expr, p1: Expr, p2: Expr, p_tank: Expr) -> Expr:
        """The pressure [Pa] this section sends to the LS line (load_sensing.load_signal)."""
        return load_signal(x_v, p1, p2, p_tank, self.gain_cap.deadband)

    def _orifice(self, g: Expr, dp: Expr) -> Expr:
        return orifice_flow(g, dp, self.density, self.dp_laminar)
