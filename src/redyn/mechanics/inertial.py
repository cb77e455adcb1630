"""The inertial parameters of a machine: names, values, and the standard linear form π.

Every body's mass properties are named parameters, like the hydraulic ones, by the path
of their field in the model file (docs/model-format.md):

* a link or dyad body ``[links.NAME]``: "links.NAME.mass" (kg), "links.NAME.com_x",
  "links.NAME.com_y" (m, in the link's frame as the file gives it) and "links.NAME.inertia"
  (kg m², about the com);
* a cylinder's barrel and rod ``[actuators.NAME] barrel = {...}``: "NAME.barrel.mass",
  "NAME.barrel.com" (m along the axis from its own pin), "NAME.barrel.inertia", and the
  same for "NAME.rod";
* the payload ``[payload]``: "payload.mass" (kg), "payload.com_x", "payload.com_y" (m, in
  the frame of the body that carries it).

The standard linear parametrization (the robotics literature's; the dynamics are linear
in it) has four numbers per body, in the order of ``body_names``:

    π_body = [m, m c_x, m c_y, I_O]           (kg, kg m, kg m, kg m²)

with c the com in the body's file frame (a cylinder part: c = (com, 0) along its axis
from its pin, the rod's towards the barrel) and I_O = I_c + m |c|² the inertia about the
frame's origin; the payload is a body of its own (a point mass: I_O = m |c|²).

A slewing machine (``Mechanism.slew``, mechanics/plane.py) has every 3-D field too (the
lateral com offsets, the full tensors, the carriage, a cylinder part's inertia_axial) and
the spatial parametrization of ten numbers per body: mechanics/inertial_spatial.py, which
the functions here hand a slewing machine to.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from redyn.mechanics import inertial_spatial as spatial
from redyn.mechanics.inertial_bodies import body_of, frame_shift, rigid_bodies  # noqa: F401
from redyn.mechanics.mechanism import Mechanism

PAYLOAD = "payload"
LINK_FIELDS = ("mass", "com_x", "com_y", "inertia")
PART_FIELDS = ("mass", "com", "inertia")
PAYLOAD_FIELDS = ("mass", "com_x", "com_y")
STANDARD = ("m", "mc_x", "mc_y", "I_O")
UNITS = {"com_z": "m", "inertia_axial": "kg m^2", "mc_z": "kg m",
         **{f"inertia_{k}": "kg m^2" for k in ("xx", "yy", "xy", "xz", "yz")},
         **{f"I_{k}": "kg m^2" for k in ("xx", "yy", "zz", "xy", "xz", "yz")},
         "mass": "kg", "com": "m", "com_x": "m", "com_y": "m", "inertia": "kg m^2",
         "m": "kg", "mc_x": "kg m", "mc_y": "kg m", "I_O": "kg m^2"}


def body_names(mech: Mechanism) -> list[str]:
    """The bodies of π in order (parameter prefixes), the payload last if declared."""
    if mech.slew is not None:
        return spatial.body_names(mech)
    return [p for _, p in rigid_bodies(mech)] + ([PAYLOAD] if mech.payload else [])


def inertial_parameters(mech: Mechanism) -> dict[str, float]:
    """The inertial parameters by name with the model file's values (SI), in the order
    of the bodies (``rigid_bodies``), the payload's last."""
    if mech.slew is not None:
        return spatial.inertial_parameters(mech)
    out: dict[str, float] = {}
    for body, prefix in rigid_bodies(mech):
        if body.endswith((".barrel", ".rod")):
            act, part = body.rsplit(".", 1)
            b = getattr(mech.cylinders[act], part)
            out.update({f"{prefix}.mass": b.mass, f"{prefix}.com": b.com,
                        f"{prefix}.inertia": b.inertia})
        else:
            b = body_of(mech, body)
            c = np.asarray(b.com, float) + frame_shift(mech, body)
            out.update({f"{prefix}.mass": b.mass, f"{prefix}.com_x": c[0],
                        f"{prefix}.com_y": c[1], f"{prefix}.inertia": b.inertia})
    if mech.payload is not None:
        pl = mech.payload
        out.update({"payload.mass": pl.mass, "payload.com_x": pl.com[0],
                    "payload.com_y": pl.com[1]})
    return {k: float(v) for k, v in out.items()}


def check_values(mech: Mechanism, values: Mapping[str, float]) -> None:
    """InputError for inertial values the model file refuses: a slewing machine's tensors
    (``inertial_spatial.check_tensors``: a link's positive definite); a link's mass > 0
    and the planar moments ≥ 0 are checked one by one (``mechanism.admissible_parameter``)."""
    if mech.slew is not None:
        spatial.check_tensors(mech, values)


def is_inertial(name: str) -> bool:
    """True for the name of an inertial parameter (of any machine, planar or slewing)."""
    head, _, kind = name.rpartition(".")
    return (name.startswith(("links.", "payload.")) and kind in spatial.LINK_FIELDS) or (
        head.endswith((".barrel", ".rod")) and kind in spatial.PART_FIELDS)


def build_arguments(mech: Mechanism, values: Mapping[str, object]):
    """({engine body: (mass, inertia about the com, com)}, payload (body, mass, inertia,
    com (2,)) or None) for ``symbolic.build`` from inertial parameters by name (numbers or CasADi
    symbols; missing names keep the file's values). A link's com is turned to the
    engine's frame; a cylinder part's com is its distance along the axis."""
    if mech.slew is not None:
        return spatial.build_arguments(mech, values)
    v = {**inertial_parameters(mech), **values}
    bodies = {}
    for body, prefix in rigid_bodies(mech):
        if body.endswith((".barrel", ".rod")):
            com = v[f"{prefix}.com"]
        else:
            s = frame_shift(mech, body)
            com = (v[f"{prefix}.com_x"] - s[0], v[f"{prefix}.com_y"] - s[1])
        bodies[body] = (v[f"{prefix}.mass"], v[f"{prefix}.inertia"], com)
    payload = None
    if mech.payload is not None:     # "payload.inertia" (about its com) only from π
        s = frame_shift(mech, mech.payload.body)
        payload = (mech.payload.body, v["payload.mass"], v.get("payload.inertia", 0.0),
                   (v["payload.com_x"] - s[0], v["payload.com_y"] - s[1]))
    return bodies, payload


def standard_names(mech: Mechanism) -> list[str]:
    """Names of π: "links.boom.m", "links.boom.mc_x", "links.boom.mc_y", "links.boom.I_O", ..."""
    if mech.slew is not None:
        return spatial.standard_names(mech)
    return [f"{b}.{k}" for b in body_names(mech) for k in STANDARD]


def standard_parameters(mech: Mechanism, values: Mapping[str, float] | None = None) -> np.ndarray:
    """π (4 per body) from inertial parameters by name (default: the file's values)."""
    if mech.slew is not None:
        return spatial.standard_parameters(mech, values)
    v = {**inertial_parameters(mech), **(values or {})}
    out = []
    for prefix in body_names(mech):
        m = v[f"{prefix}.mass"]
        if prefix == PAYLOAD:
            c, inertia = (v["payload.com_x"], v["payload.com_y"]), 0.0
        elif prefix.startswith("links."):
            c, inertia = (v[f"{prefix}.com_x"], v[f"{prefix}.com_y"]), v[f"{prefix}.inertia"]
        else:
            c, inertia = (v[f"{prefix}.com"], 0.0), v[f"{prefix}.inertia"]
        out += [m, m * c[0], m * c[1], inertia + m * (c[0] ** 2 + c[1] ** 2)]
    return np.array(out, float)


def from_standard(mech: Mechanism, pi) -> dict:
    """Inertial parameters by name from π (numbers or CasADi symbols): the inverse of
    ``standard_parameters`` (com = mc / m, I_c = I_O − m |c|²; the payload's I_c as
    "payload.inertia", which only the regressor uses: the run-time payload is a point
    mass). Masses must be nonzero."""
    out = {}
    for j, prefix in enumerate(body_names(mech)):
        m, mx, my, io = (pi[4 * j + k] for k in range(4))
        cx, cy = mx / m, my / m
        if prefix == PAYLOAD:
            out.update({"payload.mass": m, "payload.com_x": cx, "payload.com_y": cy,
                        "payload.inertia": io - m * (cx * cx + cy * cy)})
        elif prefix.startswith("links."):
            out.update({f"{prefix}.mass": m, f"{prefix}.com_x": cx, f"{prefix}.com_y": cy,
                        f"{prefix}.inertia": io - m * (cx * cx + cy * cy)})
        else:
            out.update({f"{prefix}.mass": m, f"{prefix}.com": cx,
                        f"{prefix}.inertia": io - m * cx * cx})
    return out
