"""The MJCF tree of a redyn machine (``export/mjcf.py`` writes it as XML): bodies, joints,
``connect`` equalities, fixed-tendon couplings, and the maps between redyn's q and the
tree's joint values.

Bodies, in this order (a host always before what it carries):

* links: hinged about +X at their joint point on the parent (or welded, see ``mjcf.py``);
  joint value = relative angle row · q + offset; a sliding link (a telescopic stage)
  instead slides along its own x axis on its parent, joint value = its slide s (m);
* dyad bodies (DESIGN.md 3b), in closing order: each of the two is hinged at its *outer* pin
  on the body that carries that pin (a link, an earlier dyad body or the frame); the
  *inner* pin E is closed by a connect equality between the two bodies' sites. The body
  frame is the file frame of the dyad body moved to its hinge pin (``shift``, m);
  joint value = the body's angle minus its host's (rad). An RRP dyad's slider instead
  slides on its guide's body, its frame at its point on the line, x along the line;
  joint value = t · (S − G1), the slider point's distance along the line (m);
* cylinders: a barrel hinged at its pivot (on the frame or on the body that carries it,
  link or dyad body) and a rod on a slide along the axis (value d, m); the rod eye is closed
  onto its body's point by a connect.

Joint values off the link hinges are nonlinear in q: ``joint_function`` gives them from
redyn's own positions (the cylinders' closures, the dyad bodies' placed points) with their
rates by forward-mode AD (jtimes) — the export's own path, not the engine's Jacobians.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import casadi as ca
import numpy as np

from redyn.errors import InputError
from redyn.export.mjcf_bodies import (  # noqa: F401  (_Joint, _Body: re-exported)
    _add_points,
    _body_3d,
    _Body,
    _e3,
    _Joint,
    _rot2,
    _wrap,
    place_stage,
)
from redyn.mechanics.stage import Stage, is_dyad

_ROW_TOL = 1e-12


@dataclass
class _Layout:
    roots: list
    bodies: dict                     # name -> _Body
    joints: list                     # _Joint in MJCF (depth-first) order
    connects: list                   # (name, site1, site2)
    couplings: list                  # (name, [(joint, coef)])
    basis: list                      # n joint names whose rows give q
    basis_inverse: np.ndarray        # (n, n): q = B⁻¹ (φ_B − c_B)
    site_world: dict                 # site name -> (2,) at the reference
    payload: str | None = None       # the [payload]'s body name (unique by construction)


def _row(link) -> np.ndarray:
    return np.asarray(link.angle[0], float)


_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _per_model(model, key, build):
    """build() once per (model, key); held only while the model lives."""
    entries = _CACHE.setdefault(model, {})
    if key not in entries:
        entries[key] = build()
    return entries[key]


# ----------------------------------------------------------------------------- joint values
def _angle(model, body: str | None) -> ca.SX:
    """Absolute angle (rad, SX in q) of a link, a dyad body, or the frame (None)."""
    return model.symbolic.placement.body_angle(body or "ground")


def _slide(model, dyad) -> ca.SX:
    """t · (S − G1) (m, SX in q) of an RRP dyad's slider point S on its guide G1 → G2."""
    pts = model.symbolic.points
    host, slider = dyad.outer[1][0], dyad.bodies[1]
    G1, G2 = (pts[g] if host == "ground" else pts[f"{host}.{g}"] for g in dyad.guide)
    S = pts[f"{slider.name}.{dyad.outer[1][2]}"]
    return ca.dot((G2 - G1) / ca.norm_2(G2 - G1), S - G1)


def _joint_expressions(model) -> dict:
    """{joint name: value (SX in q)}: link hinges, dyad hinges, barrel swings, strokes."""
    s, mech = model.symbolic, model.mechanism
    out = {}
    tree = s.placement.tree
    for name, link in mech.links.items():
        out[name] = (tree.displacement(name) if link.slide is not None
                     else _angle(model, name) - _angle(model, link.parent))
    for dyad in mech.dyads:
        if isinstance(dyad, Stage):                    # its own joint: q[c] (+ offset)
            if dyad.joint != "W":
                out[dyad.bodies[0].name] = s.q[dyad.coordinate] + dyad.offset
            continue
        for body, (host, _, _) in zip(dyad.bodies, dyad.outer):
            out[body.name] = _angle(model, body.name) - _angle(model, host)
        if dyad.guide is not None:                     # the slider: its place on the line
            out[dyad.bodies[1].name] = _slide(model, dyad)
    for name, act in mech.cylinders.items():
        cl = s.closures[name]
        out[f"{name}_swing"] = cl.theta - _angle(model, act.barrel_link)
        out[f"{name}_stroke"] = cl.d
    if mech.slew is not None:
        out[slew_joint(mech)] = s.q[mech.slew.coordinate]
    return out


def slew_joint(mech) -> str:
    """The name of a slewing machine's carriage hinge."""
    return f"{mech.slew.carriage}_slew"


def joint_function(model, names) -> ca.Function:
    """(q, q̇) → (values (k,), rates (k,)) of the joints ``names`` (rad or m)."""
    def build():
        s = model.symbolic
        expr = _per_model(model, "joint_expressions", lambda: _joint_expressions(model))
        val = ca.vertcat(*[expr[j] for j in names])
        return ca.Function("mjcf_joints", [s.q, s.qdot], [val, ca.jtimes(val, s.q, s.qdot)])
    return _per_model(model, ("joints", tuple(names)), build)


def joint_state(model, lay: "_Layout", q, qdot):
    """(values (nv,), rates (nv,)) of every joint of ``lay`` at redyn's (q, q̇); hinge
    values within π of their reference value."""
    q, qdot = np.asarray(q, float), np.asarray(qdot, float)
    f = joint_function(model, [j.name for j in lay.joints])
    val, rate = (np.array(x).ravel() for x in f(q, qdot))
    for i, j in enumerate(lay.joints):
        if j.role == "link":                        # linear in q: evaluated as such
            val[i], rate[i] = j.row @ q + j.offset, j.row @ qdot
        elif j.kind == "hinge":
            val[i] = j.ref + _wrap(val[i] - j.ref)
    return val, rate


# ----------------------------------------------------------------------------- bodies
def _place_links(model, bodies, roots, merge_rigid: bool) -> None:
    links, q0 = model.mechanism.links, model.mechanism.q_reference

    def place(name: str) -> _Body:
        if name in bodies:
            return bodies[name]
        link = links[name]
        parent = place(link.parent) if link.parent is not None else None
        alpha = float(np.dot(link.angle[0], q0) + link.angle[1])
        origin = np.asarray(link.origin, float)
        row = _row(link) - (_row(links[link.parent]) if parent is not None else 0.0)
        offset = link.angle[1] - (links[link.parent].angle[1] if parent is not None else 0.0)
        host, pos2, rel = parent, origin, alpha - (parent.world_angle if parent else 0.0)
        joint = None
        if link.slide is not None:           # a telescopic stage: a slide along its x axis
            s_ref = link.slide.at(q0)
            origin = origin + np.asarray(link.slide.axis, float) * s_ref
            pos2 = origin
            joint = _Joint(f"{name}", "slide", s_ref, np.asarray(link.slide.coeffs, float),
                           float(link.slide.offset), role="link")
        elif not (merge_rigid and np.all(np.abs(row) < _ROW_TOL)):     # else welded
            sibling = None
            if merge_rigid:
                for other in list(bodies.values()):
                    ol = links.get(other.name)
                    if (ol is not None and other.name != name and ol.parent == link.parent
                            and np.allclose(ol.origin, link.origin, atol=1e-12)
                            and np.allclose(_row(ol), _row(link), atol=_ROW_TOL)):
                        sibling = other
                        break
            if sibling is not None:                 # rigid on an earlier sibling
                host, pos2 = sibling, np.zeros(2)
                rel = alpha - sibling.world_angle
            else:
                joint = _Joint(f"{name}", "hinge", rel, row, float(offset), role="link")
        world = (origin if parent is None
                 else parent.world_pos + _rot2(parent.world_angle) @ origin)
        b = _Body(name, _e3(pos2), rel, joint, link.body.mass, _e3(link.body.com),
                  link.body.inertia, world_pos=world, world_angle=alpha, parent=host)
        _body_3d(b, link.body)
        _add_points(b, name, link.points, np.zeros(2))
        if not link.points:
            b.geoms.append((np.concatenate([np.zeros(3), _e3(link.body.com)]), 0.02))
        (host.children if host is not None else roots).append(b)
        bodies[name] = b
        return b

    for name in links:
        place(name)


def _place_dyads(model, bodies, roots, connects) -> None:
    """Each dyad body hinged at its outer pin on its host; the inner pin a connect."""
    mech = model.mechanism
    pts = model.points(mech.q_reference)
    names = [b.name for dy in mech.dyads for b in dy.bodies]
    angles = np.array(ca.Function("a", [model.symbolic.q], [ca.vertcat(
        *[_angle(model, b) for b in names])])(mech.q_reference)).ravel() if names else []
    angle = dict(zip(names, angles))
    slides = [dy.bodies[1].name for dy in mech.dyads if is_dyad(dy) and dy.guide is not None]
    s_ref = dict(zip(slides, np.array(joint_function(model, slides)(
        mech.q_reference, np.zeros(mech.n))[0]).ravel())) if slides else {}
    for dyad in mech.dyads:
        if isinstance(dyad, Stage):
            place_stage(model, dyad, bodies, pts, angle)
            continue
        for body, (host, _, own) in zip(dyad.bodies, dyad.outer):
            shift = np.asarray(body.points[own], float)
            world, alpha = pts[f"{body.name}.{own}"], float(angle[body.name])
            parent = None if host == "ground" else bodies[host]
            if parent is None:
                pos2, rel = world, alpha
            else:
                pos2 = _rot2(-parent.world_angle) @ (world - parent.world_pos)
                rel = alpha - parent.world_angle
            joint = (_Joint(body.name, "slide", float(s_ref[body.name]), role="dyad")
                     if body.name in s_ref else _Joint(body.name, "hinge", rel, role="dyad"))
            b = _Body(body.name, _e3(pos2), rel, joint,
                      body.body.mass, _e3(np.asarray(body.body.com, float) - shift),
                      body.body.inertia, world_pos=world, world_angle=alpha, parent=parent,
                      shift=shift)
            _body_3d(b, body.body)
            _add_points(b, body.name, body.points, shift)
            (parent.children if parent is not None else roots).append(b)
            bodies[body.name] = b
        (b1, b2), (e1, e2) = dyad.bodies, dyad.inner
        connects.append((f"{dyad.name}_inner", f"{b1.name}.{e1}", f"{b2.name}.{e2}"))


def _place_cylinders(model, bodies, roots, connects) -> None:
    """Barrel hinged at its pivot (frame or the body carrying it), rod on a slide."""
    mech = model.mechanism
    pts = model.points(mech.q_reference)
    names = [f"{a}_{r}" for a in mech.cylinders for r in ("swing", "stroke")]
    ref = np.array(joint_function(model, names)(mech.q_reference, np.zeros(mech.n))[0]).ravel()
    for k, (aname, act) in enumerate(mech.cylinders.items()):
        if act.barrel_link is None:
            host, host_angle = None, 0.0
            local = L = np.asarray(act.barrel_pivot, float)
        else:
            if act.barrel_link not in bodies:
                raise InputError(f"cylinder '{aname}': barrel body '{act.barrel_link}' is "
                                 "neither a link nor a dyad body")
            host = bodies[act.barrel_link]
            local = np.asarray(act.barrel_pivot, float) - host.shift
            L = host.world_pos + _rot2(host.world_angle) @ local
            host_angle = host.world_angle
        E = pts[f"{act.rod_eye[0]}.{act.rod_eye[1]}"]
        r = E - L
        theta, d = math.atan2(r[1], r[0]), float(np.linalg.norm(r))
        rel = theta - host_angle
        if abs(d - ref[2 * k + 1]) > 1e-9 or abs(_wrap(rel - ref[2 * k])) > 1e-9:
            raise ValueError(f"cylinder '{aname}': positions disagree with redyn's closure")
        barrel = _Body(f"{aname}_barrel", _e3(local), rel,
                       _Joint(f"{aname}_swing", "hinge", rel, actuator=aname, role="swing"),
                       act.barrel.mass, _e3([act.barrel.com, 0.0]), act.barrel.inertia,
                       world_pos=L, world_angle=theta, parent=host)
        barrel.sites.append((f"{aname}.barrel_pivot", np.zeros(3)))
        barrel.geoms.append((np.concatenate([np.zeros(3), _e3([0.6 * act.s_min, 0.0])]), 0.05))
        rod = _Body(f"{aname}_rod", _e3([d, 0.0]), 0.0,
                    _Joint(f"{aname}_stroke", "slide", d, actuator=aname, role="stroke"),
                    act.rod.mass, _e3([-act.rod.com, 0.0]), act.rod.inertia,
                    world_pos=E, world_angle=theta, parent=barrel)
        rod.sites.append((f"{aname}.rod_eye", np.zeros(3)))
        rod.geoms.append((np.concatenate([_e3([-0.6 * act.s_min, 0.0]), np.zeros(3)]), 0.03))
        if mech.slew is not None:            # axisymmetric: diag(I, axial, I) in (n, x, y)
            for body, part in ((barrel, act.barrel), (rod, act.rod)):
                body.tensor = np.diag([part.inertia, part.inertia_axial, part.inertia])
        barrel.children.append(rod)
        (host.children if host is not None else roots).append(barrel)
        bodies[barrel.name], bodies[rod.name] = barrel, rod
        connects.append((f"{aname}_eye", f"{aname}.rod_eye", f"{act.rod_eye[0]}.{act.rod_eye[1]}"))


# ----------------------------------------------------------------------------- layout
def _place_payload(model, bodies) -> str | None:
    """The ``[payload]``: a point mass on a body of its own without a joint (MuJoCo welds
    it to its carrier), at its point in the carrier's frame; its body's name ("payload",
    else the first free "payload_2", "payload_3", ...), None when absent."""
    mech = model.mechanism
    pl = mech.payload
    if pl is None:
        return None
    host = bodies[pl.body]
    p2 = np.asarray(pl.com, float) - host.shift
    taken = set(bodies) | ({"front_plane", mech.slew.carriage} if mech.slew else set())
    name = "payload"
    k = 1
    while name in taken:
        k += 1
        name = f"payload_{k}"
    b = _Body(name, _e3(p2) + np.array([pl.lateral, 0.0, 0.0]), 0.0, None, float(pl.mass),
              np.zeros(3), 0.0, world_pos=host.world_pos + _rot2(host.world_angle) @ p2,
              world_angle=host.world_angle, parent=host)
    host.children.append(b)
    bodies[name] = b
    return name


def _layout(model, merge_rigid: bool = True) -> _Layout:
    mech = model.mechanism
    pts = model.points(mech.q_reference)
    bodies: dict[str, _Body] = {}
    roots: list[_Body] = []
    connects: list = []
    _place_links(model, bodies, roots, merge_rigid)
    _place_dyads(model, bodies, roots, connects)
    _place_cylinders(model, bodies, roots, connects)
    payload = _place_payload(model, bodies)
    for lname, a, b in mech.loops:
        connects.append((f"loop_{lname}", a, b))

    if mech.slew is not None:
        roots = _carry(model, roots)
    joints: list[_Joint] = []

    def walk(b: _Body):
        if b.joint is not None:
            joints.append(b.joint)
        for c in b.children:
            walk(c)

    for b in roots:
        walk(b)

    # -- site world positions at the reference (checked against redyn's points)
    site_world = {}
    for b in bodies.values():
        for sname, p in b.sites:
            site_world[sname] = b.world_pos + _rot2(b.world_angle) @ p[1:]
    for sname, p in site_world.items():
        if sname in pts and np.linalg.norm(p - pts[sname]) > 1e-9:
            raise ValueError(f"site {sname} misplaced by {np.linalg.norm(p - pts[sname]):.3g} m")
    for name, a, b in connects:
        gap = np.linalg.norm(site_world[a] - site_world[b])
        if gap > 1e-7:
            raise ValueError(f"constraint {name} does not close at the reference ({gap:.3g} m)")

    # -- basis: n link hinges whose relative-angle rows give q (unit rows first)
    hinges = [j for j in joints if j.role == "link"]
    order = sorted(hinges, key=lambda j: (np.count_nonzero(np.abs(j.row) > _ROW_TOL) != 1,
                                          joints.index(j)))
    basis, rows = [], np.zeros((0, mech.n))
    for j in order:
        trial = np.vstack([rows, j.row])
        if np.linalg.matrix_rank(trial, tol=1e-9) > rows.shape[0]:
            basis.append(j)
            rows = trial
        if len(basis) == mech.n:
            break
    if len(basis) < mech.n:
        raise ValueError("the link hinges do not determine every coordinate")
    layout = _Layout(roots, bodies, joints, connects, [], [j.name for j in basis],
                     np.linalg.inv(rows), site_world, payload)
    _couple(model, layout, hinges, basis)
    return layout


def _carry(model, roots: list) -> list:
    """A slewing machine's roots: the planar tree (in its plane's frame) on a welded plane
    body, on the carriage hinged about the slew axis at S (its hinge a link hinge of q row
    e_ψ, the first joint). The planar checks of ``_layout`` stay in the plane: the tree's
    bodies keep no parent above the plane, the slew moving every site of a loop alike."""
    from redyn.mechanics.plane import rotation as _rotation
    mech, sl = model.mechanism, model.mechanism.slew
    psi = float(mech.q_reference[sl.coordinate])
    R = np.array(ca.evalf(_rotation(sl.axis, ca.DM(psi))))
    row = np.zeros(mech.n)
    row[sl.coordinate] = 1.0
    joint = _Joint(slew_joint(mech), "hinge", psi, row, 0.0, actuator=sl.drive, role="link")
    plane = _Body("front_plane", np.asarray(sl.origin, float), 0.0, None, 0.0, np.zeros(3),
                  0.0, rotation=np.asarray(sl.frame, float), children=list(roots))
    carriage = _Body(sl.carriage, np.asarray(sl.point, float), 0.0, joint, sl.body.mass,
                     np.asarray(sl.body.com, float), 0.0, rotation=R,
                     tensor=np.asarray(sl.body.inertia, float),
                     axis=np.asarray(sl.axis, float), children=[plane])
    for pname, p in sl.points.items():
        carriage.sites.append((f"{sl.carriage}.{pname}", np.asarray(p, float)))
    return [carriage]


def _couple(model, layout: _Layout, hinges, basis) -> None:
    """Extra freedoms: couple hinges redyn ties to q that no loop closes (fixed tendons)."""
    n = model.n
    Jc = _constraint_jacobian(layout)
    V = _velocity_map(model, layout, model.mechanism.q_reference)
    if np.max(np.abs(Jc @ V), initial=0.0) > 1e-8:
        raise ValueError("the MJCF constraints do not admit redyn's motion")
    nv = len(layout.joints)
    index = {j.name: i for i, j in enumerate(layout.joints)}
    rank = np.linalg.matrix_rank(Jc, tol=1e-9) if Jc.size else 0
    for j in hinges:
        if nv - rank <= n:
            break
        if j in basis:
            continue
        w = j.row @ layout.basis_inverse             # φ_j − offset_j = w · (φ_B − c_B)
        terms = [(j.name, 1.0)] + [(bj.name, -float(wk)) for bj, wk in zip(basis, w)
                                   if abs(wk) > _ROW_TOL]
        c = np.zeros(nv)
        for jn, coef in terms:
            c[index[jn]] = coef
        trial = np.vstack([Jc, c]) if Jc.size else c[None, :]
        r2 = np.linalg.matrix_rank(trial, tol=1e-9)
        if r2 > rank:
            Jc, rank = trial, r2
            layout.couplings.append((f"couple_{j.name}", terms))
    if nv - rank != n:
        raise ValueError(f"the MJCF tree has {nv - rank} degrees of freedom, redyn {n}")


def _ancestors(b: _Body) -> list[_Body]:
    out = []
    while b is not None:
        out.append(b)
        b = b.parent
    return out


def _point_jacobian(layout: _Layout, body: _Body, p: np.ndarray) -> np.ndarray:
    """(2, nv) planar velocity Jacobian of the world point p (2,) carried by ``body``."""
    J = np.zeros((2, len(layout.joints)))
    index = {j.name: i for i, j in enumerate(layout.joints)}
    for a in _ancestors(body):
        if a.joint is None:
            continue
        i = index[a.joint.name]
        if a.joint.kind == "hinge":
            r = p - a.world_pos
            J[:, i] = [-r[1], r[0]]
        else:                                           # slide along the body's local Y
            J[:, i] = [math.cos(a.world_angle), math.sin(a.world_angle)]
    return J


def _constraint_jacobian(layout: _Layout) -> np.ndarray:
    owner = {s: b for b in layout.bodies.values() for s, _ in b.sites}
    rows = []
    for _, a, b in layout.connects:
        rows.append(_point_jacobian(layout, owner[a], layout.site_world[a])
                    - _point_jacobian(layout, owner[b], layout.site_world[b]))
    return np.vstack(rows) if rows else np.zeros((0, len(layout.joints)))


def _velocity_map(model, layout: _Layout, q) -> np.ndarray:
    """(nv, n): qvel = V q̇ at q."""
    n = model.n
    cols = [joint_state(model, layout, q, e)[1] for e in np.eye(n)]
    return np.array(cols).T.reshape(len(layout.joints), n)


def cached_layout(model, merge_rigid: bool = True) -> _Layout:
    """The layout of ``model``, computed once per model."""
    return _per_model(model, ("layout", merge_rigid), lambda: _layout(model, merge_rigid))


def layout_for(model, mj) -> _Layout:
    """The layout ``mj`` was exported with (rigid links merged, or not)."""
    import mujoco
    for merge in (True, False):
        lay = cached_layout(model, merge)
        if len(lay.joints) == mj.njnt and all(
                mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, j.name) >= 0
                for j in lay.joints):
            return lay
    raise ValueError(f"this MuJoCo model is not redyn's export of '{model.name}'")
