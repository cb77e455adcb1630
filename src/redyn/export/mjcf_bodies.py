"""The bodies of the MJCF tree (``export/mjcf_layout.py`` builds it): joints, bodies with
their sites and geoms, the planar helpers they share, and a stage's body on its dyad body
(mechanics/stage.py)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class _Joint:
    name: str
    kind: str                       # "hinge" or "slide"
    ref: float                      # joint value at the reference configuration
    row: np.ndarray | None = None   # link hinge: relative angle = row · q + offset
    offset: float = 0.0
    actuator: str | None = None     # cylinder joints: the actuator's name
    role: str = ""                  # "link", "dyad", "swing", "stroke"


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
    shift: np.ndarray = field(default_factory=lambda: np.zeros(2))  # (2,) m, see above
    # 3-D (a slewing machine): the full tensor (3, 3) about the com in the body frame, the
    # body's orientation as a rotation matrix (3, 3) in its parent, the joint's axis (3,)
    tensor: np.ndarray | None = None
    rotation: np.ndarray | None = None
    axis: np.ndarray | None = None


def _rot2(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


def _e3(p2) -> np.ndarray:
    return np.array([0.0, float(p2[0]), float(p2[1])])


def _plane_tensor(T) -> np.ndarray | None:
    """A body tensor (3, 3) in (x, y, z = n) as the MJCF body frame's (n, x, y), or None."""
    if T is None:
        return None
    P = np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0]])
    return P @ np.asarray(T, float) @ P.T


def _body_3d(b: "_Body", body) -> None:
    """A link's or dyad body's 3-D data (lateral com, tensor) on its MJCF body."""
    if body.tensor is not None or body.lateral:
        b.com = b.com + np.array([body.lateral, 0.0, 0.0])
        T = body.tensor if body.tensor is not None else np.diag([0.0, 0.0, body.inertia])
        b.tensor = _plane_tensor(T)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _add_points(b: _Body, name: str, points, shift) -> None:
    for pname, p in points.items():
        b.sites.append((f"{name}.{pname}", _e3(np.asarray(p, float) - shift)))
        b.geoms.append((np.concatenate([np.zeros(3), _e3(np.asarray(p, float) - shift)]), 0.02))


def place_stage(model, st, bodies, pts, angle) -> None:
    """A stage (mechanics/stage.py) on its dyad body: a slide along its x axis (value
    q[c], m) or a hinge at its pin (value q[c] + offset, rad), a link joint of row e_c, or
    no joint (welded); its frame the file's moved to its point on the line (or its pin)."""
    mech = model.mechanism
    body = st.bodies[0]
    shift = np.asarray(body.points[st.own_point], float)
    world, alpha = pts[f"{body.name}.{st.own_point}"], float(angle[body.name])
    parent = bodies[st.host]
    pos2 = _rot2(-parent.world_angle) @ (world - parent.world_pos)
    rel = alpha - parent.world_angle
    joint = None                                 # welded ("W"): rigid on its host
    if st.joint != "W":
        row = np.zeros(mech.n)
        row[st.coordinate] = 1.0
        value = float(mech.q_reference[st.coordinate]) + st.offset
        joint = _Joint(body.name, "slide" if st.joint == "P" else "hinge",
                       value if st.joint == "P" else value + _wrap(rel - value), row,
                       st.offset, role="link")
    b = _Body(body.name, _e3(pos2), rel, joint, body.body.mass,
              _e3(np.asarray(body.body.com, float) - shift), body.body.inertia,
              world_pos=world, world_angle=alpha, parent=parent, shift=shift)
    _body_3d(b, body.body)
    _add_points(b, body.name, body.points, shift)
    parent.children.append(b)
    bodies[body.name] = b
