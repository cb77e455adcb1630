"""Merging the modules by virtual work, and the actuator-space form (eq. 5-6, 11-15).

Module i has D_i, H_Ci, g_i in its own coordinates q_i, with q̇_i = J_i q̇ and
q̈_i = J_i q̈ + q̇ᵀ H_i q̇. The principle of virtual work gives, in q (eq. 12),

    M   = Σ J_iᵀ D_i J_i
    C q̇ = Σ J_iᵀ [ D_i (q̇ᵀ H_i q̇) + (J_i q̇)ᵀ H_Ci (J_i q̇) ]
    G   = Σ J_iᵀ g_i,            τ = Jᵀ f

and with d̈ = J q̈ + q̇ᵀ H q̇, in the cylinder lengths d (eq. 13-15),

    D_d = J⁻ᵀ M J⁻¹,   C_d ḋ = J⁻ᵀ [ C q̇ − M J⁻¹ (q̇ᵀ H q̇) ],   G_d = J⁻ᵀ G.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from redyn.mechanics.modules import ModuleDynamics
from redyn.mechanics.screw import quadratic


@dataclass(frozen=True)
class ModuleTerms:
    """A module's dynamics and its kinematic maps to q: J_i (n_i, n), H_i (n_i of (n, n))."""

    name: str
    dynamics: ModuleDynamics
    J: ca.SX
    H: list | None       # None for a module in q itself (H_i = 0)


def merge(modules: list[ModuleTerms], qdot: ca.SX):
    """M (n, n), C q̇ (n,), G (n,) of the whole machine (eq. 12)."""
    n = qdot.shape[0]
    M, Cqd, G = ca.SX.zeros(n, n), ca.SX.zeros(n), ca.SX.zeros(n)
    for m in modules:
        D, J = m.dynamics.D, m.J
        qdot_i = ca.mtimes(J, qdot)
        bias = m.dynamics.bias(qdot_i)
        if m.H is not None:
            bias += ca.mtimes(D, quadratic(m.H, qdot))
        M += ca.mtimes([J.T, D, J])
        Cqd += ca.mtimes(J.T, bias)
        G += ca.mtimes(J.T, m.dynamics.g)
    return M, Cqd, G


def to_actuator_space(M, Cqd, G, J, H, qdot):
    """D_d (n, n), C_d ḋ (n,), G_d (n,) from the joint-space terms (eq. 15)."""
    J_inv = ca.inv(J)
    D_d = ca.mtimes([J_inv.T, M, J_inv])
    Cd_dd = ca.mtimes(J_inv.T, Cqd - ca.mtimes([M, J_inv, quadratic(H, qdot)]))
    G_d = ca.mtimes(J_inv.T, G)
    return D_d, Cd_dd, G_d
