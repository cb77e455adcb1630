"""The hydraulic parts of a machine as its model file chose them (``Mechanism``), built on
the parameter symbols of ``HydraulicSystem`` (any mapping name -> symbol or number, named
as ``names.hydraulic_parameters``): the oil, the supply and each cylinder's drive."""

from __future__ import annotations

import math
from dataclasses import dataclass

from redyn.expr import parse
from redyn.hydraulics.bulk_modulus import ConstantBulkModulus, EntrainedAirBulkModulus
from redyn.hydraulics.bulk_modulus_law import FormulaBulkModulus, TableBulkModulus
from redyn.hydraulics.chamber import Cylinder
from redyn.hydraulics.counterbalance import CounterbalancedValve, CounterbalanceValve
from redyn.hydraulics.flow_gain import FlowGain
from redyn.hydraulics.fluid import Fluid
from redyn.hydraulics.friction import Friction
from redyn.hydraulics.load_sensing import LoadSensingSupply
from redyn.hydraulics.names import COUNTERBALANCE_PARAMETERS
from redyn.hydraulics.opening import LinearOpening, PolynomialEdge, ScaledOpening
from redyn.hydraulics.opening_table import TableOpening
from redyn.hydraulics.pump_relief import PumpReliefSupply
from redyn.hydraulics.rack import RackDrive
from redyn.hydraulics.servo_valve import ServoValve
from redyn.hydraulics.spool import FirstOrderSpool, SpoolDynamics
from redyn.hydraulics.supply import ConstantPressureSupply
from redyn.hydraulics.swing_motor import SwingBrake, SwingMotor
from redyn.hydraulics.twin_cylinders import TwinCylinderDrive
from redyn.hydraulics.valve import PressureCompensatedValve
from redyn.hydraulics.valve_4_3 import ProportionalValve43

EDGE_DIRECTIONS = {"PA": 1, "AT": -1, "PB": -1, "BT": 1}
#: The guard volume of a zero dead volume, per m^2 of piston area [m^3/m^2]: 0.1 mm.
ZERO_DEAD_VOLUME_GUARD = 1.0e-4


def fluid(sup, par) -> Fluid:
    """The oil of [hydraulics] (density, bulk_modulus) or of [hydraulics.fluid]."""
    part = sup.fluid
    if part is None:
        return Fluid(par["density"], par["bulk_modulus"])
    f, d = (lambda k: par[f"fluid.{k}"]), part.data
    if part.kind == "constant":
        beta = ConstantBulkModulus(f("bulk_modulus"))
    elif part.kind == "entrained_air":
        beta = EntrainedAirBulkModulus(f("bulk_modulus"), f("air_fraction"),
                                       d["atmospheric_pressure"], f("polytropic_exponent"))
    elif part.kind == "formula":
        constants = dict(d["constants"])
        law = parse(d["law"], names=("p",) + tuple(constants))
        beta = FormulaBulkModulus(law, d["p_min"], d["p_max"], constants)
    else:
        beta = TableBulkModulus(d["pressures"], d["values"])
    return Fluid(f("density"), beta)


def supply(sup, par, options):
    """ConstantPressureSupply, PumpReliefSupply or LoadSensingSupply of the file."""
    part, pt = sup.source, par["tank_pressure"]
    if part is None:
        return ConstantPressureSupply(par["supply_pressure"], pt)
    s = lambda k: par[f"supply.{k}"]
    if part.kind == "constant":
        return ConstantPressureSupply(s("pressure"), pt)
    floor = {"cavitation_pressure": options.cavitation_pressure}
    if part.kind == "pump_relief":
        return PumpReliefSupply(s("pump_flow"), s("relief_setting"), s("relief_override"),
                                s("line_volume"), pt, **floor)
    return LoadSensingSupply(s("margin"), s("flow_limit"), s("max_pressure"),
                             s("line_volume"), pt, s("regulator_band"), **floor,
                             unloading_flow=s("unloading_flow"))


@dataclass(frozen=True)
class Drive:
    """One cylinder's parts: chamber, valve (base.Valve), friction and spool (or None)."""

    cylinder: Cylinder
    valve: object
    friction: Friction
    spool: object
    brake: object = None      # a swing drive's SwingBrake (swing_motor.py), or None


def drive(name: str, act, sup, par, oil: Fluid, options) -> Drive:
    """The parts of cylinder ``name`` (an Actuator), with SystemOptions ``options``."""
    h = act.hydraulics
    if h.cylinder in ("motor", "rack", "twin"):
        return _swing(name, h, sup, par, oil, options)
    cyl = _cylinder(name, h, act.stroke, act.s_min, par, oil, options)
    valve = options.valve_override(name) or _valve(name, h, sup, par, oil, options)
    cb = h.counterbalance
    if cb is not None:      # in the circuit of the file, whichever valve drives it
        valve = CounterbalancedValve(valve, CounterbalanceValve(
            cb.side, density=oil.density, dp_laminar=options.dp_laminar,
            **{k: par[f"{name}.counterbalance.{k}"] for k in COUNTERBALANCE_PARAMETERS}))
    a = lambda k: par[f"{name}.{k}"]
    smoothing = {"smoothing_velocity": options.coulomb_smoothing}
    if h.friction == "viscous":
        friction = Friction(0.0, a("viscous_friction"), **smoothing)
    elif h.friction == "stribeck":
        friction = Friction(a("coulomb_friction"), a("viscous_friction"), **smoothing,
                            stribeck=(a("static_friction"), a("stribeck_velocity")))
    else:
        friction = Friction(a("coulomb_friction"), a("viscous_friction"), **smoothing)
    return Drive(cyl, valve, friction, options.spool or _spool(name, h, par))


def _cylinder(name, h, stroke, s_min, par, oil: Fluid, options) -> Cylinder:
    """The chambers of cylinder ``name`` (Hydraulics h) over ``stroke`` from ``s_min`` [m],
    with the zero-dead-volume guard: a cylinder's, and a rack drive's."""
    guard = ZERO_DEAD_VOLUME_GUARD * min(h.area_cap, h.area_rod)
    return Cylinder(h.area_cap, h.area_rod, stroke, s_min, par[f"{name}.dead_volume_cap"],
                    par[f"{name}.dead_volume_rod"], par[f"{name}.leakage"], oil.bulk_modulus,
                    cavitation_pressure=options.cavitation_pressure, volume_floor=guard,
                    double_rod=h.cylinder == "double_rod")


def _swing(name, h, sup, par, oil, options) -> Drive:
    """The parts of a swing drive: motor and gear, its valve, friction and brake."""
    a = lambda k: par[f"{name}.{k}"]
    relief = a("relief_setting") if "relief_setting" in h.extra else None
    if h.cylinder == "rack":                 # a cylinder through rack and pinion
        motor = RackDrive(_cylinder(name, h, a("rack_stroke"), 0.0, par, oil, options),
                          a("pinion_radius"), a("rack_offset"), relief, par["tank_pressure"])
    elif h.cylinder == "twin":               # two cylinders on a crank, cross-connected
        pair = h.cranks
        motor = TwinCylinderDrive(_cylinder(name, h, pair.stroke, pair.s_min, par, oil,
                                            options), pair.cranks, relief, par["tank_pressure"])
    else:
        motor = SwingMotor(a("displacement"), a("gear_ratio"), a("efficiency"),
                           a("dead_volume_cap"), a("dead_volume_rod"), a("leakage"),
                           oil.bulk_modulus, relief, options.cavitation_pressure)
    valve = options.valve_override(name) or _valve(name, h, sup, par, oil, options)
    friction = Friction(a("coulomb_friction"), a("viscous_friction"),
                        smoothing_velocity=options.coulomb_smoothing)
    brake = SwingBrake(a("brake_torque"), a("brake_release"),
                       engage_speed=a("brake_engage_speed")) if "brake_torque" in h.extra else None
    return Drive(motor, valve, friction, options.spool or _spool(name, h, par), brake)


def _valve(name, h, sup, par, oil, options):
    lam = {"dp_laminar": options.dp_laminar}
    margin = par.get("supply.margin")        # a load-sensing supply's (LUDV: dp unused)
    if h.valve is None:                      # the paper's valve, written on the cylinder
        a = lambda k: par[f"{name}.{k}"]
        poly = sup.flow_gain_polynomial
        dp = par.get("compensator_dp", margin)
        return PressureCompensatedValve(
            FlowGain(a("gmax_cap"), a("deadband"), poly),
            FlowGain(a("gmax_rod"), a("deadband"), poly), a("valve_gain"), dp, oil.density,
            **lam)
    v, part = (lambda k: par[f"{name}.valve.{k}"]), h.valve
    if part.kind == "pressure_compensated":
        poly = part.data["flow_gain_polynomial"]
        dp = v("compensator_dp") if "compensator_dp" in part.values else margin
        return PressureCompensatedValve(
            FlowGain(v("gmax_cap"), v("deadband"), poly),
            FlowGain(v("gmax_rod"), v("deadband"), poly), v("valve_gain"), dp, oil.density,
            **lam)
    if part.kind == "servo":
        qb = v("rated_flow_b") if "rated_flow_b" in part.values else None
        return ServoValve(v("valve_gain"), v("rated_flow"), v("rated_pressure_drop"), qb, **lam)
    cd = v("discharge_coefficient") if "discharge_coefficient" in part.values else 1.0
    edges = {e: _opening(e, data, v, cd, oil.density)
             for e, data in part.data["edges"].items()}
    return ProportionalValve43(v("valve_gain"), cd, oil.density, edges["PA"], edges["AT"],
                               edges["PB"], edges["BT"], **lam)


def _opening(edge: str, data, v, cd, rho):
    """The opening-area function of one 4/3 edge; a flow-gain edge as an equivalent area."""
    direction, form = EDGE_DIRECTIONS[edge], data["form"]
    if data["shape"] == "table":
        opening = TableOpening(data["x"], data["y"], direction)
    else:
        size, overlap = v(f"{edge}.{form}"), v(f"{edge}.overlap")
        if data["shape"] == "linear":
            opening = LinearOpening(size, overlap, direction)
        else:
            opening = PolynomialEdge(size, data["coefficients"], overlap, direction)
    if form == "flow_gain":
        return ScaledOpening(opening, 1 / (cd * (2 / rho) ** 0.5))
    return opening


def _spool(name, h, par):
    """The spool dynamics of the cylinder's [valve] table, or None."""
    order = h.spool_order
    if not order:
        return None
    omega = 2 * math.pi * par[f"{name}.valve.spool_bandwidth"]
    if order == 1:
        return FirstOrderSpool(omega)
    return SpoolDynamics(omega, par[f"{name}.valve.spool_damping"])
