"""Loop closure of a cylinder module by screw theory (paper section III, eq. 22-26).

The closed chain is cut at the rod eye E. Chain (1) reaches E through the links, with
coordinates q; chain (k) is the cylinder, an R-P chain from its barrel pivot L with module
coordinates q_k = [θ, d] — or, when the barrel is pinned to a moving link, that link's
joints followed by the R-P pair, with q_k = [q, θ_rel, d] and J_k = [I; ·]. Equal velocity
and acceleration of E in both chains give

    J_E^(1) q̇ = J_E^(k) q̇_k                                    (eq. 22)
    J_k = (J_E^(k))⁻¹ J_E^(1)                                    (eq. 23)
    H_k = (J_E^(k))⁻¹ * ( H_E^(1) − J_kᵀ H_E^(k) J_k )            (eq. 24-26)

with the factor (J_E^(k))⁻¹ that the printed eq. 26 drops. At position level the R-P-R
dyad closes explicitly: d = |E − L|, θ = atan2(E − L).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from redyn.mechanics.kinematics import X_AXIS, LinkChain, embed
from redyn.mechanics.screw import PRISMATIC, REVOLUTE, ScrewJoint, star


@dataclass(frozen=True)
class CylinderClosure:
    """Closure of one cylinder at its rod eye, symbolic in q (n coordinates).

    theta, d: cylinder axis angle from +Y (rad) and length (m); L, u: (3,) barrel pivot
    and unit axis L→E; chain: the chain (k) — the base link's joints, if the barrel sits on
    a link, then R at L and P along u — over the module coordinates q_k, which are [θ, d]
    for a barrel on the frame and [q, θ_rel, d] for one on a moving link; n_base: number
    of base joints. J_E1 (2, n), J_Ek (2, n_k) planar velocity maps of E; J = J_k (n_k, n),
    H = H_k (n_k matrices (n, n)); the cylinder length is always the last row. eta:
    q̇ (n,) → q̇ᵀ H_k q̇ (n_k,), the closure contracted with q̇ first (no H formed).
    """

    theta: ca.SX
    d: ca.SX
    L: ca.SX
    u: ca.SX
    chain: LinkChain
    n_base: int
    J_E1: ca.SX
    J_Ek: ca.SX
    J: ca.SX
    H: list
    eta: object = None


PLANE = slice(1, 3)  # the (Y, Z) rows of a base-frame 3-vector


def close_cylinder(L2, E2, chain: LinkChain, base: LinkChain | None = None) -> CylinderClosure:
    """Close the cylinder from its barrel pivot L2 (2,) on the rod eye E2 (2,) of ``chain``.

    ``base`` is the chain of the link that carries the barrel pivot (None: the frame).
    """
    L, E = embed(L2), embed(E2)
    r = E - L
    d = ca.norm_2(r)
    u = r / d
    theta = ca.atan2(r[2], r[1])
    n = chain.A.shape[1]
    base_joints = base.joints if base is not None else ()
    nb, n_dep = len(base_joints), (n if base is not None else 0)
    # Module coordinates q_k = [q (n_dep), θ, d] map linearly onto the chain's joints.
    B = np.zeros((nb + 2, n_dep + 2))
    if base is not None:
        B[:nb, :n_dep] = base.A
    B[nb, n_dep] = B[nb + 1, n_dep + 1] = 1.0
    chain_k = LinkChain((*base_joints, ScrewJoint(REVOLUTE, X_AXIS, L),
                         ScrewJoint(PRISMATIC, u, L)), B)
    inf_k, inf_1 = chain_k.influence(E), chain.influence(E)
    J_Ek, J_E1 = inf_k.G[PLANE, :], inf_1.G[PLANE, :]
    # eq. (22)-(23): J_E^(k) q̇_k = J_E^(1) q̇, solved for [θ̇, ḋ]; the [θ, d] block of
    # J_E^(k) has det = −d: never singular for a real cylinder.
    J_td_inv = ca.inv(J_Ek[:, n_dep:])
    J_td = ca.mtimes(J_td_inv, J_E1 - J_Ek[:, :n_dep] if n_dep else J_E1)
    J_k = ca.vertcat(ca.SX.eye(n_dep), J_td) if n_dep else J_td
    # eq. (24)-(26) with the inverse the printed eq. 26 drops.
    rhs = [inf_1.H[PLANE][c] - ca.mtimes([J_k.T, inf_k.H[PLANE][c], J_k]) for c in range(2)]
    H_k = [ca.SX.zeros(n, n)] * n_dep + star(J_td_inv, rhs)

    def eta(qdot):
        """q̇ᵀ H_k q̇ = [0; J_td⁻¹ (q̇ᵀ H_E^(1) q̇ − q̇_kᵀ H_E^(k) q̇_k)]."""
        r = (inf_1.products(qdot)[0][PLANE]
             - inf_k.products(ca.mtimes(J_k, qdot))[0][PLANE])
        return ca.vertcat(ca.SX.zeros(n_dep), ca.mtimes(J_td_inv, r))
    return CylinderClosure(theta, d, L, u, chain_k, nb, J_E1, J_Ek, J_k, H_k, eta)
