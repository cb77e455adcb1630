"""A fixed-displacement pump with a relief valve: the supply pressure is a state.

State p_s [Pa], the pressure of the supply line of volume V_s [m^3] between the pump, the
relief valve and the valves' P ports:

    Q_r = Q_p smooth_ramp(p_s - P_cr, band) / dP_ov                     (relief valve)
    p_s' = beta_e(p_s)/V_s (Q_p - Q_r - sum_i Q_P,i)                    (cavitation floor)

Q_p [m^3/s] the pump's flow (displacement times speed); P_cr the relief's cracking
pressure, dP_ov its override (the pressure rise at which it passes the whole pump flow:
a linear relief characteristic of slope Q_p/dP_ov), band = 0.1 MPa rounds the cracking
point. With every valve closed the relief takes the whole pump flow and holds
p_s = P_cr + dP_ov + band/2 (``rest_pressure``; dP_ov >= band/2).
"""

from __future__ import annotations

from dataclasses import dataclass

from redyn.errors import ModelFileError
from redyn.hydraulics import _validate
from redyn.hydraulics.base import Expr
from redyn.hydraulics.cavitation import stretchable
from redyn.hydraulics.smooth import smooth_ramp

RELIEF_BAND = 1.0e5    # [Pa]


@dataclass(frozen=True)
class PumpReliefSupply:
    """pump_flow Q_p [m^3/s]; relief_setting P_cr [Pa]; relief_override dP_ov [Pa];
    line_volume V_s [m^3]; p_tank P_T [Pa]; cavitation floor and band [Pa]."""

    pump_flow: float
    relief_setting: float
    relief_override: float
    line_volume: float
    p_tank: float
    cavitation_pressure: float = 0.0
    cavitation_band: float = 1.0e5

    n_states = 1
    load_sensing = False

    def __post_init__(self):
        for name in ("pump_flow", "relief_setting", "relief_override", "line_volume",
                     "cavitation_band"):
            _validate.positive(name, getattr(self, name))
        _validate.nonnegative("p_tank", self.p_tank)
        p_t = _validate.number("p_tank", self.p_tank)
        p_cr = _validate.number("relief_setting", self.relief_setting)
        if p_t is not None and p_cr is not None and not p_cr > p_t:
            raise ModelFileError(f"must exceed p_tank = {p_t!r}, got {p_cr!r}",
                                 field="relief_setting")

    def relief_flow(self, p_s: Expr, p_ls: Expr | None = None) -> Expr:
        """Q_r [m^3/s] through the relief valve to tank at supply pressure p_s [Pa]."""
        return self.pump_flow * smooth_ramp(p_s - self.relief_setting,
                                            RELIEF_BAND) / self.relief_override

    def rate(self, p_s: Expr, q_drawn: Expr, beta: Expr, p_ls: Expr | None = None) -> Expr:
        """p_s' [Pa/s] with the valves drawing q_drawn [m^3/s]; beta = beta_e(p_s) [Pa]."""
        q = self.pump_flow - self.relief_flow(p_s) - q_drawn
        return beta / self.line_volume * stretchable(q, p_s, self.cavitation_pressure,
                                                     self.cavitation_band)

    def rest_pressure(self) -> float:
        """p_s [Pa] held by the relief with every valve closed: smooth_ramp(x) = dP_ov."""
        ov, w = float(self.relief_override), RELIEF_BAND
        x = ov + w / 2 if ov >= w / 2 else (2 * w * ov) ** 0.5
        return float(self.relief_setting) + x

    def highest_pressure(self) -> float:
        """The pressure [Pa] at which the relief passes the whole pump flow."""
        return self.rest_pressure()
