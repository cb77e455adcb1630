"""Export a redyn machine to MuJoCo's MJCF, and map redyn states onto MuJoCo states.

The MJCF model is built generically from ``model.mechanism`` (any planar redyn machine):

* every link is a body of a kinematic tree, hinged about the plane normal (+X) at its joint
  point on its parent (or on the ground); its body frame is the link frame embedded in 3-D
  (a link point [x, y] is the body point (0, x, y), as redyn embeds [Y, Z] as (0, Y, Z)).
  A link whose angle relative to its parent is constant is welded to it (no joint), and a
  link that shares its parent, its joint point and its angle with an earlier sibling (e.g.
  the luffing boom's hook load on its pendulum) is welded to that sibling;
* every ``[loops]`` pair (the redundant connections: parallelograms) is closed by an
  ``<equality><connect site1 site2>`` between the two named points (sites);
* every cylinder is a barrel body hinged at its pivot plus a rod body on a slide joint
  along the cylinder axis (slide qpos = pin-to-pin length d); the barrel is a root body
  for a pivot on the frame, or a child of the link body that carries the pivot (the
  excavator's arm cylinder on the boom); the rod eye is closed onto its link's point by a
  connect constraint; a ``<motor gear="1">`` on the slide joint applies the cylinder force
  f (N, positive extending);
* masses, centres of mass, planar inertias about X from the model file. MuJoCo needs a full
  inertia tensor obeying the triangle inequality (A + B >= C), so "small" out-of-plane
  moments are rejected by its compiler; the two other principal moments are set to the
  planar lamina's I_yy = I_zz = I_xx / 2 (+ 1e-9 kg m²). With every joint axis along X, the
  angular velocity stays along the principal axis X, so they never enter the dynamics;
* gravity −Z with the model's g; contacts disabled (the geoms are visual only).

The tree is written in the reference configuration with each joint's ``ref`` equal to its
value there, so ``qpos0`` is the reference configuration and every joint value is the
physical quantity itself: hinge qpos = the link's angle relative to its parent (rad), barrel
hinge qpos = the cylinder's angle relative to the body it is hinged on (the absolute angle
for a pivot on the frame), slide qpos = d (m).

Constraint settings (experimented with; see tests/test_mjcf.py for the measured errors):

* ``solimp="0.9999 0.9999 0.001 0.5 2"``: impedance d = 0.9999 at any violation, MuJoCo's
  maximum (mjMAXIMP: 0.99999 or more gives the same result). The regulariser of each
  constraint row is R = (1 − d)/d · diagApprox, and this softness — not the solver —
  bounds the agreement with redyn (see the last points).
* ``solref="2e-4 1"``: time constant 2 timesteps (the smallest ``refsafe`` allows), critical
  damping: the stiffest Baumgarte drift correction for mj_step. At a consistent state it
  acts only on round-off violations (~1e-16 m); measured: 0.02 s or the (−stiffness,
  −damping) form change nothing as loaded; with ``load_mujoco`` the negative form 1e9, 1e5
  amplifies round-off to 2e-7, 2e-4 s gives ~5e-9 like 0.02 s.
* ``solver="Newton" iterations="1000" tolerance="1e-15" ls_iterations="100"
  ls_tolerance="1e-15"``: the equality-only problem is quadratic, Newton converges in one to
  three iterations (CG the same; PGS is worse). ``jacobian="dense"`` (sparse: same),
  ``cone="elliptic"`` (pyramidal: same; no contacts), ``noslip_iterations="0"`` (noslip
  off), ``integrator="implicitfast"`` with ``timestep="1e-4"`` (Euler, RK4: same qacc;
  only mj_step uses them).
* diagApprox is built from ``body_invweight0``: the bodies' inverse inertias in the *tree*
  at qpos0, without the loops. The parallelogram couplers and the cylinders are light
  bodies that swing freely in the tree, so their R is large against the stiffness the
  closed loops really have: as loaded from this MJCF, the forging manipulator's q̈ differs
  from redyn's by up to a few per cent (the luffing boom: ~1e-4). MJCF cannot set
  ``body_invweight0``; ``load_mujoco`` scales it after compiling (``INVWEIGHT_SCALE`` =
  1e-10). That changes nothing but the constraint softness (M, bias forces, Jacobians are
  untouched); the error falls linearly with the scale (1e-4 → ~1e-5, 1e-8 → ~7e-9) down to
  a round-off floor of ~5e-9, reached at about 1e-9 (measured in tests/test_mjcf.py).
* MuJoCo 4 puts the loops' J̇ v into the reference acceleration (efc_aref ≠ 0 at a
  consistent moving state), so states with velocity agree as well as states at rest.
  ``exact_constrained_qacc`` solves the hard-constrained KKT system from MuJoCo's own M,
  bias forces, constraint Jacobians and J̇ v: it agrees with redyn to round-off, which
  shows that the exported machine itself is exact and the rest is constraint softness.

``mujoco_state(model, mj, q, qdot)`` gives the (qpos, qvel) of redyn's (q, q̇);
``coordinate_accelerations(model, mj, qacc)`` maps MuJoCo's qacc back to q̈.
"""

from __future__ import annotations

import math
import weakref
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from redyn.errors import InputError
from redyn.io.files import write_text
from redyn.io.load import as_model

TIMESTEP = 1e-4
SOLREF = (2 * TIMESTEP, 1.0)
SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
INVWEIGHT_SCALE = 1e-10     # load_mujoco: scale of body_invweight0 (constraint softness)
OUT_OF_PLANE_FLOOR = 1e-9   # kg m², added to the lamina's out-of-plane moments
_ROW_TOL = 1e-12


# ----------------------------------------------------------------------------- layout
@dataclass
class _Joint:
    name: str
    kind: str                       # "hinge" or "slide"
    ref: float                      # joint value at the reference configuration
    row: np.ndarray | None = None   # link hinge: relative angle = row · q + offset
    offset: float = 0.0
    actuator: str | None = None     # cylinder joints: the actuator's name
    role: str = ""                  # "link", "swing", "stroke"


@dataclass
class _Body:
    name: str
    pos: np.ndarray                  # (3,) in the parent body's frame
    angle: float                     # rotation about X relative to the parent body
    joint: _Joint | None
    mass: float
    com: np.ndarray                  # (3,) body frame
    ixx: float
    sites: list = field(default_factory=list)      # (name, (3,))
    geoms: list = field(default_factory=list)      # (fromto (6,), radius)
    children: list = field(default_factory=list)
    world_pos: np.ndarray | None = None            # (2,) [Y, Z] of the body origin
    world_angle: float = 0.0
    parent: "_Body | None" = None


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


def _rot2(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


def _e3(p2) -> np.ndarray:
    return np.array([0.0, float(p2[0]), float(p2[1])])


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _link_angle(link, q) -> float:
    a, b = link.angle
    return float(np.dot(a, q) + b)


def _row(link) -> np.ndarray:
    return np.asarray(link.angle[0], float)


_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _per_model(model, key, build):
    """build() once per (model, key); held only while the model lives."""
    entries = _CACHE.setdefault(model, {})
    if key not in entries:
        entries[key] = build()
    return entries[key]


def _cylinder_function(model) -> ca.Function:
    return _per_model(model, "cylinders", lambda: _cylinder_expressions(model))


def _cylinder_expressions(model) -> ca.Function:
    """[θ, d] and [θ̇, ḋ] of every cylinder from redyn's closures, (2m,) each; θ is the
    barrel's angle relative to the link that carries its pivot (absolute for a pivot on
    the frame), the coordinate of its MJCF hinge. redyn's closure gives the absolute θ and
    J_k = ∂q_k/∂q with q_k = [θ, d], or [q, θ_rel, d] on a moving link: the last two rows."""
    s = model.symbolic
    links = model.mechanism.links
    pos, vel = [], []
    for name, act in model.mechanism.actuators.items():
        cl = s.closures[name]
        theta = cl.theta
        if act.barrel_link is not None:
            a, b = links[act.barrel_link].angle
            theta = theta - (ca.mtimes(ca.DM(np.asarray(a, float)).T, s.q) + float(b))
        pos += [theta, cl.d]
        vel.append(ca.mtimes(cl.J[-2:, :], s.qdot))
    return ca.Function("mjcf_cylinders", [s.q, s.qdot], [ca.vertcat(*pos), ca.vertcat(*vel)])


def _layout(model, merge_rigid: bool = True) -> _Layout:
    mech = model.mechanism
    q0 = mech.q_reference
    pts = model.points(q0)
    bodies: dict[str, _Body] = {}
    roots: list[_Body] = []
    links = mech.links

    # -- links, in file order (a parent always comes before its children in redyn files,
    #    but do not rely on it: place recursively)
    def place(name: str) -> _Body:
        if name in bodies:
            return bodies[name]
        link = links[name]
        parent = place(link.parent) if link.parent is not None else None
        alpha = _link_angle(link, q0)
        origin = np.asarray(link.origin, float)
        row = _row(link) - (_row(links[link.parent]) if parent is not None else 0.0)
        offset = link.angle[1] - (links[link.parent].angle[1] if parent is not None else 0.0)
        host, pos2, rel = parent, origin, alpha - (parent.world_angle if parent else 0.0)
        joint = None
        if merge_rigid and np.all(np.abs(row) < _ROW_TOL):
            pass                                    # welded to its parent
        else:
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
        world = (np.asarray(origin, float) if parent is None
                 else parent.world_pos + _rot2(parent.world_angle) @ origin)
        b = _Body(name, _e3(pos2), rel, joint, link.body.mass, _e3(link.body.com),
                  link.body.inertia, world_pos=world, world_angle=alpha, parent=host)
        for pname, p in link.points.items():
            b.sites.append((f"{name}.{pname}", _e3(p)))
            b.geoms.append((np.concatenate([np.zeros(3), _e3(p)]), 0.02))
        if not link.points:
            b.geoms.append((np.concatenate([np.zeros(3), _e3(link.body.com)]), 0.02))
        (host.children if host is not None else roots).append(b)
        bodies[name] = b
        return b

    for name in links:
        place(name)

    # -- cylinders: barrel hinged at its pivot (on the frame, or on the link body that
    #    carries it), rod on a slide along the axis
    cyl_pos, _ = (np.array(x).ravel() for x in _cylinder_function(model)(q0, np.zeros(mech.n)))
    connects = []
    for k, (aname, act) in enumerate(mech.actuators.items()):
        local = np.asarray(act.barrel_pivot, float)
        if act.barrel_link is None:
            host, L, host_angle = None, local, 0.0
        else:
            if act.barrel_link not in bodies:
                raise InputError(f"cylinder '{aname}': barrel link '{act.barrel_link}' is "
                                 "not a link")
            host = bodies[act.barrel_link]
            L = host.world_pos + _rot2(host.world_angle) @ local
            host_angle = host.world_angle
        E = pts[f"{act.rod_eye[0]}.{act.rod_eye[1]}"]
        r = E - L
        theta, d = math.atan2(r[1], r[0]), float(np.linalg.norm(r))
        rel = theta - host_angle
        if abs(d - cyl_pos[2 * k + 1]) > 1e-9 or abs(_wrap(rel - cyl_pos[2 * k])) > 1e-9:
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
        barrel.children.append(rod)
        (host.children if host is not None else roots).append(barrel)
        bodies[barrel.name], bodies[rod.name] = barrel, rod
        connects.append((f"{aname}_eye", f"{aname}.rod_eye", f"{act.rod_eye[0]}.{act.rod_eye[1]}"))
    for lname, a, b in mech.loops:
        connects.append((f"loop_{lname}", a, b))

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
    B = rows
    layout = _Layout(roots, bodies, joints, connects, [], [j.name for j in basis],
                     np.linalg.inv(B), site_world)

    # -- extra freedoms: couple hinges redyn ties to q that no loop closes (fixed tendons)
    Jc = _constraint_jacobian(layout)
    V = _velocity_map(model, layout, q0)
    if np.max(np.abs(Jc @ V), initial=0.0) > 1e-8:
        raise ValueError("the MJCF constraints do not admit redyn's motion")
    nv = len(joints)
    index = {j.name: i for i, j in enumerate(joints)}
    rank = np.linalg.matrix_rank(Jc, tol=1e-9) if Jc.size else 0
    for j in hinges:
        if nv - rank <= mech.n:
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
    if nv - rank != mech.n:
        raise ValueError(f"the MJCF tree has {nv - rank} degrees of freedom, redyn {mech.n}")
    return layout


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
        else:                                           # slide along the parent's local Y
            ang = a.parent.world_angle if a.parent is not None else 0.0
            J[:, i] = [math.cos(ang), math.sin(ang)]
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
    V = np.zeros((len(layout.joints), n))
    names = list(model.mechanism.actuators)
    for i, j in enumerate(layout.joints):
        if j.role == "link":
            V[i] = j.row
    for k in range(n):
        e = np.zeros(n)
        e[k] = 1.0
        _, vel = (np.array(x).ravel() for x in _cylinder_function(model)(q, e))
        for i, j in enumerate(layout.joints):
            if j.actuator is not None:
                a = names.index(j.actuator)
                V[i, k] = vel[2 * a] if j.role == "swing" else vel[2 * a + 1]
    return V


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


# ----------------------------------------------------------------------------- XML
def _f(x: float) -> str:
    return repr(float(x)) if x != 0 else "0"


def _v(a) -> str:
    return " ".join(_f(x) for x in a)


def _quat(angle: float) -> str:
    return _v([math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0])


def _body_xml(parent: ET.Element, b: _Body) -> None:
    attrs = {"name": b.name, "pos": _v(b.pos)}
    if abs(b.angle) > 0:
        attrs["quat"] = _quat(b.angle)
    el = ET.SubElement(parent, "body", attrs)
    if b.joint is not None:
        axis = "1 0 0" if b.joint.kind == "hinge" else "0 1 0"
        ET.SubElement(el, "joint", {"name": b.joint.name, "type": b.joint.kind,
                                    "axis": axis, "ref": _f(b.joint.ref)})
    side = 0.5 * b.ixx + OUT_OF_PLANE_FLOOR
    ET.SubElement(el, "inertial", {"pos": _v(b.com), "mass": _f(b.mass),
                                   "diaginertia": _v([b.ixx, side, side])})
    for fromto, radius in b.geoms:
        if np.linalg.norm(fromto[3:] - fromto[:3]) > 1e-9:
            ET.SubElement(el, "geom", {"type": "capsule", "fromto": _v(fromto),
                                       "size": _f(radius)})
    for sname, p in b.sites:
        ET.SubElement(el, "site", {"name": sname, "pos": _v(p), "size": "0.03"})
    for c in b.children:
        _body_xml(el, c)


def to_mjcf(model, *, merge_rigid: bool = True) -> str:
    """The MJCF text (a ``<mujoco>`` document) of a redyn model (a Model or its name).

    ``merge_rigid=False`` keeps a joint for every link and ties the links that redyn moves
    rigidly together by fixed-tendon equalities instead (a check of that general path)."""
    model = as_model(model)
    mech = model.mechanism
    lay = cached_layout(model, merge_rigid)
    root = ET.Element("mujoco", {"model": mech.name})
    root.append(ET.Comment(
        f" generated by redyn.export.mjcf from {Path(mech.source).name}: {mech.title}. "
        "Units SI, angles rad; plane O-YZ, hinge axes +X. qpos0 = the reference "
        "configuration; hinge qpos = link angle relative to its parent, slide qpos = d; "
        "motor ctrl = cylinder force (N, + extends). Constraints: solimp 0.9999 (MuJoCo's "
        "maximum), solref 2 timesteps, Newton to 1e-15; the loops' softness then follows "
        "body_invweight0, which MJCF cannot set: redyn.export.mjcf.load_mujoco scales it by "
        f"{INVWEIGHT_SCALE:g} for accelerations within ~1e-8 of redyn's. "))
    ET.SubElement(root, "compiler", {"angle": "radian", "autolimits": "true",
                                     "inertiafromgeom": "false"})
    opt = ET.SubElement(root, "option", {
        "timestep": _f(TIMESTEP), "gravity": _v([0, 0, -mech.gravity]),
        "integrator": "implicitfast", "cone": "elliptic", "jacobian": "dense",
        "solver": "Newton", "iterations": "1000", "tolerance": "1e-15",
        "ls_iterations": "100", "ls_tolerance": "1e-15", "noslip_iterations": "0"})
    ET.SubElement(opt, "flag", {"contact": "disable", "frictionloss": "disable"})
    default = ET.SubElement(root, "default")
    ET.SubElement(default, "joint", {"damping": "0", "armature": "0", "frictionloss": "0",
                                     "stiffness": "0", "limited": "false"})
    ET.SubElement(default, "geom", {"contype": "0", "conaffinity": "0", "group": "1",
                                    "rgba": "0.6 0.6 0.7 1"})
    ET.SubElement(default, "site", {"group": "2"})
    ET.SubElement(default, "equality", {"solref": _v(SOLREF), "solimp": _v(SOLIMP)})
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", {"pos": "5 0 5", "dir": "-1 0 -1"})
    for b in lay.roots:
        _body_xml(world, b)
    if lay.couplings:
        tendon = ET.SubElement(root, "tendon")
        for name, terms in lay.couplings:
            fx = ET.SubElement(tendon, "fixed", {"name": name})
            for jn, coef in terms:
                ET.SubElement(fx, "joint", {"joint": jn, "coef": _f(coef)})
    eq = ET.SubElement(root, "equality")
    for name, a, b in lay.connects:
        ET.SubElement(eq, "connect", {"name": name, "site1": a, "site2": b})
    for name, _ in lay.couplings:
        ET.SubElement(eq, "tendon", {"name": name, "tendon1": name})
    act = ET.SubElement(root, "actuator")
    for aname in mech.actuators:
        ET.SubElement(act, "motor", {"name": aname, "joint": f"{aname}_stroke", "gear": "1",
                                     "ctrllimited": "false"})
    key = ET.SubElement(root, "keyframe")
    ET.SubElement(key, "key", {"name": "reference", "qpos": _v([j.ref for j in lay.joints]),
                               "ctrl": _v(np.zeros(mech.n_act))})
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode") + "\n"


def write_mjcf(model, path, overwrite: bool = False) -> Path:
    """Write ``to_mjcf(model)`` to ``path``; never replaces a file unless ``overwrite``."""
    return write_text(path, to_mjcf(model), overwrite)
