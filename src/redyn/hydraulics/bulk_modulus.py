"""Effective bulk modulus beta_e(p) [Pa] of the oil in a chamber; pressures absolute [Pa]."""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import casadi as ca

from redyn.errors import ModelFileError
from redyn.hydraulics import _validate
from redyn.hydraulics.base import Expr


@dataclass(frozen=True)
class ConstantBulkModulus:
    """beta_e(p) = beta [Pa], the paper's constant effective bulk modulus (eq. 30)."""

    beta: float  # [Pa]

    def __post_init__(self):
        _validate.positive("beta", self.beta)

    def __call__(self, p: Expr) -> Expr:
        return self.beta


@dataclass(frozen=True)
class EntrainedAirBulkModulus:
    """Oil with entrained free air compressed polytropically (a common textbook mixture).

    With r(p) = a (p_atm/p)^(1/n) the air-to-oil volume ratio, a = air_fraction /
    (1 - air_fraction) its value at p_atm, the mixture's 1/beta = (1/beta_oil + r/(n p)) /
    (1 + r), i.e. beta_e(p) = beta_oil (1 + r) / (1 + r beta_oil / (n p)).
    It tends to beta_oil at high pressure and to about n p near atmospheric. p is taken
    no lower than p_atm/100 (a guard: the chamber's cavitation floor keeps p above it).

    beta_oil [Pa]; air_fraction [-] free-air volume fraction at p_atm, in [0, 1);
    p_atm [Pa] absolute; polytropic exponent n (1 isothermal, 1.4 adiabatic).
    """

    beta_oil: float  # [Pa]
    air_fraction: float  # [-]
    p_atm: float = 1.01325e5  # [Pa]
    polytropic: float = 1.4  # n [-]

    def __post_init__(self):
        _validate.positive("beta_oil", self.beta_oil)
        _validate.require("air_fraction", self.air_fraction, lambda x: 0 <= x < 1,
                          "in [0, 1)")
        _validate.positive("p_atm", self.p_atm)
        _validate.positive("polytropic", self.polytropic)

    def __call__(self, p: Expr) -> Expr:
        p = ca.fmax(p, self.p_atm / 100)
        n = self.polytropic
        r = self.air_fraction / (1 - self.air_fraction) * (self.p_atm / p) ** (1 / n)
        return self.beta_oil * (1 + r) / (1 + r * self.beta_oil / (n * p))


def as_bulk_modulus(beta):
    """A BulkModulus from a law (kept) or a number or CasADi symbol [Pa] (constant)."""
    if isinstance(beta, (numbers.Real, ca.SX, ca.MX)):
        return ConstantBulkModulus(beta)
    if not callable(beta):
        raise ModelFileError(f"must be a number [Pa] or a BulkModulus, got {beta!r}",
                             field="bulk_modulus")
    return beta
