"""The drawing of a machine at a configuration: bodies, pins, cylinders, centres of mass.

Every pin is one Matplotlib artist whose ``gid`` is ``"pin:<name>"`` (the name of
``model.points``), a loop's gap ``"gap:<loop>"``, a cylinder ``"cylinder:<name>"``, so that
a test (or a user) reads the drawing back from the figure. ``MachineArtists`` keeps the
artists and moves them to a new scene (the animation reuses it frame by frame).
"""

from __future__ import annotations

import numpy as np

from redyn.draw.geometry import Geometry, Scene, frame_axes
from redyn.errors import InputError

GAP_DRAWN = 1e-6        # m: a loop whose points are further apart is drawn as a red gap
BODY_COLORS = ("#4c72b0", "#55a868", "#8172b2", "#ccb974", "#64b5cd", "#937860", "#da8bc3")


def check_configuration(mech, q) -> np.ndarray:
    """q (n,) rad as an array, or InputError when its size is wrong or it leaves the ranges."""
    q = np.asarray(q, float)
    if q.shape != (mech.n,) or not np.all(np.isfinite(q)):
        raise InputError(f"the configuration needs {mech.n} finite values "
                         f"({', '.join(c.name for c in mech.coordinates)}), got {q.tolist()}")
    for c, v in zip(mech.coordinates, q):
        if not c.lower - 1e-9 <= v <= c.upper + 1e-9:
            u = c.display_unit
            raise InputError(f"{c.name} = {c.display(v):.6g} {u} is outside its range "
                             f"[{c.display(c.lower):.6g}, {c.display(c.upper):.6g}] {u}")
    return q


class MachineArtists:
    """The artists of one machine on ``ax``; ``update(scene)`` moves them (m, base frame)."""

    def __init__(self, ax, geometry: Geometry, scene: Scene, labels: bool = True,
                 animated: bool = False):
        self.ax, self.geometry, self.labels = ax, geometry, labels
        kw = {"animated": animated}
        self.bodies, self.coms, self.pins, self.names, self.cyls, self.gaps = {}, {}, {}, {}, {}, {}
        for k, b in enumerate(scene.bodies):
            color = BODY_COLORS[k % len(BODY_COLORS)]
            (self.bodies[b.name],) = ax.fill(*_closed(b.outline).T, facecolor=color, alpha=0.25,
                                             edgecolor=color, linewidth=5, joinstyle="round",
                                             gid=f"body:{b.name}", **kw)
            (self.coms[b.name],) = ax.plot(*b.com, marker="P", color="k", markersize=7,
                                           linestyle="none", gid=f"com:{b.name}", **kw)
        for c in scene.cylinders:
            barrel, = ax.plot([], [], color="#555555", linewidth=7, solid_capstyle="butt", **kw)
            rod, = ax.plot([], [], color="#b0b0b0", linewidth=3, solid_capstyle="butt",
                           gid=f"cylinder:{c.name}", **kw)
            text = ax.text(0, 0, "", fontsize=7, ha="center", va="center", **kw) if labels else None
            self.cyls[c.name] = (barrel, rod, text)
        for name in scene.pins():
            fixed = name in scene.fixed
            (self.pins[name],) = ax.plot([], [], marker="^" if fixed else "o", markersize=8 if
                                         fixed else 5, markerfacecolor="w", color="k",
                                         linestyle="none", gid=f"pin:{name}", **kw)
            if labels:
                self.names[name] = ax.annotate(name, (0, 0), xytext=(4, 4), fontsize=7,
                                               textcoords="offset points", **kw)
        self.payload = None
        pl = geometry.mech.payload
        if scene.payload is not None and pl.mass > 0:     # the [payload]: a square
            (self.payload,) = ax.plot([], [], marker="s", markersize=9, color="#7a4a00",
                                      linestyle="none", gid="payload",
                                      label=f"payload {pl.mass:g} kg", **kw)
        for g in scene.gaps:
            line, = ax.plot([], [], color="red", linewidth=2, marker="o", markersize=6,
                            gid=f"gap:{g.loop}", **kw)
            text = ax.text(0, 0, "", color="red", fontsize=8, **kw)
            self.gaps[g.loop] = (line, text)
        self._mine = set(self.bodies.values()) | set(self.coms.values()) | set(
            self.pins.values()) | set(self.names.values()) | {self.payload} - {None} | {
            a for t in (*self.cyls.values(), *self.gaps.values()) for a in t if a is not None}
        self.update(scene)

    def artists(self) -> list:
        """Every artist that moves, in the order made (that of a full draw, for blitting)."""
        return [a for a in self.ax.get_children() if a in self._mine]

    def update(self, scene: Scene) -> None:
        if self.payload is not None:
            self.payload.set_data([scene.payload[0]], [scene.payload[1]])
        for b in scene.bodies:
            self.bodies[b.name].set_xy(_closed(b.outline))
            self.coms[b.name].set_data([b.com[0]], [b.com[1]])
        for c in scene.cylinders:
            barrel, rod, text = self.cyls[c.name]
            u = (c.eye - c.pivot) / max(c.length, 1e-12)
            barrel_end = c.pivot + u * min(0.85 * c.s_min, c.length)
            rod_end = c.eye - u * min(c.stroke + 0.1 * c.s_min, c.length)
            barrel.set_data(*np.vstack([c.pivot, barrel_end]).T)
            rod.set_data(*np.vstack([rod_end, c.eye]).T)
            if text is not None:
                mid = (c.pivot + c.eye) / 2
                text.set_position(mid)
                text.set_text(f"{c.name}\n{c.length:.3f} m, {100 * c.use:.0f} %")
                text.set_color("red" if not 0 <= c.use <= 1 else "k")
        for name, p in scene.pins().items():
            self.pins[name].set_data([p[0]], [p[1]])
            if name in self.names:
                self.names[name].xy = (p[0], p[1])
        for g in scene.gaps:
            line, text = self.gaps[g.loop]
            shown = g.size > GAP_DRAWN
            line.set_data(*np.vstack([g.pa, g.pb]).T)
            line.set_visible(shown)
            text.set_position((g.pa + g.pb) / 2)
            text.set_text(f"loop {g.loop} open: {g.a}-{g.b} {1e3 * g.size:.4g} mm" if shown else "")


def _closed(outline: np.ndarray) -> np.ndarray:
    return np.vstack([outline, outline[:1]])


def pin_positions(fig) -> dict:
    """{name: (2,) m} read back from the pin artists of a drawing (its first axes)."""
    out = {}
    for line in fig.axes[0].lines:
        gid = line.get_gid() or ""
        if gid.startswith("pin:"):
            x, y = line.get_data()
            out[gid[4:]] = np.array([x[0], y[0]], float)
    return out


def coordinates_text(mech, q) -> str:
    """One line per coordinate: value and range in deg (m for a slider)."""
    return "\n".join(f"{c.name} = {c.display(v):.2f}"
                     f"{' m' if c.unit == 'm' else chr(176)}  [{c.display(c.lower):.4g}, "
                     f"{c.display(c.upper):.4g}]" for c, v in zip(mech.coordinates, q))


def draw_scene(geometry: Geometry, scene: Scene, title: str = ""):
    """A new figure of ``scene`` with pin labels, the coordinates' values and any gap."""
    import matplotlib.pyplot as plt

    slewing = geometry.mech.slew is not None
    if slewing:          # the side view of the front, and the plan view (draw/plan.py)
        from redyn.draw.plan import PlanArtists, PlanView, frame_plan
        fig, (ax, top) = plt.subplots(1, 2, figsize=(14, 6.5),
                                      gridspec_kw={"width_ratios": [1.3, 1]})
        plan = PlanView(geometry.mech)
        PlanArtists(top, plan, scene, BODY_COLORS)
        frame_plan(top, plan.extent([scene]))
    else:
        fig, ax = plt.subplots(figsize=(9, 6.5))
    MachineArtists(ax, geometry, scene, labels=True)
    frame_axes(ax, scene.extent())
    if slewing:
        ax.set_xlabel("Y in the front plane [m]")
        ax.set_ylabel("Z in the front plane [m]")
    ax.text(0.01, 0.99, coordinates_text(geometry.mech, scene.q), transform=ax.transAxes,
            va="top", fontsize=8, family="monospace",
            bbox={"facecolor": "w", "alpha": 0.8, "edgecolor": "0.7"})
    open_loops = [g for g in scene.gaps if g.size > GAP_DRAWN]
    if open_loops:
        title += f"  ({len(open_loops)} loop(s) do not close: gaps in red)"
    ax.set_title(title + ("  (side view)" if slewing else ""), fontsize=10)
    fig.subplots_adjust(left=0.06 if slewing else 0.08, right=0.98, bottom=0.08, top=0.94)
    return fig


def draw_machine(model, q=None):
    """The machine drawn at q (n,) rad (default: the reference); a Matplotlib Figure.
    InputError for a q outside the coordinates' ranges."""
    mech = model.mechanism
    q = mech.q_reference if q is None else check_configuration(mech, q)
    geometry = Geometry.of_model(model)
    return draw_scene(geometry, geometry.scene(q), mech.title or mech.name)


def draw_mechanism(mech, q=None):
    """A bare Mechanism (``io.modelfile.read_model``, not validated) drawn at q (n,) rad:
    a loop that does not close shows its gap in red."""
    q = mech.q_reference if q is None else check_configuration(mech, q)
    geometry = Geometry(mech)
    return draw_scene(geometry, geometry.scene(q), mech.title or mech.name)
