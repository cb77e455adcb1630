"""Position kinematics of the explicit links and their serial chains, in the base frame.

Each link's absolute angle is linear in q (α = a·q + b), and each link turns about a point
of its parent, or slides on it (a telescopic stage: its joint point moves along a line of
the parent by s = c·q + const, its angle the parent's plus a constant). The chain of a link
is the path from the ground: one joint per link, revolute at the link's origin with joint
coordinate φ = α_link − α_parent = A_row · q + const, or prismatic along the line (a pure
translation's twist: S_n the line's direction, φ = s). The influence coefficients of a
point w.r.t. q then follow from those w.r.t. φ by the constant map A (G_q = G_φ A,
H_q = Aᵀ H_φ A): screw theory, with no differentiation.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from redyn.mechanics.mechanism import Mechanism
from redyn.mechanics.screw import (
    PRISMATIC,
    REVOLUTE,
    Influence,
    ScrewJoint,
    congruence,
    influence,
)

X_AXIS = ca.SX([1.0, 0.0, 0.0])   # normal of the base plane O-YZ


def embed(p2) -> ca.SX:
    """A planar point [Y, Z] as a 3-vector (0, Y, Z)."""
    return ca.vertcat(0, p2[0], p2[1])


def as_local(v2):
    """A point of a body's frame (2,) as CasADi: DM for numbers, SX if symbolic."""
    if isinstance(v2, (ca.SX, ca.MX)) or any(isinstance(x, ca.SX) for x in v2):
        return ca.vertcat(v2[0], v2[1])
    return ca.DM(v2)


def rot(alpha, v2) -> ca.SX:
    """Rotate the planar vector v2 (2,) by alpha (rad) about +X."""
    c, s = ca.cos(alpha), ca.sin(alpha)
    return ca.vertcat(c * v2[0] - s * v2[1], s * v2[0] + c * v2[1])


@dataclass(frozen=True)
class LinkChain:
    """A serial chain: joints and the constant map A (j, n) from the coordinates to the
    joint coordinates (φ = A q + const)."""

    joints: tuple[ScrewJoint, ...]
    A: np.ndarray

    def influence(self, P, link: int | None = None) -> Influence:
        """Influence coefficients of point P (3,) on link ``link`` (default the last)
        w.r.t. the chain's coordinates (the columns of A)."""
        inf = influence(self.joints, P, link)
        A = ca.SX(ca.DM(self.A))
        return Influence(ca.mtimes(inf.G, A), congruence(inf.H, A),
                         ca.mtimes(inf.Gw, A), congruence(inf.Hw, A),
                         lambda qdot: inf.products(ca.mtimes(A, qdot)))


class TreeKinematics:
    """Symbolic positions of all links for coordinates q (SX (n,))."""

    def __init__(self, mech: Mechanism, q: ca.SX):
        self.mech, self.q = mech, q
        self.angle: dict[str, ca.SX] = {}
        self.origin: dict[str, ca.SX] = {}   # planar (2,)
        for name in mech.links:
            self._place(name)

    def _place(self, name: str) -> None:
        if name in self.angle:
            return
        link = self.mech.links[name]
        a, b = link.angle
        self.angle[name] = ca.mtimes(ca.DM(a).T, self.q) + b
        joint = ca.SX(ca.DM(link.origin))
        if link.slide is not None:
            joint = joint + ca.DM(link.slide.axis) * self.displacement(name)
        if link.parent is None:
            self.origin[name] = joint
        else:
            self._place(link.parent)
            self.origin[name] = self.origin[link.parent] + rot(self.angle[link.parent], joint)

    def displacement(self, link: str) -> ca.SX:
        """The slide s (m) of a sliding link on its parent (SX)."""
        sl = self.mech.links[link].slide
        return ca.mtimes(ca.DM(sl.coeffs).T, self.q) + sl.offset

    def slide_axis(self, link: str) -> ca.SX:
        """Base-frame unit direction (2,) of a sliding link's line."""
        link_ = self.mech.links[link]
        axis = ca.DM(link_.slide.axis)
        return axis if link_.parent is None else rot(self.angle[link_.parent], axis)

    def point(self, link: str, local) -> ca.SX:
        """Base-frame position (2,) of a point given in the link's frame (2,)."""
        return self.origin[link] + rot(self.angle[link], as_local(local))

    def barrel_pivot(self, act) -> ca.SX:
        """Base-frame position (2,) of a cylinder's barrel pivot (fixed, or on its link)."""
        if act.barrel_link is None:
            return ca.SX(ca.DM(act.barrel_pivot))
        return self.point(act.barrel_link, act.barrel_pivot)

    def named_point(self, link: str, point: str) -> ca.SX:
        return self.point(link, self.mech.links[link].points[point])

    def path(self, link: str) -> list[str]:
        """Links from the ground to ``link``, ground side first."""
        out = []
        while link is not None:
            out.append(link)
            link = self.mech.links[link].parent
        return out[::-1]

    def chain(self, link: str) -> LinkChain:
        """The serial chain that carries ``link``: one joint per link on the path, revolute
        at its origin, or prismatic along its line for a sliding link."""
        joints, rows, parent_a = [], [], np.zeros(self.mech.n)
        for name in self.path(link):
            lk = self.mech.links[name]
            a = lk.angle[0]
            if lk.slide is not None:
                joints.append(ScrewJoint(PRISMATIC, embed(self.slide_axis(name)),
                                         embed(self.origin[name])))
                rows.append(np.asarray(lk.slide.coeffs, float))
            else:
                joints.append(ScrewJoint(REVOLUTE, X_AXIS, embed(self.origin[name])))
                rows.append(a - parent_a)
            parent_a = a
        return LinkChain(tuple(joints), np.array(rows))


@dataclass(frozen=True)
class BodyChain:
    """How a body moves: it is link ``link`` (1-based) of the serial ``chain``, whose
    coordinates q_c map onto q by q̇_c = J q̇, q̈_c = J q̈ + q̇ᵀ H q̇ (J (n_c, n), H a list of
    n_c matrices (n, n)); eta: q̇ (n,) → q̇ᵀ H q̇ (n_c,) without forming H. J None means
    q_c = q (an explicit link: J = I, H = 0)."""

    chain: LinkChain
    link: int
    J: ca.SX | None = None
    H: list | None = None
    eta: object | None = None

    @property
    def joints(self) -> tuple[ScrewJoint, ...]:
        """The joints up to this body."""
        return self.chain.joints[:self.link]

    @property
    def A(self) -> np.ndarray:
        """(link, n_c): the joint map of those joints."""
        return self.chain.A[:self.link]

    def influence_q(self, P) -> Influence:
        """Influence coefficients of point P (3,) of this body w.r.t. q:
        G = G_c J, H[r] = Jᵀ H_c[r] J + Σ_l G_c[r, l] H[l] (and likewise for ω)."""
        inf = self.chain.influence(P, self.link)
        if self.J is None:
            return inf

        def lift(G, Hs):
            return [ca.mtimes([self.J.T, Hs[r], self.J])
                    + sum((G[r, k] * self.H[k] for k in range(G.shape[1])),
                          ca.SX.zeros(self.J.shape[1], self.J.shape[1])) for r in range(3)]

        def bias(qdot):          # q̇_cᵀ H_c q̇_c + G_c (q̇ᵀ H q̇), q̇_c = J q̇
            a, aw = inf.products(ca.mtimes(self.J, qdot))
            eta = self.eta(qdot)
            return a + ca.mtimes(inf.G, eta), aw + ca.mtimes(inf.Gw, eta)
        return Influence(ca.mtimes(inf.G, self.J), lift(inf.G, inf.H),
                         ca.mtimes(inf.Gw, self.J), lift(inf.Gw, inf.Hw), bias)
