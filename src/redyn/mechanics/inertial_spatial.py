"""The inertial parameters of a slewing machine (issue 24 on issue 26's machines): every
3-D field of the model file by name, and the spatial linear parametrization π.

The names follow the model file's fields (docs/model-format.md, "Slewing machines"):

* a front link or dyad body ``[links.NAME]``: "links.NAME.mass" (kg), "links.NAME.com_x",
  "links.NAME.com_y", "links.NAME.com_z" (m, in the link's frame; z the lateral offset
  along the plane normal n), "links.NAME.inertia" (I_zz, the moment about n, kg m²) and
  the other entries of its tensor about the com "links.NAME.inertia_xx", "…_yy", "…_xy",
  "…_xz", "…_yz" (a body given only a planar moment: 0);
* the carriage ``[links.CARRIAGE]`` likewise, in the carriage frame U (z_U the slew axis
  when it is vertical: "links.CARRIAGE.inertia" is the moment about it);
* a cylinder's barrel and rod: "NAME.barrel.mass", ".com", ".inertia" (about the
  transverse axes) and ".inertia_axial" (about its axis), the same for ".rod";
* the payload: "payload.mass", "payload.com_x", "payload.com_y", "payload.com_z" (m, the
  carrying body's frame; a point mass).

The standard spatial parametrization has ten numbers per body, in the order of
``body_names`` (the carriage first):

    π_body = [m, m c_x, m c_y, m c_z, I_xx, I_yy, I_zz, I_xy, I_xz, I_yz]
                                                      (kg, kg m ×3, kg m² ×6)

with c the com in the body's frame and I = I_c + m (|c|² 1 − c cᵀ) the tensor about the
frame's origin (entries of the tensor, not products of inertia). The frames: a link's and
the payload's the file's; the carriage's U; a barrel's at its base pin with x along the
axis towards the eye, a rod's at the eye with x towards the barrel, z = n for both. The
kinetic and potential energies are linear in π (ω·(I ω), v·(m c × ω), m |v|²), so are
M, C q̇ and G: the regressor of mechanics/regressor.py.
"""

from __future__ import annotations

from typing import Mapping

import casadi as ca
import numpy as np

from redyn.mechanics.inertial_bodies import body_of, frame_shift, rigid_bodies
from redyn.mechanics.mechanism import Mechanism

PAYLOAD = "payload"
#: The tensor entries (row, column) by the suffix of their name.
ENTRIES = {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}
LINK_FIELDS = ("mass", "com_x", "com_y", "com_z", "inertia", "inertia_xx", "inertia_yy",
               "inertia_xy", "inertia_xz", "inertia_yz")
PART_FIELDS = ("mass", "com", "inertia", "inertia_axial")
PAYLOAD_FIELDS = ("mass", "com_x", "com_y", "com_z")
STANDARD = ("m", "mc_x", "mc_y", "mc_z", "I_xx", "I_yy", "I_zz", "I_xy", "I_xz", "I_yz")


def bodies(mech: Mechanism) -> list[tuple[str, str]]:
    """(engine body name, parameter prefix): the carriage, then ``rigid_bodies``."""
    return [(mech.slew.carriage, f"links.{mech.slew.carriage}")] + rigid_bodies(mech)


def body_names(mech: Mechanism) -> list[str]:
    """The bodies of π in order (parameter prefixes), the payload last if declared."""
    return [p for _, p in bodies(mech)] + ([PAYLOAD] if mech.payload else [])


def _tensor_fields(prefix: str, T) -> dict:
    T = np.asarray(T, float)
    out = {f"{prefix}.inertia": T[2, 2]}
    out.update({f"{prefix}.inertia_{k}": T[ij] for k, ij in ENTRIES.items() if k != "zz"})
    return out


def inertial_parameters(mech: Mechanism) -> dict[str, float]:
    """The inertial parameters by name with the model file's values (SI), in the order of
    ``bodies``, the payload's last."""
    out: dict[str, float] = {}
    for body, prefix in bodies(mech):
        if body == mech.slew.carriage:
            rb = mech.slew.body
            c, T = np.asarray(rb.com, float), rb.inertia
        elif body.endswith((".barrel", ".rod")):
            act, part = body.rsplit(".", 1)
            b = getattr(mech.cylinders[act], part)
            out.update({f"{prefix}.mass": b.mass, f"{prefix}.com": b.com,
                        f"{prefix}.inertia": b.inertia,
                        f"{prefix}.inertia_axial": b.inertia_axial})
            continue
        else:
            b = body_of(mech, body)
            c = np.append(np.asarray(b.com, float) + frame_shift(mech, body), b.lateral)
            T = (np.diag([0.0, 0.0, b.inertia]) if b.tensor is None
                 else np.array(b.tensor, float))
            rb = b
        out.update({f"{prefix}.mass": rb.mass, f"{prefix}.com_x": c[0],
                    f"{prefix}.com_y": c[1], f"{prefix}.com_z": c[2]})
        out.update(_tensor_fields(prefix, T))
    if mech.payload is not None:
        pl = mech.payload
        out.update({"payload.mass": pl.mass, "payload.com_x": pl.com[0],
                    "payload.com_y": pl.com[1], "payload.com_z": pl.lateral})
    return {k: float(v) for k, v in out.items()}


def _matrix(entries) -> ca.SX:
    """A symmetric 3 × 3 SX from {"xx": ..., "yy": ..., ...} (numbers or SX)."""
    T = ca.SX.zeros(3, 3)
    for k, (i, j) in ENTRIES.items():
        T[i, j] = T[j, i] = entries[k]
    return T


def _named_tensor(v: Mapping, prefix: str) -> ca.SX:
    return _matrix({k: v[f"{prefix}.inertia" if k == "zz" else f"{prefix}.inertia_{k}"]
                    for k in ENTRIES})


def link_tensors(mech: Mechanism, values: Mapping[str, object]) -> list[tuple[str, ca.SX]]:
    """(parameter prefix, inertia tensor (3, 3) about the com, kg m^2) of each link of a
    slewing machine (the carriage first; a cylinder part's diagonal tensor left out), from
    inertial parameters by name (numbers or CasADi symbols; missing names keep the file's
    values)."""
    v = {**inertial_parameters(mech), **values}
    return [(prefix, _named_tensor(v, prefix)) for body, prefix in bodies(mech)
            if not body.endswith((".barrel", ".rod"))]


def build_arguments(mech: Mechanism, values: Mapping[str, object]):
    """({engine body: (mass, tensor (3, 3) about the com, com)}, payload (body, mass, 0,
    com (3,)) or None) for ``symbolic.build`` from inertial parameters by name (numbers or
    CasADi symbols; missing names keep the file's values): a link's com (3,) in the
    engine's frame (x, y, lateral), the carriage's (3,) in U, a cylinder part's its
    distance along the axis."""
    v = {**inertial_parameters(mech), **values}
    out = {}
    for body, prefix in bodies(mech):
        if body.endswith((".barrel", ".rod")):
            I, axial = v[f"{prefix}.inertia"], v[f"{prefix}.inertia_axial"]
            out[body] = (v[f"{prefix}.mass"], _matrix({"xx": axial, "yy": I, "zz": I,
                                                       "xy": 0, "xz": 0, "yz": 0}),
                         v[f"{prefix}.com"])
            continue
        s = np.zeros(2) if body == mech.slew.carriage else frame_shift(mech, body)
        com = (v[f"{prefix}.com_x"] - s[0], v[f"{prefix}.com_y"] - s[1], v[f"{prefix}.com_z"])
        out[body] = (v[f"{prefix}.mass"], _named_tensor(v, prefix), com)
    payload = None
    if mech.payload is not None:
        s = frame_shift(mech, mech.payload.body)
        payload = (mech.payload.body, v["payload.mass"], 0.0,
                   (v["payload.com_x"] - s[0], v["payload.com_y"] - s[1], v["payload.com_z"]))
    return out, payload


def standard_names(mech: Mechanism) -> list[str]:
    """Names of π: "links.carriage.m", "links.carriage.mc_x", ..., "payload.I_yz"."""
    return [f"{b}.{k}" for b in body_names(mech) for k in STANDARD]


def _about_origin(m, c, Ic) -> np.ndarray:
    """The 10 numbers of one body from its mass, com (3,) and tensor (3, 3) about the com."""
    c, Ic = np.asarray(c, float), np.asarray(Ic, float)
    I = Ic + m * (c @ c * np.eye(3) - np.outer(c, c))
    return np.concatenate([[m], m * c, [I[ij] for ij in ENTRIES.values()]])


def standard_parameters(mech: Mechanism, values: Mapping[str, float] | None = None) -> np.ndarray:
    """π (10 per body) from inertial parameters by name (default: the file's values)."""
    v = {**inertial_parameters(mech), **(values or {})}
    out = []
    for prefix in body_names(mech):
        m = v[f"{prefix}.mass"]
        if prefix == PAYLOAD:
            c, Ic = [v[f"payload.com_{k}"] for k in "xyz"], np.zeros((3, 3))
        elif prefix.startswith("links."):
            c = [v[f"{prefix}.com_{k}"] for k in "xyz"]
            Ic = np.array(ca.DM(_named_tensor(v, prefix)))
        else:
            I = v[f"{prefix}.inertia"]
            c, Ic = [v[f"{prefix}.com"], 0.0, 0.0], np.diag([v[f"{prefix}.inertia_axial"], I, I])
        out.append(_about_origin(m, c, Ic))
    return np.concatenate(out)


def standard_bodies(mech: Mechanism, pi):
    """(bodies, payload) for ``symbolic.build`` from π (numbers or SX, nonzero masses):
    per body m, c = m c / m, I_c = I − m (|c|² 1 − c cᵀ), every body with a general com
    (3,) and tensor (a cylinder part's com (along, across, n) in its frame); the payload
    with its tensor (which only π gives: the run-time payload is a point mass)."""
    out, payload = {}, None
    names = dict(bodies(mech))
    for j, prefix in enumerate(body_names(mech)):
        p = [pi[10 * j + k] for k in range(10)]
        m = p[0]
        c = [p[1] / m, p[2] / m, p[3] / m]
        I = _matrix(dict(zip(ENTRIES, p[4:])))
        cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
        Ic = I - m * (cc * ca.SX.eye(3) - ca.mtimes(ca.vertcat(*c), ca.vertcat(*c).T))
        if prefix == PAYLOAD:
            s = frame_shift(mech, mech.payload.body)
            payload = (mech.payload.body, m, Ic, (c[0] - s[0], c[1] - s[1], c[2]))
            continue
        body = next(b for b, q in names.items() if q == prefix)
        s = (frame_shift(mech, body) if prefix.startswith("links.") and
             body != mech.slew.carriage else np.zeros(2))
        out[body] = (m, Ic, ca.vertcat(c[0] - s[0], c[1] - s[1], c[2]))
    return out, payload


def check_tensors(mech: Mechanism, values: Mapping[str, float]) -> None:
    """InputError naming the parameters of a body whose tensor about its com violates
    the triangle inequality or is not positive definite (a link's, as its model file
    requires: io/spatial.py ``tensor``) or semidefinite (a cylinder part's, which may be
    massless) — no rigid body has it."""
    from redyn.errors import InputError
    v = {**inertial_parameters(mech), **values}
    for body, prefix in bodies(mech):
        part = body.endswith((".barrel", ".rod"))
        if part:
            I, axial = v[f"{prefix}.inertia"], v[f"{prefix}.inertia_axial"]
            T, names = np.diag([axial, I, I]), f"{prefix}.inertia, {prefix}.inertia_axial"
        else:
            T = np.array(ca.DM(_named_tensor(v, prefix)))
            names = f"{prefix}.inertia, {prefix}.inertia_xx, ... {prefix}.inertia_yz"
        moments = np.linalg.eigvalsh(T)
        definite = moments[0] >= 0 if part else moments[0] > 1e-9 * (np.max(np.abs(T)) or 1.0)
        if not definite or moments[0] + moments[1] < moments[2] * (1 - 1e-9):
            need = "positive semidefinite" if part else "positive definite (as the file's)"
            raise InputError(f"the inertia tensor of '{prefix}' ({names}) has principal "
                             f"moments {', '.join(f'{x:.6g}' for x in moments)} kg m^2: "
                             f"not {need} or not obeying the triangle inequality, which "
                             "no rigid body has")


def unit_parameters(mech: Mechanism) -> np.ndarray:
    """π with every mass 1 kg, com at the frame origin, I = 1 (identity): all finite."""
    return np.tile([1.0, 0, 0, 0, 1, 1, 1, 0, 0, 0], len(body_names(mech)))
