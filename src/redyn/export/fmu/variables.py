"""The variables of an exported FMU: the one table that modelDescription.xml, the
generated C and the tests read.

Value references, the same in FMI 2.0 and 3.0 (m cylinders, n coordinates, n_z states):

    0                 time [s] (declared in FMI 3.0 only; independent)
    u_<cyl>           valve input voltages [V]                      input, continuous
    d_<cyl>, ddot_<cyl>, p_cap_<cyl>, p_rod_<cyl>, q_<coordinate>   output, continuous
                      (a swing drive's d, ddot: the slew angle [rad, rad/s], p_cap, p_rod
                      its motor's ports A, B; its friction parameters torques [N m])
    p_supply          the supply pressure [Pa], if it is a state    output, continuous
    <parameter>       every hydraulic parameter of the circuit, named as
                      HydraulicSystem.parameter_names ("lift.leakage")  parameter, tunable
    initial.q_<coordinate> [rad], then ("given" mode, initial.py) initial.qdot_<coordinate>
                      [rad/s] and initial.p_cap_<cyl> [Pa], then initial.p_rod_<cyl> [Pa],
                      then initial.p_supply [Pa] for a supply with a state  parameter, fixed
    rtol [-]          redyn's BDF in doStep (co-simulation only)       parameter, tunable
    z.<state>         the state of eq. 33 (HydraulicSystem.state_names) local, calculated
    der(z.<state>)    its derivative                                    local, calculated
    <drive>.brake_state  the swing brake's state 0 released, 1 engaged, 2 slipping
                      (a machine with a holding brake)                output, discrete
    <drive>.brake_indicator_<k>  k = 1..3: the brake's event indicators (FMI 3.0
                      model exchange, referred to by <EventIndicator>)  local, calculated

Every parameter's declared min and max are exactly the values the FMU accepts when it is
set (an open bound is the nearest double inside it: 5e-324 for "> 0", 1 - 2^-53 for
"< 1"); the rules between parameters (``initial.margins``) are checked when a run starts.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from redyn.errors import InputError
from redyn.export.fmu.functions import CYLINDER_OUTPUTS, SUPPLY_OUTPUT, FmuFunctions
from redyn.export.fmu.initial import initial_mode, supply_pressures
from redyn.mechanics.mechanism import (
    ANY_VALUE,
    FRACTION,
    NON_NEGATIVE,
    SIGNED_FRACTION,
    UNIT_INTERVAL,
)
from redyn.plant.compile import state_scale
from redyn.plant.initial_state import BACK_PRESSURE
from redyn.plant.simulator import MIN_RTOL
from redyn.plant.strokes import check_dead_volumes
from redyn.plant.system import UNITS as PARAMETER_UNITS

#: FMI units: name -> (SI base-unit exponents, display units {name: factor}).
UNIT_DEFINITIONS = {
    "s": ({"s": 1}, {}),
    "V": ({"kg": 1, "m": 2, "s": -3, "A": -1}, {}),
    "m": ({"m": 1}, {"mm": 1e3}),
    "m/s": ({"m": 1, "s": -1}, {"mm/s": 1e3}),
    "m/s2": ({"m": 1, "s": -2}, {}),
    "rad": ({"rad": 1}, {"deg": 180 / np.pi}),
    "rad/s": ({"rad": 1, "s": -1}, {"deg/s": 180 / np.pi}),
    "rad/s2": ({"rad": 1, "s": -2}, {}),
    "Pa": ({"kg": 1, "m": -1, "s": -2}, {"MPa": 1e-6, "bar": 1e-5}),
    "Pa/s": ({"kg": 1, "m": -1, "s": -3}, {"MPa/s": 1e-6}),
    "Hz": ({"s": -1}, {}),
    "m3/s": ({"m": 3, "s": -1}, {"l/min": 6e4}),
    "m3/(s.Pa0.5)": ({}, {}),   # no integer base-unit exponents
    "m3": ({"m": 3}, {"l": 1e3}),
    "m2": ({"m": 2}, {"mm2": 1e6}),
    "m3/(s.Pa)": ({"kg": -1, "m": 4, "s": 1}, {}),
    "N": ({"kg": 1, "m": 1, "s": -2}, {}),
    "N.s/m": ({"kg": 1, "s": -1}, {}),
    "1/V": ({"kg": -1, "m": -2, "s": 3, "A": 1}, {}),
    "kg/m3": ({"kg": 1, "m": -3}, {}),
    "kg": ({"kg": 1}, {}),
    "kg.m2": ({"kg": 1, "m": 2}, {}),
    # a swing drive's (hydraulics/swing_motor.py): torque, rotary damping, displacement
    "N.m": ({"kg": 1, "m": 2, "s": -2}, {"kN.m": 1e-3}),
    "N.m.s/rad": ({"kg": 1, "m": 2, "s": -1, "rad": -1}, {}),
    "m3/rev": ({"m": 3, "rad": -1, "factor": 1 / (2 * np.pi)}, {"cm3/rev": 1e6}),
}
#: redyn's unit strings (plant.system.UNITS) as FMI unit names; "-": dimensionless.
_FMI_UNIT = {"m^3": "m3", "m^2": "m2", "m^3/(s Pa)": "m3/(s.Pa)", "N s/m": "N.s/m",
             "kg/m^3": "kg/m3", "kg m^2": "kg.m2", "-": None, "m^3/s": "m3/s", "m^3/(s Pa^0.5)": "m3/(s.Pa0.5)",
             "m^3/rev": "m3/rev", "N m": "N.m"}
#: A swing drive's parameters whose units differ from a cylinder's (torques, not forces).
_SWING_UNIT = {"coulomb_friction": "N.m", "viscous_friction": "N.m.s/rad"}
#: The nearest doubles inside the open bounds 0 and ±1.
TINY, BELOW_ONE = 5e-324, 1.0 - 2.0 ** -53
#: Rules of the admissible values (mechanism.admissible): name -> (min, max, text), the
#: bounds inclusive (None: unbounded), as declared and as the C core checks them.
RULES = {"positive": (TINY, None, "> 0"), "non_negative": (0.0, None, ">= 0"),
         "unit_interval": (0.0, BELOW_ONE, "in [0, 1)"), "fraction": (TINY, 1.0, "in (0, 1]"),
         "signed_fraction": (-BELOW_ONE, BELOW_ONE, "in (-1, 1)"), "any": (None, None, "finite")}
RTOL_RANGE = (MIN_RTOL, BELOW_ONE)

_PARAMETER_TEXT = {
    "dead_volume_cap": "cap-side dead volume V01 (eq. 30)",
    "dead_volume_rod": "rod-side dead volume V02 (eq. 30)",
    "leakage": "internal leakage coefficient C_t (eq. 30)",
    "coulomb_friction": "Coulomb friction force F_c (eq. 31)",
    "viscous_friction": "viscous friction coefficient beta (eq. 31)",
    "gmax_cap": "largest opening area of the cap-side metering edge (eq. 28)",
    "gmax_rod": "largest opening area of the rod-side metering edge (eq. 28)",
    "valve_gain": "valve gain k_v, spool position per volt (eq. 27)",
    "deadband": "valve deadband x0, a fraction of the spool stroke (eq. 28)",
    "bulk_modulus": "effective bulk modulus beta_e of the oil (eq. 30)",
    "supply_pressure": "supply pressure P_s",
    "tank_pressure": "tank pressure P_T",
    "compensator_dp": "pressure difference Delta P held by the compensator (eq. 29)",
    "density": "oil density rho (eq. 29)",
    "setting": "counterbalance valve: cracking pressure",
    "pilot_ratio": "counterbalance valve: pilot ratio",
    "area": "counterbalance valve: largest opening area",
    "opening_band": "counterbalance valve: pressure band over which it opens",
    "static_friction": "static (breakaway) friction force F_s (Stribeck)",
    "stribeck_velocity": "Stribeck velocity",
    "discharge_coefficient": "discharge coefficient C_d of the valve's edges",
    "overlap": "overlap of the edge, a fraction of the spool stroke (< 0: underlap)",
    "flow_gain": "flow gain of the edge, C_d sqrt(2/rho) included",
    "rated_flow": "servo valve: rated flow Q_N",
    "rated_flow_b": "servo valve: rated flow of the B side",
    "rated_pressure_drop": "servo valve: rated pressure drop over the whole valve",
    "spool_bandwidth": "spool: bandwidth (natural frequency)",
    "spool_damping": "spool: damping ratio",
    "air_fraction": "fluid: entrained free-air fraction at atmospheric pressure",
    "polytropic_exponent": "fluid: polytropic exponent of the air",
    "atmospheric_pressure": "fluid: atmospheric pressure",
    "pressure": "constant supply pressure P_s",
    "pump_flow": "pump: flow Q_p",
    "relief_setting": "relief valve: cracking pressure",
    "relief_override": "relief valve: override (rise passing the whole pump flow)",
    "line_volume": "supply line volume V_s",
    "margin": "load sensing: pressure margin above the load pressure",
    "flow_limit": "load sensing: largest pump flow",
    "max_pressure": "load sensing: cut-off pressure",
    "regulator_band": "load sensing: regulator band",
    "unloading_flow": "load sensing: unloading valve flow",
    "compensator_dp_valve": "pressure difference held by the valve's compensator",
    "mass": "mass", "com": "centre of mass along the cylinder axis, from its own pin",
    "com_x": "centre of mass, x in the body's frame",
    "com_y": "centre of mass, y in the body's frame",
    "inertia": "moment of inertia about the centre of mass",
    "com_z": "centre of mass, z in the body's frame (lateral, along the plane normal)",
    "inertia_axial": "moment of inertia about the cylinder axis",
    **{f"inertia_{k}": f"inertia tensor entry {k} about the centre of mass, body frame"
       for k in ("xx", "yy", "xy", "xz", "yz")},
}
#: A swing drive's parameters (hydraulics/swing_motor.py) where they differ from a cylinder's.
_SWING_TEXT = {
    "dead_volume_cap": "volume V_A of the lines between valve and motor port A",
    "dead_volume_rod": "volume V_B of the lines between valve and motor port B",
    "leakage": "cross-port leakage coefficient C_t of the motor",
    "coulomb_friction": "Coulomb friction torque of slew ring and gear",
    "viscous_friction": "viscous friction coefficient of the slew [N m s/rad]",
    "displacement": "motor displacement D per motor revolution",
    "gear_ratio": "gear ratio i, motor revolutions per carriage revolution",
    "efficiency": "mechanical efficiency eta of motor and gear",
    "brake_torque": "holding brake: rated holding torque T_b (sliding torque when applied)",
    "brake_release": "holding brake: release threshold x_r, fraction of the spool travel",
    "brake_engage_speed": "holding brake: slew speed below which it engages (simulate)",
    "brake_locked": "holding brake state: 0 released/sliding, 1 engaged (swing locked); "
                    "switched by the FMU (read it, or brake_state); set by the master, it "
                    "stays fixed for the run",
    "relief_setting": "crossport relief valves: cracking pressure difference p_r",
}
#: A cylinder-and-rack swing drive's (kind = "rack", hydraulics/rack.py) where they differ
#: from the motor's: its chambers are the cylinder's, its reliefs discharge to the tank.
_RACK_TEXT = {
    "dead_volume_cap": "dead volume of the rack cylinder's cap chamber (and its line)",
    "dead_volume_rod": "dead volume of the rack cylinder's rod chamber (and its line)",
    "leakage": "internal leakage coefficient of the rack cylinder",
    "coulomb_friction": "Coulomb friction torque of slew ring, gear and cylinder",
    "relief_setting": "port relief valves (each chamber to tank): cracking pressure p_r "
                      "above the tank",
    "pinion_radius": "pinion radius r: the cylinder's length x = r psi + x_0",
    "rack_stroke": "stroke of the rack cylinder",
    "rack_offset": "travel x_0 of the rack cylinder's piston at psi = 0",
}
#: A two-cylinder swing drive's (kind = "cylinders", hydraulics/twin_cylinders.py): its
#: ports are the joined chambers of the cross-connected pair.
_TWIN_TEXT = {
    "dead_volume_cap": "dead volume of each cylinder's cap chamber (and its line)",
    "dead_volume_rod": "dead volume of each cylinder's rod chamber (and its line)",
    "leakage": "internal leakage coefficient of each cylinder (cap to rod)",
    "coulomb_friction": "Coulomb friction torque of slew ring and cylinders",
    "relief_setting": "port relief valves (each port to tank): cracking pressure p_r "
                      "above the tank",
}
_OUTPUT_TEXT = {"d": ("m", "length (pin to pin) of cylinder '{}'"),
                "ddot": ("m/s", "velocity of cylinder '{}', positive extending"),
                "p_cap": ("Pa", "cap-side chamber pressure of cylinder '{}'"),
                "p_rod": ("Pa", "rod-side chamber pressure of cylinder '{}'")}
#: A swing drive's: d the slew angle, its ports A (turning towards +psi) and B.
_SWING_OUTPUT_TEXT = {"d": ("rad", "slew angle of swing drive '{}'"),
                      "ddot": ("rad/s", "slew velocity of swing drive '{}'"),
                      "p_cap": ("Pa", "port A pressure of the motor of swing drive '{}' "
                                "(turning towards + slew)"),
                      "p_rod": ("Pa", "port B pressure of the motor of swing drive '{}'")}
_RACK_OUTPUT_TEXT = {"p_cap": ("Pa", "cap-chamber pressure of the rack cylinder of swing "
                                 "drive '{}' (extending: turning towards + slew)"),
                     "p_rod": ("Pa", "rod-chamber pressure of the rack cylinder of swing "
                                 "drive '{}'")}
_TWIN_OUTPUT_TEXT = {"p_cap": ("Pa", "port A pressure of swing drive '{}': cylinder 1's cap "
                                 "and cylinder 2's rod (turning towards + slew)"),
                     "p_rod": ("Pa", "port B pressure of swing drive '{}': cylinder 1's rod "
                                 "and cylinder 2's cap")}
#: The texts of a swing drive by its Hydraulics.cylinder, where they differ from the motor's.
_KIND_TEXT = {"rack": (_RACK_TEXT, _RACK_OUTPUT_TEXT), "twin": (_TWIN_TEXT, _TWIN_OUTPUT_TEXT)}
_DISPLAY = {"Pa": "MPa", "rad": "deg", "rad/s": "deg/s"}


#: The swing brake's event indicators (redyn_brake.c, rf_brake_indicators), each
#: changing sign where a condition of simulate's rule does.
EVENT_INDICATOR_TEXT = (
    "x_r - |x_v|, the spool inside the release threshold (fraction of travel)",
    "released: brake_engage_speed - |slew speed| (rad/s); engaged: T_b - |torque needed| "
    "(N m)",
    "released: 0.995 T_b - |torque needed after the lock's impulse| (N m); engaged: 1")


@dataclass(frozen=True)
class Variable:
    """One scalar FMI variable (Real / Float64). ``unit``: a key of UNIT_DEFINITIONS or
    None (dimensionless); ``derivative_of``: the vr of the state it is the derivative of."""

    name: str
    vr: int
    group: str            # time, input, output, parameter, initial, rtol, state, derivative,
    #                       brake, indicator
    causality: str
    variability: str
    initial: str | None
    unit: str | None
    description: str
    start: float | None = None
    minimum: float | None = None
    maximum: float | None = None
    nominal: float | None = None
    derivative_of: int | None = None

    @property
    def display_unit(self) -> str | None:
        return _DISPLAY.get(self.unit)


@dataclass(frozen=True)
class Interface:
    """Every variable of one FMU, in value-reference order, and the structure of its
    equations: ``dependencies`` maps an output's or a derivative's vr to the vrs of the
    states and inputs it depends on."""

    model_name: str
    description: str
    kind: str                          # "cs", "me" or "both"
    variables: tuple[Variable, ...]
    dependencies: dict[int, tuple[int, ...]]
    parameter_rules: tuple[str, ...]   # per hydraulic parameter, a member of RULES
    duration: float                    # s, the default experiment's stop time

    @property
    def co_simulation(self) -> bool:
        return self.kind in ("cs", "both")

    @property
    def model_exchange(self) -> bool:
        return self.kind in ("me", "both")

    def group(self, name: str) -> tuple[Variable, ...]:
        return tuple(v for v in self.variables if v.group == name)

    def first(self, name: str) -> int:
        """The vr of the first variable of a group (-1 if the group is empty)."""
        return next((v.vr for v in self.variables if v.group == name), -1)


def rule(name: str, model=None) -> str:
    """The admissible-value rule of a hydraulic parameter (a key of RULES, as
    mechanism.admissible); a dead volume of ``model`` is "positive" where zero would let
    its chamber empty over the working range (plant.strokes.check_dead_volumes)."""
    kind = name.rsplit(".", 1)[-1]
    if kind in ANY_VALUE:                                  # (inertial: a centre of mass)
        return "any"
    if kind == "mass" and name.startswith("links."):      # mechanism.admissible_parameter
        return "positive"
    if kind.startswith("dead_volume_") and model is not None:
        try:
            check_dead_volumes(model, {name: 0.0})
        except InputError:
            return "positive"
    return ("non_negative" if kind in NON_NEGATIVE else "unit_interval" if kind in UNIT_INTERVAL
            else "fraction" if kind in FRACTION else "signed_fraction"
            if kind in SIGNED_FRACTION else "positive")


def _unit(kind: str, swing: bool = False) -> str | None:
    """The FMI unit of a parameter of this kind (of a swing drive: torques)."""
    if swing and kind in _SWING_UNIT:
        return _SWING_UNIT[kind]
    unit = PARAMETER_UNITS.get(kind)
    unit = _FMI_UNIT.get(unit, unit)
    return unit if unit in UNIT_DEFINITIONS else None


def _parameter_text(name: str, kinds=None) -> str:
    """The description of parameter ``name``; ``kinds``: {swing drive: its
    Hydraulics.cylinder} ("motor", "rack", "twin"), the actuators that are not cylinders."""
    kinds = kinds or {}
    parts = name.split(".")
    kind = parts[-1]
    if len(parts) == 1:
        return _PARAMETER_TEXT.get(kind, kind)
    if parts[0] == "fluid" or parts[0] == "supply":
        return f"{parts[0]} section: " + _PARAMETER_TEXT.get(kind, kind)
    if parts[0] in ("links", "payload") or parts[1] in ("rod", "barrel"):   # inertial
        return f"{name.rsplit('.', 1)[0]}: " + _PARAMETER_TEXT.get(kind, kind)
    if parts[0] in kinds and len(parts) == 2:
        own = _KIND_TEXT.get(kinds[parts[0]], ({}, {}))[0]
        text = own.get(kind) or _SWING_TEXT.get(kind, _PARAMETER_TEXT.get(kind, kind))
        return f"swing drive '{parts[0]}': " + text
    where = f"{'swing drive' if parts[0] in kinds else 'cylinder'} '{parts[0]}'"
    if len(parts) >= 3 and parts[1] == "valve":
        where += " valve" + (f" edge {parts[2]}" if len(parts) == 4 else "")
        if kind == "compensator_dp":
            kind = "compensator_dp_valve"
    return f"{where}: " + _PARAMETER_TEXT.get(kind, kind)


def fmu_interface(functions: FmuFunctions, kind: str, fmi_version: int = 2) -> Interface:
    """The variables of the FMU of ``functions.system`` for ``kind`` ("cs", "me", "both")
    and FMI ``fmi_version`` (3 with model exchange and a swing brake: the three event
    indicators as variables, FMI 3.0's <EventIndicator> refers to them)."""
    system = functions.system
    model, mech = system.model, system.model.mechanism
    exp = mech.experiment
    nominal = system.parameter_vector()
    q0 = exp.initial_q if exp else mech.q_reference
    given = initial_mode(system) == "given"
    if given:
        p_cap0, p_rod0 = exp.initial_pressures
        qdot0 = np.zeros(model.n) if exp.initial_velocity is None else exp.initial_velocity
    else:
        p_rod0 = np.broadcast_to(exp.initial_rod_pressure if exp is not None and
                                 exp.initial_rod_pressure is not None else BACK_PRESSURE,
                                 (model.n_act,))
    coords = {c.name: c for c in mech.coordinates}
    swings = tuple(a for a in system.actuator_names if a not in mech.cylinders)
    kinds = {a: getattr(mech.actuators[a].hydraulics, "cylinder", None) for a in swings}
    out: list[Variable] = []

    def add(name, group, causality, variability, initial, unit, text, **kw):
        out.append(Variable(name, len(out), group, causality, variability, initial, unit,
                            text, **kw))

    add("time", "time", "independent", "continuous", None, "s", "simulation time")
    for a in system.actuator_names:
        add(f"u_{a}", "input", "input", "continuous", None, "V",
            f"valve input voltage of {'swing drive' if a in swings else 'cylinder'} '{a}' "
            "(held over a co-simulation step)", start=0.0)
    for a in system.actuator_names:
        for k in CYLINDER_OUTPUTS:
            texts = _SWING_OUTPUT_TEXT if a in swings else _OUTPUT_TEXT
            own = _KIND_TEXT.get(kinds.get(a), ({}, {}))[1]
            unit, text = own.get(k, texts[k])
            add(f"{k}_{a}", "output", "output", "continuous", "calculated", unit,
                text.format(a))
    for c in model.coordinate_names:
        add(f"q_{c}", "output", "output", "continuous", "calculated", "rad",
            f"joint coordinate {c}: {coords[c].description}")
    has_supply = SUPPLY_OUTPUT in system.state_names()
    if has_supply:
        add(SUPPLY_OUTPUT, "output", "output", "continuous", "calculated", "Pa",
            "supply pressure p_s (a state of the pump's supply line)")
    rules = []
    for name, value in zip(system.parameter_names, nominal):
        r = rule(name, model)
        rules.append(r)
        lo, hi, need = RULES[r]
        kind_, swing = name.rsplit(".", 1)[-1], name.split(".")[0] in swings
        add(name, "parameter", "parameter", "tunable", "exact", _unit(kind_, swing),
            f"{_parameter_text(name, kinds)}; must be {need}", start=float(value),
            minimum=lo, maximum=hi)
    for c, value in zip(model.coordinate_names, q0):
        add(f"initial.q_{c}", "initial", "parameter", "fixed", "exact", "rad",
            f"initial joint coordinate {c} (redyn.simulate's initial_q)", start=float(value))
    if given:
        for c, value in zip(model.coordinate_names, qdot0):
            add(f"initial.qdot_{c}", "initial", "parameter", "fixed", "exact", "rad/s",
                f"initial joint velocity of {c} (the file's initial_velocity)",
                start=float(value))
        for a, value in zip(system.actuator_names, p_cap0):
            add(f"initial.p_cap_{a}", "initial", "parameter", "fixed", "exact", "Pa",
                f"initial cap-side pressure of '{a}' (absolute, the file's initial_pressures)",
                start=float(value), minimum=TINY)
    for a, value in zip(system.actuator_names, p_rod0):
        add(f"initial.p_rod_{a}", "initial", "parameter", "fixed", "exact", "Pa",
            f"initial rod-side pressure of '{a}' (absolute)" + (
                "" if given else "; at rest the back pressure: the cap side follows from "
                "the static balance A1 P1 - A2 P2 = f, J^T f = G, or, where the cylinder "
                "pulls, the cap is at it and the rod side holds (redyn.plant.initial_state)"),
            start=float(value), minimum=TINY)
    if has_supply:
        ps0 = exp.initial_supply_pressure if exp else None
        if ps0 is None:           # the supply's pressure at rest at the nominal parameters
            ps0 = float(ca.Function("rest", [system.p], [supply_pressures(system)[1]])(nominal))
        add("initial.p_supply", "initial", "parameter", "fixed", "exact", "Pa",
            "initial supply pressure (absolute); if not set, the supply's pressure with every "
            "valve closed for the parameters of the run",
            start=float(ps0), minimum=TINY)
    if kind in ("cs", "both"):
        add("rtol", "rtol", "parameter", "tunable", "exact", None,
            "relative (= absolute) tolerance of redyn's BDF in doStep, on the state scaled "
            "to m, rad, 0.1 m/s, MPa; the importer's tolerance if not set", start=1e-6,
            minimum=RTOL_RANGE[0], maximum=RTOL_RANGE[1])
    first_state = len(out)
    names, scale = system.state_names(), state_scale(system)
    for i, name in enumerate(names):
        add(f"z.{name}", "state", "local", "continuous", "calculated",
            _state_unit(name, swings),
            f"state z[{i}] of eq. 33 ({system.coordinates} coordinates)",
            nominal=float(scale[i]))
    for i, name in enumerate(names):
        add(f"der(z.{name})", "derivative", "local", "continuous", "calculated",
            _rate_unit(_state_unit(name, swings)), f"time derivative of z[{i}] (eq. 33)",
            derivative_of=first_state + i)
    if system.brake_drive is not None:
        drive = system.actuator_names[system.brake_drive]
        add(f"{drive}.brake_state", "brake", "output", "discrete", "calculated", None,
            f"swing drive '{drive}': its holding brake's state, switched by the FMU as by "
            "redyn.simulate: 0 released, 1 engaged (the swing locked), 2 slipping (the "
            f"spool centred, the sliding torque acting); fixed where {drive}.brake_locked "
            "is set", start=None)
        if fmi_version == 3 and kind in ("me", "both"):
            for k, text in enumerate(EVENT_INDICATOR_TEXT, 1):
                add(f"{drive}.brake_indicator_{k}", "indicator", "local", "continuous",
                    "calculated", None, f"swing drive '{drive}': model exchange's event "
                    f"indicator {k} of its brake's rule: {text}")
    # The Jacobian's rows are [zdot; y], its columns [z; u].
    rows = [v.vr for v in out if v.group == "derivative"] + [v.vr for v in out
                                                              if v.group == "output"]
    cols = [v.vr for v in out if v.group == "state"] + [v.vr for v in out if v.group == "input"]
    dependencies = {rows[r]: tuple(sorted(cols[c] for c in deps))
                    for r, deps in enumerate(functions.dependencies)}
    return Interface(model.name, mech.title, kind, tuple(out), dependencies, tuple(rules),
                     float(exp.duration) if exp else 10.0)


def _state_unit(name: str, swings=()) -> str:
    """The FMI unit of a state of HydraulicSystem.state_names (a swing drive's d, ḋ: the
    slew angle in rad, rad/s)."""
    if name.startswith("d_") and name[2:] in swings:
        return "rad"
    if name.startswith("ddot_") and name[5:] in swings:
        return "rad/s"
    for start, unit in (("ddot_", "m/s"), ("d_", "m"), ("p_cap_", "Pa"), ("p_rod_", "Pa"),
                        ("x_v_", None), ("v_v_", None), ("p_supply", "Pa")):
        if name.startswith(start):
            return unit
    return "rad/s" if name.endswith("_dot") else "rad"


def _rate_unit(unit: str | None) -> str | None:
    return {"m": "m/s", "m/s": "m/s2", "Pa": "Pa/s", "rad": "rad/s", "rad/s": "rad/s2"}.get(unit)
