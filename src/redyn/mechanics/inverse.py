"""The position map d → q in closed form, one cylinder dyad at a time.

Cylinders are taken in an order in which each one adds exactly one new coordinate q_c,
entering its rod eye's chain through a single revolute joint at R (coefficient a), while
its barrel pivot L (fixed, or on a link) is placed by the coordinates found so far. With
those fixed, the rod eye E then moves on a circle about R, and the cylinder length
d = |E − L| fixes the angle at R by the law of cosines:

    cos γ = (ρ² + |L − R|² − d²) / (2 ρ |L − R|),    ρ = |E − R|

with the branch (sign of γ) of the reference configuration (or the other one, ``flip``).
At the toggle itself (γ = 0 or π, d at the end of its reach) the cosine is clamped to ±1
within ``REACH_TOLERANCE``: the lengths of a toggle are reached there, and the model then
judges the configuration singular, as ``forward_dynamics`` does. The result is an explicit
expression q(d), exact to rounding, that can be compiled and differentiated like the rest.
Machines that are not fully actuated or not solvable this way get ``None`` and a reason.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from redyn.mechanics.kinematics import TreeKinematics
from redyn.mechanics.mechanism import Mechanism


#: |cos γ| up to 1 + this counts as reached (rounding of the lengths of a toggle itself).
REACH_TOLERANCE = 1e-12


def _cross2(a, b):
    return a[0] * b[1] - a[1] * b[0]


def _wrap(x):
    return ca.atan2(ca.sin(x), ca.cos(x))


def solve_order(mech: Mechanism, tree: TreeKinematics):
    """[(actuator, coordinate index, joint index)] in solving order, or (None, reason)."""
    if mech.n_act != mech.n:
        return None, (f"{mech.n_act} cylinder(s) for {mech.n} coordinates: "
                      "not fully actuated, so d does not determine q")
    pending, known, order = list(mech.actuators), set(), []
    while pending:
        for name in pending:
            act = mech.actuators[name]
            A = tree.chain(act.rod_eye[0]).A
            # A barrel on a moving link must be placed by coordinates already found.
            base = (np.any(tree.chain(act.barrel_link).A != 0, axis=0) if act.barrel_link
                    else np.zeros(mech.n, bool))
            new = [c for c in range(mech.n)
                   if (np.any(A[:, c] != 0) or base[c]) and c not in known]
            if len(new) == 1 and not base[new[0]] and np.count_nonzero(A[:, new[0]]) == 1:
                order.append((name, new[0], int(np.flatnonzero(A[:, new[0]])[0])))
                known.add(new[0])
                pending.remove(name)
                break
        else:
            return None, ("the cylinders cannot be closed one dyad at a time "
                          f"(left: {', '.join(pending)})")
    return order, ""


def clamped_acos(x):
    """acos x with x within REACH_TOLERANCE beyond ±1 taken as ±1 (NaN further out)."""
    return ca.acos(ca.if_else(ca.fabs(x) <= 1 + REACH_TOLERANCE, ca.fmin(ca.fmax(x, -1), 1), x))


def inverse_position(mech: Mechanism, tree: TreeKinematics, d: ca.SX, flip=frozenset()):
    """Explicit q(d) (SX (n,)) for the symbolic cylinder lengths d (n_act,), or (None, reason);
    the cylinders named in ``flip`` on the branch other than the reference's."""
    order, reason = solve_order(mech, tree)
    if order is None:
        return None, reason
    q, names = tree.q, list(mech.actuators)
    solved = ca.SX.zeros(mech.n)
    q_ref = mech.q_reference
    for name, c, j in order:
        act = mech.actuators[name]
        link, point = act.rod_eye
        a = tree.chain(link).A[j, c]
        R = tree.origin[tree.path(link)[j]]
        E = tree.named_point(link, point)
        w = tree.barrel_pivot(act) - R
        # Branch of the reference configuration: which side of R→L the rod eye lies on.
        side = ca.Function("side", [q], [_cross2(w, E - R)])
        s = float(np.sign(float(side(q_ref)))) * (-1 if name in flip else 1)
        # Everything below is evaluated with the coordinates solved so far and q_c = 0.
        known = ca.vertcat(*[solved[k] if k != c else 0 for k in range(mech.n)])
        R_k, E0, w_k = (ca.substitute(x, q, known) for x in (R, E, w))
        rho, l = ca.norm_2(E0 - R_k), ca.norm_2(w_k)
        dk = d[names.index(name)]
        gamma = clamped_acos((rho**2 + l**2 - dk**2) / (2 * rho * l))
        dpsi = ca.atan2(w_k[1], w_k[0]) + s * gamma - ca.atan2(E0[1] - R_k[1], E0[0] - R_k[0])
        solved[c] = q_ref[c] + _wrap(dpsi - a * q_ref[c]) / a
    return solved, ""
