"""The oil: its density and its effective bulk modulus law."""

from __future__ import annotations

from dataclasses import dataclass


from redyn.hydraulics import _validate
from redyn.hydraulics.base import BulkModulus
from redyn.hydraulics.bulk_modulus import as_bulk_modulus


@dataclass(frozen=True)
class Fluid:
    """density rho [kg/m^3]; bulk_modulus beta_e(p) [Pa], a BulkModulus (a number becomes
    ConstantBulkModulus)."""

    density: float  # rho [kg/m^3]
    bulk_modulus: BulkModulus | float  # beta_e [Pa]

    def __post_init__(self):
        _validate.positive("density", self.density)
        object.__setattr__(self, "bulk_modulus", as_bulk_modulus(self.bulk_modulus))
