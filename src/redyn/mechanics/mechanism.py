"""What a machine is: the frozen, validated description loaded from a model file.

Everything here is in SI units and radians (the file may use degrees and other units;
conversion happens once, in ``io.modelfile``). Nothing here depends on a configuration:
state lives in arrays passed to the model, results in result objects.

Planar machines live in the base plane O-YZ (Y horizontal, Z up, gravity −Z, angles
counter-clockwise from +Y). Points are 2-vectors [Y, Z]; inside the engine they are embedded
in 3-D as (0, Y, Z) with every revolute axis along +X. A slewing machine (``Slew``) carries
that plane on a carriage turning about a slew axis of a 3-D base frame (X, Y, Z up, gravity
−Z); the plane's (0, Y, Z) frame is then placed in the carriage (mechanics/plane.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np


ANGLE, LENGTH = "angle", "length"


@dataclass(frozen=True)
class Coordinate:
    """An independent generalized coordinate: a pin angle (kind "angle", rad) or a
    slider's displacement (kind "length", m); reference, lower and upper in that unit."""

    name: str
    reference: float          # rad (m), the configuration where closures are checked
    lower: float              # rad (m), lower bound of the working range
    upper: float              # rad (m)
    description: str = ""
    kind: str = ANGLE

    @property
    def unit(self) -> str:
        """The SI unit of the coordinate: "rad" or "m"."""
        return "m" if self.kind == LENGTH else "rad"

    @property
    def display_unit(self) -> str:
        """The unit it is shown in: "deg" or "m"."""
        return "m" if self.kind == LENGTH else "deg"

    def display(self, value):
        """A value (or array) in SI shown in ``display_unit``."""
        return value if self.kind == LENGTH else np.degrees(value)


def display(coordinates, q) -> np.ndarray:
    """q (n,) (or (N, n)) SI → the display units of the coordinates (deg or m)."""
    q = np.asarray(q, float)
    scale = np.array([1.0 if c.kind == LENGTH else 180.0 / np.pi for c in coordinates])
    return q * scale


def from_display(coordinates, values) -> np.ndarray:
    """Values (n,) in display units (deg for angles, m for sliders) → SI (the inverse of
    ``display``); values of another shape come back as they are, for the caller to
    report."""
    v = np.asarray(values, float)
    if v.shape != (len(coordinates),):
        return v
    return v * np.array([1.0 if c.kind == LENGTH else np.pi / 180.0 for c in coordinates])


def shown(coordinates, q, digits: int = 4) -> str:
    """q (n,) SI as text in display units, "[35. -70. 0.8] (deg, m)"."""
    return f"{np.round(display(coordinates, q), digits)} ({display_units(coordinates)})"


def display_units(coordinates) -> str:
    """"deg", "m" or "deg, m" (what ``display`` gives), for messages."""
    units = list(dict.fromkeys(c.display_unit for c in coordinates))
    return ", ".join(units) if len(units) > 1 else units[0]


@dataclass(frozen=True)
class Body:
    """Mass properties of a rigid body: mass (kg), com (2,) in its own frame (m),
    inertia about the com, about the plane normal (kg m²). Optional, for 3-D: the com's
    lateral offset along the plane normal (m) and the full tensor (3, 3) about the com in
    the body's frame (x, y in the plane, z = normal; tensor[2, 2] = inertia, kg m²)."""

    mass: float
    com: np.ndarray
    inertia: float
    lateral: float = 0.0
    tensor: np.ndarray | None = None


@dataclass(frozen=True)
class RigidBody:
    """Mass properties of a body in 3-D: mass (kg), com (3,) and inertia tensor (3, 3)
    about the com, both in the body's frame (m, kg m²)."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class Slew:
    """A slewing base: the carriage turns by the coordinate ``coordinate`` (index into q,
    rad) about the unit ``axis`` (3,) through ``point`` S (3,) of the base frame (m); its
    frame U is the base frame turned by that angle about the axis, origin S. The planar
    front lives in the plane fixed in U with origin ``origin`` (3,) and ``frame`` (3, 3),
    whose columns are the plane's normal n and its planar axes Y and Z (unit, in U;
    n = Y × Z). ``points``: the carriage's named points (3,) in U; ``drive``: the name of
    the actuator that turns it (its d is the slew angle, its force the torque about the
    axis)."""

    coordinate: int
    point: np.ndarray
    axis: np.ndarray
    carriage: str
    body: RigidBody
    points: Mapping[str, np.ndarray]
    origin: np.ndarray
    frame: np.ndarray
    drive: str


@dataclass(frozen=True)
class Slide:
    """A prismatic joint to the parent: the link's joint point sits at
    origin + axis · (coeffs · q + offset) in the parent's frame; axis (2,) unit, in the
    parent's frame (the base frame on the ground); coeffs (n,), offset m."""

    axis: np.ndarray
    coeffs: np.ndarray
    offset: float = 0.0

    def at(self, q) -> float:
        """The joint displacement (m) at q (n,)."""
        return float(self.coeffs @ np.asarray(q, float) + self.offset)


@dataclass(frozen=True)
class Link:
    """A rigid link of the explicit module, carried by a point of its parent.

    parent: the parent link's name, or None when the link turns about a fixed point.
    origin: (2,) the joint point, in the parent's frame (or the base frame for None), m.
    angle: (coefficients (n,), offset rad): the absolute angle of the link's x axis is
        coefficients · q + offset, linear in the coordinates (parallelogram links have
        constant angle and only translate).
    points: named points (2,) in the link's frame, m.
    slide: None for a revolute joint at ``origin``; a ``Slide`` when the link slides on
        its parent (a telescopic stage: its angle is then the parent's plus a constant).
    """

    name: str
    parent: str | None
    origin: np.ndarray
    angle: tuple[np.ndarray, float]
    points: Mapping[str, np.ndarray]
    body: Body
    slide: Slide | None = None


@dataclass(frozen=True)
class CylinderBody:
    """Barrel or rod of a cylinder: mass (kg), com distance (m) along the cylinder axis
    from its own pin (barrel: from the barrel pivot; rod: back from the rod eye), inertia
    about its com (kg m²)."""

    mass: float
    com: float
    inertia: float
    inertia_axial: float = 0.0    # kg m², about the cylinder axis (3-D only)


@dataclass(frozen=True)
class Payload:
    """A point mass carried rigidly by a body (a link or a dyad body): mass (kg, may be 0)
    at com (2,) m in that body's frame as the file gives it (``[payload]``: a named point
    of the body, ``point``, or ``com``); lateral: m along the front plane's normal (a
    slewing machine's ``com = [x, y, z]``, as a link's; 0 on planar machines)."""

    body: str
    mass: float
    com: np.ndarray
    point: str | None = None
    lateral: float = 0.0


@dataclass(frozen=True)
class Counterbalance:
    """A counterbalance valve in the line of one chamber (hydraulics/counterbalance.py)."""

    side: str                # "cap" or "rod": the chamber that holds the load
    setting: float           # P_set, Pa
    pilot_ratio: float       # ψ, -
    area: float              # A_max, m², C_d included
    opening_band: float      # Pa, from closed to fully open


@dataclass(frozen=True)
class Part:
    """A hydraulic part chosen by kind in the model file (a valve, the fluid, the supply;
    io/circuit.py, docs/model-format.md): ``values`` its numeric parameters by field (SI,
    named "<owner>.<field>" among the hydraulic parameters), ``data`` what is fixed
    (tables, formulas, polynomial coefficients, the spool's order)."""

    kind: str
    values: Mapping[str, float] = field(default_factory=dict)
    data: Mapping[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class Hydraulics:
    """Hydraulic parameters of one cylinder and its valve (paper eq. 27-32), SI.

    The valve fields (valve_gain ... gmax_rod) are those of the paper's valve written on
    the cylinder (the default); None when the cylinder's valve is a ``Part`` (``valve``).
    coulomb_friction is None for viscous friction; ``extra`` holds the Stribeck fields."""

    area_cap: float          # A1, m²
    area_rod: float          # A2, m²
    dead_volume_cap: float   # V01, m³ (0 allowed where the chamber never empties)
    dead_volume_rod: float   # V02 without the stroke volume, m³
    leakage: float           # C_t, m³/(s Pa)
    coulomb_friction: float | None  # F_c, N
    viscous_friction: float  # β, N s/m
    valve_gain: float | None  # k_v, 1/V
    deadband: float | None   # x0 of the flow-gain functions, -
    gmax_cap: float | None   # m², metering chamber 1
    gmax_rod: float | None   # m², metering chamber 2
    counterbalance: Counterbalance | None = None
    valve: Part | None = None                 # a valve chosen by kind, else the above
    cylinder: str = "single_rod"             # or "double_rod"
    friction: str = "coulomb_viscous"        # or "stribeck", "viscous"
    extra: Mapping[str, float] = field(default_factory=dict)   # static_friction, ...
    cranks: object = None    # a two-cylinder slew's CrankPair (mechanics/crank.py), or None

    @property
    def spool_order(self) -> int:
        """The order (0, 1, 2) of the spool dynamics the file's [valve] table gives; 0: none."""
        return int(self.valve.data.get("spool_order", 0)) if self.valve is not None else 0


# Hydraulic parameters (by the last part of their name) that may be zero; those below lie
# in [0, 1), (0, 1] and (-1, 1); all others are > 0.
NON_NEGATIVE = ("leakage", "coulomb_friction", "viscous_friction", "tank_pressure",
                "dead_volume_cap", "dead_volume_rod", "static_friction", "spool_damping",
                "mass", "inertia", "brake_torque", "inertia_xx", "inertia_yy", "inertia_axial",
                "brake_locked")
UNIT_INTERVAL = ("deadband", "air_fraction")
#: Parameters of any finite value: centres of mass and a tensor's off-diagonal entries
#: (inertial parameters, mechanics/inertial.py and inertial_spatial.py).
ANY_VALUE = ("com", "com_x", "com_y", "com_z", "inertia_xy", "inertia_xz", "inertia_yz")
FRACTION = ("discharge_coefficient", "efficiency", "brake_release")
SIGNED_FRACTION = ("overlap",)


def admissible(kind: str):
    """(test, description) of the values a hydraulic parameter of this kind may take."""
    if kind in NON_NEGATIVE:
        return (lambda v: v >= 0), "≥ 0"
    if kind in ANY_VALUE:
        return (lambda v: True), "a number"
    if kind in UNIT_INTERVAL:
        return (lambda v: 0 <= v < 1), "in [0, 1)"
    if kind in FRACTION:
        return (lambda v: 0 < v <= 1), "in (0, 1]"
    if kind in SIGNED_FRACTION:
        return (lambda v: -1 < v < 1), "in (-1, 1)"
    return (lambda v: v > 0), "> 0"


def admissible_parameter(name: str):
    """(test, description) of a run-time parameter ``name``'s values: its kind's
    (``admissible``), a link's mass > 0 as the model file requires (a cylinder part's and
    the payload's may be 0), a swing brake's state 0 or 1 (plant/brake.py)."""
    kind = name.rsplit(".", 1)[-1]
    if kind == "mass" and name.startswith("links."):
        return (lambda v: v > 0), "> 0 (a link has mass, as its model file says)"
    if kind == "brake_locked":
        return (lambda v: v in (0, 1)), "0 (released) or 1 (engaged)"
    return admissible(kind)


@dataclass(frozen=True)
class Actuator:
    """A hydraulic cylinder between its barrel pivot and a rod eye on a link.

    d (pin-to-pin length, m) runs from s_min (fully retracted) to s_min + stroke. The barrel
    pivot is fixed on the frame (barrel_link None) or a point of the link barrel_link.
    """

    name: str
    barrel_pivot: np.ndarray      # (2,) m, base frame, or barrel_link's frame
    rod_eye: tuple[str, str]      # (link name, point name)
    barrel: CylinderBody
    rod: CylinderBody
    stroke: float                 # m
    s_min: float                  # m
    hydraulics: Hydraulics | None
    barrel_link: str | None = None


@dataclass(frozen=True)
class SwingDrive:
    """The drive of a slewing base (``Slew.drive``): an actuator whose coordinate d is the
    slew angle (rad) and whose force is the torque about the slew axis (N m), + towards
    +ψ; ``hydraulics``: its motor and valve (None: a torque input)."""

    name: str
    coordinate: int
    lower: float                  # rad, the range of the slew angle
    upper: float                  # rad
    hydraulics: object | None = None
    kind: str = "swing"

    @property
    def s_min(self) -> float:
        """The lower end of d's range (rad): as a cylinder's retracted length."""
        return self.lower

    @property
    def stroke(self) -> float:
        """The width of d's range (rad): as a cylinder's stroke."""
        return self.upper - self.lower


@dataclass(frozen=True)
class DyadBody:
    """A body placed by a dyad: named points (2,) and mass properties in its own frame (m),
    and the approximate absolute angle of its x axis at the reference configuration (rad,
    None if not given) that chooses the dyad's assembly branch."""

    name: str
    points: Mapping[str, np.ndarray]
    body: Body
    reference_angle: float | None = None


@dataclass(frozen=True)
class Dyad:
    """A dyad (Assur group of class II): two bodies joined at an inner pin E, each joined
    to a body already placed (DESIGN.md 3b).

    RRR: bodies (first, second); outer: ((host of the first, its point, the first's
    point), (host of the second, its point, the second's point)), host "ground" for the
    frame (its point is then a fixed point); inner: (point of the first, point of the
    second). RRP: the first body is the rod, the second the slider; outer[1] is (guide
    body, first guide point, the slider's point on the line) and ``guide`` the two guide
    points (first, second) whose line the slider's point runs on, its x axis along it.
    """

    name: str
    bodies: tuple[DyadBody, DyadBody]
    outer: tuple[tuple[str, str, str], tuple[str, str, str]]
    inner: tuple[str, str]
    field: str = "topology"           # where the file describes it, for error messages
    guide: tuple[str, str] | None = None

    @property
    def kind(self) -> str:
        return "RRR" if self.guide is None else "RRP"


@dataclass(frozen=True)
class Module:
    """A module of the reduced system: "links" (explicit in q, J_i = I, H_i = 0),
    "cylinder" (an R-P chain closed on the links at the rod eye, q_i = [θ, d]), "dyad"
    (the two bodies of an RRR or RRP dyad, q_i = [prefix, own joints], closed at its far
    pin) or "stage" (mechanics/stage.py: q_i = [its host's q_k, its coordinate])."""

    name: str
    kind: str
    links: tuple[str, ...] = ()
    actuator: str | None = None


@dataclass(frozen=True)
class SupplyParameters:
    """Circuit-wide hydraulic parameters (SI). supply_pressure is None when ``source``
    (a supply chosen by kind) replaces the constant supply; density and bulk_modulus are
    None when ``fluid`` is given; compensator_dp is None when no cylinder has the paper's
    valve written on the cylinder."""

    supply_pressure: float | None   # P_s, Pa
    tank_pressure: float     # P_T, Pa
    compensator_dp: float | None    # ΔP, Pa
    density: float | None    # ρ, kg/m³
    bulk_modulus: float | None      # β_e, Pa
    flow_gain_polynomial: tuple[float, ...] = (0.3, 0.5, 0.2)
    fluid: Part | None = None       # [hydraulics.fluid]
    source: Part | None = None      # [hydraulics.supply]


@dataclass(frozen=True)
class Experiment:
    """A default experiment: valve inputs as expressions of t, duration, initial state.

    The initial state is rest at initial_q with initial_rod_pressure and cap pressures
    from the static balance; or, with initial_pressures (p_cap (m,), p_rod (m,) Pa), both
    chamber pressures given, at rest or, with initial_velocity (n,) rad/s, moving.
    initial_supply_pressure (Pa) starts a supply whose pressure is a state."""

    inputs: Mapping[str, str]        # actuator name -> expression of t (V)
    duration: float                  # s
    sample_period: float             # s, position sensor sampling
    initial_q: np.ndarray            # (n,) rad
    initial_rod_pressure: float | None   # Pa, None with initial_pressures
    initial_pressures: tuple[np.ndarray, np.ndarray] | None = None
    initial_velocity: np.ndarray | None = None
    initial_supply_pressure: float | None = None


@dataclass(frozen=True)
class Mechanism:
    """A whole machine: coordinates, fixed points, links, actuators, modules, loops.

    ``links`` are the bodies explicit in q (angles linear in q: driving, welded and
    parallelogram links), ``dyads`` the RRR and RRP dyads placed on them in closing order,
    with the stages (``stage.Stage``: a body driven by a coordinate on a dyad body) among
    them;
    a cylinder's rod eye or barrel may be on either. ``loops``: the points that coincide
    where a parallelogram or a redundant link closes (checked across the working range).
    """

    name: str
    title: str
    source: str                                # the model file it came from
    gravity: float                             # m/s², along −Z
    coordinates: tuple[Coordinate, ...]
    points: Mapping[str, np.ndarray]           # fixed points (2,), m
    links: Mapping[str, Link]
    actuators: Mapping[str, Actuator]
    modules: tuple[Module, ...]
    # (loop name, "link.point", "link.point"): two points that must coincide
    loops: tuple[tuple[str, str, str], ...] = ()
    supply: SupplyParameters | None = None
    experiment: Experiment | None = None
    parameters: Mapping[str, float] = field(default_factory=dict)
    # dyads in closing order (mechanics/decompose.py), and the joint graph of the file
    # (mechanics/graph.py)
    dyads: tuple[Dyad, ...] = ()
    graph: object | None = None
    # {loop name: the field of the file that closes it} (a pin of [topology])
    loop_fields: Mapping[str, str] = field(default_factory=dict)
    payload: Payload | None = None            # [payload], mechanics/inertial.py
    # a slewing base carrying the plane (None: a planar machine); ``actuators`` then holds
    # its SwingDrive among the cylinders, in file order
    slew: Slew | None = None

    @property
    def cylinders(self) -> dict:
        """The actuators that are cylinders, {name: Actuator}, in order."""
        return {k: a for k, a in self.actuators.items() if isinstance(a, Actuator)}

    @property
    def n(self) -> int:
        return len(self.coordinates)

    @property
    def n_act(self) -> int:
        return len(self.actuators)

    @property
    def q_reference(self) -> np.ndarray:
        return np.array([c.reference for c in self.coordinates])
