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
    """A module's dynamics and its kinematic maps to q: J_i (n_i, n), H_i (n_i of (n, n)),
    and eta: q̇ → η_i = q̇ᵀ H_i q̇ (n_i,) from its closure without forming H_i (None: from
    H_i)."""

    name: str
    dynamics: ModuleDynamics
    J: ca.SX
    H: list | None       # None for a module in q itself (H_i = 0)
    eta: object = None

    def products(self, qdot) -> ca.SX:
        """η_i = q̇ᵀ H_i q̇ (n_i,)."""
        return self.eta(qdot) if self.eta is not None else quadratic(self.H, qdot)


def merge(modules: list[ModuleTerms], qdot: ca.SX, by_body: bool = False):
    """M (n, n), C q̇ (n,), G (n,) of the whole machine (eq. 12).

    by_body: evaluate eq. 12 body by body for the modules with more coordinates than q
    (dyads, cylinders on moving links, whose q_i include the prefix) that keep their
    bodies: with D_i = Σ_k m_k G_kᵀ G_k + Gω_kᵀ I_k Gω_k (DESIGN.md 2), J_iᵀ D_i J_i =
    Σ_k m_k (G_k J_i)ᵀ (G_k J_i) + ..., and likewise J_iᵀ [D_i η_i + q̇_iᵀ H_Ci q̇_i] and
    J_iᵀ g_i: the same sums in another order, without forming the n_i × n_i matrices."""
    n = qdot.shape[0]
    M, Cqd, G = ca.SX.zeros(n, n), ca.SX.zeros(n), ca.SX.zeros(n)
    for m in modules:
        if by_body and m.dynamics.bodies and m.dynamics.D.shape[0] > n:
            dM, dC, dG = _module_by_body(m, qdot)
            M, Cqd, G = M + dM, Cqd + dC, G + dG
            continue
        D, J = m.dynamics.D, m.J
        qdot_i = ca.mtimes(J, qdot)
        bias = m.dynamics.bias(qdot_i)
        if m.H is not None:
            bias += ca.mtimes(D, m.products(qdot))
        M += ca.mtimes([J.T, D, J])
        Cqd += ca.mtimes(J.T, bias)
        G += ca.mtimes(J.T, m.dynamics.g)
    return M, Cqd, G


def _module_by_body(m: ModuleTerms, qdot: ca.SX):
    """(J_iᵀ D_i J_i, J_iᵀ [D_i η_i + q̇_iᵀ H_Ci q̇_i], J_iᵀ g_i) of one module, summed over
    its bodies: G_q = G_k J_i and the body's acceleration at q̈ = 0, G_k η_i + q̇_iᵀ H_k q̇_i."""
    n = qdot.shape[0]
    J = m.J
    qdot_i = ca.mtimes(J, qdot)
    eta = m.products(qdot) if m.H is not None else None
    M, Cqd, G = ca.SX.zeros(n, n), ca.SX.zeros(n), ca.SX.zeros(n)
    for b in m.dynamics.bodies:
        inf, I = b.influence, b.inertia
        Gq, Gwq = ca.mtimes(inf.G, J), ca.mtimes(inf.Gw, J)
        a, aw = inf.products(qdot_i)
        if eta is not None:
            a, aw = a + ca.mtimes(inf.G, eta), aw + ca.mtimes(inf.Gw, eta)
        w = ca.mtimes(Gwq, qdot)
        M += b.mass * ca.mtimes(Gq.T, Gq) + ca.mtimes([Gwq.T, I, Gwq])
        if b.velocity_terms:
            Cqd += b.mass * ca.mtimes(Gq.T, a) + ca.mtimes(Gwq.T, ca.mtimes(I, aw)
                                                          + ca.cross(w, ca.mtimes(I, w)))
        G -= b.mass * ca.mtimes(Gq.T, m.dynamics.gravity)
    return M, Cqd, G


def solve_spd(M, b):
    """x = M⁻¹ b for a symmetric positive definite M (n, n), b (n,) by LDLᵀ (no pivoting
    needed; no square roots): about half the operations of a general solve in closed form.
    A non-positive pivot (M not positive definite) gives inf or NaN, which the model's
    finiteness checks report."""
    n = M.shape[0]
    L = [[None] * n for _ in range(n)]
    D = [None] * n
    for j in range(n):
        D[j] = M[j, j] - sum((L[j][k] ** 2 * D[k] for k in range(j)), ca.SX(0))
        for i in range(j + 1, n):
            L[i][j] = (M[i, j] - sum((L[i][k] * L[j][k] * D[k] for k in range(j)),
                                     ca.SX(0))) / D[j]
    y = []
    for i in range(n):
        y.append(b[i] - sum((L[i][k] * y[k] for k in range(i)), ca.SX(0)))
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = y[i] / D[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), ca.SX(0))
    return ca.vertcat(*x)


def to_actuator_space(M, Cqd, G, J, H, qdot):
    """D_d (n, n), C_d ḋ (n,), G_d (n,) from the joint-space terms (eq. 15)."""
    J_inv = ca.inv(J)
    D_d = ca.mtimes([J_inv.T, M, J_inv])
    Cd_dd = ca.mtimes(J_inv.T, Cqd - ca.mtimes([M, J_inv, quadratic(H, qdot)]))
    G_d = ca.mtimes(J_inv.T, G)
    return D_d, Cd_dd, G_d
