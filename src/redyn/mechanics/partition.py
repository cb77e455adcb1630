"""The modules of the reduced method for a decomposed mechanism: redyn's own, or the ones
a file forces with ``[modules]``.

A module is a simple subchain with one closure: any set of links explicit in q (J_i = I,
H_i = 0; the paper's Module I), the two bodies of one dyad (q_i = [q_pre, own joints]),
or one cylinder (q_i = [θ, d] or [q_pre, θ, d]). By default redyn makes the fewest: one of
all explicit links, one per dyad, one per cylinder. A forced partition must respect the
same rules; where a mechanism closes in more than one way, the decomposition first tries
the dyads of links that share a forced module (``together``).
"""

from __future__ import annotations

from dataclasses import dataclass

from redyn.errors import ModelFileError
from redyn.mechanics.mechanism import Module


@dataclass(frozen=True)
class ForcedModule:
    """One ``[modules.NAME]`` table: its links, or its actuator; field "modules.NAME"."""

    name: str
    links: tuple[str, ...]
    actuator: str | None
    field: str


def together(forced) -> object:
    """The predicate ``(a, b) -> bool`` of links that share a forced module (None: none
    forced)."""
    if forced is None:
        return None
    home = {link: m.name for m in forced for link in m.links}
    return lambda a, b: home.get(a) is not None and home.get(a) == home.get(b)


def default_modules(explicit: list[str], closing: list[tuple[str, str, tuple]]) -> tuple:
    """One module of the explicit links, then (name, kind, members) of each dyad and
    cylinder in closing order."""
    out = [Module("links", "links", tuple(explicit))] if explicit else []
    for name, kind, members in closing:
        out.append(Module(name, kind, members) if kind in ("dyad", "stage")
                   else Module(name, "cylinder", actuator=name))
    return tuple(out)


def forced_modules(source: str, forced, explicit: set, dyads: dict) -> tuple:
    """The forced modules, checked: each holds explicit links only, or exactly the two
    bodies of one dyad (``dyads``: {a dyad body: the dyad's two bodies}), or one actuator."""
    out = []
    for m in forced:
        if m.actuator is not None:
            out.append(Module(m.name, "cylinder", actuator=m.actuator))
            continue
        placed = [x for x in m.links if x not in explicit]
        if not placed:
            out.append(Module(m.name, "links", m.links))
            continue
        bodies = dyads[placed[0]]
        if len(bodies) == 1:                                     # a stage (stage.py)
            if set(m.links) != set(bodies):
                raise ModelFileError(f"{bodies[0]} is a stage on a body a dyad places: its "
                                     "module holds it alone", source, f"{m.field}.links")
            out.append(Module(m.name, "stage", bodies))
            continue
        if set(m.links) != set(bodies):
            if set(bodies) <= set(m.links):
                why = (f"{bodies[0]} and {bodies[1]} form a dyad, whose module holds its two "
                       "bodies and nothing else")
            else:
                why = (f"{placed[0]} forms a dyad with "
                       f"{next(b for b in bodies if b != placed[0])}: the two bodies of a dyad "
                       "form one module")
            raise ModelFileError(why, source, f"{m.field}.links")
        out.append(Module(m.name, "dyad", bodies))
    return tuple(out)
