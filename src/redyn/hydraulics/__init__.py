"""Hydraulic components (paper section IV), one concept per module, all CasADi-symbolic.

Interfaces (base): Valve, BulkModulus, Opening. Sign convention everywhere: valve flows
q_a, q_b go INTO chamber 1 (cap) and chamber 2 (rod) [m^3/s]; pressures in Pa.
"""

from redyn.hydraulics.base import BulkModulus, Opening, Valve
from redyn.hydraulics.bulk_modulus import ConstantBulkModulus, EntrainedAirBulkModulus
from redyn.hydraulics.chamber import Cylinder
from redyn.hydraulics.counterbalance import CounterbalancedValve, CounterbalanceValve
from redyn.hydraulics.flow_gain import FlowGain
from redyn.hydraulics.friction import Friction
from redyn.hydraulics.opening import LinearOpening, PolynomialOpening
from redyn.hydraulics.orifice import orifice_flow, signed_sqrt
from redyn.hydraulics.spool import SpoolDynamics
from redyn.hydraulics.supply import ConstantPressureSupply
from redyn.hydraulics.valve import PressureCompensatedValve
from redyn.hydraulics.valve_4_3 import ProportionalValve43

__all__ = [
    "BulkModulus", "ConstantBulkModulus", "ConstantPressureSupply", "CounterbalanceValve",
    "CounterbalancedValve", "Cylinder",
    "EntrainedAirBulkModulus", "FlowGain", "Friction", "LinearOpening", "Opening",
    "PolynomialOpening", "PressureCompensatedValve", "ProportionalValve43", "SpoolDynamics",
    "Valve", "orifice_flow", "signed_sqrt",
]
