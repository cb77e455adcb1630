"""Decomposition of a joint graph into driving links and Assur groups of class II.

Starting from the frame, bodies are placed one group at a time, each on bodies already
placed (DESIGN.md 3b):

* a driving link: joined to a placed body by a pin whose angle is a coordinate;
* a sliding link (a telescopic stage): running on the guide of a placed body, by a slider
  whose displacement is a coordinate;
* a welded link: welded to a placed body;
* a redundant link (declared in the file): both its pins on placed bodies;
* an RRR dyad: two unplaced bodies joined at an inner pin E, each pinned to a placed body
  (a four-bar's rocker and coupler, a Z-bar's bell crank and tilt link, a parallelogram);
* an RRP dyad: a rod pinned to a placed body and, at E, to a slider that runs on the guide
  of a placed body (a slider-crank's connecting rod and slider);
* an RPR dyad: a cylinder, once both bodies it is pinned to are placed.

Bodies that never get placed are reported by name: the mechanism is not of this class.
Which links end up explicit in q (the driving links, and the dyads that turn out to be
parallelograms) and the modules follow in ``assemble``.

``inverse_steps`` decomposes the same graph with each cylinder as a rigid link of known
length and no coordinate driving: the dyads, in order, that give q from d; the links that
``explicit`` names (explicit in q, not driving) are placed from their parent once the
coordinates they turn with are known.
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
class SlideStep:
    """``link`` placed on its guide ``host`` by slider ``slider`` (index) whose
    displacement is coordinate ``coordinate``."""

    link: str
    host: str
    slider: int
    coordinate: int


@dataclass(frozen=True)
class WeldStep:
    """``link`` welded to the placed ``host`` by weld ``weld`` (index)."""

    link: str
    host: str
    weld: int


@dataclass(frozen=True)
class RedundantStep:
    """The redundant ``link`` between two placed bodies by its pins ``pins`` (first: the
    one it hangs on; second: the closure)."""

    link: str
    pins: tuple[int, int]


@dataclass(frozen=True)
class DyadStep:
    """A dyad: bodies (first, second) pinned to hosts (h1, h2) by the outer joints, to each
    other by the inner pin (indices into the pins of the decomposition). RRR: both outer
    joints are pins. RRP: the first is the rod (outer pin on h1), the second the slider,
    whose outer joint is slider ``slider`` (index) on its guide h2."""

    bodies: tuple[str, str]
    hosts: tuple[str, str]
    outer: tuple[int, int | None]
    inner: int
    slider: int | None = None

    @property
    def name(self) -> str:
        return "_".join(self.bodies)

    @property
    def kind(self) -> str:
        return "RRR" if self.slider is None else "RRP"


@dataclass(frozen=True)
class ExplicitStep:
    """An explicit link placed from its parent (inverse decomposition only)."""

    link: str


@dataclass(frozen=True)
class CylinderStep:
    """An RPR dyad: cylinder ``name`` between its base body and its eye body."""

    name: str
    hosts: tuple[str, str]


@dataclass(frozen=True)
class Decomposition:
    """The closing order of a mechanism."""

    steps: tuple

    def of(self, kind) -> list:
        return [s for s in self.steps if isinstance(s, kind)]

    @property
    def dyads(self) -> list[DyadStep]:
        return self.of(DyadStep)


class _Solver:
    """The greedy Assur decomposition over bodies, pins [(a, a_point, b, b_point)], sliders
    [(guide, body)], welds [(a, b)], cylinders [(name, base body, eye body)]."""

    def __init__(self, bodies, pins, driver_of=None, cylinders=(), welds=(), sliders=(),
                 redundant=(), together=None, explicit=None, coordinate_pins=None,
                 slide_of=None):
        self.bodies, self.pins, self.welds, self.sliders = bodies, pins, welds, sliders
        self.driver_of, self.redundant = driver_of or {}, set(redundant)
        self.slide_of = slide_of or {}      # {slider index: coordinate}
        self.together = together or (lambda a, b: True)
        # inverse mode: {link: (parent, coordinates it needs)}, {coordinate: (body, body)}
        self.explicit, self.coordinate_pins = explicit or {}, coordinate_pins or {}
        self.placed, self.used, self.used_welds, self.used_sliders = {GROUND}, set(), set(), set()
        self.steps, self.pending = [], list(cylinders)

    def other(self, k: int, x: str) -> str:
        p = self.pins[k]
        return p[2] if p[0] == x else p[0]

    def free_pins(self, x, pred):
        """Unused pins of body x, not a coordinate's, whose other body passes ``pred``."""
        return [k for k, p in enumerate(self.pins) if k not in self.used
                and k not in self.driver_of and x in (p[0], p[2]) and pred(self.other(k, x))]

    def movable(self, x) -> bool:
        """x can be a dyad's body: unplaced, not redundant, not placed by a rule."""
        return x not in self.placed and x not in self.redundant and x not in self.explicit

    def run(self):
        while True:
            for cyl in list(self.pending):
                if cyl[1] in self.placed and cyl[2] in self.placed:
                    self.steps.append(CylinderStep(cyl[0], (cyl[1], cyl[2])))
                    self.pending.remove(cyl)
            step = (self._driver() or self._slide() or self._weld() or self._explicit()
                    or self._redundant() or self._rrr() or self._rrp())
            if step is None:
                break
            self.steps.append(step)
        unplaced = [b for b in self.bodies if b not in self.placed]
        unused = [k for k in range(len(self.pins)) if k not in self.used]
        return self.steps, unplaced, unused

    def _place(self, bodies, pins=(), weld=None, slider=None):
        self.placed.update(bodies)
        self.used.update(pins)
        if weld is not None:
            self.used_welds.add(weld)
        if slider is not None:
            self.used_sliders.add(slider)

    def _driver(self):
        for k, c in self.driver_of.items():
            a, _, b, _ = self.pins[k]
            if k not in self.used and (a in self.placed) != (b in self.placed):
                host, link = (a, b) if a in self.placed else (b, a)
                self._place([link], [k])
                return DriverStep(link, host, k, c)
        return None

    def _slide(self):
        for k, c in self.slide_of.items():
            guide, body = self.sliders[k]
            if k not in self.used_sliders and guide in self.placed and body not in self.placed:
                self._place([body], slider=k)
                return SlideStep(body, guide, k, c)
        return None

    def _weld(self):
        for k, (a, b) in enumerate(self.welds):
            if k not in self.used_welds and (a in self.placed) != (b in self.placed):
                host, link = (a, b) if a in self.placed else (b, a)
                self._place([link], weld=k)
                return WeldStep(link, host, k)
        return None

    def _known(self, c) -> bool:
        return all(b in self.placed for b in self.coordinate_pins[c])

    def _explicit(self):
        for link, (parent, needs) in self.explicit.items():
            if link not in self.placed and parent in self.placed and all(map(self._known, needs)):
                self._place([link], [k for k, p in enumerate(self.pins)
                                     if link in (p[0], p[2]) and self.other(k, link) in self.placed])
                return ExplicitStep(link)
        return None

    def _redundant(self):
        for link in self.bodies:
            if link in self.redundant and link not in self.placed:
                ks = self.free_pins(link, lambda o: o in self.placed)
                if len(ks) == 2:
                    self._place([link], ks)
                    return RedundantStep(link, (ks[0], ks[1]))
        return None

    def _rrr(self):
        for paired in (self.together, lambda a, b: True):   # a forced pairing first
            for u1 in self.bodies:
                if not self.movable(u1):
                    continue
                for pa in self.free_pins(u1, lambda o: o in self.placed):
                    for pe in self.free_pins(u1, lambda o, u=u1, f=paired: self.movable(o)
                                             and f(u, o)):
                        u2 = self.other(pe, u1)
                        for pb in self.free_pins(u2, lambda o: o in self.placed):
                            step = DyadStep((u1, u2), (self.other(pa, u1), self.other(pb, u2)),
                                            (pa, pb), pe)
                            self._place((u1, u2), (pa, pb, pe))
                            return step
        return None

    def _rrp(self):
        for paired in (self.together, lambda a, b: True):
            for s, (guide, slider) in enumerate(self.sliders):
                if (s in self.used_sliders or s in self.slide_of or guide not in self.placed
                        or not self.movable(slider)):
                    continue
                for pe in self.free_pins(slider, lambda o, s=slider, f=paired: self.movable(o)
                                         and f(o, s)):
                    rod = self.other(pe, slider)
                    for pa in self.free_pins(rod, lambda o: o in self.placed):
                        step = DyadStep((rod, slider), (self.other(pa, rod), guide), (pa, None),
                                        pe, s)
                        self._place((rod, slider), (pa, pe), slider=s)
                        return step
        return None


def _pin_tuples(graph: JointGraph):
    return [(p.a, p.a_point, p.b, p.b_point) for p in graph.pins]


def decompose(graph: JointGraph, together=None) -> Decomposition:
    """Driving links, welded and redundant links, dyads and cylinders of ``graph`` in
    closing order; ``together(a, b)``: whether two links should form a dyad (a forced
    ``[modules]``: such pairs are tried first). A ModelFileError names the links left
    over, or the joint that no group closes."""
    driver_of = {d.pin: d.coordinate for d in graph.drivers if not d.slides}
    slide_of = {d.pin: d.coordinate for d in graph.drivers if d.slides}
    solver = _Solver(list(graph.links), _pin_tuples(graph), driver_of,
                     [(c.name, c.base[0], c.eye[0]) for c in graph.cylinders],
                     [(w.a, w.b) for w in graph.welds],
                     [(s.guide, s.body) for s in graph.sliders],
                     [name for name, _ in graph.redundant], together, slide_of=slide_of)
    steps, unplaced, unused = solver.run()
    if unplaced:
        raise graph.error(
            "the mechanism does not decompose into driving links and dyads (Assur groups of "
            f"class II: RRR, RRP, RPR); left over: {', '.join(unplaced)}", "topology")
    for k in unused:
        pin = graph.pins[k]
        d = next((d for d in graph.drivers if d.pin == k and not d.slides), None)
        if d is not None:
            raise graph.error(f"the angle of pin {pin.a}.{pin.a_point}-{pin.b}.{pin.b_point} "
                              "is fixed by a dyad already: it cannot be a coordinate", d.field)
        raise graph.error(f"pin {pin.a}.{pin.a_point}-{pin.b}.{pin.b_point} closes a loop "
                          "that no dyad closes (over-constrained; a link that duplicates a "
                          "side of a parallelogram belongs in [topology] redundant)", pin.field)
    for k, w in enumerate(graph.welds):
        if k not in solver.used_welds:
            raise graph.error(f"the weld {w.a}.{w.a_point}-{w.b}.{w.b_point} joins two bodies "
                              "placed already (over-constrained)", w.field)
    for k, s in enumerate(graph.sliders):
        d = next((d for d in graph.drivers if d.slides and d.pin == k), None)
        if k not in solver.used_sliders and d is not None:
            raise graph.error(f"the displacement of the slider of '{s.body}' on '{s.guide}' "
                              "is fixed by the rest of the mechanism already (its guide is "
                              "placed from the slider, or a dyad places both): it cannot be "
                              "a coordinate", d.field)
        if k not in solver.used_sliders:
            raise graph.error(f"the slider of '{s.body}' on '{s.guide}' closes a loop that no "
                              "RRP dyad closes (over-constrained)", s.field)
    assert not solver.pending   # every body is placed, so every cylinder closed
    return Decomposition(tuple(steps))


def inverse_graph(graph: JointGraph):
    """(bodies, pins) of the graph with each cylinder a rigid link of its own."""
    bodies = list(graph.links) + [CYLINDER_LINK + c.name for c in graph.cylinders]
    pins = _pin_tuples(graph)
    for c in graph.cylinders:
        pins.append((CYLINDER_LINK + c.name, "base", *c.base))
        pins.append((CYLINDER_LINK + c.name, "eye", *c.eye))
    return bodies, pins


def inverse_steps(graph: JointGraph, explicit=None):
    """(steps giving every link from the cylinder lengths, "") or (None, reason).

    explicit: {link: (parent, coordinate indices it turns with)} of the links explicit in q
    that no coordinate drives (welded, parallelogram and redundant links)."""
    n, m = len(graph.drivers), len(graph.cylinders)
    if n != m:
        return None, (f"{m} cylinder(s) for {n} coordinates: not fully actuated, so d "
                      "does not determine q")
    bodies, pins = inverse_graph(graph)
    solver = _Solver(bodies, pins, welds=[(w.a, w.b) for w in graph.welds],
                     sliders=[(s.guide, s.body) for s in graph.sliders], explicit=explicit,
                     coordinate_pins={d.coordinate: d.bodies for d in graph.drivers})
    steps, unplaced, _ = solver.run()
    if unplaced:
        return None, ("the cylinder lengths do not place the links dyad by dyad (left: "
                      f"{', '.join(unplaced)})")
    return steps, ""
