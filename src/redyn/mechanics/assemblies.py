"""The assemblies of d → q, for machines with a toggle inside their declared range.

The inverse position q(d) (``inverse.py``, ``inverse_graph.py``) closes every cylinder and
dyad on the branch of the reference configuration. Where a toggle lies inside the declared
range (``toggles.py``), the lengths on either side of it are reached by two configurations
within the range, so that branch alone may be the wrong one. ``from_actuator`` of such a
machine therefore looks at every assembly (each branch flipped or not: at most
``MAX_FLIPS`` flipped at once) and

* with a reference configuration q_r, continues from it: the assembly nearest q_r among
  those on q_r's side of the toggles (det J of the same sign: it changes sign wherever
  one branch passes its toggle);
* without one, returns the only assembly inside the declared range, and raises
  SingularConfigurationError naming the candidates where there are several.

Every candidate is checked against the forward kinematics (d(q) = d to 1e-9 relative).
"""

from __future__ import annotations

from itertools import combinations

import casadi as ca
import numpy as np

from redyn.errors import SingularConfigurationError, UnreachableError
from redyn.mechanics.decompose import DyadStep
from redyn.mechanics.inverse import inverse_position
from redyn.mechanics.inverse_graph import (
    inverse_dyads,
    inverse_position_actuators,
    solves_by_graph,
)

#: Most branches flipped at once (2 ** k assemblies for k ≤ 6 branches, fewer beyond).
MAX_FLIPS = 6
#: Relative tolerance of d(q) = d for a candidate, and of two candidates being one.
TOLERANCE = 1e-9


def other_assemblies(model) -> list[ca.Function]:
    """q(d) of every assembly but the reference's, as CasADi functions of d (m,)."""
    s, mech = model.symbolic, model.mechanism
    if solves_by_graph(mech):          # the rule of symbolic.build: the same q(d)
        dyads, _ = inverse_dyads(mech, s.placement)
        branches = [k for k, (step, _, _) in enumerate(dyads or ()) if isinstance(step, DyadStep)]

        def solve(flip):
            return inverse_position_actuators(mech, s.placement, s.d_sym, frozenset(flip))[0]
    else:
        branches = list(mech.actuators)

        def solve(flip):
            return inverse_position(mech, s.placement.tree, s.d_sym, frozenset(flip))[0]
    out = []
    for k in range(1, min(len(branches), MAX_FLIPS) + 1):
        for flip in combinations(branches, k):
            q = solve(flip)
            if q is not None:
                out.append(ca.Function("inverse_position_other", [s.d_sym], [q]))
    return out


def candidates(model, d: np.ndarray) -> list[np.ndarray]:
    """The distinct configurations (n,) rad that reach d (m,) m: the reference's assembly
    first."""
    scale = max(float(np.max(np.abs(d))), 1.0)
    out: list[np.ndarray] = []
    for f in [model._inv] + model._other_assemblies:
        q = np.array(f(d), float).ravel()
        if not np.all(np.isfinite(q)):
            continue
        if np.max(np.abs(model.kinematics(q)[0] - d)) > TOLERANCE * scale:
            continue
        if all(np.max(np.abs(q - c)) > TOLERANCE * max(1.0, np.max(np.abs(c))) for c in out):
            out.append(q)
    return out


def inside(model, q: np.ndarray) -> bool:
    """Whether q (n,) lies in the declared ranges (to TOLERANCE)."""
    return all(c.lower - TOLERANCE <= x <= c.upper + TOLERANCE
               for c, x in zip(model.mechanism.coordinates, q))


def choose(model, d: np.ndarray, reference: np.ndarray | None) -> np.ndarray:
    """The configuration of d (see the module docstring); raises UnreachableError where no
    assembly reaches d, SingularConfigurationError where the choice is ambiguous."""
    found = candidates(model, d)
    if not found:
        raise UnreachableError(f"cylinder lengths d = {d} m cannot be reached by the "
                               "mechanism", None)
    if reference is not None:
        side = _side(model, reference)
        same = [q for q in found if _side(model, q) == side] or found
        return min(same, key=lambda q: float(np.linalg.norm(q - reference)))
    within = [q for q in found if inside(model, q)]
    if len(within) > 1:
        shown = " and ".join(_shown(model, q) for q in within)
        where = "; ".join(t.describe().split(", inside")[0] for t in model.toggles)
        raise SingularConfigurationError(
            f"cylinder lengths d = {d} m are reached by {len(within)} configurations inside "
            f"the declared ranges, {shown} ({where}): pass reference= (the configuration to "
            "continue from) to choose", within[0])
    return within[0] if within else found[0]


def _side(model, q) -> float:
    """The sign of det J at q: it changes at every toggle a single branch passes."""
    return float(np.sign(np.linalg.det(model.kinematics(q)[1])))


def _shown(model, q) -> str:
    parts = [f"{c.name} = {c.display(x):.4g} {c.display_unit}"
             for c, x in zip(model.mechanism.coordinates, q)]
    return "(" + ", ".join(parts) + ")"
