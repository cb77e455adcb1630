"""The working-range diagram of a point: its envelope over the coordinates' ranges.

The point p(q) (base frame [Y, Z], m) is sampled densely on the faces of the box of the
ranges (n = 2: the whole box), where the envelope of a planar arm lies away from interior
singular sets, and coarsely inside; the samples fill a grid of cells of side ``resolution``
(m, dilated by one cell), whose outer contour is the boundary: it encloses every sample and
lies within about 1.5 cells of the true envelope. A machine of one coordinate moves its
points on a curve: the working range is that path, sampled finely enough that consecutive
points lie within one cell, and the boundary is the path itself (open). The data-sheet figures (maximum reach,
reach at ground level, depth and height) are refined by optimization over the ranges from
the best samples. Configurations near a toggle (a dyad's transmission angle below
``NEAR_TOGGLE_ANGLE``, or the lever ratio of J below ``NEAR_TOGGLE`` of the reference's,
``mechanics/singularity.py``) are collected for marking.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.optimize import minimize

from redyn.errors import InputError
from redyn.mechanics.mechanism import display
from redyn.mechanics.singularity import NEAR_TOGGLE, NEAR_TOGGLE_ANGLE, lever_ratio

CELLS = 250             # cells across the envelope's larger side
INTERIOR = 12           # samples per coordinate inside the box
CURVE_MAX = 5000        # samples of a one-coordinate machine's path


@dataclass(frozen=True)
class Workspace:
    """The envelope of ``point``: ``samples`` (N, 2) m, ``boundary`` (K, 2) m (closed),
    ``resolution`` m, ``figures`` {name: (value m, position (2,) m, q (n,) rad)},
    ``toggles`` (M, 2) m positions of sampled configurations near a toggle, ``ground`` Z m;
    ``curve``: one coordinate, ``boundary`` is then the path of the point (open, in the
    order of q)."""

    point: str
    samples: np.ndarray
    boundary: np.ndarray
    resolution: float
    figures: dict
    toggles: np.ndarray
    ground: float
    curve: bool = False


def default_point(model) -> str:
    """The tool point: on the links deepest in the tree, the point farthest from its link's
    joint (a bucket's tip, a gripper's jaw)."""
    links = model.mechanism.links

    def depth(name):
        return 0 if links[name].parent is None else 1 + depth(links[name].parent)

    ranked = [(depth(k), float(np.linalg.norm(v)), f"{k}.{p}")
              for k, link in links.items() for p, v in link.points.items()]
    if not ranked:
        raise InputError(f"'{model.name}' has no named points on its links")
    return max(ranked)[2]


def _point_function(model, point: str):
    s = model.symbolic
    if point not in s.points:
        known = ", ".join(k for k in s.points if "." in k)
        raise InputError(f"'{point}' is not a point of '{model.name}'; its points are {known}")
    p = s.points[point]
    return ca.Function("p", [s.q], [p, ca.jacobian(p, s.q)])


def _samples(f, lo, hi, n_axis) -> np.ndarray:
    """q (N, n) rad: every 2-D face of the box (n_axis points per axis), and a coarse interior."""
    n = len(lo)
    axes = [np.linspace(a, b, k) for a, b, k in zip(lo, hi, n_axis)]
    out = [np.array(list(itertools.product(*[np.linspace(a, b, INTERIOR)
                                            for a, b in zip(lo, hi)])))]
    pairs = [(0, 1)] if n == 2 else itertools.combinations(range(n), 2)
    for i, j in pairs:
        rest = [k for k in range(n) if k not in (i, j)]
        gi, gj = np.meshgrid(axes[i], axes[j], indexing="ij")
        for corner in itertools.product(*[(lo[k], hi[k]) for k in rest]):
            Q = np.empty((gi.size, n))
            Q[:, i], Q[:, j] = gi.ravel(), gj.ravel()
            for k, v in zip(rest, corner):
                Q[:, k] = v
            out.append(Q)
    return np.vstack(out)


def _boundary(P: np.ndarray, h: float) -> np.ndarray:
    """The outer contour (K, 2) m of the cells of side h holding the points P (N, 2)."""
    import contourpy

    lo = P.min(axis=0) - 3 * h
    idx = np.floor((P - lo) / h).astype(int)
    shape = idx.max(axis=0) + 4
    occ = np.zeros(shape, bool)
    occ[idx[:, 0], idx[:, 1]] = True
    grown = occ.copy()                               # dilate by one cell
    for di, dj in itertools.product((-1, 0, 1), repeat=2):
        grown[1:-1, 1:-1] |= occ[1 + di:shape[0] - 1 + di, 1 + dj:shape[1] - 1 + dj]
    y = lo[0] + (np.arange(shape[0]) + 0.5) * h
    z = lo[1] + (np.arange(shape[1]) + 0.5) * h
    lines = contourpy.contour_generator(y, z, grown.T.astype(float)).lines(0.5)

    def area(c):
        return 0.5 * abs(np.dot(c[:, 0], np.roll(c[:, 1], 1)) - np.dot(c[:, 1], np.roll(c[:, 0], 1)))

    return max(lines, key=area)


def _extreme(f, lo, hi, c, starts, constraint=None):
    """max of c·p(q) over the box from the given starts (k, n); (value, p, q)."""
    bounds = list(zip(lo, hi))

    def obj(q):
        p, J = (np.array(x) for x in f(q))
        return -float(c @ p.ravel()), -(c @ J)

    best = None
    for q0 in starts:
        if constraint is None:
            r = minimize(obj, q0, jac=True, bounds=bounds, method="L-BFGS-B")
        else:
            r = minimize(obj, q0, jac=True, bounds=bounds, method="SLSQP",
                         constraints=[constraint])
            if abs(constraint["fun"](r.x)) > 1e-6:
                continue
        if best is None or r.fun < best[0]:
            best = (r.fun, r.x)
    if best is None:
        return None
    q = np.clip(best[1], lo, hi)
    p = np.array(f(q)[0]).ravel()
    return float(c @ p), p, q


def workspace(model, point: str | None = None, ground: float = 0.0,
              cells: int = CELLS) -> Workspace:
    """The working range of ``point`` ("link.point"; default ``default_point``) with ground
    level Z = ``ground`` m in the base frame."""
    from redyn.io.reader import MAX_LENGTH

    mech = model.mechanism
    if isinstance(ground, bool) or not isinstance(ground, (int, float, np.floating)) or not (
            math.isfinite(ground) and abs(ground) <= MAX_LENGTH):
        raise InputError(f"--ground must be a finite height in m within ±{MAX_LENGTH:g}, got "
                         f"{ground!r}")
    point = point or default_point(model)
    f = _point_function(model, point)
    lo = np.array([c.lower for c in mech.coordinates])
    hi = np.array([c.upper for c in mech.coordinates])
    # A coarse pass sizes the cells and the sampling of each coordinate.
    coarse = np.array(list(itertools.product(*[np.linspace(a, b, 9) for a, b in zip(lo, hi)])))
    fm = f.map(len(coarse))
    Pc, Jc = (np.array(x) for x in fm(coarse.T))
    Pc = Pc.T
    h = float(np.max(Pc.max(axis=0) - Pc.min(axis=0))) / cells
    if not h > 0:
        raise InputError(f"'{point}' does not move over the ranges of '{model.name}'")
    arm = np.linalg.norm(Jc.reshape(2, len(coarse), mech.n), axis=0).max(axis=0)   # m/rad
    curve = mech.n == 1
    if curve:            # the path: consecutive samples within one cell (at most ~CURVE_MAX)
        n_path = int(np.clip(np.ceil(2.0 * arm[0] * (hi[0] - lo[0]) / h), 50, CURVE_MAX))
        Q = np.linspace(lo[0], hi[0], n_path)[:, None]
    else:
        n_axis = np.clip(np.ceil(1.5 * arm * (hi - lo) / h), 8, 600).astype(int)
        Q = _samples(f, lo, hi, n_axis)
    P = np.array(f.map(len(Q))(Q.T)[0]).T
    boundary = P.copy() if curve else _boundary(P, h)
    figures = _figures(f, lo, hi, Q, P, ground, h)
    return Workspace(point, P, boundary, h, figures, _toggles(model, Q[::max(1, len(Q) // 20000)],
                                                              P[::max(1, len(Q) // 20000)]),
                     ground, curve)


def _figures(f, lo, hi, Q, P, ground, h) -> dict:
    """The data-sheet figures that apply: {name: (value m, p (2,) m, q (n,) rad)}."""
    out = {}

    def best(c, mask=None):
        score = P @ c if mask is None else np.where(mask, P @ c, -np.inf)
        return Q[np.argsort(score)[-3:]]

    r = _extreme(f, lo, hi, np.array([1.0, 0.0]), best(np.array([1.0, 0.0])))
    out["maximum reach (Y)"] = r
    top = _extreme(f, lo, hi, np.array([0.0, 1.0]), best(np.array([0.0, 1.0])))
    bottom = _extreme(f, lo, hi, np.array([0.0, -1.0]), best(np.array([0.0, -1.0])))
    out["maximum height above ground"] = (top[0] - ground, top[1], top[2])
    if bottom[1][1] < ground < top[1][1]:
        out["maximum depth below ground"] = (ground - bottom[1][1], bottom[1], bottom[2])
        near = np.abs(P[:, 1] - ground) < 2 * h
        con = {"type": "eq", "fun": lambda q: float(np.array(f(q)[0]).ravel()[1] - ground),
               "jac": lambda q: np.array(f(q)[1])[1]}
        g = _extreme(f, lo, hi, np.array([1.0, 0.0]), best(np.array([1.0, 0.0]), near), con)
        if g is not None:
            out["maximum reach at ground level"] = g
    return out


def _toggles(model, Q, P) -> np.ndarray:
    """Positions (M, 2) m of the sampled q (N, n) near a toggle (dyad or cylinder)."""
    s = model.symbolic
    outs = [s.J] + ([ca.vertcat(*s.transmission.values())] if s.transmission else [])
    fm = ca.Function("toggle", [s.q], outs).map(len(Q))
    res = fm(Q.T)
    res = res if isinstance(res, (list, tuple)) else [res]
    J = np.array(res[0]).reshape(model.n_act, len(Q), model.n).transpose(1, 0, 2)
    J_ref = model.kinematics(model.mechanism.q_reference)[1]
    weak = lever_ratio(J, J_ref) < NEAR_TOGGLE * lever_ratio(J_ref, J_ref)
    if len(res) > 1:
        mu = np.degrees(np.array(res[1])).reshape(-1, len(Q))
        weak |= (mu < NEAR_TOGGLE_ANGLE).any(axis=0)
    return P[weak]


def workspace_figure(ws: Workspace, model):
    """The working-range diagram: samples, boundary, figures, near-toggle marks, the machine
    at its reference in grey."""
    import matplotlib.pyplot as plt

    from redyn.draw.geometry import Geometry

    fig, ax = plt.subplots(figsize=(9, 7))
    scene = Geometry.of_model(model).scene(model.mechanism.q_reference)
    for b in scene.bodies:
        ax.fill(*np.vstack([b.outline, b.outline[:1]]).T, facecolor="0.85", edgecolor="0.6",
                linewidth=3)
    for c in scene.cylinders:
        ax.plot(*np.vstack([c.pivot, c.eye]).T, color="0.6", linewidth=3)
    step = max(1, len(ws.samples) // 20000)
    ax.plot(*ws.samples[::step].T, ".", color="C0", markersize=1, alpha=0.3, label="samples")
    if not ws.curve:
        ax.fill(*ws.boundary.T, facecolor="C0", alpha=0.08)
    ax.plot(*ws.boundary.T, color="C0", linewidth=1.5, gid="boundary",
            label=f"{'path' if ws.curve else 'working range'} of {ws.point}")
    if len(ws.toggles):
        ax.plot(*ws.toggles.T, "x", color="red", markersize=4, gid="toggles",
                label=f"near a toggle (transmission < {NEAR_TOGGLE_ANGLE:g}\u00b0 or weak J)")
    ax.axhline(ws.ground, color="saddlebrown", linewidth=1, linestyle="--", label="ground")
    for k, (name, (value, p, _)) in enumerate(ws.figures.items()):
        ax.plot(*p, "o", color=f"C{k + 1}", markersize=6, label=f"{name}: {value:.3f} m")
    ax.set_aspect("equal")
    ax.set_xlabel("Y [m]")
    ax.set_ylabel("Z [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title(f"{model.mechanism.title or model.name}: working range "
                 f"(cells {ws.resolution * 1e3:.0f} mm)", fontsize=9)
    fig.tight_layout()
    return fig


def workspace_table(ws: Workspace, model) -> str:
    """The figures as CSV text: name, value, Y, Z (m) and q (deg; m for a slider)."""
    coords = model.mechanism.coordinates
    rows = [f"# redyn working range of {ws.point}, ground at Z = {ws.ground:g} m, cells "
            f"{ws.resolution:.4g} m",
            "figure, value [m], Y [m], Z [m], " + ", ".join(f"{c.name} [{c.display_unit}]"
                                                             for c in coords)]
    for name, (value, p, q) in ws.figures.items():
        rows.append(f"{name}, {value:.6g}, {p[0]:.6g}, {p[1]:.6g}, "
                    + ", ".join(f"{v:.6g}" for v in display(coords, q)))
    return "\n".join(rows) + "\n"


def boundary_table(ws: Workspace) -> str:
    """The boundary polyline as CSV text (Y, Z in m): closed, or a one-coordinate
    machine's path (said in a closing comment line)."""
    return ("Y [m], Z [m]\n" + "\n".join(f"{y:.6g}, {z:.6g}" for y, z in ws.boundary) + "\n"
            + ("# the path of the point (one coordinate), in the order of q\n" if ws.curve
               else ""))
