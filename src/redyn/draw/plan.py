"""The plan view of a slewing machine: its bodies seen from above (base frame X, Y; the
slew axis points at the viewer when it is vertical), beside the side view of its front.

The side view's scene is the front plane's (``geometry.Scene``, [Y, Z] in the plane);
each of its points goes into the base frame as p = S + R(ψ) (O + Y e_Y + Z e_Z) and the
carriage's own points as S + R(ψ) p_U (``mechanics/plane.py``, numerically here), then
drops its Z. Every pin is an artist with ``gid`` "plan:<name>" (the names of
``model.positions``), the carriage's outline "plan-body:<carriage>", the front plane's
trace "plan:front_plane".
"""

from __future__ import annotations

import math

import numpy as np

from redyn.draw.geometry import Scene, _hull_order, frame_axes

CARRIAGE_COLOR = "#c44e52"


def _rotation(axis, angle: float) -> np.ndarray:
    k = np.asarray(axis, float)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    c, s = math.cos(angle), math.sin(angle)
    return c * np.eye(3) + s * K + (1 - c) * np.outer(k, k)


class PlanView:
    """The map of a slewing machine's scene into the base frame (``mech.slew``)."""

    def __init__(self, mech):
        self.mech, self.sl = mech, mech.slew

    def base(self, q, p2) -> np.ndarray:
        """Base-frame position (3,) of the plane's point p2 (2,) at q (n,) rad."""
        sl = self.sl
        R = _rotation(sl.axis, float(q[sl.coordinate]))
        return sl.point + R @ (sl.origin + sl.frame[:, 1] * p2[0] + sl.frame[:, 2] * p2[1])

    def carriage(self, q) -> dict:
        """{"carriage.P": (3,)} of the carriage's points, and "carriage.com"."""
        sl = self.sl
        R = _rotation(sl.axis, float(q[sl.coordinate]))
        out = {f"{sl.carriage}.{k}": sl.point + R @ p for k, p in sl.points.items()}
        out[f"{sl.carriage}.com"] = sl.point + R @ sl.body.com
        return out

    def pins(self, scene: Scene) -> dict:
        """{name: (2,) X, Y} of every pin of ``scene`` and of the carriage, seen from above."""
        out = {k: v[:2] for k, v in self.carriage(scene.q).items()}
        out.update({k: self.base(scene.q, p)[:2] for k, p in scene.pins().items()
                    if k not in self.mech.points})
        return out

    def extent(self, scenes) -> np.ndarray:
        """[[X_min, Y_min], [X_max, Y_max]] m over the scenes, the slew ring included."""
        pts = [np.array(list(self.pins(s).values())) for s in scenes]
        r = self.ring_radius()
        c = self.sl.point[:2]
        allp = np.vstack(pts + [c - r, c + r])
        return np.vstack([allp.min(axis=0), allp.max(axis=0)])

    def ring_radius(self) -> float:
        """Radius (m) of the slew ring drawn: the carriage's farthest point from the axis."""
        sl = self.sl
        pts = np.array([*sl.points.values(), sl.body.com]) - sl.point
        radial = pts - np.outer(pts @ sl.axis, sl.axis)
        return max(float(np.max(np.linalg.norm(radial, axis=1))), 0.5)


class PlanArtists:
    """The plan view's artists on ``ax`` (bodies in ``colors``, those of the side view);
    ``update(scene)`` moves them."""

    def __init__(self, ax, plan: PlanView, scene: Scene, colors, animated: bool = False):
        self.ax, self.plan = ax, plan
        kw = {"animated": animated}
        sl = plan.sl
        t = np.linspace(0, 2 * np.pi, 73)
        r, c = plan.ring_radius(), sl.point[:2]
        ax.plot(c[0] + r * np.cos(t), c[1] + r * np.sin(t), color="0.6", linestyle="--",
                linewidth=1, gid="plan:slew_ring")
        ax.plot(*c, marker="x", color="k", markersize=9, gid="plan:slew_axis")
        (self.carriage,) = ax.fill([], [], facecolor=CARRIAGE_COLOR, alpha=0.2,
                                   edgecolor=CARRIAGE_COLOR, gid=f"plan-body:{sl.carriage}", **kw)
        (self.trace,) = ax.plot([], [], color="0.4", linewidth=1, linestyle=":",
                                gid="plan:front_plane", **kw)
        self.bodies = {}
        for k, b in enumerate(scene.bodies):
            color = colors[k % len(colors)]
            (self.bodies[b.name],) = ax.plot([], [], color=color, linewidth=5, alpha=0.6,
                                             solid_capstyle="round", gid=f"plan-body:{b.name}",
                                             **kw)
        self.cyls = {}
        for cyl in scene.cylinders:
            (self.cyls[cyl.name],) = ax.plot([], [], color="#555555", linewidth=3,
                                             gid=f"plan-cylinder:{cyl.name}", **kw)
        self.pins = {}
        for name in plan.pins(scene):
            (self.pins[name],) = ax.plot([], [], marker="o", markersize=4, markerfacecolor="w",
                                         color="k", linestyle="none", gid=f"plan:{name}", **kw)
        self._mine = {self.carriage, self.trace, *self.bodies.values(), *self.cyls.values(),
                      *self.pins.values()}
        self.update(scene)

    def artists(self) -> list:
        return [a for a in self.ax.get_children() if a in self._mine]

    def update(self, scene: Scene) -> None:
        plan, q = self.plan, scene.q
        pins = plan.pins(scene)
        car = np.array(list(plan.carriage(q).values()))[:, :2]
        hull = car if len(car) < 3 else car[_hull(car)]
        self.carriage.set_xy(_closed(hull))
        ends = [plan.base(q, p)[:2] for p in ([-1.0, 0.0], [12.0, 0.0])]
        self.trace.set_data(*np.array(ends).T)
        for b in scene.bodies:
            xy = np.array([plan.base(q, p)[:2] for p in b.outline])
            self.bodies[b.name].set_data(*_closed(xy).T)
        for cyl in scene.cylinders:
            xy = np.array([plan.base(q, cyl.pivot)[:2], plan.base(q, cyl.eye)[:2]])
            self.cyls[cyl.name].set_data(*xy.T)
        for name, p in pins.items():
            self.pins[name].set_data([p[0]], [p[1]])


def _hull(P: np.ndarray) -> list[int]:
    return _hull_order(P)


def _closed(outline: np.ndarray) -> np.ndarray:
    return np.vstack([outline, outline[:1]])


def frame_plan(ax, extent: np.ndarray, pad: float = 0.08) -> None:
    """Equal scale, limits around extent, X-Y labels: the view from above."""
    frame_axes(ax, extent, pad, axes=("X", "Y"))
    ax.set_title("plan view (from above)", fontsize=9)


def plan_pin_positions(fig) -> dict:
    """{name: (2,) m} read back from the plan view's pins (its second axes)."""
    out = {}
    for line in fig.axes[1].lines:
        gid = line.get_gid() or ""
        if gid.startswith("plan:") and line.get_marker() == "o":
            x, y = line.get_data()
            out[gid[5:]] = np.array([x[0], y[0]], float)
    return out
