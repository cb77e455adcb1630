"""A counterbalance (load-holding) valve in the line of the chamber that holds the load.

Cranes and excavators lower overrunning loads through such a valve: flow INTO the holding
chamber passes its check valve freely; flow OUT of it passes a pilot-operated relief that
opens with the load pressure P_L and, ψ times amplified, the pilot pressure P_X of the
opposite chamber:

    opening s = smooth_step(P_L + ψ P_X - P_set, band)       (0 closed ... 1 open, C1)
    A_c = s A_max                                             [m², C_d included]

So the load cannot run away: the outflow needs the other chamber pressurized, which the
valve's meter-in edge does, and the chamber being filled no longer cavitates. With P_set
above the highest load pressure it holds the load whenever nothing pilots it open. The
load pressure alone opens it at P_set, but only in series with an open meter-out edge:
no shock or thermal relief is modelled.

The relief sits in series with the valve's meter-out edge. Two turbulent orifices in
series pass Q = Q_v Q_c / sqrt(Q_v² + Q_c²), where Q_v and Q_c are the flows each would pass
alone under the whole pressure difference (the intermediate pressure eliminated exactly;
exact while both drops are turbulent, above the 0.1 MPa laminar cores). ``series_flow``
applies this to the valve's net outflow of that port, computed by the valve itself, with
the relief's flow taken under the drop to tank: a flow reversed through a meter-in edge
(load pressure above supply) is overestimated by a few per cent, and a spool with both
edges of a port open at once (underlap) is treated as one edge.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from redyn.errors import ModelFileError
from redyn.hydraulics import _validate
from redyn.hydraulics.base import Expr
from redyn.hydraulics.orifice import orifice_flow
from redyn.hydraulics.smooth import smooth_step

SIDES = ("cap", "rod")
_FLOW_FLOOR = 1e-12   # m³/s, keeps Q_v Q_c / sqrt(Q_v² + Q_c²) finite when both are zero


@dataclass(frozen=True)
class CounterbalanceValve:
    """side: the holding chamber ("cap" or "rod"); setting P_set [Pa]; pilot_ratio ψ [-];
    area A_max [m²] fully open, C_d included; opening_band [Pa] from closed to fully open;
    density ρ [kg/m³]; dp_laminar [Pa], the laminar core of the orifice root."""

    side: str
    setting: float
    pilot_ratio: float
    area: float
    density: float
    opening_band: float = 2.0e6
    dp_laminar: float = 1.0e5

    def __post_init__(self):
        if self.side not in SIDES:
            raise ModelFileError(f"must be 'cap' or 'rod', got {self.side!r}", field="side")
        for name in ("setting", "pilot_ratio", "area", "density", "opening_band", "dp_laminar"):
            _validate.positive(name, getattr(self, name))

    def opening(self, p_load: Expr, p_pilot: Expr) -> Expr:
        """s in [0, 1] from the holding chamber's and the pilot chamber's pressures [Pa]."""
        return smooth_step(p_load + self.pilot_ratio * p_pilot - self.setting,
                           self.opening_band)

    def relief_flow(self, p_load: Expr, p_pilot: Expr, p_down: Expr) -> Expr:
        """Q_c [m³/s] the relief alone would pass from the chamber to p_down [Pa]."""
        return orifice_flow(self.area * self.opening(p_load, p_pilot), p_load - p_down,
                            self.density, self.dp_laminar)

    def series_flow(self, q_valve: Expr, p_load: Expr, p_pilot: Expr, p_down: Expr) -> Expr:
        """The flow INTO the holding chamber [m³/s] when the valve alone would pass q_valve:
        inflow unchanged (check valve), outflow through valve edge and relief in series."""
        q_in = ca.fmax(q_valve, 0)
        q_v = q_in - q_valve                                   # outflow of the valve, >= 0
        q_c = ca.fmax(self.relief_flow(p_load, p_pilot, p_down), 0)
        return q_in - q_v * q_c / ca.sqrt(q_v**2 + q_c**2 + _FLOW_FLOOR**2)


@dataclass(frozen=True)
class CounterbalancedValve:
    """A valve (``base.Valve``) with a counterbalance valve in the line of one chamber.

    Same interface as the valve: flows(u, p1, p2, P_s, P_T) and spool_flows(x_v, ...)
    -> (q_a, q_b) [m³/s] into cap and rod chamber; valve_gain as the valve's."""

    valve: object
    counterbalance: CounterbalanceValve

    @property
    def valve_gain(self):
        return self.valve.valve_gain

    def flows(self, u: Expr, p1: Expr, p2: Expr, p_supply: Expr,
              p_tank: Expr) -> tuple[Expr, Expr]:
        return self._through(self.valve.flows(u, p1, p2, p_supply, p_tank), p1, p2, p_tank)

    def spool_flows(self, x_v: Expr, p1: Expr, p2: Expr, p_supply: Expr,
                    p_tank: Expr) -> tuple[Expr, Expr]:
        return self._through(self.valve.spool_flows(x_v, p1, p2, p_supply, p_tank), p1, p2,
                             p_tank)

    def port_flows(self, x_v: Expr, p1: Expr, p2: Expr, p_supply: Expr, p_tank: Expr,
                   p_ls: Expr | None = None) -> tuple[Expr, Expr, Expr]:
        """(q_a, q_b, q_P): the supply flow is the valve's meter-in flow, which passes the
        counterbalance valve's check valve unchanged."""
        q_a, q_b, q_p = self.valve.port_flows(x_v, p1, p2, p_supply, p_tank, p_ls)
        return (*self._through((q_a, q_b), p1, p2, p_tank), q_p)

    def load_pressure(self, x_v: Expr, p1: Expr, p2: Expr, p_tank: Expr) -> Expr:
        return self.valve.load_pressure(x_v, p1, p2, p_tank)

    def _through(self, flows, p1, p2, p_tank):
        q_a, q_b = flows
        cb = self.counterbalance
        if cb.side == "cap":
            return cb.series_flow(q_a, p1, p2, p_tank), q_b
        return q_a, cb.series_flow(q_b, p2, p1, p_tank)
