"""The 3-D sections of the model file: a slewing base ([slew], [front_plane], the carriage's
link table with 3-D points) and the optional 3-D data of the planar bodies (a lateral
centre-of-mass offset, full inertia tensors; docs/model-format.md).

The front stays a planar joint graph: the carriage is its frame, the carriage's points in
the front plane become its fixed points (planar [Y, Z] in the plane's axes), and the slew
coordinate is no pin angle of that graph. Every 3-vector of the carriage is in its frame U
(the base frame at ψ = 0, origin at the slew point S).
"""

from __future__ import annotations

import numpy as np

from redyn.io.reader import Reader, Table
from redyn.mechanics.mechanism import RigidBody, Slew, SwingDrive

#: Relative tolerance for "in the plane", "orthogonal", "symmetric".
TOL = 1e-9


def tensor(r: Reader, v, field: str) -> np.ndarray:
    """A 3 × 3 inertia tensor (kg m²) about the com: symmetric, positive definite, its
    principal moments obeying the triangle inequality (I_a + I_b ≥ I_c)."""
    if not (isinstance(v, list) and len(v) == 3 and all(isinstance(x, list) for x in v)):
        raise r.error(f"expected a 3 x 3 inertia tensor [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], "
                      f"[Ixz, Iyz, Izz]] (kg m^2) or a number (the planar moment), found {v!r}",
                      field)
    T = np.array([r.vector(row, "inertia", f"{field}[{i}]", 3) for i, row in enumerate(v)])
    scale = float(np.max(np.abs(T))) or 1.0
    if np.max(np.abs(T - T.T)) > TOL * scale:
        i, j = np.unravel_index(np.argmax(np.abs(T - T.T)), T.shape)
        raise r.error(f"the inertia tensor is not symmetric: [{i}][{j}] = {T[i, j]:.6g} but "
                      f"[{j}][{i}] = {T[j, i]:.6g}", field)
    moments = np.linalg.eigvalsh(0.5 * (T + T.T))
    if not moments[0] > TOL * scale:
        raise r.error(f"the inertia tensor is not positive definite (principal moments "
                      f"{', '.join(f'{x:.6g}' for x in moments)} kg m^2)", field)
    if moments[0] + moments[1] < moments[2] * (1 - TOL):
        raise r.error(f"the principal moments {', '.join(f'{x:.6g}' for x in moments)} kg m^2 "
                      f"violate the triangle inequality ({moments[0]:.6g} + {moments[1]:.6g} < "
                      f"{moments[2]:.6g}): no rigid body has this inertia", field)
    return 0.5 * (T + T.T)


def planar_inertia(r: Reader, t: Table) -> tuple[float, np.ndarray | None]:
    """(I_zz kg m², the tensor (3, 3) or None) of a planar body's ``inertia``: a number
    (the moment about the plane normal) or a 3 × 3 tensor in the body's frame (z = normal)."""
    v = t.raw("inertia")
    if isinstance(v, list):
        T = tensor(r, v, t.key("inertia"))
        return float(T[2, 2]), T
    return t.number("inertia", "inertia", nonneg=True), None


def planar_com(r: Reader, t: Table) -> tuple[np.ndarray, float]:
    """(com [x, y] (2,) m, lateral offset along the plane normal m) of ``com``: [x, y] or
    [x, y, z]."""
    v = t.raw("com")
    if isinstance(v, list) and len(v) == 3:
        c = r.vector(v, "length", t.key("com"), 3)
        return c[:2], float(c[2])
    if isinstance(v, list) and len(v) != 2:
        raise r.error(f"expected [x, y] in the link's plane or [x, y, z] with z the lateral "
                      f"offset along the plane normal, found {v!r}", t.key("com"))
    from redyn.io.reader import local_point
    return local_point(r, v, t.key("com")), 0.0


def unit(r: Reader, t: Table, key: str, what: str) -> np.ndarray:
    """A direction (3,) normalised; a clear error for zero length."""
    v = t.vector(key, "ratio", 3)
    norm = float(np.linalg.norm(v))
    if not norm > TOL:
        raise r.error(f"the {what} has zero length: it gives no direction", t.key(key))
    return v / norm


def carriage(r: Reader, t: Table) -> tuple[dict, RigidBody]:
    """The carriage's link table: points (3,) in U, mass, com (3,), inertia tensor."""
    pts = t.table("points")
    points = {}
    for k in pts.data:
        v = pts.raw(k)
        points[k] = r.vector(v, "length", pts.key(k), 3)
    pts.done()
    mass = t.number("mass", "mass", positive=True)
    com = t.vector("com", "length", 3)
    body = RigidBody(mass, com, tensor(r, t.raw("inertia"), t.key("inertia")))
    t.done()
    return points, body


def slew(r: Reader, top: Table, links, cnames: list[str]):
    """(Slew without its drive's name, planar fixed points {name: (2,)}) of [slew] and
    [front_plane], or None for a planar machine."""
    if not top.has("slew"):
        if top.has("front_plane"):
            raise r.error("a front plane belongs to a slewing machine: add [slew] (its "
                          "coordinate, carriage, point and axis)", "front_plane")
        return None
    s = top.table("slew")
    name = s.string("coordinate")
    if name not in cnames:
        raise r.error(f"unknown coordinate '{name}' (coordinates: {', '.join(cnames)})",
                      s.key("coordinate"))
    body = s.string("carriage")
    if not isinstance(links, dict) or body not in links:
        raise r.error(f"no link '{body}' ([links.{body}] with its 3-D points, mass, com and "
                      "inertia tensor)", s.key("carriage"))
    point = s.vector("point", "length", 3)
    axis = unit(r, s, "axis", "slew axis")
    s.done()
    points, rigid = carriage(r, Table(r, links[body], f"links.{body}"))
    f = top.table("front_plane")
    origin = f.vector("origin", "length", 3)
    ey, ez = unit(r, f, "axis_y", "plane's Y axis"), unit(r, f, "axis_z", "plane's Z axis")
    if abs(float(ey @ ez)) > TOL:
        raise r.error(f"axis_y and axis_z must be perpendicular (their angle is "
                      f"{np.degrees(np.arccos(np.clip(ey @ ez, -1, 1))):.6g} deg)",
                      f.key("axis_z"))
    f.done()
    frame = np.column_stack([np.cross(ey, ez), ey, ez])
    planar = {}
    for k, p in points.items():
        w = frame.T @ (p - origin)
        planar[k] = (w[1:], abs(float(w[0])))
    out = Slew(cnames.index(name), point, axis, body, rigid, points, origin, frame, "")
    return out, planar


def front_points(r: Reader, sl: Slew, planar: dict, used: dict) -> dict:
    """The carriage points the front uses ({point: field}), planar (2,): each must lie in
    the front plane."""
    out = {}
    scale = 1.0 + float(np.max(np.abs(list(sl.points.values()))))
    for k, field in used.items():
        if k not in planar:
            raise r.error(f"the carriage '{sl.carriage}' has no point '{k}' (it has "
                          f"{', '.join(planar) or 'none'})", field)
        p2, off = planar[k]
        if off > TOL * scale:
            raise r.error(f"the front plane does not contain the carriage's pin {k}: it lies "
                          f"{off:.6g} m off the plane (every pin of the front lies in the "
                          "front plane, [front_plane])", f"links.{sl.carriage}.points.{k}")
        out[k] = p2
    return out


def on_carriage(r: Reader, sl: Slew, joints, used: dict) -> tuple:
    """Pins or welds with the carriage as the front's frame ("ground" of the planar
    graph); the carriage points they use go into ``used`` ({point: field})."""
    from dataclasses import replace

    from redyn.mechanics.graph import GROUND
    out = []
    for j in joints:
        if GROUND in (j.a, j.b):
            raise r.error(f"on a slewing machine the front is carried by the carriage "
                          f"'{sl.carriage}': pin it there, not to the ground", j.field)
        for body, point in ((j.a, j.a_point), (j.b, j.b_point)):
            if body == sl.carriage:
                used.setdefault(point, j.field)
        out.append(replace(j, a=GROUND if j.a == sl.carriage else j.a,
                           b=GROUND if j.b == sl.carriage else j.b))
    return tuple(out)


def sliders_on_carriage(r: Reader, sl: Slew, sliders, used: dict) -> tuple:
    """Prismatic joints with the carriage as the front's frame: a guide on the carriage
    becomes the planar graph's ground (its line points go into ``used``); a slider body
    is a link of the front, never the carriage or the ground."""
    from dataclasses import replace

    from redyn.mechanics.graph import GROUND
    out = []
    for s in sliders:
        if GROUND in (s.guide, s.body) or s.body == sl.carriage:
            raise r.error(f"on a slewing machine a prismatic joint slides a link of the front "
                          f"on a link or on the carriage '{sl.carriage}', not on the ground",
                          s.field)
        if s.guide == sl.carriage:
            for point in s.line:
                used.setdefault(point, s.field)
            s = replace(s, guide=GROUND)
        out.append(s)
    return tuple(out)


def end(r: Reader, e: Table, sl: Slew | None, used: dict) -> tuple[str, str]:
    """(body, point) of a cylinder's base or eye; the carriage as the planar frame."""
    from redyn.mechanics.graph import GROUND
    body, point = e.string("body"), e.string("point")
    if sl is None:
        return body, point
    if body == GROUND:
        raise r.error(f"on a slewing machine the front is carried by the carriage "
                      f"'{sl.carriage}': pin the cylinder there", e.key("body"))
    if body == sl.carriage:
        used.setdefault(point, e.key("point"))
        return GROUND, point
    return body, point


def with_drive(r: Reader, sl: Slew, swings: list, coords) -> tuple[Slew, SwingDrive]:
    """The slew with the name of its one swing drive, and that drive; ``swings``: [(name,
    hydraulics or None)] of the actuators of kind "swing"."""
    from dataclasses import replace
    if len(swings) != 1:
        raise r.error(f"a slewing base needs exactly one swing drive ([actuators.NAME] kind "
                      f"= \"swing\"), found {len(swings)}", "actuators")
    (name, hyd), c = swings[0], coords[sl.coordinate]
    if hyd is not None and hyd.cylinder == "rack":       # x = r ψ + x_0 within the stroke
        e = hyd.extra
        x = [e["pinion_radius"] * v + e["rack_offset"] for v in (c.lower, c.upper)]
        if min(x) < 0 or max(x) > e["rack_stroke"]:
            raise r.error(f"the slew range [{c.display(c.lower):.4g}, "
                          f"{c.display(c.upper):.4g}] {c.display_unit} takes the rack's "
                          f"cylinder to {min(x):.4g}..{max(x):.4g} m of travel, outside its "
                          f"stroke [0, {e['rack_stroke']:.4g}] m (pinion_radius, rack_offset)",
                          f"actuators.{name}.rack_stroke")
    if hyd is not None and hyd.cylinder == "twin":
        twin_range(r, name, hyd, c)
    return replace(sl, drive=name), SwingDrive(name, sl.coordinate, c.lower, c.upper, hyd)


#: Samples of the slew range on which a two-cylinder slew's port levers are checked.
TWIN_SAMPLES = 721


def twin_range(r: Reader, name: str, hyd, c) -> None:
    """A two-cylinder slew over the coordinate ``c``'s range: each piston within its stroke
    (d_k's extremes, at the ends or a dead centre, ``Crank.extremes``), and both ports
    turning the slew the right way, a_A > 0 and a_B > 0 at every sample (a_A ≤ 0: port A no
    longer turns +ψ there, the pair's dead centre); a ModelFileError otherwise."""
    pair, key = hyd.cranks, f"actuators.{name}"
    lo, hi = c.lower, c.upper
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise r.error(f"a two-cylinder slew needs the slew coordinate's range (its pistons "
                      f"must stay within their strokes), found [{lo}, {hi}]",
                      f"coordinates.{c.name}.range")
    for k, crank in enumerate(pair.cranks, 1):
        d_min, d_max = crank.extremes(lo, hi)
        if d_min < pair.s_min or d_max > pair.s_min + pair.stroke:
            raise r.error(f"over the slew range [{c.display(lo):.4g}, {c.display(hi):.4g}] "
                          f"{c.display_unit} cylinder {k} runs {d_min:.4g}..{d_max:.4g} m, "
                          f"outside its lengths [{pair.s_min:.4g}, "
                          f"{pair.s_min + pair.stroke:.4g}] m (s_min, stroke)",
                          f"{key}.cylinder_{k}")
    psis = np.linspace(lo, hi, TWIN_SAMPLES)
    a_As, a_Bs = pair.swallows(psis, hyd.area_cap, hyd.area_rod)
    bad = np.flatnonzero((a_As <= 0) | (a_Bs <= 0))
    if len(bad):
        psi, a_A, a_B = psis[bad[0]], a_As[bad[0]], a_Bs[bad[0]]
        port = "A (cap 1 + rod 2)" if a_A <= 0 else "B (rod 1 + cap 2)"
        raise r.error(f"at the slew angle {c.display(psi):.4g} {c.display_unit} port "
                      f"{port} no longer turns the slew its way (a_A = {a_A:.4g}, a_B = "
                      f"{a_B:.4g} m^3/rad): the pair's dead centre lies inside the range "
                      f"[{c.display(lo):.4g}, {c.display(hi):.4g}] {c.display_unit}; "
                      f"narrow it or move the pins (cylinder 1 must turn +psi "
                      f"extending)", f"{key}.cylinder_1")
