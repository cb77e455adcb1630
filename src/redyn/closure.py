"""Loop closure of a cylinder module by screw theory (paper section III, eq. 22-26).

The closed chain is cut at the rod eye E. Chain (1) reaches E through the links, with
coordinates q; chain (k) is the cylinder, an R-P chain from its fixed barrel pivot L with
module coordinates q_k = [θ, d]. Equal velocity and acceleration of E in both chains give

    J_E^(1) q̇ = J_E^(k) q̇_k                                    (eq. 22)
    J_k = (J_E^(k))⁻¹ J_E^(1)                                    (eq. 23)
    H_k = (J_E^(k))⁻¹ * ( H_E^(1) − J_kᵀ H_E^(k) J_k )            (eq. 24-26)

with the factor (J_E^(k))⁻¹ that the printed eq. 26 drops. At position level the R-P-R
dyad closes explicitly: d = |E − L|, θ = atan2(E − L).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .kinematics import X_AXIS, LinkChain, embed
from .screw import PRISMATIC, REVOLUTE, ScrewJoint, influence, star


@dataclass(frozen=True)
class CylinderClosure:
    """Closure of one cylinder at its rod eye, symbolic in q.

    theta, d: cylinder angle (rad) and length (m); u: (3,) unit axis L→E;
    joints: the R-P chain (k); J_E1 (2, n), J_Ek (2, 2) planar velocity maps of E;
    J (2, n) = J_k and H (list of 2 matrices (n, n)) = H_k.
    """

    theta: ca.SX
    d: ca.SX
    u: ca.SX
    joints: tuple[ScrewJoint, ...]
    J_E1: ca.SX
    J_Ek: ca.SX
    J: ca.SX
    H: list


PLANE = slice(1, 3)  # the (Y, Z) rows of a base-frame 3-vector


def close_cylinder(L2, E2, chain: LinkChain) -> CylinderClosure:
    """Close the R-P chain from the fixed pivot L2 (2,) on the rod eye E2 (2,) of ``chain``."""
    L, E = embed(L2), embed(E2)
    r = E - L
    d = ca.norm_2(r)
    u = r / d
    theta = ca.atan2(r[2], r[1])
    joints = (ScrewJoint(REVOLUTE, X_AXIS, L), ScrewJoint(PRISMATIC, u, L))
    chain_k = influence(joints, E)
    chain_1 = chain.influence(E)
    J_Ek = chain_k.G[PLANE, :]
    J_E1 = chain_1.G[PLANE, :]
    # (J_E^(k))⁻¹ for the planar dyad, det = −d: never singular for a real cylinder.
    J_Ek_inv = ca.inv(J_Ek)
    J_k = ca.mtimes(J_Ek_inv, J_E1)
    H_E1 = chain_1.H[PLANE]
    H_Ek = chain_k.H[PLANE]
    rhs = [H_E1[c] - ca.mtimes([J_k.T, H_Ek[c], J_k]) for c in range(2)]
    H_k = star(J_Ek_inv, rhs)
    return CylinderClosure(theta, d, u, joints, J_E1, J_Ek, J_k, H_k)
