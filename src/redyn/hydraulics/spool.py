"""Spool dynamics, for valves whose spool lags the command x_v_command = k_v u [-].

Both kinds have ``order`` (their number of states, [x_v] or [x_v, v_v]) and
``state_rates(states, x_v_command)``, so the system treats them alike.
"""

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

    order = 2

    def __post_init__(self):
        _validate.positive("natural_frequency", self.natural_frequency)
        _validate.nonnegative("damping", self.damping)

    def rates(self, x_v: Expr, v_v: Expr, x_v_command: Expr) -> tuple[Expr, Expr]:
        """(x_v', v_v') [1/s, 1/s^2] for position x_v, velocity v_v and command x_v_command."""
        omega = self.natural_frequency
        return v_v, omega**2 * (x_v_command - x_v) - 2 * self.damping * omega * v_v

    def state_rates(self, states, x_v_command: Expr) -> list:
        """[x_v', v_v'] of states [x_v, v_v]."""
        return list(self.rates(states[0], states[1], x_v_command))


@dataclass(frozen=True)
class FirstOrderSpool:
    """x_v' = omega (x_v_command - x_v): a first-order lag of bandwidth omega [rad/s]
    (-3 dB at omega, time constant 1/omega)."""

    bandwidth: float  # omega [rad/s]

    order = 1

    def __post_init__(self):
        _validate.positive("bandwidth", self.bandwidth)

    def state_rates(self, states, x_v_command: Expr) -> list:
        """[x_v'] [1/s] of states [x_v]."""
        return [self.bandwidth * (x_v_command - states[0])]
