"""What a machine is: the frozen, validated description loaded from a model file.

Everything here is in SI units and radians (the file may use degrees and other units;
conversion happens once, in ``io.modelfile``). Nothing here depends on a configuration:
state lives in arrays passed to the model, results in result objects.

Planar machines live in the base plane O-YZ (Y horizontal, Z up, gravity −Z, angles
counter-clockwise from +Y). Points are 2-vectors [Y, Z]; inside the engine they are embedded
in 3-D as (0, Y, Z) with every revolute axis along +X.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np


@dataclass(frozen=True)
class Coordinate:
    """An independent generalized coordinate (an angle, rad)."""

    name: str
    reference: float          # rad, the configuration where closures are checked
    lower: float              # rad, lower bound of the working range
    upper: float              # rad
    description: str = ""


@dataclass(frozen=True)
class Body:
    """Mass properties of a rigid body: mass (kg), com (2,) in its own frame (m),
    inertia about the com, about the plane normal (kg m²)."""

    mass: float
    com: np.ndarray
    inertia: float


@dataclass(frozen=True)
class Link:
    """A rigid link of the explicit module, carried by a point of its parent.

    parent: the parent link's name, or None when the link turns about a fixed point.
    origin: (2,) the joint point, in the parent's frame (or the base frame for None), m.
    angle: (coefficients (n,), offset rad): the absolute angle of the link's x axis is
        coefficients · q + offset, linear in the coordinates (parallelogram links have
        constant angle and only translate).
    points: named points (2,) in the link's frame, m.
    """

    name: str
    parent: str | None
    origin: np.ndarray
    angle: tuple[np.ndarray, float]
    points: Mapping[str, np.ndarray]
    body: Body


@dataclass(frozen=True)
class CylinderBody:
    """Barrel or rod of a cylinder: mass (kg), com distance (m) along the cylinder axis
    from its own pin (barrel: from the barrel pivot; rod: back from the rod eye), inertia
    about its com (kg m²)."""

    mass: float
    com: float
    inertia: float


@dataclass(frozen=True)
class Counterbalance:
    """A counterbalance valve in the line of one chamber (hydraulics/counterbalance.py)."""

    side: str                # "cap" or "rod": the chamber that holds the load
    setting: float           # P_set, Pa
    pilot_ratio: float       # ψ, -
    area: float              # A_max, m², C_d included
    opening_band: float      # Pa, from closed to fully open


@dataclass(frozen=True)
class Hydraulics:
    """Hydraulic parameters of one cylinder and its valve (paper eq. 27-32), SI."""

    area_cap: float          # A1, m²
    area_rod: float          # A2, m²
    dead_volume_cap: float   # V01, m³
    dead_volume_rod: float   # V02 without the stroke volume, m³
    leakage: float           # C_t, m³/(s Pa)
    coulomb_friction: float  # F_c, N
    viscous_friction: float  # β, N s/m
    valve_gain: float        # k_v, 1/V
    deadband: float          # x0 of the flow-gain functions, -
    gmax_cap: float          # m², metering chamber 1
    gmax_rod: float          # m², metering chamber 2
    counterbalance: Counterbalance | None = None


# Hydraulic parameters that may be zero; the deadband lies in [0, 1); all others are > 0.
NON_NEGATIVE = ("leakage", "coulomb_friction", "viscous_friction", "tank_pressure")


def admissible(kind: str):
    """(test, description) of the values a hydraulic parameter of this kind may take."""
    if kind in NON_NEGATIVE:
        return (lambda v: v >= 0), "≥ 0"
    if kind == "deadband":
        return (lambda v: 0 <= v < 1), "in [0, 1)"
    return (lambda v: v > 0), "> 0"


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
    """An RRR dyad (Assur group of class II): two bodies joined at an inner pin E, each
    pinned to a body already placed (DESIGN.md 3b).

    bodies: (first, second); outer: ((host of the first, its point, the first's point),
    (host of the second, its point, the second's point)), host "ground" for the frame
    (its point is then a fixed point); inner: (point of the first, point of the second).
    """

    name: str
    bodies: tuple[DyadBody, DyadBody]
    outer: tuple[tuple[str, str, str], tuple[str, str, str]]
    inner: tuple[str, str]
    field: str = "topology"           # where the file describes it, for error messages


@dataclass(frozen=True)
class Module:
    """A module of the reduced system: "links" (explicit in q, J_i = I, H_i = 0),
    "cylinder" (an R-P chain closed on the links at the rod eye, q_i = [θ, d]) or "dyad"
    (the two bodies of an RRR dyad, q_i = [prefix, φ_1, φ_2], closed at its far pin)."""

    name: str
    kind: str
    links: tuple[str, ...] = ()
    actuator: str | None = None


@dataclass(frozen=True)
class SupplyParameters:
    """Circuit-wide hydraulic parameters (SI)."""

    supply_pressure: float   # P_s, Pa
    tank_pressure: float     # P_T, Pa
    compensator_dp: float    # ΔP, Pa
    density: float           # ρ, kg/m³
    bulk_modulus: float      # β_e, Pa
    flow_gain_polynomial: tuple[float, ...] = (0.3, 0.5, 0.2)


@dataclass(frozen=True)
class Experiment:
    """A default experiment: valve inputs as expressions of t, duration, initial state."""

    inputs: Mapping[str, str]        # actuator name -> expression of t (V)
    duration: float                  # s
    sample_period: float             # s, position sensor sampling
    initial_q: np.ndarray            # (n,) rad, at rest
    initial_rod_pressure: float      # Pa


@dataclass(frozen=True)
class Mechanism:
    """A whole machine: coordinates, fixed points, links, actuators, modules, loops.

    ``links`` are the bodies explicit in q (angles linear in q), ``dyads`` the RRR dyads
    placed on them in closing order; a cylinder's rod eye or barrel may be on either.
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
    # RRR dyads in closing order (mechanics/decompose.py), and the joint graph of a file in
    # the joint-graph form (mechanics/graph.py; None for the legacy form)
    dyads: tuple[Dyad, ...] = ()
    graph: object | None = None

    @property
    def n(self) -> int:
        return len(self.coordinates)

    @property
    def n_act(self) -> int:
        return len(self.actuators)

    @property
    def q_reference(self) -> np.ndarray:
        return np.array([c.reference for c in self.coordinates])
