"""Links whose angle stays linear in q although a loop places them: parallelograms and
redundant links (the paper's Module I).

A point of a link explicit in q (angle a·q + b about a point of its parent) is, as a
complex number Y + iZ, a sum of constant vectors turned by angles linear in q. Grouped
by the coefficients a of those angles,

    P(q) = Σ_g w_g exp(i g·q)          (w_g complex, m; g (n,) integer combinations)

An RRR dyad between explicit bodies whose outer pins A, B differ by exactly two such
terms, B − A = w_1 e^{i g_1·q} + w_2 e^{i g_2·q} with |w_1| = a = |AE| and |w_2| = b = |EB|,
closes for every q as E = A + w_1 e^{i g_1·q}: its first body turns with g_1·q and its
second with g_2·q — a parallelogram (opposite sides equal and parallel), both bodies
explicit in q. One term only (c = |B − A| constant) is a rigid triangle: both bodies
turn with it, in either assembly. A redundant link between two explicit bodies keeps
its two pins at a constant distance only if they differ by one term of its length: it
then turns with that term. Exact: no sampling, no tolerance beyond rounding.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

from redyn.mechanics.dyad import inner_pin_numeric


@dataclass(frozen=True)
class LinearAngle:
    """An absolute angle coeffs · q + offset (coeffs (n,), offset rad)."""

    coeffs: np.ndarray
    offset: float

    def at(self, q) -> float:
        return float(self.coeffs @ np.asarray(q, float) + self.offset)


def point_groups(links, n: int, body: str, p) -> dict[tuple, complex] | None:
    """{g: w} of the point p (2,) of ``body`` (in its engine frame; a fixed point for the
    ground) over the explicit ``links`` (mechanism.Link by name); None when a link on its
    path slides (the point is then no sum of turning vectors of constant length)."""
    if body == "ground":
        return {(0.0,) * n: complex(p[0], p[1])}
    link = links[body]
    if link.slide is not None:
        return None
    a, b = link.angle
    out = point_groups(links, n, link.parent or "ground", link.origin)
    if out is None:
        return None
    key = tuple(float(x) for x in a)
    out[key] = out.get(key, 0j) + cmath.exp(1j * b) * complex(p[0], p[1])
    return out


def difference(P: dict, Q: dict, tol: float) -> dict[tuple, complex]:
    """P − Q without the terms smaller than tol (m)."""
    out = {k: P.get(k, 0j) - Q.get(k, 0j) for k in {*P, *Q}}
    return {k: w for k, w in sorted(out.items()) if abs(w) > tol}


def value(groups: dict, q) -> np.ndarray:
    """The point (2,) at q (n,)."""
    z = sum((w * cmath.exp(1j * float(np.dot(g, q))) for g, w in groups.items()), 0j)
    return np.array([z.real, z.imag])


def _angle(g, w: complex, r) -> LinearAngle:
    """The body angle that turns its local vector r (2,) into w e^{i g·q}."""
    return LinearAngle(np.array(g, float), cmath.phase(w) - math.atan2(r[1], r[0]))


def linear_assemblies(W: dict, a: float, b: float, r1, r2, A0, B0, q0, tol: float):
    """[(angle of body 1, angle of body 2, E (2,) at q0)] of the assemblies of an RRR dyad
    in which both bodies turn linearly with q: W = B − A in groups, a = |AE|, b = |EB|,
    r1 = E − A and r2 = B − E in the bodies' frames, A0, B0 the outer pins at q0."""
    out = []
    if len(W) == 2:
        (g1, w1), (g2, w2) = W.items()
        for (ga, wa), (gb, wb) in (((g1, w1), (g2, w2)), ((g2, w2), (g1, w1))):
            if abs(abs(wa) - a) < tol and abs(abs(wb) - b) < tol:
                E0 = np.asarray(A0) + value({ga: wa}, q0)
                out.append((_angle(ga, wa, r1), _angle(gb, wb, r2), E0))
    elif len(W) == 1:
        (g, w), = W.items()
        z = complex(*(np.asarray(B0) - np.asarray(A0)))
        for sigma in (1, -1):
            E0 = inner_pin_numeric(A0, B0, a, b, sigma)
            e = complex(*(E0 - np.asarray(A0)))
            out.append((_angle(g, w * e / z, r1), _angle(g, w * (z - e) / z, r2), E0))
    return out


def redundant_angle(W: dict, r, tol: float) -> LinearAngle | None:
    """The angle of a redundant link whose pins differ by W (groups) and by r (2,) in its
    own frame, or None if their distance would change with q (the link would lock)."""
    if len(W) != 1:
        return None
    (g, w), = W.items()
    if abs(abs(w) - float(np.hypot(*r))) > tol:
        return None
    return _angle(g, w, r)
