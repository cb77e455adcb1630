"""What is drawn where: the bodies, pins, cylinders and loop gaps of a machine at q.

``Geometry`` compiles, once per mechanism, one CasADi function q (n,) rad -> every position
that a drawing needs (base frame [Y, Z], m): each body's named points (the same expressions
as ``model.points``), its joint origin and centre of mass, each cylinder's barrel pivot and
rod eye, and both points of every declared loop. It works on a bare ``Mechanism`` as read
from a file, before ``Model`` validates it, so a loop that does not close can be drawn with
its gap instead of only being reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from redyn.mechanics.mechanism import Mechanism
from redyn.mechanics.placement import Placement
from redyn.mechanics.stage import stages


@dataclass(frozen=True)
class BodyShape:
    """A rigid body at q: ``pins`` {"body.point": (2,) m}, ``outline`` (k, 2) m (a convex
    polygon through its pins and joint origin, k ≥ 1), ``com`` (2,) m."""

    name: str
    pins: dict
    outline: np.ndarray
    com: np.ndarray


@dataclass(frozen=True)
class CylinderShape:
    """A cylinder at q: barrel pivot and rod eye (2,) m, length d m, s_min and stroke m."""

    name: str
    pivot: np.ndarray
    eye: np.ndarray
    length: float
    s_min: float
    stroke: float

    @property
    def use(self) -> float:
        """Stroke used, (d - s_min) / stroke: 0 retracted, 1 extended (outside: beyond)."""
        return (self.length - self.s_min) / self.stroke


@dataclass(frozen=True)
class Gap:
    """A declared loop at q: its two points (2,) m, which a correct model makes coincide."""

    loop: str
    a: str
    b: str
    pa: np.ndarray
    pb: np.ndarray

    @property
    def size(self) -> float:
        """Distance between the two points, m."""
        return float(np.linalg.norm(self.pa - self.pb))


@dataclass(frozen=True)
class Scene:
    """Everything drawn at one configuration q (n,) rad."""

    q: np.ndarray
    fixed: dict             # {fixed point: (2,) m}
    bodies: tuple           # BodyShape
    cylinders: tuple        # CylinderShape
    gaps: tuple             # Gap, every declared loop (size ~0 when it closes)
    payload: np.ndarray | None = None   # (2,) m, the [payload]'s place, None without one

    def pins(self) -> dict:
        """{name: (2,) m} of every fixed point and "body.point", as ``model.points``."""
        out = dict(self.fixed)
        for b in self.bodies:
            out.update(b.pins)
        return out

    def extent(self) -> np.ndarray:
        """[[Y_min, Z_min], [Y_max, Z_max]] m of everything drawn."""
        pts = [np.atleast_2d(p) for p in self.pins().values()]
        pts += [b.outline for b in self.bodies] + [np.vstack([c.pivot, c.eye])
                                                   for c in self.cylinders]
        allp = np.vstack(pts)
        return np.vstack([allp.min(axis=0), allp.max(axis=0)])


def _hull_order(local: np.ndarray) -> list[int]:
    """Indices of the convex hull of points (k, 2), counter-clockwise (monotone chain)."""
    idx = sorted(range(len(local)), key=lambda i: (local[i][0], local[i][1]))
    uniq = []
    for i in idx:
        if not uniq or np.linalg.norm(local[i] - local[uniq[-1]]) > 1e-9:
            uniq.append(i)
    if len(uniq) <= 2:
        return uniq

    def cross(o, a, b):
        return ((local[a] - local[o])[0] * (local[b] - local[o])[1]
                - (local[a] - local[o])[1] * (local[b] - local[o])[0])

    lower, upper = [], []
    for i in uniq:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], i) <= 1e-12:
            lower.pop()
        lower.append(i)
    for i in reversed(uniq):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], i) <= 1e-12:
            upper.pop()
        upper.append(i)
    hull = lower[:-1] + upper[:-1]
    return hull if len(hull) >= 2 else uniq


def stage_outlines(mech: Mechanism) -> dict[str, list]:
    """{sliding link or stage: the corners (2,) of its box in its engine frame}: a
    telescopic stage of known ``length`` ([topology] prismatic) drawn from its point back
    along its line, so that it is seen sliding in its guide (its x axis along the line; a
    link's frame origin is its point, a stage on a dyad body (mechanics/stage.py) keeps
    the file's frame)."""
    graph, out = mech.graph, {}
    if graph is None:
        return out
    on_dyads = {st.bodies[0].name: st for st in stages(mech) if st.joint == "P"}
    for drv in graph.drivers:
        sl = graph.sliders[drv.pin] if drv.slides else None
        link = mech.links.get(sl.body) if sl is not None else None
        if sl is None or sl.length is None:
            continue
        if link is not None and link.slide is not None:
            at = np.zeros(2)
        elif sl.body in on_dyads:           # a stage on a dyad body keeps the file's frame
            at = np.asarray(on_dyads[sl.body].bodies[0].points[sl.point], float)
        else:
            continue
        h = 0.04 * sl.length
        out[sl.body] = [at + np.array(p) for p in ((0.0, h), (0.0, -h), (-sl.length, -h),
                                                   (-sl.length, h))]
    return out


class Geometry:
    """The drawing positions of a mechanism as one compiled function of q (rad)."""

    def __init__(self, mech: Mechanism, place: Placement | None = None):
        self.mech = mech
        place = place if place is not None else Placement(mech, ca.SX.sym("q", mech.n))
        self.fixed_names = list(mech.points)
        exprs = [ca.SX(ca.DM(mech.points[k])) for k in self.fixed_names]
        self._bodies = []            # (name, pin names, outline index order, slice)
        bodies = [(name, link.points, link.body.com) for name, link in mech.links.items()]
        bodies += [(b.name, b.points, b.body.com) for dy in mech.dyads for b in dy.bodies]
        stages = stage_outlines(mech)
        for name, points, com in bodies:
            names = list(points)
            local = ([np.asarray(points[p], float) for p in names] + [np.zeros(2)]
                     + stages.get(name, []))
            order = _hull_order(np.array(local))
            start = len(exprs)
            exprs += [place.point(name, v) for v in local] + [place.point(name, com)]
            self._bodies.append((name, names, order, start, len(local)))
        self._cyl_start = len(exprs)
        for act in mech.cylinders.values():
            pivot = (ca.SX(ca.DM(act.barrel_pivot)) if act.barrel_link is None
                     else place.point(act.barrel_link, act.barrel_pivot))
            exprs += [pivot, place.named_point(*act.rod_eye)]
        self._loop_start = len(exprs)
        for _, a, b in mech.loops:
            exprs += [place.named_point(*a.split(".", 1)), place.named_point(*b.split(".", 1))]
        if mech.payload is not None:       # the last row
            exprs.append(place.point(mech.payload.body, np.asarray(mech.payload.com, float)))
        self._f = ca.Function("drawing", [place.q], [ca.horzcat(*exprs).T])

    @classmethod
    def of_model(cls, model) -> "Geometry":
        """The geometry of a loaded ``Model``, reusing its symbolic placement."""
        return cls(model.mechanism, getattr(model.symbolic, "placement", None))

    def positions(self, q) -> np.ndarray:
        """All positions (k, 2) m at q (n,) rad, in the order the scene reads them."""
        return np.array(self._f(np.asarray(q, float)))

    def scene(self, q) -> Scene:
        """The scene at q (n,) rad."""
        q = np.asarray(q, float)
        P = self.positions(q)
        fixed = {k: P[i] for i, k in enumerate(self.fixed_names)}
        bodies = []
        for name, names, order, s, k in self._bodies:
            pts = P[s:s + k]
            pins = {f"{name}.{p}": pts[i] for i, p in enumerate(names)}
            bodies.append(BodyShape(name, pins, pts[order], P[s + k]))
        cyls = []
        for k, act in enumerate(self.mech.cylinders.values()):
            pivot, eye = P[self._cyl_start + 2 * k], P[self._cyl_start + 2 * k + 1]
            cyls.append(CylinderShape(act.name, pivot, eye, float(np.linalg.norm(eye - pivot)),
                                      act.s_min, act.stroke))
        gaps = tuple(Gap(name, a, b, P[self._loop_start + 2 * k], P[self._loop_start + 2 * k + 1])
                     for k, (name, a, b) in enumerate(self.mech.loops))
        return Scene(q, fixed, tuple(bodies), tuple(cyls), gaps,
                     P[-1] if self.mech.payload is not None else None)


def frame_axes(ax, extent: np.ndarray, pad: float = 0.12, axes=("Y", "Z")) -> None:
    """Equal scale, limits around extent [[a_min, b_min], [a_max, b_max]] m, labels of
    the base-frame ``axes`` (the side view: Y, Z)."""
    lo, hi = extent
    span = max(float(np.max(hi - lo)), 1e-3)
    ax.set_xlim(lo[0] - pad * span, hi[0] + pad * span)
    ax.set_ylim(lo[1] - pad * span, hi[1] + pad * span)
    ax.set_aspect("equal")
    ax.set_xlabel(f"{axes[0]} [m]")
    ax.set_ylabel(f"{axes[1]} [m]")
    ax.grid(True, alpha=0.3)
