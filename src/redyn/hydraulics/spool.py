"""Second-order spool dynamics, for valves whose spool lags the command."""

from __future__ import annotations

from dataclasses import dataclass

from redyn.hydraulics import _validate
from redyn.hydraulics.base import Expr


@dataclass(frozen=True)
class SpoolDynamics:
    """x_v'' = omega^2 (x_v_command - x_v) - 2 zeta omega x_v'.

    natural_frequency omega [rad/s]; damping zeta [-]; x_v normalized [-].
    """

    natural_frequency: float  # omega [rad/s]
    damping: float  # zeta [-]

    def __post_init__(self):
        _validate.positive("natural_frequency", self.natural_frequency)
        _validate.nonnegative("damping", self.damping)

    def rates(self, x_v: Expr, v_v: Expr, x_v_command: Expr) -> tuple[Expr, Expr]:
        """(x_v', v_v') [1/s, 1/s^2] for position x_v, velocity v_v and command x_v_command."""
        omega = self.natural_frequency
        return v_v, omega**2 * (x_v_command - x_v) - 2 * self.damping * omega * v_v
