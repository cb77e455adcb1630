"""Kinematic influence coefficients of serial chains by screw theory (paper Table 2).

A serial chain is a list of joints 1..j, each revolute ("R": unit axis S_n through the
point R_n) or prismatic ("P": unit direction S_n), all given in the current
configuration, in the base frame. For a point P on link j (the link after the last joint):

    v = G q̇,            a = G q̈ + q̇ᵀ H q̇          (translation of P)
    ω = Gω q̇,           ω̇ = Gω q̈ + q̇ᵀ Hω q̇       (rotation of link j)

where q̇ᵀ H q̇ means the vector [q̇ᵀ H[c] q̇]_c. No Jacobian is ever differentiated: the
second-order coefficients come straight from the axes (Table 2):

    [G]_n     = S_n × (P − R_n)  (R),         S_n  (P)
    [H]_{m,n} = S_m × [S_n × (P − R_n)]       (R m ≤ n R)
              = S_m × S_n                     (R m < n P)
              = 0                             (P m < n R, P P)
    [Hω]_{m,n} = ½ S_m × S_n                  (R m < n R; ½ because the form is symmetric)

and H[m, n] = H[n, m]. Everything works on CasADi SX (symbolic) or plain numbers.

Contracted with the joint rates, the same coefficients give the velocity-product terms in
O(j) (``chain_bias``; ω_n = Σ_{m≤n, R} S_m q̇_m, ω_0 = 0):

    q̇ᵀ H q̇  = Σ_{n R} (ω_{n−1} + ω_n) × (S_n × (P − R_n)) q̇_n + Σ_{n P} 2 ω_{n−1} × S_n q̇_n
    q̇ᵀ Hω q̇ = Σ_{n R} ω_{n−1} × S_n q̇_n

(group the double sum by its larger index n: S_n q̇_n + 2 Σ_{m<n} S_m q̇_m = ω_{n−1} + ω_n).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import casadi as ca

REVOLUTE, PRISMATIC = "R", "P"


@dataclass(frozen=True)
class ScrewJoint:
    """One joint of a serial chain in the current configuration.

    kind: "R" or "P"; axis: (3,) unit vector S_n; point: (3,) a point R_n on the axis (m).
    """

    kind: str
    axis: ca.SX
    point: ca.SX


@dataclass(frozen=True)
class Influence:
    """First- and second-order influence coefficients of a point and its link.

    G, Gw: (3, j) translational and rotational first order.
    H, Hw: lists of 3 symmetric (j, j) matrices, one per base-frame component.
    bias: q̇ (j,) → (q̇ᵀ H q̇ (3,), q̇ᵀ Hω q̇ (3,)) without forming H (``chain_bias``), or
    None: contract H and Hω.
    """

    G: ca.SX
    H: list
    Gw: ca.SX
    Hw: list
    bias: Callable | None = None

    def products(self, qdot) -> tuple[ca.SX, ca.SX]:
        """(q̇ᵀ H q̇ (3,), q̇ᵀ Hω q̇ (3,)): the accelerations of the point and of its link at
        q̈ = 0."""
        if self.bias is not None:
            return self.bias(qdot)
        return quadratic(self.H, qdot), quadratic(self.Hw, qdot)


def influence(joints: Sequence[ScrewJoint], P, link: int | None = None) -> Influence:
    """Influence coefficients (Table 2) of point P (3,) rigid with link ``link``.

    Link n is the body after joint n (1-based); by default the last link. Columns of
    joints beyond that link are zero, so every body of a chain shares one coordinate set.
    """
    j = len(joints)
    link = j if link is None else link
    P = ca.SX(P)
    G = ca.SX.zeros(3, j)
    Gw = ca.SX.zeros(3, j)
    for n, jn in enumerate(joints[:link]):
        if jn.kind == REVOLUTE:
            G[:, n] = ca.cross(jn.axis, P - jn.point)
            Gw[:, n] = jn.axis
        else:
            G[:, n] = jn.axis
    H = [ca.SX.zeros(j, j) for _ in range(3)]
    Hw = [ca.SX.zeros(j, j) for _ in range(3)]
    for m, jm in enumerate(joints[:link]):
        if jm.kind != REVOLUTE:
            continue  # a prismatic joint before anything contributes nothing
        for n in range(m, link):
            jn = joints[n]
            if jn.kind == REVOLUTE:
                h = ca.cross(jm.axis, ca.cross(jn.axis, P - jn.point))
                hw = 0.5 * ca.cross(jm.axis, jn.axis) if n > m else ca.SX.zeros(3)
            else:
                h = ca.cross(jm.axis, jn.axis)
                hw = ca.SX.zeros(3)
            for c in range(3):
                H[c][m, n] = h[c]
                H[c][n, m] = h[c]
                Hw[c][m, n] = hw[c]
                Hw[c][n, m] = hw[c]
    chain = tuple(joints[:link])
    return Influence(G, H, Gw, Hw, lambda qdot: chain_bias(chain, P, qdot))


def chain_bias(joints: Sequence[ScrewJoint], P, qdot) -> tuple[ca.SX, ca.SX]:
    """(q̇ᵀ H q̇ (3,), q̇ᵀ Hω q̇ (3,)) of point P (3,) on the last of ``joints`` at the joint
    rates q̇ (≥ len(joints),), in O(j) (module docstring): the same numbers as
    ``quadratic`` of ``influence``'s H and Hω."""
    w = ca.SX.zeros(3)
    a, aw = ca.SX.zeros(3), ca.SX.zeros(3)
    for n, jn in enumerate(joints):
        rate = jn.axis * qdot[n]
        if jn.kind == REVOLUTE:
            w_n = w + rate
            a += ca.cross(w + w_n, ca.cross(rate, P - jn.point))
            aw += ca.cross(w, rate)
            w = w_n
        else:
            a += 2 * ca.cross(w, rate)
    return a, aw


def quadratic(Hs: Sequence, qdot) -> ca.SX:
    """The vector [q̇ᵀ H[c] q̇]_c of a 3-index array given as a list of matrices."""
    return ca.vertcat(*[ca.mtimes([qdot.T, Hc, qdot]) for Hc in Hs])


def star(P, Hs: Sequence) -> list:
    """Generalized scalar product of eq. (7): [P * H]_k = Σ_l P_kl H_l."""
    return [sum((P[k, l] * Hs[l] for l in range(P.shape[1])), ca.SX.zeros(Hs[0].shape))
            for k in range(P.shape[0])]


def congruence(Hs: Sequence, J) -> list:
    """Jᵀ H[c] J for every component c of a 3-index array (change of coordinates)."""
    return [ca.mtimes([J.T, Hc, J]) for Hc in Hs]
