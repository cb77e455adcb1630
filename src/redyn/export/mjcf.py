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
* every RRR dyad (a four-bar's rocker and coupler, a Z-bar's bell crank and tilt link) is
  two bodies, each hinged at its outer pin on the body that carries it, with the inner pin
  closed by a connect between the two (``export/mjcf_layout.py``);
* every cylinder is a barrel body hinged at its pivot plus a rod body on a slide joint
  along the cylinder axis (slide qpos = pin-to-pin length d); the barrel is a root body
  for a pivot on the frame, or a child of the link or dyad body that carries the pivot (the
  excavator's arm cylinder on the boom); the rod eye is closed onto its body's point by a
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
for a pivot on the frame), dyad hinge qpos = the dyad body's angle relative to its host's,
slide qpos = d (m).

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

``joint_state(model, layout, q, qdot)`` gives every joint's value and rate at redyn's
(q, q̇); tests/mujoco_runtime.py maps them onto (qpos, qvel) and MuJoCo's qacc back to q̈.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from redyn.export.mjcf_layout import (  # noqa: F401  (re-exported for tests/mujoco_runtime)
    _Body,
    _Layout,
    _wrap,
    cached_layout,
    joint_state,
    layout_for,
    slew_joint,
)
from redyn.io.files import write_text
from redyn.io.load import as_model

PAYLOAD_NOTE = " the [payload] is the body "   # + its name: how describe_mjcf knows it
MASSLESS_NOTE = " massless parts written with "
TIMESTEP = 1e-4
SOLREF = (2 * TIMESTEP, 1.0)
SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
INVWEIGHT_SCALE = 1e-10     # load_mujoco: scale of body_invweight0 (constraint softness)
#: The same for a slewing machine (measured on the slewing excavator at 10 states: q̈
#: within 4.4e-10 of redyn's at 1e-8, 3.3e-8 at 1e-10 and below; the exact KKT: 3e-14).
SLEWING_INVWEIGHT_SCALE = 1e-8


def invweight_scale(model) -> float:
    """The body_invweight0 scale of ``load_mujoco`` for this model (see the notes)."""
    return SLEWING_INVWEIGHT_SCALE if model.mechanism.slew is not None else INVWEIGHT_SCALE
OUT_OF_PLANE_FLOOR = 1e-9   # kg m², added to the lamina's out-of-plane moments
#: A massless part (a cylinder's barrel or rod of mass 0, a link of inertia 0) is written
#: with this mass (kg) and planar inertia (kg m²): MuJoCo refuses moving bodies whose mass
#: or inertia lies below mjMINVAL (1e-15), and a body near that bound would make its
#: constraint's regulariser (∝ 1/mass) swamp the loop it closes. A milligram changes q̈
#: of the machines by less than 1e-8 relative (tests/test_mjcf_massless.py).
MASSLESS_MASS = 1e-6
MASSLESS_INERTIA = 1e-9


# ----------------------------------------------------------------------------- XML
def _f(x: float) -> str:
    return repr(float(x)) if x != 0 else "0"


def _v(a) -> str:
    return " ".join(_f(x) for x in a)


def _quat(angle: float) -> str:
    return _v([math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0])


def _matrix_quat(R) -> str:
    """The unit quaternion (w, x, y, z) of a rotation matrix (3, 3)."""
    R = np.asarray(R, float)
    w = math.sqrt(max(0.0, 1 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    x = math.copysign(math.sqrt(max(0.0, 1 + R[0, 0] - R[1, 1] - R[2, 2])) / 2, R[2, 1] - R[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1 - R[0, 0] + R[1, 1] - R[2, 2])) / 2, R[0, 2] - R[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1 - R[0, 0] - R[1, 1] + R[2, 2])) / 2, R[1, 0] - R[0, 1])
    return _v([w, x, y, z])


def _is_frame(b: _Body) -> bool:
    """A massless welded frame (a slewing machine's front plane): no <inertial>, MuJoCo
    merges it into its parent."""
    return b.joint is None and b.mass == 0 and b.ixx == 0 and b.tensor is None


def _inertial(el: ET.Element, b: _Body) -> None:
    """The body's <inertial>: its full tensor (a slewing machine's bodies), or the planar
    lamina's moments (module notes); massless parts with MASSLESS_MASS and
    MASSLESS_INERTIA (MuJoCo refuses moving bodies below mjMINVAL); none for a massless
    welded frame."""
    if _is_frame(b):
        return
    mass = max(b.mass, MASSLESS_MASS)
    if b.tensor is not None:
        T = np.array(b.tensor, float)
        if not np.any(T):
            T = np.eye(3) * MASSLESS_INERTIA
        if np.allclose(T, np.diag(np.diag(T)), rtol=0, atol=0):
            inertia = {"diaginertia": _v(np.diag(T))}
        else:
            inertia = {"fullinertia": _v([T[0, 0], T[1, 1], T[2, 2], T[0, 1], T[0, 2], T[1, 2]])}
        ET.SubElement(el, "inertial", {"pos": _v(b.com), "mass": _f(mass), **inertia})
        return
    ixx = max(b.ixx, MASSLESS_INERTIA)
    side = 0.5 * ixx + OUT_OF_PLANE_FLOOR
    ET.SubElement(el, "inertial", {"pos": _v(b.com), "mass": _f(mass),
                                   "diaginertia": _v([ixx, side, side])})


def _body_xml(parent: ET.Element, b: _Body) -> None:
    attrs = {"name": b.name, "pos": _v(b.pos)}
    if b.rotation is not None:
        attrs["quat"] = _matrix_quat(b.rotation)
    elif abs(b.angle) > 0:
        attrs["quat"] = _quat(b.angle)
    el = ET.SubElement(parent, "body", attrs)
    if b.joint is not None:
        axis = (_v(b.axis) if b.axis is not None else
                "1 0 0" if b.joint.kind == "hinge" else "0 1 0")
        ET.SubElement(el, "joint", {"name": b.joint.name, "type": b.joint.kind,
                                    "axis": axis, "ref": _f(b.joint.ref)})
    _inertial(el, b)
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
        "motor ctrl = cylinder force (N, + extends)"
        + ("" if mech.slew is None else
           f"; slewing: the plane's tree on the welded body front_plane, on the carriage "
           f"hinged ({slew_joint(mech)}) about the slew axis, 3-D base frame Z up, its motor "
           "ctrl the slew torque (N m), full inertia tensors")
        + ". Constraints: solimp 0.9999 (MuJoCo's "
        "maximum), solref 2 timesteps, Newton to 1e-15; the loops' softness then follows "
        "body_invweight0, which MJCF cannot set: redyn.export.mjcf.load_mujoco scales it by "
        f"{invweight_scale(model):g} for accelerations within ~1e-8 of redyn's. "))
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
    light = [b.name for b in _walk(lay.roots) if b.mass < MASSLESS_MASS and not _is_frame(b)]
    if lay.payload is not None:
        root.append(ET.Comment(f"{PAYLOAD_NOTE}{lay.payload} "))
    if light:
        root.append(ET.Comment(
            f"{MASSLESS_NOTE}{MASSLESS_MASS:g} kg and {MASSLESS_INERTIA:g} kg m^2 "
            f"(MuJoCo refuses moving bodies below mjMINVAL): {', '.join(light)} "))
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
        joint = slew_joint(mech) if aname not in mech.cylinders else f"{aname}_stroke"
        ET.SubElement(act, "motor", {"name": aname, "joint": joint, "gear": "1",
                                     "ctrllimited": "false"})
    key = ET.SubElement(root, "keyframe")
    ET.SubElement(key, "key", {"name": "reference", "qpos": _v([j.ref for j in lay.joints]),
                               "ctrl": _v(np.zeros(mech.n_act))})
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode") + "\n"


def _walk(bodies):
    for b in bodies:
        yield b
        yield from _walk(b.children)


def describe_mjcf(text: str) -> str:
    """What an MJCF text of ``to_mjcf`` holds, counted in the XML itself: bodies (links,
    dyad bodies, cylinder barrels and rods) and the loops closed by connect equalities;
    the payload's body and the massless parts by the notes ``to_mjcf`` writes (exact: a
    link may be called ``payload_frame``)."""
    root = ET.fromstring(text, ET.XMLParser(target=ET.TreeBuilder(insert_comments=True)))
    notes = [c.text or "" for c in root if c.tag is ET.Comment]
    bodies = [b.get("name") for b in root.iter("body")]
    cylinders = [m.get("name") for m in root.iter("motor")
                 if m.get("joint") == f"{m.get('name')}_stroke"]
    parts = {f"{a}_{p}" for a in cylinders for p in ("barrel", "rod")}
    cyl = sum(n in parts for n in bodies)      # by the motors' names: a link may be a tie_rod
    marked = {n[len(PAYLOAD_NOTE):].strip() for n in notes if n.startswith(PAYLOAD_NOTE)}
    payload = sum(n in marked for n in bodies)
    connects = [c.get("name") for c in root.iter("connect")]
    eye_names = {f"{a}_eye" for a in cylinders}
    eyes = sum(n in eye_names for n in connects)
    loops = sum(n.startswith("loop_") for n in connects)
    dyads = len(connects) - eyes - loops
    tendon = root.find("tendon")
    ties = 0 if tendon is None else len(tendon)
    light = any(n.startswith(MASSLESS_NOTE) for n in notes)
    return (f"{len(bodies)} bodies ({len(bodies) - cyl - payload} links and dyad bodies, "
            f"{cyl} cylinder barrels and rods" + (", the payload" if payload else "") + "), "
            f"{len(connects)} closed loop(s) as connect "
            f"equalities ({loops} parallelogram or redundant link, {dyads} dyad, {eyes} "
            f"cylinder rod eye)" + (f", {ties} rigid couplings as tendons" if ties else "")
            + (f"; massless parts given {MASSLESS_MASS:g} kg" if light else ""))


def write_mjcf(model, path, overwrite: bool = False) -> Path:
    """Write ``to_mjcf(model)`` to ``path``; never replaces a file unless ``overwrite``."""
    return write_text(path, to_mjcf(model), overwrite)
