"""The variables of an exported FMU: the one table that modelDescription.xml, the
generated C and the tests read.

Value references, the same in FMI 2.0 and 3.0 (m cylinders, n coordinates, n_z states):

    0                 time [s] (declared in FMI 3.0 only; independent)
    u_<cyl>           valve input voltages [V]                      input, continuous
    d_<cyl>, ddot_<cyl>, p_cap_<cyl>, p_rod_<cyl>, q_<coordinate>   output, continuous
    <parameter>       hydraulic and friction parameters, named as
                      HydraulicSystem.parameter_names ("lift.leakage")  parameter, tunable
    initial.q_<coordinate> [rad], initial.p_rod_<cyl> [Pa]          parameter, fixed
    rtol [-]          redyn's BDF in doStep (co-simulation only)       parameter, tunable
    z.<state>         the state of eq. 33 (HydraulicSystem.state_names) local, calculated
    der(z.<state>)    its derivative                                    local, calculated
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from redyn.export.fmu.functions import CYLINDER_OUTPUTS, FmuFunctions
from redyn.mechanics.inertial import is_inertial
from redyn.mechanics.mechanism import ANY_VALUE, NON_NEGATIVE
from redyn.plant.compile import state_scale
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
    "m3": ({"m": 3}, {"l": 1e3}),
    "m2": ({"m": 2}, {"mm2": 1e6}),
    "m3/(s.Pa)": ({"kg": -1, "m": 4, "s": 1}, {}),
    "N": ({"kg": 1, "m": 1, "s": -2}, {}),
    "N.s/m": ({"kg": 1, "s": -1}, {}),
    "1/V": ({"kg": -1, "m": -2, "s": 3, "A": 1}, {}),
    "kg/m3": ({"kg": 1, "m": -3}, {}),
    "kg": ({"kg": 1}, {}),
    "kg.m2": ({"kg": 1, "m": 2}, {}),
}
#: redyn's unit strings (plant.system.UNITS) as FMI unit names; "-": dimensionless.
_FMI_UNIT = {"m^3": "m3", "m^2": "m2", "m^3/(s Pa)": "m3/(s.Pa)", "N s/m": "N.s/m",
             "kg/m^3": "kg/m3", "kg m^2": "kg.m2", "-": None}
#: Rules of the admissible values (mechanism.admissible), as the C core numbers them.
RULES = ("positive", "non_negative", "unit_interval", "any")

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
    "mass": "mass",
    "com": "centre of mass along the cylinder axis, from its own pin",
    "com_x": "centre of mass, x in the body's frame",
    "com_y": "centre of mass, y in the body's frame",
    "inertia": "moment of inertia about the centre of mass",
}
_RULE_TEXT = {"positive": "> 0", "non_negative": ">= 0", "unit_interval": "in [0, 1)",
              "any": "finite"}
_OUTPUT_TEXT = {"d": ("m", "length (pin to pin) of cylinder '{}'"),
                "ddot": ("m/s", "velocity of cylinder '{}', positive extending"),
                "p_cap": ("Pa", "cap-side chamber pressure of cylinder '{}'"),
                "p_rod": ("Pa", "rod-side chamber pressure of cylinder '{}'")}
_DISPLAY = {"Pa": "MPa", "rad": "deg", "rad/s": "deg/s"}


@dataclass(frozen=True)
class Variable:
    """One scalar FMI variable (Real / Float64). ``unit``: a key of UNIT_DEFINITIONS or
    None (dimensionless); ``derivative_of``: the vr of the state it is the derivative of."""

    name: str
    vr: int
    group: str            # time, input, output, parameter, initial, rtol, state, derivative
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


def rule(name: str) -> str:
    """The admissible-value rule of a hydraulic parameter (mechanism.admissible)."""
    kind = name.rsplit(".", 1)[-1]
    if kind in ANY_VALUE:
        return "any"
    return "non_negative" if kind in NON_NEGATIVE else (
        "unit_interval" if kind == "deadband" else "positive")


def fmu_interface(functions: FmuFunctions, kind: str) -> Interface:
    """The variables of the FMU of ``functions.system`` for ``kind`` ("cs", "me", "both")."""
    system = functions.system
    model, mech = system.model, system.model.mechanism
    exp = mech.experiment
    nominal = system.parameter_vector()
    q0 = exp.initial_q if exp else mech.q_reference
    p_rod0 = exp.initial_rod_pressure if exp else 0.1 * system.nominal["supply_pressure"]
    coords = {c.name: c for c in mech.coordinates}
    out: list[Variable] = []

    def add(name, group, causality, variability, initial, unit, text, **kw):
        out.append(Variable(name, len(out), group, causality, variability, initial, unit,
                            text, **kw))

    add("time", "time", "independent", "continuous", None, "s", "simulation time")
    for a in system.actuator_names:
        add(f"u_{a}", "input", "input", "continuous", None, "V",
            f"valve input voltage of cylinder '{a}' (held over a co-simulation step)",
            start=0.0)
    for a in system.actuator_names:
        for k in CYLINDER_OUTPUTS:
            unit, text = _OUTPUT_TEXT[k]
            add(f"{k}_{a}", "output", "output", "continuous", "calculated", unit,
                text.format(a))
    for c in model.coordinate_names:
        add(f"q_{c}", "output", "output", "continuous", "calculated", "rad",
            f"joint coordinate {c}: {coords[c].description}")
    rules = []
    for name, value in zip(system.parameter_names, nominal):
        r, kind_ = rule(name), name.rsplit(".", 1)[-1]
        rules.append(r)
        owner = name.split(".")[0] if "." in name else None
        if is_inertial(name):            # "links.boom.mass", "lift.rod.com", "payload.mass"
            text = f"{name.rsplit('.', 1)[0]}: {_PARAMETER_TEXT[kind_]}"
        else:
            text = (f"cylinder '{owner}': " if owner else "") + _PARAMETER_TEXT[kind_]
        add(name, "parameter", "parameter", "tunable", "exact",
            _FMI_UNIT.get(PARAMETER_UNITS[kind_], PARAMETER_UNITS[kind_]),
            f"{text}; must be {_RULE_TEXT[r]}", start=float(value),
            minimum=None if r == "any" else 0.0,
            maximum=1.0 if r == "unit_interval" else None)
    for c, value in zip(model.coordinate_names, q0):
        add(f"initial.q_{c}", "initial", "parameter", "fixed", "exact", "rad",
            f"initial joint coordinate {c}, at rest (redyn.simulate's initial_q)",
            start=float(value))
    for a in system.actuator_names:
        add(f"initial.p_rod_{a}", "initial", "parameter", "fixed", "exact", "Pa",
            f"initial rod-side pressure of '{a}' (absolute); the cap side follows from the "
            "static balance A1 P1 - A2 P2 = f, J^T f = G", start=float(p_rod0), minimum=0.0)
    if kind in ("cs", "both"):
        add("rtol", "rtol", "parameter", "tunable", "exact", None,
            "relative (= absolute) tolerance of redyn's BDF in doStep, on the state scaled "
            "to m, rad, 0.1 m/s, MPa; the importer's tolerance if not set", start=1e-6,
            minimum=0.0, maximum=1.0)
    first_state = len(out)
    names, scale = system.state_names(), state_scale(system)
    for i, name in enumerate(names):
        add(f"z.{name}", "state", "local", "continuous", "calculated", _state_unit(name),
            f"state z[{i}] of eq. 33 ({system.coordinates} coordinates)",
            nominal=float(scale[i]))
    for i, name in enumerate(names):
        add(f"der(z.{name})", "derivative", "local", "continuous", "calculated",
            _rate_unit(_state_unit(name)), f"time derivative of z[{i}] (eq. 33)",
            derivative_of=first_state + i)
    # The Jacobian's rows are [zdot; y], its columns [z; u].
    rows = [v.vr for v in out if v.group == "derivative"] + [v.vr for v in out
                                                              if v.group == "output"]
    cols = [v.vr for v in out if v.group == "state"] + [v.vr for v in out if v.group == "input"]
    dependencies = {rows[r]: tuple(sorted(cols[c] for c in deps))
                    for r, deps in enumerate(functions.dependencies)}
    return Interface(model.name, mech.title, kind, tuple(out), dependencies, tuple(rules),
                     float(exp.duration) if exp else 10.0)


def _state_unit(name: str) -> str:
    """The FMI unit of a state of HydraulicSystem.state_names."""
    for start, unit in (("ddot_", "m/s"), ("d_", "m"), ("p_cap_", "Pa"), ("p_rod_", "Pa"),
                        ("x_v_", None), ("v_v_", None), ("p_supply", "Pa")):
        if name.startswith(start):
            return unit
    return "rad/s" if name.endswith("_dot") else "rad"


def _rate_unit(unit: str | None) -> str | None:
    return {"m": "m/s", "m/s": "m/s2", "Pa": "Pa/s", "rad": "rad/s", "rad/s": "rad/s2"}.get(unit)
