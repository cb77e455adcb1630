"""Pressure supply of the valves."""

from __future__ import annotations

from dataclasses import dataclass

from redyn.errors import ModelFileError
from redyn.hydraulics import _validate


@dataclass(frozen=True)
class ConstantPressureSupply:
    """Constant supply pressure P_s [Pa] (pressure-controlled pump) and tank pressure P_T [Pa]."""

    p_supply: float  # P_s [Pa]
    p_tank: float  # P_T [Pa]

    n_states = 0          # no state of its own (pump_relief.py, load_sensing.py have one)
    load_sensing = False

    def __post_init__(self):
        p_t = _validate.number("p_tank", self.p_tank)
        _validate.positive("p_supply", self.p_supply)
        p_s = _validate.number("p_supply", self.p_supply)
        if p_s is not None and p_t is not None and not p_s > p_t:
            raise ModelFileError(
                f"must exceed p_tank = {p_t!r}, got {p_s!r}", field="p_supply")

    def highest_pressure(self) -> float:
        """P_s [Pa]."""
        return float(self.p_supply)
