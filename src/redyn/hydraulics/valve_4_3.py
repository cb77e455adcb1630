"""A standard 4/3 proportional valve with four metering edges P->A, A->T, P->B, B->T.

Each edge k has an opening area A_k(x_v) [m^2] and passes the orifice flow
C_d A_k sqrt(2/rho) signed_sqrt(dp_k); with x_v = k_v u,

    q_a = Q_PA(P_s - P1) - Q_AT(P1 - P_T),    q_b = Q_PB(P_s - P2) - Q_BT(P2 - P_T),

flows INTO chamber 1 (cap, A) and chamber 2 (rod, B) [m^3/s], as for every Valve; the
flow drawn from the supply line is Q_PA + Q_PB.
"""

from __future__ import annotations

from dataclasses import dataclass

from redyn.errors import ModelFileError
from redyn.hydraulics import _validate
from redyn.hydraulics.base import Expr, Opening
from redyn.hydraulics.load_sensing import load_signal
from redyn.hydraulics.opening import LinearOpening, opening_point
from redyn.hydraulics.orifice import orifice_flow


@dataclass(frozen=True)
class ProportionalValve43:
    """4/3 proportional valve: opening_PA, opening_AT, opening_PB, opening_BT are A(x_v) [m^2].

    valve_gain k_v [1/V]; discharge_coefficient C_d [-]; density rho [kg/m^3];
    dp_laminar [Pa] of the laminar core of each orifice.
    """

    valve_gain: float  # k_v [1/V]
    discharge_coefficient: float  # C_d [-]
    density: float  # rho [kg/m^3]
    opening_PA: Opening
    opening_AT: Opening
    opening_PB: Opening
    opening_BT: Opening
    dp_laminar: float = 1.0e5  # [Pa]

    def __post_init__(self):
        for name in ("valve_gain", "discharge_coefficient", "density", "dp_laminar"):
            _validate.positive(name, getattr(self, name))
        for name in ("opening_PA", "opening_AT", "opening_PB", "opening_BT"):
            if not callable(getattr(self, name)):
                raise ModelFileError(
                    f"must be an opening-area function of x_v, got {getattr(self, name)!r}",
                    field=name)

    @classmethod
    def linear(cls, valve_gain: float, discharge_coefficient: float, density: float,
               area_a: float, area_b: float, overlap: float = 0.0,
               dp_laminar: float = 1.0e5) -> ProportionalValve43:
        """Linear edges: P->A, A->T up to area_a; P->B, B->T up to area_b [m^2]; one overlap."""
        return cls(valve_gain, discharge_coefficient, density,
                   opening_PA=LinearOpening(area_a, overlap, +1),
                   opening_AT=LinearOpening(area_a, overlap, -1),
                   opening_PB=LinearOpening(area_b, overlap, -1),
                   opening_BT=LinearOpening(area_b, overlap, +1),
                   dp_laminar=dp_laminar)

    def flows(self, u: Expr, p1: Expr, p2: Expr, p_supply: Expr,
              p_tank: Expr) -> tuple[Expr, Expr]:
        """(q_a, q_b) [m^3/s] into cap and rod chamber for input u [V], pressures [Pa]."""
        return self.spool_flows(self.valve_gain * u, p1, p2, p_supply, p_tank)

    def spool_flows(self, x_v: Expr, p1: Expr, p2: Expr, p_supply: Expr,
                    p_tank: Expr) -> tuple[Expr, Expr]:
        """(q_a, q_b) [m^3/s] for normalized spool position x_v [-]."""
        q_a = self._edge(self.opening_PA, x_v, p_supply - p1) \
            - self._edge(self.opening_AT, x_v, p1 - p_tank)
        q_b = self._edge(self.opening_PB, x_v, p_supply - p2) \
            - self._edge(self.opening_BT, x_v, p2 - p_tank)
        return q_a, q_b

    def port_flows(self, x_v: Expr, p1: Expr, p2: Expr, p_supply: Expr, p_tank: Expr,
                   p_ls: Expr | None = None) -> tuple[Expr, Expr, Expr]:
        """(q_a, q_b, q_P) [m^3/s]: spool_flows and the flow Q_PA + Q_PB drawn from the
        supply (no compensator: p_ls is not used)."""
        q_pa = self._edge(self.opening_PA, x_v, p_supply - p1)
        q_pb = self._edge(self.opening_PB, x_v, p_supply - p2)
        q_a = q_pa - self._edge(self.opening_AT, x_v, p1 - p_tank)
        q_b = q_pb - self._edge(self.opening_BT, x_v, p2 - p_tank)
        return q_a, q_b, q_pa + q_pb

    def load_pressure(self, x_v: Expr, p1: Expr, p2: Expr, p_tank: Expr) -> Expr:
        """The pressure [Pa] this valve sends to the LS line (load_sensing.load_signal),
        from where the meter-in edge (P->A for x_v > 0, P->B for x_v < 0) starts to open."""
        return load_signal(x_v, p1, p2, p_tank, opening_point(self.opening_PA),
                           opening_point(self.opening_PB))

    def _edge(self, opening: Opening, x_v: Expr, dp: Expr) -> Expr:
        area = self.discharge_coefficient * opening(x_v)
        return orifice_flow(area, dp, self.density, self.dp_laminar)
