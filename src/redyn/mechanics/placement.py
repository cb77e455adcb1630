"""Symbolic positions and carrying chains of every body of a machine: the explicit links
(``kinematics.TreeKinematics``, angles linear in q) and then the RRR dyads in closing order
(``dyad``: closed-form positions, J_k and H_k by the closure with known prefix).

The assembly branch σ of each dyad is chosen at the reference configuration: the one whose
body angle is nearest the ``reference_angle`` of the file, and kept everywhere. A dyad that
cannot close there, or whose hint is far from both assemblies, is a ``ModelFileError``.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from redyn.errors import ModelFileError
from redyn.mechanics.dyad import DyadClosure, close_rrr, inner_pin, reach, transmission_angle
from redyn.mechanics.kinematics import BodyChain, TreeKinematics, embed, rot
from redyn.mechanics.mechanism import Mechanism
from redyn.mechanics.screw import Influence

# A reference_angle this far (deg) from both assemblies is taken for a mistake in the file.
BRANCH_TOLERANCE = 30.0


def _wrap_deg(x: float) -> float:
    return (x + 180.0) % 360.0 - 180.0


class Placement:
    """Positions (2,) in the base frame, angles (rad) and BodyChains of all bodies at the
    symbolic coordinates q (SX (n,)): ``origin``, ``angle``, ``carrier``; ``closures``
    {dyad name: DyadClosure}, ``sigma`` {dyad name: ±1}, ``transmission`` {dyad name: SX},
    ``inner`` {dyad name: inner pin E (2,)}."""

    def __init__(self, mech: Mechanism, q: ca.SX):
        self.mech, self.q = mech, q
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
        for dyad in mech.dyads:
            self._place(dyad)

    def named_point(self, body: str, point: str) -> ca.SX:
        """Base-frame position (2,) of a named point of a body, or of a fixed point."""
        if body == "ground":
            return ca.SX(ca.DM(self.mech.points[point]))
        return self.point(body, self.local[body][point])

    def point(self, body: str, local) -> ca.SX:
        """Base-frame position (2,) of a point given in the body's frame (2,)."""
        return self.origin[body] + rot(self.angle[body], ca.DM(local))

    def _carrier(self, host: str) -> BodyChain | None:
        return None if host == "ground" else self.carrier[host]

    def _place(self, dyad) -> None:
        (h1, pa_host, pa_own), (h2, pb_host, pb_own) = dyad.outer
        b1, b2 = dyad.bodies
        e1, e2 = dyad.inner
        A, B = self.named_point(h1, pa_host), self.named_point(h2, pb_host)
        r1 = np.asarray(b1.points[e1]) - np.asarray(b1.points[pa_own])   # A → E on body 1
        r2 = np.asarray(b2.points[pb_own]) - np.asarray(b2.points[e2])   # E → B on body 2
        a, b = float(np.linalg.norm(r1)), float(np.linalg.norm(r2))
        sigma = self._branch(dyad, A, B, a, b, r1, r2)
        E = self.inner[dyad.name] = inner_pin(A, B, a, b, sigma)
        phi1 = ca.atan2(E[1] - A[1], E[0] - A[0]) - math.atan2(r1[1], r1[0])
        phi2 = ca.atan2(B[1] - E[1], B[0] - E[0]) - math.atan2(r2[1], r2[0])
        self.angle[b1.name], self.angle[b2.name] = phi1, phi2
        self.origin[b1.name] = A - rot(phi1, ca.DM(b1.points[pa_own]))
        self.origin[b2.name] = E - rot(phi2, ca.DM(b2.points[e2]))
        self.local[b1.name], self.local[b2.name] = b1.points, b2.points
        n = self.mech.n
        target = (self.carrier[h2].influence_q(embed(B)) if h2 != "ground" else
                  Influence(ca.SX.zeros(3, n), [ca.SX.zeros(n, n)] * 3, ca.SX.zeros(3, n),
                            [ca.SX.zeros(n, n)] * 3))
        cl = close_rrr(A, E, B, self._carrier(h1), target, self.mech.n)
        self.closures[dyad.name], self.sigma[dyad.name] = cl, sigma
        self.carrier[b1.name], self.carrier[b2.name] = cl.carrier(1), cl.carrier(2)
        self.transmission[dyad.name] = transmission_angle(E - A, B - E)

    def _branch(self, dyad, A, B, a, b, r1, r2) -> int:
        """σ of the reference configuration, from the bodies' reference angles."""
        q0 = self.mech.q_reference
        A0, B0 = (np.array(ca.Function("p", [self.q], [p])(q0)).ravel() for p in (A, B))
        c, lo, hi = reach(A0, B0, a, b)
        names = f"{dyad.bodies[0].name} and {dyad.bodies[1].name}"
        if not lo - 1e-12 <= c <= hi + 1e-12:
            raise ModelFileError(
                f"the loop of {names} cannot close at the reference configuration: its "
                f"outer pins are {c:.6g} m apart, but the two links reach only "
                f"[{lo:.6g}, {hi:.6g}] m", self.mech.source, dyad.field)
        hints = [(k, bd) for k, bd in enumerate(dyad.bodies) if bd.reference_angle is not None]
        if not hints:
            raise ModelFileError(
                f"the dyad {names} closes in two assemblies: give the reference_angle of "
                f"{dyad.bodies[0].name} (deg, its x axis at the reference configuration) "
                "to choose one", self.mech.source, f"links.{dyad.bodies[0].name}")
        k, body = hints[0]
        found = {}
        for sigma in (1, -1):
            E = np.array(ca.evalf(inner_pin(ca.DM(A0), ca.DM(B0), a, b, sigma))).ravel()
            v, r = (E - A0, r1) if k == 0 else (B0 - E, r2)
            phi = math.degrees(math.atan2(v[1], v[0]) - math.atan2(r[1], r[0]))
            found[sigma] = abs(_wrap_deg(phi - math.degrees(body.reference_angle)))
        sigma = min(found, key=found.get)
        if found[sigma] > BRANCH_TOLERANCE:
            raise ModelFileError(
                f"reference_angle {math.degrees(body.reference_angle):.4g} deg is "
                f"{found[sigma]:.3g} deg from the nearest assembly of {names}: check the "
                "link's frame and the reference configuration", self.mech.source,
                f"links.{body.name}.reference_angle")
        return sigma
