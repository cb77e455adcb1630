"""A planar mechanism as a joint graph: links, the joints that join them, the cylinders and
the joint angles chosen as coordinates.

Every pin is a revolute joint between a point of one body and a point of another (the
frame is the body ``"ground"``, whose points are the fixed points). A slider is a
prismatic joint: a point of the slider body runs on the line through two points of its
guide body, the slider's x axis along that line. A weld joins two bodies rigidly at a
point, their frames parallel. A redundant link duplicates a side of a parallelogram (the
forging manipulator's link_HI): its two pins add one constraint that the others already
impose. A cylinder is a barrel pinned at its base and a rod pinned at its eye, sliding in
each other: two bodies, two pins and a prismatic joint, 6 constraints for 6 freedoms, so
it adds nothing to the mobility (Grübler–Kutzbach, planar):

    F = 3 · links − 2 · (pins + sliders) − 3 · welds + redundant links

A coordinate is the angle of one pin: ``"absolute"`` (the angle of the second body's x
axis from +Y) or ``"relative"`` (that angle minus the first body's); or the displacement
of one slider (``"slide"``: the signed distance from the guide's second point to the
slider's point, along first → second; a telescopic stage). ``check()`` rejects a
malformed graph with a ``ModelFileError`` naming the file and the field.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from redyn.errors import ModelFileError
from redyn.mechanics.mechanism import Body

GROUND = "ground"
ABSOLUTE, RELATIVE, SLIDE = "absolute", "relative", "slide"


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
class Slider:
    """A prismatic joint: point ``point`` of body ``body`` runs on the line through the
    points ``line`` (first, second) of body ``guide``; the slider's x axis points along
    that line, first to second. length: the stage's length behind its point along the
    line (m), or None; a slider coordinate checks that it stays in its guide."""

    guide: str
    line: tuple[str, str]
    body: str
    point: str
    field: str                # "topology.prismatic[0]"
    length: float | None = None

    def joins(self, body: str) -> bool:
        return body in (self.guide, self.body)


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
    first's; for kind SLIDE, the displacement of slider ``pin`` (an index into the
    sliders) with bodies (guide, slider)."""

    coordinate: int
    pin: int
    kind: str                 # ABSOLUTE, RELATIVE or SLIDE
    bodies: tuple[str, str]
    field: str                # "coordinates.theta2.pin"

    @property
    def slides(self) -> bool:
        return self.kind == SLIDE


@dataclass(frozen=True)
class JointGraph:
    """The joint graph of a machine (SI units, radians)."""

    source: str
    ground: Mapping[str, np.ndarray]
    links: Mapping[str, GraphLink]
    pins: tuple[Pin, ...]
    cylinders: tuple[GraphCylinder, ...]
    drivers: tuple[Driver, ...]
    welds: tuple[Pin, ...] = ()
    sliders: tuple[Slider, ...] = ()
    redundant: tuple[tuple[str, str], ...] = ()     # (link, field)

    @property
    def mobility(self) -> int:
        """Grübler–Kutzbach mobility F = 3 L − 2 (P + S) − 3 W + R (cylinders add nothing)."""
        return (3 * len(self.links) - 2 * (len(self.pins) + len(self.sliders))
                - 3 * len(self.welds) + len(self.redundant))

    def count(self) -> str:
        """The terms of ``mobility``, in words."""
        terms = [f"3 x {len(self.links)} links", f"- 2 x {len(self.pins)} pins"]
        if self.sliders:
            terms.append(f"- 2 x {len(self.sliders)} sliders")
        if self.welds:
            terms.append(f"- 3 x {len(self.welds)} welds")
        if self.redundant:
            terms.append(f"+ {len(self.redundant)} redundant link(s)")
        return " ".join(terms)

    def local(self, body: str, point: str) -> np.ndarray:
        """A point in its body's frame (the base frame for the ground), m."""
        return self.ground[point] if body == GROUND else self.links[body].points[point]

    def pins_of(self, body: str) -> list[int]:
        return [k for k, p in enumerate(self.pins) if p.joins(body)]

    def joined(self, body: str) -> bool:
        """Whether any pin, weld or slider joins ``body``."""
        return any(j.joins(body) for j in (*self.pins, *self.welds, *self.sliders))

    def error(self, message: str, field: str) -> ModelFileError:
        return ModelFileError(message, self.source, field)

    def check(self) -> None:
        """Reject dangling joints, unknown bodies or points, links joined to nothing, joints
        listed twice, redundant links that are not binary and a mobility that differs from
        the number of coordinates."""
        seen = {}
        for what, joints in (("pin", self.pins), ("weld", self.welds)):
            for pin in joints:
                for body, point in ((pin.a, pin.a_point), (pin.b, pin.b_point)):
                    self._check_point(body, point, pin.field, what)
                if pin.a == pin.b:
                    raise self.error(f"the {what} joins '{pin.a}' to itself", pin.field)
                self._once(seen, pin.a, pin.b, pin.field)
        for sl in self.sliders:
            for point in sl.line:
                self._check_point(sl.guide, point, f"{sl.field}.guide", "slider")
            self._check_point(sl.body, sl.point, f"{sl.field}.slider", "slider")
            if sl.body == sl.guide:
                raise self.error(f"the slider joins '{sl.body}' to itself", sl.field)
            a, b = (self.local(sl.guide, p) for p in sl.line)
            if not float(np.linalg.norm(b - a)) > 1e-9:
                raise self.error(f"the guide's points {sl.line[0]} and {sl.line[1]} coincide: "
                                 "they give no direction", f"{sl.field}.guide")
            self._once(seen, sl.guide, sl.body, sl.field)
        for name in self.links:
            if not self.joined(name):
                raise self.error("dangling link: no pin joins it to the frame or another "
                                 "link", f"links.{name}")
        for name, field in self.redundant:
            if name not in self.links:
                raise self.error(f"unknown link '{name}' (links: {', '.join(self.links)})", field)
            if len(self.pins_of(name)) != 2 or any(j.joins(name) for j in
                                                   (*self.welds, *self.sliders)):
                raise self.error(f"a redundant link duplicates a side of a parallelogram: "
                                 f"'{name}' must be joined by exactly two pins", field)
        for cyl in self.cylinders:
            for end, (body, point) in (("base", cyl.base), ("eye", cyl.eye)):
                self._check_point(body, point, f"{cyl.field}.{end}", "cylinder pin")
            if cyl.base[0] == cyl.eye[0]:
                raise self.error(f"base and eye are both on '{cyl.base[0]}': the cylinder "
                                 "could never move", f"{cyl.field}.eye")
        F, n = self.mobility, len(self.drivers)
        if F != n:
            hint = ("; if a link duplicates a side of a parallelogram, it adds a constraint the "
                    "others already impose: list it in [topology] redundant" if F < n else "")
            raise self.error(f"the joint graph has mobility {F} ({self.count()}; cylinders add "
                             f"none) but {n} coordinate(s) are given: the mobility and the "
                             f"number of coordinates must be equal{hint}", "coordinates")

    def _once(self, seen: dict, a: str, b: str, field: str) -> None:
        pair = frozenset((a, b))
        if pair in seen:
            raise self.error(f"'{a}' and '{b}' are already joined ({seen[pair]}): two joints "
                             "would weld them", field)
        seen[pair] = field

    def _check_point(self, body: str, point: str, field: str, what: str) -> None:
        if body != GROUND and body not in self.links:
            raise self.error(f"dangling {what}: '{body}' is neither 'ground' nor a link "
                             f"(links: {', '.join(self.links)})", field)
        known = self.ground if body == GROUND else self.links[body].points
        if point not in known:
            owner = "the ground (a fixed point)" if body == GROUND else f"link '{body}'"
            raise self.error(f"dangling {what}: {owner} has no point '{point}' (it has "
                             f"{', '.join(known) or 'none'})", field)
