"""A planar mechanism as a joint graph: links, the pins that join them, the cylinders and
the joint angles chosen as coordinates.

Every pin is a revolute joint between a point of one body and a point of another (the
frame is the body ``"ground"``, whose points are the fixed points). A cylinder is a
barrel pinned at its base and a rod pinned at its eye, sliding in each other: two bodies,
two pins and a prismatic joint, 6 constraints for 6 freedoms, so it adds nothing to the
mobility (Grübler–Kutzbach, planar):

    F = 3 · (number of links) − 2 · (number of pins)

A coordinate is the angle of one pin: ``"absolute"`` (the angle of the second body's x
axis from +Y) or ``"relative"`` (that angle minus the first body's). ``check()`` rejects
a malformed graph with a ``ModelFileError`` naming the file and the field.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from redyn.errors import ModelFileError
from redyn.mechanics.mechanism import Body

GROUND = "ground"
ABSOLUTE, RELATIVE = "absolute", "relative"


@dataclass(frozen=True)
class GraphLink:
    """A rigid link: named points (2,) and mass properties in its own frame (m, kg, kg m²);
    reference_angle: approximate absolute angle (rad) of its x axis at the reference
    configuration, or None (needed only by links that a dyad places)."""

    name: str
    points: Mapping[str, np.ndarray]
    body: Body
    reference_angle: float | None = None


@dataclass(frozen=True)
class Pin:
    """A revolute pin joining ``a_point`` of body ``a`` and ``b_point`` of body ``b``."""

    a: str
    a_point: str
    b: str
    b_point: str
    field: str                # "topology.revolute[2]"

    def other(self, body: str) -> tuple[str, str, str]:
        """(this body's point, the other body, its point) seen from ``body``."""
        return (self.a_point, self.b, self.b_point) if body == self.a else \
            (self.b_point, self.a, self.a_point)

    def joins(self, body: str) -> bool:
        return body in (self.a, self.b)


@dataclass(frozen=True)
class GraphCylinder:
    """A cylinder: base (barrel pivot) and eye (rod eye), each (body, point)."""

    name: str
    base: tuple[str, str]
    eye: tuple[str, str]
    field: str                # "actuators.bucket"


@dataclass(frozen=True)
class Driver:
    """Coordinate ``coordinate`` (index into q) is the angle of pin ``pin`` (index)
    between ``bodies`` (first, second): the second's absolute angle, or that minus the
    first's."""

    coordinate: int
    pin: int
    kind: str                 # ABSOLUTE or RELATIVE
    bodies: tuple[str, str]
    field: str                # "coordinates.theta2.pin"


@dataclass(frozen=True)
class JointGraph:
    """The joint graph of a machine (SI units, radians)."""

    source: str
    ground: Mapping[str, np.ndarray]
    links: Mapping[str, GraphLink]
    pins: tuple[Pin, ...]
    cylinders: tuple[GraphCylinder, ...]
    drivers: tuple[Driver, ...]

    @property
    def mobility(self) -> int:
        """Grübler–Kutzbach mobility F = 3 L − 2 P (cylinders add nothing)."""
        return 3 * len(self.links) - 2 * len(self.pins)

    def local(self, body: str, point: str) -> np.ndarray:
        """A point in its body's frame (the base frame for the ground), m."""
        return self.ground[point] if body == GROUND else self.links[body].points[point]

    def pins_of(self, body: str) -> list[int]:
        return [k for k, p in enumerate(self.pins) if p.joins(body)]

    def error(self, message: str, field: str) -> ModelFileError:
        return ModelFileError(message, self.source, field)

    def check(self) -> None:
        """Reject dangling pins, unknown bodies or points, links joined to nothing, pins
        listed twice and a mobility that differs from the number of coordinates."""
        seen = {}
        for pin in self.pins:
            for body, point in ((pin.a, pin.a_point), (pin.b, pin.b_point)):
                self._check_point(body, point, pin.field, "pin")
            if pin.a == pin.b:
                raise self.error(f"the pin joins '{pin.a}' to itself", pin.field)
            pair = frozenset((pin.a, pin.b))
            if pair in seen:
                raise self.error(f"'{pin.a}' and '{pin.b}' are already pinned together "
                                 f"({seen[pair]}): two pins would weld them", pin.field)
            seen[pair] = pin.field
        for name in self.links:
            if not self.pins_of(name):
                raise self.error("dangling link: no pin joins it to the frame or another "
                                 "link", f"links.{name}")
        for cyl in self.cylinders:
            for end, (body, point) in (("base", cyl.base), ("eye", cyl.eye)):
                self._check_point(body, point, f"{cyl.field}.{end}", "cylinder pin")
            if cyl.base[0] == cyl.eye[0]:
                raise self.error(f"base and eye are both on '{cyl.base[0]}': the cylinder "
                                 "could never move", f"{cyl.field}.eye")
        F, n = self.mobility, len(self.drivers)
        if F != n:
            raise self.error(f"the joint graph has mobility {F} (3 x {len(self.links)} links "
                             f"- 2 x {len(self.pins)} pins; cylinders add none) but {n} "
                             f"coordinate(s) are given: the mobility and the number of "
                             "coordinates must be equal", "coordinates")

    def _check_point(self, body: str, point: str, field: str, what: str) -> None:
        if body != GROUND and body not in self.links:
            raise self.error(f"dangling {what}: '{body}' is neither 'ground' nor a link "
                             f"(links: {', '.join(self.links)})", field)
        known = self.ground if body == GROUND else self.links[body].points
        if point not in known:
            owner = "the ground (a fixed point)" if body == GROUND else f"link '{body}'"
            raise self.error(f"dangling {what}: {owner} has no point '{point}' (it has "
                             f"{', '.join(known) or 'none'})", field)
