"""The bodies that carry inertial parameters (mechanics/inertial.py), and where their file
frames sit in the engine's: shared by the planar and the spatial parametrizations."""

from __future__ import annotations

import numpy as np

from redyn.mechanics.mechanism import Mechanism


def rigid_bodies(mech: Mechanism) -> list[tuple[str, str]]:
    """(engine body name, parameter prefix) of every body with mass properties: the
    links, the dyad bodies, then "<cylinder>.barrel" and "<cylinder>.rod"."""
    out = [(name, f"links.{name}") for name in mech.links]
    out += [(b.name, f"links.{b.name}") for dy in mech.dyads for b in dy.bodies]
    for name in mech.cylinders:
        out += [(f"{name}.barrel", f"{name}.barrel"), (f"{name}.rod", f"{name}.rod")]
    return out


def frame_shift(mech: Mechanism, body: str) -> np.ndarray:
    """(2,) m: the file frame's com minus the engine's (explicit links are moved to their
    joint, mechanics/assemble.py; dyad bodies keep the file's frame)."""
    graph = getattr(mech, "graph", None)
    if body in mech.links and graph is not None and body in graph.links:
        return np.asarray(graph.links[body].body.com, float) - mech.links[body].body.com
    return np.zeros(2)


def body_of(mech: Mechanism, name: str):
    """The planar ``Body`` of a link or dyad body by its engine name."""
    if name in mech.links:
        return mech.links[name].body
    return next(b.body for dy in mech.dyads for b in dy.bodies if b.name == name)
