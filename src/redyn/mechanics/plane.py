"""The planar engine's plane placed in 3-D: where its points, axes and bodies are in the
base frame when a slewing base carries it (issue 26; the plane as data, one engine).

The engine works in the plane's own 3-D frame: a planar point [Y, Z] is (0, Y, Z) and every
pin's axis is +X, the plane's normal n. A planar machine's plane is the base frame itself
(``SlewPlane`` is not used: nothing moves it). A slewing machine's plane is fixed in the
carriage frame U, which turns by ψ about the slew axis k through S:

    p = S + R_k(ψ) (O + F p_plane),        v = R_k(ψ) F v_plane

(F (3, 3): columns n, e_Y, e_Z of the plane in U; O: the plane's origin in U; R_k the
rotation about k, Rodrigues). Every body's serial chain then starts with the slew joint
(R, axis k through S, coordinate ψ), followed by its planar joints carried into the base
frame: the same screw coefficients (Table 2), now in 3-D, so the Hessians pick up the cross
terms S_ψ × S_n of the slew and pin axes (centrifugal and Coriolis loads of the swing). The
loop closures stay in the plane, where they do not depend on ψ: a module's coordinates
gain ψ in front, q_i' = [ψ, q_i], J_i' = [e_ψ; J_i], H_i' = [0; H_i]. A body's inertia
tensor in the base frame is R_b I_b R_bᵀ with R_b = R_k(ψ) F R_plane(φ), R_plane(φ) the
body frame in the plane's frame (x = (0, cos φ, sin φ), y = (0, −sin φ, cos φ), z = n).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from redyn.mechanics.kinematics import BodyChain, LinkChain
from redyn.mechanics.mechanism import Slew
from redyn.mechanics.modules import BodyMotion
from redyn.mechanics.screw import REVOLUTE, ScrewJoint


def rotation(axis, angle) -> ca.SX:
    """R (3, 3) turning by ``angle`` (rad, SX) about the unit ``axis`` (3,) (Rodrigues)."""
    k = np.asarray(axis, float)
    c, s = ca.cos(angle), ca.sin(angle)
    K = ca.DM([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return c * ca.DM.eye(3) + s * K + (1 - c) * ca.DM(np.outer(k, k))


def plane_frame(c, s) -> ca.SX:
    """R_plane (3, 3): a body frame turned by φ (cos φ = c, sin φ = s) in the plane, in the
    plane's frame (columns x, y, z = n)."""
    return ca.vertcat(ca.horzcat(0, 0, 1), ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0))


def is_tensor(x) -> bool:
    """True for a 3 × 3 tensor (an array, DM or SX), False for a number or a symbol."""
    return tuple(getattr(x, "shape", ())) == (3, 3)


def tensor(body, inertia) -> ca.SX | np.ndarray:
    """The inertia tensor (3, 3) of a link or dyad body in its frame: ``inertia`` itself
    when it is a tensor (the run-time 3-D parameters, mechanics/inertial_spatial.py), else
    the file's tensor with I_zz = ``inertia`` (the planar moment: a number or an SX
    parameter), or diag(0, 0, I) (also for ``body`` None: a point mass such as the
    payload)."""
    if is_tensor(inertia):
        return ca.SX(inertia) if isinstance(inertia, (ca.SX, ca.DM)) else ca.SX(ca.DM(inertia))
    base = (np.zeros((3, 3)) if body is None or body.tensor is None
            else np.array(body.tensor, float))
    T = ca.SX(ca.DM(base))
    T[2, 2] = inertia
    return T


def split_com(com, lateral) -> tuple:
    """(planar com [x, y], lateral offset along n) of a com given as [x, y] (the offset
    ``lateral``) or [x, y, z] (z the offset; numbers or SX)."""
    n = com.shape[0] if isinstance(com, (ca.SX, ca.DM)) else len(com)
    if n == 3:
        return (com[0], com[1]), com[2]
    return com, lateral


class SlewPlane:
    """The plane of a slewing machine at the symbolic coordinates q (SX (n,)).

    ``R`` (3, 3): R_k(ψ); ``RF`` (3, 3): R_k(ψ) F; ``joint``: the slew joint; ``T`` (3, 3):
    the map of a vector of the carriage frame U into the frame of the vectors.

    ``carriage_frame``: every vector in the plane's own frame at its origin O (columns n,
    e_Y, e_Z of F, fixed in U) instead, for the dynamics: a point of the front is its
    planar (lateral, Y, Z) itself, R = RF = I, no sine or cosine of ψ. Turning the whole
    machine about the fixed slew axis changes neither |v| nor ωᵀ I ω, and a frame fixed
    in U changes neither, so the kinetic energy, M and C q̇ do not depend on ψ and equal
    their values at ψ = 0; the potential −Σ m g⃗ · R(ψ) p₀ is that of ψ = 0 with g⃗ turned
    into the plane's frame, Fᵀ R(ψ)ᵀ g⃗ (``gravity``: Fᵀ g⃗ when the axis is vertical).
    The plane's frame keeps the front's planar numbers exact and its vectors sparse
    (the slew axis Fᵀ k, the pins' axis (1, 0, 0)): fewer operations than in U."""

    def __init__(self, slew: Slew, q: ca.SX, carriage_frame: bool = False):
        self.slew, self.n = slew, q.shape[0]
        self.carriage_frame = carriage_frame
        self._psi = q[slew.coordinate]
        F = ca.DM(slew.frame)
        if carriage_frame:          # the plane's frame at O: U-vectors x ↦ Fᵀ (x − O_U)
            self.R = self.RF = ca.DM.eye(3)
            self.T = F.T
            self.S = -ca.mtimes(F.T, ca.DM(slew.origin))
            self.O = ca.DM.zeros(3)
        else:                       # the base frame
            self.R = rotation(slew.axis, self._psi)
            self.RF = ca.mtimes(self.R, F)
            self.T = self.R
            self.S = ca.DM(slew.point)
            self.O = self.S + ca.mtimes(self.R, ca.DM(slew.origin))
        axis = ca.mtimes(self.T, ca.DM(slew.axis)) if carriage_frame else ca.DM(slew.axis)
        self.joint = ScrewJoint(REVOLUTE, ca.SX(axis), ca.SX(self.S))
        self.e = np.zeros(self.n)
        self.e[slew.coordinate] = 1.0

    def gravity(self, g) -> ca.SX | ca.DM:
        """g⃗ (3,) in the frame of the vectors: as given, or Fᵀ R(ψ)ᵀ g⃗ in the plane's frame
        (Fᵀ g⃗ when g⃗ is parallel to the slew axis)."""
        g = ca.DM(g) if not isinstance(g, (ca.SX, ca.MX)) else g
        if not self.carriage_frame:
            return g
        k = np.asarray(self.slew.axis, float)
        if isinstance(g, ca.DM):
            gv = np.array(g).ravel()
            parallel = np.linalg.norm(np.cross(gv, k)) <= 1e-15 * (np.linalg.norm(gv) + 1e-300)
        else:       # a symbolic g⃗ along Z (the printed equations' g): is k along Z?
            parallel = (isinstance(g, ca.SX) and g[0].is_zero() and g[1].is_zero()
                        and np.linalg.norm(k[:2]) <= 1e-15)
        if parallel:
            return ca.mtimes(self.T, g)
        return ca.mtimes(self.T, ca.mtimes(rotation(self.slew.axis, self._psi).T, g))

    # -- positions -----------------------------------------------------------------------
    def point(self, p3) -> ca.SX:
        """Base-frame position (3,) of a point (3,) of the plane's frame (0, Y, Z)."""
        return self.O + ca.mtimes(self.RF, p3)

    def planar(self, p2, lateral=0.0) -> ca.SX:
        """Base-frame position (3,) of the planar point [Y, Z] (2,), ``lateral`` along n."""
        return self.point(ca.vertcat(lateral, p2[0], p2[1]))

    def carriage_point(self, p3) -> ca.SX:
        """Position (3,) of a point (3,) given in the carriage frame U (relative to S):
        numbers, or SX entries (the run-time inertial parameters)."""
        entries = [p3[k] for k in range(3)]
        p = (ca.vertcat(*entries) if any(isinstance(x, (ca.SX, ca.MX)) for x in entries)
             else ca.DM(np.asarray(entries, float)))
        if self.carriage_frame:
            return ca.mtimes(self.T, p - ca.DM(self.slew.origin))
        return self.S + ca.mtimes(self.R, p)

    def carry(self, j: ScrewJoint) -> ScrewJoint:
        """A planar joint (plane frame) in the frame of the vectors."""
        if self.carriage_frame:
            return j
        return ScrewJoint(j.kind, ca.mtimes(self.RF, j.axis), self.point(j.point))

    # -- chains --------------------------------------------------------------------------
    def carried(self, bc: BodyChain) -> BodyChain:
        """The body's chain in 3-D: the slew joint, then its planar joints carried. An
        explicit link keeps q as chain coordinates (A gains the row e_ψ); a closed body's
        coordinates gain ψ in front (J' = [e_ψ; J], H' = [0; H], η' = [0; η])."""
        joints = (self.joint, *(self.carry(j) for j in bc.chain.joints))
        if bc.J is None:
            return BodyChain(LinkChain(joints, np.vstack([self.e, bc.chain.A])), bc.link + 1)
        nj, nc = bc.chain.A.shape
        A = np.zeros((nj + 1, nc + 1))
        A[0, 0], A[1:, 1:] = 1.0, bc.chain.A
        J = ca.vertcat(ca.SX(ca.DM(self.e)).T, bc.J)
        H = [ca.SX.zeros(self.n, self.n)] + list(bc.H)
        eta = bc.eta
        return BodyChain(LinkChain(joints, A), bc.link + 1, J, H,
                         lambda qdot: ca.vertcat(0, eta(qdot)))

    def carriage_chain(self) -> BodyChain:
        """The carriage: link 1 of the chain of the slew joint alone (coordinates q)."""
        return BodyChain(LinkChain((self.joint,), self.e[None, :]), 1)

    # -- bodies --------------------------------------------------------------------------
    def body(self, name: str, mass, I_body, com3, bc: BodyChain, c, s) -> BodyMotion:
        """BodyMotion of a body on ``bc`` (already ``carried``): com3 (3,) its centre of mass
        in the frame of the vectors, I_body (3, 3) its tensor in its frame, turned by φ in
        the plane (cos φ = c, sin φ = s); influence in the chain's coordinates."""
        I = in_plane(ca.SX(I_body), c, s)
        if not self.carriage_frame:
            I = ca.mtimes([self.RF, I, self.RF.T])
        return BodyMotion(name, mass, I, bc.chain.influence(com3, bc.link))

    def carriage_body(self, mass, inertia_U, com_U=None) -> BodyMotion:
        """BodyMotion of the carriage (its tensor (3, 3) about its com, in U; its com (3,)
        in U, default the file's)."""
        com = self.carriage_point(self.slew.body.com if com_U is None else com_U)
        bc = self.carriage_chain()
        return BodyMotion(self.slew.carriage, mass, ca.mtimes([self.T, inertia_U, self.T.T]),
                          bc.chain.influence(com, 1))


def in_plane(I, c, s) -> ca.SX:
    """R_plane I R_planeᵀ (3, 3) in the plane's frame (n, Y, Z) of a body tensor I (3, 3)
    turned by φ in the plane (cos φ = c, sin φ = s), in the double angle: with
    A = (I_xx + I_yy)/2, B = (I_xx − I_yy)/2, c₂ = c² − s², s₂ = 2cs the in-plane block is
    [A + B c₂ − I_xy s₂, B s₂ + I_xy c₂; ·, A − B c₂ + I_xy s₂] (the same numbers as the
    product, in fewer operations)."""
    c2, s2 = c * c - s * s, 2 * c * s
    A, B = 0.5 * (I[0, 0] + I[1, 1]), 0.5 * (I[0, 0] - I[1, 1])
    YY = A + B * c2 - I[0, 1] * s2
    YZ = B * s2 + I[0, 1] * c2
    ZZ = 2 * A - YY
    nY = c * I[0, 2] - s * I[1, 2]
    nZ = s * I[0, 2] + c * I[1, 2]
    return ca.vertcat(ca.horzcat(I[2, 2], nY, nZ), ca.horzcat(nY, YY, YZ),
                      ca.horzcat(nZ, YZ, ZZ))
