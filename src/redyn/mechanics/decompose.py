"""Decomposition of a joint graph into driving links and Assur groups of class II.

Starting from the frame, bodies are placed one group at a time, each on bodies already
placed (DESIGN.md 3b):

* a driving link: joined to a placed body by a pin whose angle is a coordinate;
* an RRR dyad: two unplaced bodies joined at an inner pin E, each pinned to a placed body
  (a four-bar's rocker and coupler, a Z-bar's bell crank and tilt link);
* an RPR dyad: a cylinder, once both bodies it is pinned to are placed.

Bodies that never get placed are reported by name: the mechanism is not of this class.
The modules of the reduced method follow (``modules``): one module of all driving links
(explicit in q: J_i = I), one per RRR dyad and one per cylinder — the fewest simple
subchains with one closure each.

``inverse_steps`` decomposes the same graph with each cylinder as a rigid link of known
length and no coordinate driving: the RRR dyads, in order, that give q from d.
"""

from __future__ import annotations

from dataclasses import dataclass

from redyn.mechanics.graph import GROUND, JointGraph

# A cylinder taken as one rigid link between its two pins (inverse kinematics only).
CYLINDER_LINK = "cylinder:"


@dataclass(frozen=True)
class DriverStep:
    """``link`` placed on ``host`` by pin ``pin`` whose angle is coordinate ``coordinate``."""

    link: str
    host: str
    pin: int
    coordinate: int


@dataclass(frozen=True)
class DyadStep:
    """An RRR dyad: bodies (first, second) pinned to hosts (h1, h2) by the outer pins,
    to each other by the inner pin (pin indices into the pin list of the decomposition)."""

    bodies: tuple[str, str]
    hosts: tuple[str, str]
    outer: tuple[int, int]
    inner: int

    @property
    def name(self) -> str:
        return "_".join(self.bodies)


@dataclass(frozen=True)
class CylinderStep:
    """An RPR dyad: cylinder ``name`` between its base body and its eye body."""

    name: str
    hosts: tuple[str, str]


@dataclass(frozen=True)
class Decomposition:
    """The closing order of a mechanism: driver, dyad and cylinder steps."""

    steps: tuple

    @property
    def drivers(self) -> list[DriverStep]:
        return [s for s in self.steps if isinstance(s, DriverStep)]

    @property
    def dyads(self) -> list[DyadStep]:
        return [s for s in self.steps if isinstance(s, DyadStep)]

    @property
    def cylinders(self) -> list[CylinderStep]:
        return [s for s in self.steps if isinstance(s, CylinderStep)]

    def modules(self) -> list[tuple[str, str, tuple[str, ...]]]:
        """(module name, kind, members): the driving links, each dyad, each cylinder."""
        out = []
        if self.drivers:
            out.append(("links", "links", tuple(s.link for s in self.drivers)))
        for s in self.steps:
            if isinstance(s, DyadStep):
                out.append((s.name, "dyad", s.bodies))
            elif isinstance(s, CylinderStep):
                out.append((s.name, "cylinder", (s.name,)))
        return out


def _solve(bodies, pins, driver_of, cylinders=()):
    """(steps, unplaced bodies, unused pin indices) of the greedy Assur decomposition.

    bodies: names in file order; pins: [(a, a_point, b, b_point)]; driver_of: {pin index:
    coordinate index}; cylinders: [(name, base body, eye body)] closed as RPR dyads.
    """
    placed, used, steps = {GROUND}, set(), []
    pending = list(cylinders)

    def pins_between(x, pred):
        return [k for k, p in enumerate(pins) if k not in used and x in (p[0], p[2])
                and pred(p[2] if p[0] == x else p[0], k)]

    while True:
        for name, base, eye in list(pending):
            if base in placed and eye in placed:
                steps.append(CylinderStep(name, (base, eye)))
                pending.remove((name, base, eye))
        step = None
        for k, c in driver_of.items():
            a, _, b, _ = pins[k]
            if k not in used and (a in placed) != (b in placed):
                host, link = (a, b) if a in placed else (b, a)
                step = DriverStep(link, host, k, c)
                break
        if step is None:
            step = _find_dyad(bodies, pins, placed, driver_of, pins_between)
        if step is None:
            break
        steps.append(step)
        if isinstance(step, DriverStep):
            placed.add(step.link)
            used.add(step.pin)
        else:
            placed.update(step.bodies)
            used.update((*step.outer, step.inner))
    unplaced = [b for b in bodies if b not in placed]
    unused = [k for k in range(len(pins)) if k not in used]
    return steps, unplaced, unused, pending


def _find_dyad(bodies, pins, placed, driver_of, pins_between):
    free = [b for b in bodies if b not in placed]
    for u1 in free:
        for pa in pins_between(u1, lambda o, k: o in placed and k not in driver_of):
            for pe in pins_between(u1, lambda o, k: o not in placed and k not in driver_of):
                p = pins[pe]
                u2 = p[2] if p[0] == u1 else p[0]
                for pb in pins_between(u2, lambda o, k: o in placed and k not in driver_of):
                    h1 = pins[pa][2] if pins[pa][0] == u1 else pins[pa][0]
                    h2 = pins[pb][2] if pins[pb][0] == u2 else pins[pb][0]
                    return DyadStep((u1, u2), (h1, h2), (pa, pb), pe)
    return None


def _pin_tuples(graph: JointGraph):
    return [(p.a, p.a_point, p.b, p.b_point) for p in graph.pins]


def decompose(graph: JointGraph) -> Decomposition:
    """Driving links, RRR dyads and cylinders of ``graph`` in closing order; a
    ModelFileError names the links left over, or the pin that no group closes."""
    driver_of = {d.pin: d.coordinate for d in graph.drivers}
    cyl = [(c.name, c.base[0], c.eye[0]) for c in graph.cylinders]
    steps, unplaced, unused, pending = _solve(list(graph.links), _pin_tuples(graph),
                                              driver_of, cyl)
    if unplaced:
        raise graph.error(
            "the mechanism does not decompose into driving links and dyads (Assur groups of "
            f"class II: RRR, RPR); left over: {', '.join(unplaced)}", "topology")
    for k in unused:
        pin, d = graph.pins[k], next((d for d in graph.drivers if d.pin == k), None)
        if d is not None:
            raise graph.error(f"the angle of pin {pin.a}.{pin.a_point}-{pin.b}.{pin.b_point} "
                              "is fixed by a dyad already: it cannot be a coordinate", d.field)
        raise graph.error(f"pin {pin.a}.{pin.a_point}-{pin.b}.{pin.b_point} closes a loop "
                          "that no dyad closes (over-constrained)", pin.field)
    assert not pending   # every body is placed, so every cylinder closed
    return Decomposition(tuple(steps))


def inverse_graph(graph: JointGraph):
    """(bodies, pins) of the graph with each cylinder a rigid link of its own."""
    bodies = list(graph.links) + [CYLINDER_LINK + c.name for c in graph.cylinders]
    pins = _pin_tuples(graph)
    for c in graph.cylinders:
        pins.append((CYLINDER_LINK + c.name, "base", *c.base))
        pins.append((CYLINDER_LINK + c.name, "eye", *c.eye))
    return bodies, pins


def inverse_steps(graph: JointGraph):
    """(RRR dyad steps giving every link from the cylinder lengths, "") or (None, reason)."""
    n, m = len(graph.drivers), len(graph.cylinders)
    if n != m:
        return None, (f"{m} cylinder(s) for {n} coordinates: not fully actuated, so d "
                      "does not determine q")
    bodies, pins = inverse_graph(graph)
    steps, unplaced, _, _ = _solve(bodies, pins, {})
    if unplaced:
        return None, ("the cylinder lengths do not place the links dyad by dyad (left: "
                      f"{', '.join(unplaced)})")
    return steps, ""
