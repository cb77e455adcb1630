"""Lagrangian dynamics of one module from influence coefficients (DESIGN.md section 2).

A module is a set of rigid bodies whose motion is an explicit function of the module's
own coordinates q_i (a serial chain, or a linkage such as the parallelograms of Module I).
For a body k of mass m_k with centre-of-mass coefficients (G_k, H_k) and rotational
coefficients (Gω_k, Hω_k), inertia tensor I_k about its centre of mass in the base frame,
the module's equations D_i q̈_i + q̇_iᵀ H_Ci q̇_i + g_i = S_i (paper eq. 2, 8) have

    D_i            = Σ m_k G_kᵀ G_k + Gω_kᵀ I_k Gω_k
    q̇_iᵀ H_Ci q̇_i  = Σ m_k G_kᵀ (q̇ᵀ H_k q̇) + Gω_kᵀ [ I_k (q̇ᵀ Hω_k q̇) + ω_k × I_k ω_k ]
    g_i            = −Σ m_k G_kᵀ g⃗

with no symbolic differentiation anywhere. H_Ci is returned as a true 3-index array (a list
of n_i symmetric n_i × n_i matrices), so the quadratic form can be inspected term by term.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import casadi as ca

from redyn.mechanics.screw import Influence, quadratic


@dataclass(frozen=True)
class BodyMotion:
    """A body of a module: mass (kg), inertia (3, 3) about its com in the base frame
    (kg m²) and the influence coefficients of its com w.r.t. the module coordinates.
    velocity_terms False: the body adds nothing to q̇_iᵀ H_Ci q̇_i — it turns about a
    fixed axis with a constant inertia about it (a slewing carriage: T = ½ I_k ψ̇², so
    Ṁ q̇ − ∂T/∂q = 0), and ``bias`` skips the terms that would cancel exactly."""

    name: str
    mass: float
    inertia: ca.SX
    influence: Influence
    velocity_terms: bool = True


@dataclass(frozen=True)
class ModuleDynamics:
    """D_i (n_i, n_i), H_Ci (list of n_i matrices (n_i, n_i)), g_i (n_i,) of a module, and
    the bodies it was assembled from (empty for a module given by its entries)."""

    D: ca.SX
    H_C: list
    g: ca.SX
    bodies: tuple = ()
    gravity: object = None        # g⃗ (3,) m/s² of g_i, with the bodies

    def bias(self, qdot_i) -> ca.SX:
        """q̇_iᵀ H_Ci q̇_i (n_i,). From the bodies, body by body (DESIGN.md 2):

            Σ_k m_k G_kᵀ (q̇_iᵀ H_k q̇_i) + Gω_kᵀ [ I_k (q̇_iᵀ Hω_k q̇_i) + ω_k × I_k ω_k ]

        the same numbers as contracting H_Ci with q̇_i twice, in O(n_i²) per body instead of
        O(n_i³) per module (the forward dynamics' largest term); else from H_Ci."""
        if not self.bodies:
            return quadratic(self.H_C, qdot_i)
        out = ca.SX.zeros(self.D.shape[0])
        for b in self.bodies:
            if not b.velocity_terms:
                continue
            G, Gw, I = b.influence.G, b.influence.Gw, b.inertia
            w = ca.mtimes(Gw, qdot_i)
            a, aw = b.influence.products(qdot_i)
            out += b.mass * ca.mtimes(G.T, a)
            out += ca.mtimes(Gw.T, ca.mtimes(I, aw) + ca.cross(w, ca.mtimes(I, w)))
        return out


def _cross_matrix(w) -> ca.SX:
    return ca.vertcat(ca.horzcat(0, -w[2], w[1]), ca.horzcat(w[2], 0, -w[0]),
                      ca.horzcat(-w[1], w[0], 0))


def module_dynamics(bodies: Sequence[BodyMotion], gravity) -> ModuleDynamics:
    """Assemble D_i, H_Ci, g_i of a module; gravity is the vector g⃗ (3,) in m/s²."""
    n = bodies[0].influence.G.shape[1]
    D = ca.SX.zeros(n, n)
    H_C = [ca.SX.zeros(n, n) for _ in range(n)]
    g = ca.SX.zeros(n)
    for b in bodies:
        G, Gw, I = b.influence.G, b.influence.Gw, b.inertia
        D += b.mass * ca.mtimes(G.T, G) + ca.mtimes([Gw.T, I, Gw])
        g -= b.mass * ca.mtimes(G.T, ca.SX(gravity))
        if not b.velocity_terms:
            continue
        # Linear and angular parts of the quadratic velocity terms, component by component.
        IGw = ca.mtimes(I, Gw)
        for c in range(3):
            for k in range(n):
                H_C[k] += b.mass * G[c, k] * b.influence.H[c] + IGw[c, k] * b.influence.Hw[c]
        # Gyroscopic term ω × Iω = (Gω q̇) × (I Gω q̇), written as a symmetric form.
        for c in range(3):
            gyro = ca.mtimes([Gw.T, _cross_matrix(ca.SX.eye(3)[:, c]).T, IGw])
            gyro = 0.5 * (gyro + gyro.T)
            for k in range(n):
                H_C[k] += Gw[c, k] * gyro
    return ModuleDynamics(D, H_C, g, tuple(bodies), ca.SX(gravity))
