"""Symbolic positions and carrying chains of every body of a machine: the explicit links
(``kinematics.TreeKinematics``, angles linear in q) and then the RRR and RRP dyads in
closing order (``dyad``: closed-form positions, J_k and H_k by the closure with known
prefix).

The assembly branch σ of each dyad is chosen at the reference configuration (``branch``):
the one whose body angle is nearest the ``reference_angle`` of the file, and kept
everywhere. A dyad that cannot close there, or whose hint is far from both assemblies, is
a ``ModelFileError``.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from redyn.mechanics.branch import rrp_branch, rrr_branch
from redyn.mechanics.dyad import (
    DyadClosure,
    close_rrp,
    close_rrr,
    inner_pin_parts,
    slide_pin,
    transmission_angle,
)
from redyn.mechanics.kinematics import X_AXIS, BodyChain, TreeKinematics, as_local, embed, rot
from redyn.mechanics.mechanism import Mechanism
from redyn.mechanics.screw import PRISMATIC, REVOLUTE, Influence, ScrewJoint
from redyn.mechanics.stage import Stage, compose


class Placement:
    """Positions (2,) in the base frame, angles (rad) and BodyChains of all bodies at the
    symbolic coordinates q (SX (n,)): ``origin``, ``angle``, ``carrier``; ``closures``
    {dyad name: DyadClosure}, ``sigma`` {dyad name: ±1}, ``transmission`` {dyad name: SX},
    ``inner`` {dyad name: inner pin E (2,)}.

    A dyad body is turned by (cos φ, sin φ) taken from the unit vector along one of its
    sides (``turn``: no atan2, sin or cos in the compiled model); ``printable`` turns it by
    the sine and cosine of its angle φ itself (the same numbers, the form the printed
    equations name)."""

    def __init__(self, mech: Mechanism, q: ca.SX, printable: bool = False):
        self.mech, self.q, self.printable = mech, q, printable
        self.tree = TreeKinematics(mech, q)
        self.angle = dict(self.tree.angle)
        self.origin = dict(self.tree.origin)
        self.local = {name: link.points for name, link in mech.links.items()}
        self.carrier = {name: BodyChain(self.tree.chain(name), len(self.tree.path(name)))
                        for name in mech.links}
        self.closures: dict[str, DyadClosure] = {}
        self.sigma: dict[str, int] = {}
        self.transmission: dict[str, ca.SX] = {}
        self.inner: dict[str, ca.SX] = {}       # {dyad name: its inner pin E (2,)}
        # {dyad body: (cos, sin) of its angle}, from the unit vector along one of its sides
        # (no atan2, sin, cos in the compiled model)
        self.turn: dict[str, tuple] = {}
        # {dyad name: its closed form's steps (outer pins, c, cos α, sin α; or P0, t, h, s)}
        self.parts: dict[str, dict] = {}
        for dyad in mech.dyads:
            if isinstance(dyad, Stage):
                self._place_stage(dyad)
            else:
                (self._place_rrp if dyad.guide else self._place_rrr)(dyad)

    def named_point(self, body: str, point: str) -> ca.SX:
        """Base-frame position (2,) of a named point of a body, or of a fixed point."""
        if body == "ground":
            return ca.SX(ca.DM(self.mech.points[point]))
        return self.point(body, self.local[body][point])

    def point(self, body: str, local) -> ca.SX:
        """Base-frame position (2,) of a point given in the body's frame (2,)."""
        if body in self.turn:
            c, s = self.turn[body]
            return self.origin[body] + ca.vertcat(c * local[0] - s * local[1],
                                                  s * local[0] + c * local[1])
        return self.origin[body] + rot(self.angle[body], as_local(local))

    def body_angle(self, body: str) -> ca.SX:
        """Absolute angle (rad) of a body's x axis (0 for the ground)."""
        return ca.SX(0) if body == "ground" else self.angle[body]

    def _carrier(self, host: str) -> BodyChain | None:
        return None if host == "ground" else self.carrier[host]

    def _target(self, host: str, P) -> Influence:
        """Influence of the point P (2,) of ``host`` w.r.t. q (zero on the frame)."""
        n = self.mech.n
        if host != "ground":
            return self.carrier[host].influence_q(embed(P))
        return Influence(ca.SX.zeros(3, n), [ca.SX.zeros(n, n)] * 3, ca.SX.zeros(3, n),
                         [ca.SX.zeros(n, n)] * 3)

    def _numeric(self, *exprs):
        f = ca.Function("reference", [self.q], list(exprs))
        return [np.array(v).ravel() for v in f(self.mech.q_reference)]

    def _set(self, body, e, r, point, local) -> None:
        """Place ``body`` (a DyadBody) so that its local vector r (2,) points along the unit
        vector e (2,, SX), its point ``local`` at ``point``: angle atan2(e) − atan2(r)."""
        beta = math.atan2(r[1], r[0])
        cb, sb = math.cos(beta), math.sin(beta)
        self.angle[body.name] = ca.atan2(e[1], e[0]) - beta
        if not self.printable:
            self.turn[body.name] = (e[0] * cb + e[1] * sb, e[1] * cb - e[0] * sb)
        self.local[body.name] = body.points
        self.origin[body.name] = ca.SX.zeros(2)
        self.origin[body.name] = point - self.point(body.name, local)

    def _place_rrr(self, dyad) -> None:
        (h1, pa_host, pa_own), (h2, pb_host, pb_own) = dyad.outer
        b1, b2 = dyad.bodies
        e1, e2 = dyad.inner
        A, B = self.named_point(h1, pa_host), self.named_point(h2, pb_host)
        r1 = np.asarray(b1.points[e1]) - np.asarray(b1.points[pa_own])   # A → E on body 1
        r2 = np.asarray(b2.points[pb_own]) - np.asarray(b2.points[e2])   # E → B on body 2
        a, b = float(np.linalg.norm(r1)), float(np.linalg.norm(r2))
        A0, B0 = self._numeric(A, B)
        sigma = rrr_branch(self.mech.source, dyad.field, dyad.bodies, A0, B0, a, b, r1, r2)
        E, c, cos_a, sin_a = inner_pin_parts(A, B, a, b, sigma)
        self.inner[dyad.name] = E
        self.parts[dyad.name] = {"A": A, "B": B, "c": c, "cos": cos_a, "sin": sin_a}
        self._set(b1, (E - A) * (1 / a), r1, A, b1.points[pa_own])
        self._set(b2, (B - E) * (1 / b), r2, E, b2.points[e2])
        cl = close_rrr(A, E, B, self._carrier(h1), self._target(h2, B), self.mech.n)
        self.closures[dyad.name], self.sigma[dyad.name] = cl, sigma
        self.carrier[b1.name], self.carrier[b2.name] = cl.carrier(1), cl.carrier(2)
        self.transmission[dyad.name] = transmission_angle(E - A, B - E)

    def _place_stage(self, st: Stage) -> None:
        """A stage on a dyad body: its host's chain and one joint of its own (stage.py)."""
        host, body = st.host, st.bodies[0]
        own = np.asarray(body.points[st.own_point], float)
        qc = self.q[st.coordinate] if st.coordinate >= 0 else None
        if st.joint == "P":
            G1, G2 = (self.named_point(host, p) for p in st.line)
            t = (G2 - G1) / ca.norm_2(G2 - G1)
            S = G2 + qc * t
            self._set(body, t, (1.0, 0.0), S, own)
            joint = ScrewJoint(PRISMATIC, embed(t), embed(S))
        else:
            A = self.named_point(host, st.host_point)
            c, s = self.turn.get(host) or (ca.cos(self.angle[host]), ca.sin(self.angle[host]))
            if st.joint == "W":           # turned as its host, on its host's chain
                self._set(body, ca.vertcat(c, s), (1.0, 0.0), A, own)
                self.carrier[body.name] = self.carrier[host]
                return
            ang = qc + st.offset
            e = ca.vertcat(c * ca.cos(ang) - s * ca.sin(ang), s * ca.cos(ang) + c * ca.sin(ang))
            self._set(body, e, (1.0, 0.0), A, own)
            joint = ScrewJoint(REVOLUTE, X_AXIS, embed(A))
        self.carrier[body.name] = compose(self.carrier[host], joint, st.coordinate, self.mech.n)

    def _place_rrp(self, dyad) -> None:
        """Rod (first body) pinned at A to h1 and at E to the slider (second body), whose
        point S runs on the line G1 → G2 of the guide h2, its x axis along that line."""
        (h1, pa_host, pa_own), (h2, _, s_own) = dyad.outer
        rod, slider = dyad.bodies
        e_rod, e_slider = dyad.inner
        A = self.named_point(h1, pa_host)
        G1, G2 = (self.named_point(h2, g) for g in dyad.guide)
        d = G2 - G1
        t = d / ca.norm_2(d)
        phi_s = ca.atan2(t[1], t[0])                       # the slider's x axis
        o = np.asarray(slider.points[e_slider]) - np.asarray(slider.points[s_own])
        P0 = G1 + ca.vertcat(t[0] * o[0] - t[1] * o[1], t[1] * o[0] + t[0] * o[1])
        r1 = np.asarray(rod.points[e_rod]) - np.asarray(rod.points[pa_own])   # A → E
        a = float(np.linalg.norm(r1))
        A0, P00, t0, phi0 = self._numeric(A, P0, t, phi_s)
        sigma = rrp_branch(self.mech.source, dyad.field, dyad.bodies, A0, P00, t0, a, r1,
                           float(phi0[0]))
        E, slide, h = slide_pin(A, P0, t, a, sigma)
        self.inner[dyad.name] = E
        self.parts[dyad.name] = {"A": A, "P0": P0, "t": t, "h": h, "s": slide}
        self._set(rod, (E - A) * (1 / a), r1, A, rod.points[pa_own])
        self._set(slider, t, (1.0, 0.0), E, slider.points[e_slider])
        cl = close_rrp(A, E, t, self._carrier(h2), self._target(h1, A), self.mech.n)
        self.closures[dyad.name], self.sigma[dyad.name] = cl, sigma
        self.carrier[slider.name], self.carrier[rod.name] = cl.carrier(1), cl.carrier(2)
        self.transmission[dyad.name] = transmission_angle(E - A, ca.vertcat(-t[1], t[0]))
