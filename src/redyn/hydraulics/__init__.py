"""Hydraulic components (paper section IV), one concept per module, all CasADi-symbolic.

Interfaces (base): Valve, BulkModulus, Opening. Sign convention everywhere: valve flows
q_a, q_b go INTO chamber 1 (cap) and chamber 2 (rod) [m^3/s]; pressures in Pa.
"""

from .base import BulkModulus, Opening, Valve
from .bulk_modulus import ConstantBulkModulus, EntrainedAirBulkModulus
from .chamber import Cylinder
from .counterbalance import CounterbalancedValve, CounterbalanceValve
from .flow_gain import FlowGain
from .friction import Friction
from .opening import LinearOpening, PolynomialOpening
from .orifice import orifice_flow, signed_sqrt
from .spool import SpoolDynamics
from .supply import ConstantPressureSupply
from .valve import PressureCompensatedValve
from .valve_4_3 import ProportionalValve43

__all__ = [
    "BulkModulus", "ConstantBulkModulus", "ConstantPressureSupply", "CounterbalanceValve",
    "CounterbalancedValve", "Cylinder",
    "EntrainedAirBulkModulus", "FlowGain", "Friction", "LinearOpening", "Opening",
    "PolynomialOpening", "PressureCompensatedValve", "ProportionalValve43", "SpoolDynamics",
    "Valve", "orifice_flow", "signed_sqrt",
]
