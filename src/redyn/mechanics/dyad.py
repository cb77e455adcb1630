"""Dyads (Assur groups of class II): closed-form positions and the screw-theory closure
with a known prefix (DESIGN.md 3b, paper eq. 22-26).

Position, RRR, with outer pins A, B placed and a = |AE|, b = |BE|, c = |B − A|,
u = (B − A)/c:

    cos α = (a² + c² − b²) / (2 a c),   E = A + a (cos α u + σ sin α u⊥)

with the branch σ = ±1 of the reference configuration. It exists for |a − b| ≤ c ≤ a + b;
sin α → 0 is a toggle (A, E, B in line, the transmission angle at E goes to 0).

Velocity and acceleration: module k's chain runs through the joints of the body carrying
the first outer pin (rates q̇_pre = P q̇, q̈_pre = P q̈ + q̇ᵀ H_pre q̇) and then through the
dyad's own two joints q_own, reaching the far pin E that chain (1) also reaches:

    J_own = G_own⁻¹ (J_E^(1) − G_pre P)
    H_own = G_own⁻¹ * ( H_E^(1) − J_kᵀ H_E^(k) J_k − G_pre * H_pre ),   J_k = [P; J_own]

and H_k = [H_pre; H_own]. G_own (2 × 2) singular is the dyad's toggle. A cylinder is the
RPR case: own joints R at the barrel pivot L and P along the axis, q_own = [θ, d].

RRP (a rod pinned at A to a placed body and at E to a slider whose point runs on a line
of a placed guide, direction t): E runs on the line P0 + s t (P0: the guide's first point
shifted by the slider's own offset of E), so with h = t × (A − P0)

    s = t · (A − P0) + σ √(a² − h²),     E = P0 + s t

and the chain (k) runs through the guide's joints, then P along t (the slider, q = s)
and R at E (the rod), to the far pin A that chain (1) reaches through the rod's host:
q_own = [s, φ_rod]. G_own = [t, x × (A − E)] is singular where the rod stands
perpendicular to the guide, the toggle of a slider-crank.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from redyn.mechanics.closure import PLANE, CylinderClosure
from redyn.mechanics.kinematics import X_AXIS, BodyChain, LinkChain, embed
from redyn.mechanics.screw import PRISMATIC, REVOLUTE, Influence, ScrewJoint, star


def _perp(u):
    return ca.vertcat(-u[1], u[0])


def inner_pin(A, B, a: float, b: float, sigma: int) -> ca.SX:
    """E (2,) of the RRR dyad with outer pins A, B (2,), |AE| = a, |BE| = b, branch σ."""
    return inner_pin_parts(A, B, a, b, sigma)[0]


def inner_pin_parts(A, B, a: float, b: float, sigma: int):
    """(E (2,), c = |B − A|, cos α, sin α) of ``inner_pin``: its named intermediate steps."""
    r = B - A
    c = ca.norm_2(r)
    u = r / c
    cos_a = (a**2 + c**2 - b**2) / (2 * a * c)
    sin_a = ca.sqrt(1 - cos_a**2)
    return A + a * (cos_a * u + sigma * sin_a * _perp(u)), c, cos_a, sin_a


def inner_pin_numeric(A, B, a: float, b: float, sigma: int) -> np.ndarray:
    """E (2,) of ``inner_pin`` at numeric A, B (2,)."""
    return np.array(ca.evalf(inner_pin(ca.DM(np.asarray(A, float)),
                                       ca.DM(np.asarray(B, float)), a, b, sigma))).ravel()


def slide_pin(A, P0, t, a: float, sigma: int):
    """(E (2,), s, h) of the RRP dyad: E on the line P0 + s t (t unit), |E − A| = a, branch
    σ; h: the distance of A from the line (signed)."""
    w = A - P0
    h = t[0] * w[1] - t[1] * w[0]
    s = t[0] * w[0] + t[1] * w[1] + sigma * ca.sqrt(a**2 - h**2)
    return P0 + s * t, s, h


def slide_reach(A, P0, t, a: float) -> tuple[float, float]:
    """(distance of A from the line P0 + s t, a) at numeric values: closes if the first ≤ a."""
    w, t = np.asarray(A, float) - np.asarray(P0, float), np.asarray(t, float)
    return abs(float(t[0] * w[1] - t[1] * w[0])), a


def reach(A, B, a: float, b: float) -> tuple[float, float, float]:
    """(c, lower, upper) at numeric A, B: the dyad closes for lower ≤ c ≤ upper."""
    return float(np.linalg.norm(np.asarray(B) - np.asarray(A))), abs(a - b), a + b


def branch_of(A, B, E) -> int:
    """σ of the numeric configuration A, B, E: the side of the line A → B that E is on."""
    r, e = np.asarray(B) - np.asarray(A), np.asarray(E) - np.asarray(A)
    return 1 if r[0] * e[1] - r[1] * e[0] > 0 else -1


def transmission_angle(u, v) -> ca.SX:
    """The acute angle (rad, 0 = toggle, π/2 best) between the lines along u and v (2,)."""
    cross = u[0] * v[1] - u[1] * v[0]
    dot = u[0] * v[0] + u[1] * v[1]
    return ca.atan2(ca.fabs(cross), ca.fabs(dot))


@dataclass(frozen=True)
class DyadClosure:
    """Closure of a dyad module, symbolic in q (n).

    chain: the chain (k) — the prefix joints, then the two own joints — over q_k =
    [q_pre (n_pre), q_own (2)]; n_joints: number of prefix joints (the dyad's bodies are
    links n_joints + 1 and n_joints + 2); J (n_k, n), H (n_k matrices (n, n)): J_k and
    H_k; G_own (2, 2) at the far pin (singular at a toggle); eta: q̇ (n,) → q̇ᵀ H_k q̇
    (n_k,), the same closure contracted with q̇ first (no H formed: what the forward
    dynamics needs).
    """

    chain: LinkChain
    n_joints: int
    n_pre: int
    J: ca.SX
    H: list
    G_own: ca.SX
    J_E1: ca.SX
    J_Ek: ca.SX
    eta: object = None

    def carrier(self, k: int) -> BodyChain:
        """The BodyChain of the dyad's own body k (1 or 2)."""
        return BodyChain(self.chain, self.n_joints + k, self.J, self.H, self.eta)


def close_on_prefix(prefix: BodyChain | None, own: tuple[ScrewJoint, ScrewJoint], E,
                    target: Influence, n: int) -> DyadClosure:
    """J_k, H_k of the chain ``prefix`` + ``own`` joints whose far point E (3,) (on the
    second own body) is also reached by chain (1) with influence ``target`` in q (n)."""
    if prefix is None:
        joints, A, J_c, H_c = (), np.zeros((0, 0)), ca.SX.zeros(0, n), []
    else:
        joints, A = prefix.joints, prefix.A
        J_c = ca.SX.eye(n) if prefix.J is None else prefix.J
        H_c = [ca.SX.zeros(n, n)] * n if prefix.H is None else prefix.H
    nj, nc = A.shape
    B = np.zeros((nj + 2, nc + 2))
    B[:nj, :nc] = A
    B[nj, nc] = B[nj + 1, nc + 1] = 1.0
    chain = LinkChain((*joints, *own), B)
    inf_k = chain.influence(E)
    G = inf_k.G[PLANE, :]
    G_pre, G_own = G[:, :nc], G[:, nc:]
    G_inv = ca.inv(G_own)
    J_E1 = target.G[PLANE, :]
    J_own = ca.mtimes(G_inv, J_E1 - ca.mtimes(G_pre, J_c) if nc else J_E1)
    J_k = ca.vertcat(J_c, J_own)
    H_E1, H_Ek = target.H[PLANE], inf_k.H[PLANE]
    rhs = []
    for r in range(2):
        term = H_E1[r] - ca.mtimes([J_k.T, H_Ek[r], J_k])
        for k in range(nc):
            term -= G_pre[r, k] * H_c[k]
        rhs.append(term)
    H_k = list(H_c) + star(G_inv, rhs)
    eta_c = prefix.eta if prefix is not None and prefix.eta is not None else None

    def eta(qdot):
        """q̇ᵀ H_k q̇ = [η_pre; G_own⁻¹ (q̇ᵀ H_E^(1) q̇ − q̇_kᵀ H_E^(k) q̇_k − G_pre η_pre)]."""
        pre = eta_c(qdot) if eta_c is not None else ca.SX.zeros(nc)
        r = target.products(qdot)[0][PLANE] - inf_k.products(ca.mtimes(J_k, qdot))[0][PLANE]
        if nc:
            r -= ca.mtimes(G_pre, pre)
        return ca.vertcat(pre, ca.mtimes(G_inv, r))
    return DyadClosure(chain, nj, nc, J_k, H_k, G_own, J_E1, G, eta)


def close_rrr(A2, E2, B2, first: BodyChain | None, second_target: Influence,
              n: int) -> DyadClosure:
    """The RRR dyad's closure: own joints R at A and R at E, far pin B reached by chain (1)
    (``second_target``: influence of B w.r.t. q through the body that carries it)."""
    own = (ScrewJoint(REVOLUTE, X_AXIS, embed(A2)), ScrewJoint(REVOLUTE, X_AXIS, embed(E2)))
    return close_on_prefix(first, own, embed(B2), second_target, n)


def close_cylinder_on(L2, E2, base: BodyChain | None, eye_target: Influence,
                      n: int) -> CylinderClosure:
    """A cylinder closure (RPR dyad) whose barrel sits on ``base`` (None: the frame) and
    whose rod eye E is reached by chain (1) with ``eye_target`` (in q): q_k = [q_pre, θ, d]."""
    L, E = embed(L2), embed(E2)
    r = E - L
    d = ca.norm_2(r)
    u = r / d
    own = (ScrewJoint(REVOLUTE, X_AXIS, L), ScrewJoint(PRISMATIC, u, L))
    cl = close_on_prefix(base, own, E, eye_target, n)
    return CylinderClosure(ca.atan2(r[2], r[1]), d, L, u, cl.chain, cl.n_joints, cl.J_E1,
                           cl.J_Ek, cl.J, cl.H, cl.eta)


def close_rrp(A2, E2, t2, guide: BodyChain | None, rod_target: Influence,
              n: int) -> DyadClosure:
    """The RRP dyad's closure: own joints P along the guide direction t (the slider) and R
    at E (the rod), far pin A reached by chain (1) (``rod_target``: influence of A w.r.t.
    q through the rod's host); the chain's prefix is the guide's (None: the frame)."""
    own = (ScrewJoint(PRISMATIC, embed(t2), embed(E2)), ScrewJoint(REVOLUTE, X_AXIS, embed(E2)))
    return close_on_prefix(guide, own, embed(A2), rod_target, n)
