"""The oil: its density and its effective bulk modulus law."""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import casadi as ca

from redyn.errors import ModelFileError
from redyn.hydraulics import _validate
from redyn.hydraulics.base import BulkModulus
from redyn.hydraulics.bulk_modulus import ConstantBulkModulus


@dataclass(frozen=True)
class Fluid:
    """density rho [kg/m^3]; bulk_modulus beta_e(p) [Pa], a BulkModulus (a number becomes
    ConstantBulkModulus)."""

    density: float  # rho [kg/m^3]
    bulk_modulus: BulkModulus | float  # beta_e [Pa]

    def __post_init__(self):
        _validate.positive("density", self.density)
        beta = self.bulk_modulus
        if isinstance(beta, (numbers.Real, ca.SX, ca.MX)):
            object.__setattr__(self, "bulk_modulus", ConstantBulkModulus(beta))
        elif not callable(beta):
            raise ModelFileError(f"must be a number [Pa] or a BulkModulus, got {beta!r}",
                                 field="bulk_modulus")
