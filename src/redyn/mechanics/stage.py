"""Stages: a body driven by a coordinate of its own on a body that a dyad places.

A dyad body's angle is a closed-form but non-linear function of q, so a body joined to it
cannot be a link explicit in q (whose angle is linear in q). Such a body — a telescopic
extension sliding in an outer boom that a knuckle four-bar places, or a jib pinned on it —
is a ``Stage``: its chain is its host's chain (k) (the prefix and the dyad's own joints,
coordinates q_k with q̇_k = J_k q̇, q̈_k = J_k q̈ + q̇ᵀ H_k q̇) followed by one joint of its
own, prismatic along the host's line (S = the line's direction t, a pure translation's
twist) or revolute at the pin, whose coordinate is q[c]. With q_s = [q_k, q_c] the map to q
is then, with no differentiation,

    J_s = [J_k; e_cᵀ],    H_s = [H_k; 0],    q̇ᵀ H_s q̇ = [q̇ᵀ H_k q̇; 0]

and the stage's influence coefficients are those of the longer chain (screw theory, Table
2), lifted by J_s, H_s like any dyad body's (``kinematics.BodyChain``). Its module holds it
alone (with a payload riding on it): D_s, H_Cs, g_s in q_s, merged by virtual work. A
body welded to a dyad body (or a stage) is a stage without a joint: it rides on its host's
chain, J_s = J_k, H_s = H_k.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from redyn.mechanics.kinematics import BodyChain, LinkChain
from redyn.mechanics.mechanism import Dyad, DyadBody
from redyn.mechanics.screw import ScrewJoint, quadratic

PRISMATIC_STAGE, REVOLUTE_STAGE, WELDED_STAGE = "P", "R", "W"


@dataclass(frozen=True)
class Stage:
    """A body on a dyad body, driven by coordinate ``coordinate`` (index into q).

    joint "P": its point ``own_point`` runs on the host's line ``line`` (first, second
    point of the host), displaced by q[coordinate] (m) from the second, its x axis along
    the line; joint "R": it turns about its point ``own_point`` pinned at the host's point
    ``host_point``, at the host's angle + q[coordinate] + ``offset`` (rad: a relative pin
    angle); joint "W": welded, its point ``own_point`` at the host's ``host_point``, its
    frame turned as the host's, no coordinate (``coordinate`` −1): it rides on the host's
    chain itself (a payload welded at the tip of a stage). ``bodies``: (the stage,) as a
    DyadBody, in the file's frame; ``field``: the file's field of its coordinate (of the
    weld)."""

    name: str
    bodies: tuple[DyadBody]
    host: str
    joint: str
    host_point: str
    own_point: str
    coordinate: int
    field: str
    line: tuple[str, str] | None = None
    offset: float = 0.0

    @property
    def kind(self) -> str:
        """"P" (a slider), "R" (a pin) or "W" (welded)."""
        return self.joint


def is_dyad(group) -> bool:
    """Whether an entry of ``Mechanism.dyads`` is a Dyad (RRR, RRP) rather than a Stage."""
    return isinstance(group, Dyad)


def stages(mech) -> list[Stage]:
    """The stages of a machine, in closing order."""
    return [g for g in mech.dyads if isinstance(g, Stage)]


def compose(host: BodyChain, joint: ScrewJoint, coordinate: int, n: int) -> BodyChain:
    """The BodyChain of a stage: ``host``'s chain, then ``joint`` (its coordinate
    q[coordinate]), as the module docstring's J_s, H_s and η_s (q̇ (n,) → q̇ᵀ H_s q̇)."""
    A = host.A
    nj, nc = A.shape
    B = np.zeros((nj + 1, nc + 1))
    B[:nj, :nc] = A
    B[nj, nc] = 1.0
    chain = LinkChain((*host.joints, joint), B)
    row = ca.SX.zeros(1, n)
    row[0, coordinate] = 1.0
    J_k = ca.SX.eye(n) if host.J is None else host.J
    H_k = [ca.SX.zeros(n, n)] * n if host.H is None else list(host.H)
    eta_k = host.eta

    def eta(qdot):
        pre = quadratic(H_k, qdot) if eta_k is None else eta_k(qdot)
        return ca.vertcat(pre, 0)
    return BodyChain(chain, nj + 1, ca.vertcat(J_k, row), H_k + [ca.SX.zeros(n, n)], eta)
