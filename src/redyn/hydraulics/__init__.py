"""Hydraulic components (paper section IV), one concept per module, all CasADi-symbolic.

Interfaces (base): Valve, BulkModulus, Opening. Sign convention everywhere: valve flows
q_a, q_b go INTO chamber 1 (cap) and chamber 2 (rod) [m^3/s]; pressures in Pa.
"""

from redyn.hydraulics.base import BulkModulus, Opening, Valve
from redyn.hydraulics.bulk_modulus import ConstantBulkModulus, EntrainedAirBulkModulus
from redyn.hydraulics.bulk_modulus_law import FormulaBulkModulus, TableBulkModulus
from redyn.hydraulics.chamber import Cylinder
from redyn.hydraulics.counterbalance import CounterbalancedValve, CounterbalanceValve
from redyn.hydraulics.flow_gain import FlowGain
from redyn.hydraulics.fluid import Fluid
from redyn.hydraulics.friction import Friction
from redyn.hydraulics.load_sensing import LoadSensingSupply
from redyn.hydraulics.opening import LinearOpening, PolynomialEdge, PolynomialOpening
from redyn.hydraulics.opening_table import TableOpening
from redyn.hydraulics.orifice import orifice_flow, signed_sqrt
from redyn.hydraulics.pump_relief import PumpReliefSupply
from redyn.hydraulics.servo_valve import ServoValve
from redyn.hydraulics.spool import FirstOrderSpool, SpoolDynamics
from redyn.hydraulics.supply import ConstantPressureSupply
from redyn.hydraulics.valve import PressureCompensatedValve
from redyn.hydraulics.valve_4_3 import ProportionalValve43

__all__ = [
    "BulkModulus", "ConstantBulkModulus", "ConstantPressureSupply", "CounterbalanceValve",
    "CounterbalancedValve", "Cylinder",
    "EntrainedAirBulkModulus", "FirstOrderSpool", "FlowGain", "Fluid",
    "FormulaBulkModulus", "Friction", "LinearOpening", "LoadSensingSupply", "Opening",
    "PolynomialEdge", "PolynomialOpening", "PressureCompensatedValve", "ProportionalValve43",
    "PumpReliefSupply", "ServoValve", "SpoolDynamics", "TableBulkModulus", "TableOpening",
    "Valve", "orifice_flow", "signed_sqrt",
]
