"""Load-sensing pump: the supply pressure follows the highest load pressure plus a margin,
up to a flow limit; the valves share the flow when it saturates (post-compensated, LUDV).

State p_s [Pa], the pressure of the supply line of volume V_s [m^3]:

    p_LS = P_T + max(0, a_i (P_port,i - P_T))  over the valves i        (shuttle chain)
    target = smooth_min(p_LS + margin, max_pressure)                   (pressure cut-off)
    e = (target - p_s) / band
    Q_p = Q_max smooth_min(smooth_ramp(e, w), 1, w),  w = 0.05          (pump regulator)
    Q_u = Q_u,max smooth_min(smooth_ramp(-e, w), 1, w)                  (unloading bleed)
    p_s' = beta_e(p_s)/V_s (Q_p - Q_u - sum_i Q_P,i)                    (cavitation floor)

with a_i the valve's load-sense activity (``load_signal``: 0 centred, 1 once the spool is
off centre by its meter-in edge's opening point plus LS_WIDTH), P_port,i the pressure of
the port it meters into, Q_P,i the flow it draws from the supply line. The pump's
regulator is a proportional one: it gives the full flow Q_max when p_s lies
``regulator_band`` below its target, none at the target, so the margin is held to within
regulator_band * Q/Q_max. Above the target the regulator's unloading (bleed) valve opens
to tank, passing its full flow Q_u,max (``unloading_flow``) once p_s lies regulator_band
above: the pump destrokes and the line bleeds down to its target, so that with every
valve centred it returns to standby P_T + margin (a pump can only deliver, Q_p >= 0).

A pressure-compensated valve on this supply meters every section with the same drop
p_s - p_LS (flow sharing), bounded by the section's own p_s - P_port and never negative
(valve.py): when the demand exceeds Q_max, p_s sinks towards p_LS and every valve's flow
falls by the same factor; when p_s < p_LS the compensators close.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from redyn.hydraulics import _validate
from redyn.hydraulics.base import Expr
from redyn.hydraulics.cavitation import stretchable
from redyn.hydraulics.smooth import smooth_min, smooth_ramp, smooth_step

LS_WIDTH = 0.02        # [-] spool travel over which a section's LS port opens
_SAT_WIDTH = 0.05      # [-] rounding of the regulator's 0 and Q_max


def load_signal(x_v: Expr, p1: Expr, p2: Expr, p_tank: Expr, opening: Expr = 0.0,
                opening_b: Expr | None = None) -> Expr:
    """The pressure [Pa] a valve sends to the LS line: P_T centred, rising to the pressure
    of the port metered into (A for x_v > 0, B for x_v < 0) once |x_v| exceeds that meter-in
    edge's opening point (``opening`` for A, ``opening_b`` for B, default the same) plus
    LS_WIDTH."""
    a = smooth_step(ca.fabs(x_v) - opening, LS_WIDTH)
    same = opening_b is None or opening_b is opening or (
        isinstance(opening_b, float) and isinstance(opening, float) and opening_b == opening)
    if not same:
        a = ca.if_else(x_v >= 0, a, smooth_step(ca.fabs(x_v) - opening_b, LS_WIDTH))
    return p_tank + a * (ca.if_else(x_v >= 0, p1, p2) - p_tank)


@dataclass(frozen=True)
class LoadSensingSupply:
    """margin [Pa]; flow_limit Q_max [m^3/s]; max_pressure [Pa] (cut-off); line_volume V_s
    [m^3]; p_tank P_T [Pa]; regulator_band [Pa]; unloading_flow Q_u,max [m^3/s] (default
    flow_limit / 10); cavitation floor and band [Pa]."""

    margin: float
    flow_limit: float
    max_pressure: float
    line_volume: float
    p_tank: float
    regulator_band: float = 2.0e5
    cavitation_pressure: float = 0.0
    cavitation_band: float = 1.0e5
    unloading_flow: float | None = None

    n_states = 1
    load_sensing = True

    def __post_init__(self):
        if self.unloading_flow is None:
            object.__setattr__(self, "unloading_flow", self.flow_limit / 10)
        for name in ("margin", "flow_limit", "max_pressure", "line_volume", "regulator_band",
                     "cavitation_band", "unloading_flow"):
            _validate.positive(name, getattr(self, name))
        _validate.nonnegative("p_tank", self.p_tank)

    def _error(self, p_s: Expr, p_ls: Expr) -> Expr:
        """(target - p_s) / regulator_band [-]."""
        target = smooth_min(p_ls + self.margin, self.max_pressure, self.regulator_band)
        return (target - p_s) / self.regulator_band

    def pump_flow(self, p_s: Expr, p_ls: Expr) -> Expr:
        """Q_p [m^3/s] of the regulated pump at supply pressure p_s and LS pressure p_ls [Pa]."""
        demand = smooth_ramp(self._error(p_s, p_ls), _SAT_WIDTH)
        return self.flow_limit * smooth_min(demand, 1, _SAT_WIDTH)

    def relief_flow(self, p_s: Expr, p_ls: Expr) -> Expr:
        """Q_u [m^3/s] through the regulator's unloading valve to tank (p_s above target)."""
        excess = smooth_ramp(-self._error(p_s, p_ls), _SAT_WIDTH)
        return self.unloading_flow * smooth_min(excess, 1, _SAT_WIDTH)

    def rate(self, p_s: Expr, q_drawn: Expr, beta: Expr, p_ls: Expr) -> Expr:
        """p_s' [Pa/s] with the valves drawing q_drawn [m^3/s]; beta = beta_e(p_s) [Pa]."""
        q = self.pump_flow(p_s, p_ls) - self.relief_flow(p_s, p_ls) - q_drawn
        return beta / self.line_volume * stretchable(q, p_s, self.cavitation_pressure,
                                                     self.cavitation_band)

    def rest_pressure(self) -> float:
        """p_s [Pa] with every valve centred: P_T + margin (the pump at zero flow)."""
        return float(self.p_tank) + float(self.margin)

    def highest_pressure(self) -> float:
        """The cut-off pressure [Pa]."""
        return float(self.max_pressure)


def ls_pressure(signals, p_tank: Expr) -> Expr:
    """p_LS [Pa]: the highest of the valves' load signals (``load_signal``), never below
    the tank pressure p_tank [Pa] (the LS line drains to tank)."""
    out = p_tank
    for s in signals:
        out = ca.fmax(out, s)
    return out
