"""A cylinder pushing a crank on the slew post: its length, J and H over the slew angle ψ.

The cylinder's barrel is pinned at a point P of the base frame (3,), its rod at a point Q
of the carriage (3,, in the carriage frame U: turned by ψ about the unit slew axis k
through S). The pin is at S + r(ψ), r = R_k(ψ) Q, and

    e = S + r − P,    d = |e|,    u = e / d                                   [m]

The slew is one revolute joint (R, axis k through S), so the pin's influence coefficients
are Table 2's (``screw.influence``): G = k × r (the pin's velocity for a unit twist) and
H_pin = k × (k × r) (its acceleration at ψ̇ = 1, ψ̈ = 0). Projected on the cylinder's line:

    J = ∂d/∂ψ  = u · G                                                     [m/rad]
    H = ∂²d/∂ψ² = u · H_pin + (G · G − J²) / d                              [m/rad²]

(d̈ = u · a + |v_⊥|² / d: the pin's acceleration along the line plus the centripetal term of
the line's own rotation; no Jacobian is differentiated). The crank's dead centre (toggle)
is J = 0: the line through the slew axis, where the cylinder has no lever on the slew.
Everything works on CasADi SX or numbers (ψ a float: floats back).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from redyn.mechanics.plane import rotation
from redyn.mechanics.screw import REVOLUTE, ScrewJoint, influence


@dataclass(frozen=True)
class Crank:
    """One cylinder on the slew: base pin P (3,) in the base frame, rod pin Q (3,) in the
    carriage frame U (m); the slew axis k (3,, unit) through S (3,) (the ``Slew``'s)."""

    base: np.ndarray
    pin: np.ndarray
    axis: np.ndarray
    point: np.ndarray

    def kinematics(self, psi):
        """(d [m], J [m/rad], H [m/rad²]) at the slew angle ψ [rad] (module docstring); a
        float ψ gives floats."""
        if isinstance(psi, (int, float, np.floating)):
            return tuple(float(x[0]) for x in self.evaluate([psi]))
        k, S = ca.DM(self.axis), ca.DM(self.point)
        r = ca.mtimes(rotation(self.axis, psi), ca.DM(self.pin))
        pin = S + r
        inf = influence([ScrewJoint(REVOLUTE, k, S)], pin)
        G = inf.G[:, 0]
        H_pin = ca.vertcat(*[h[0, 0] for h in inf.H])
        e = pin - ca.DM(self.base)
        d = ca.norm_2(e)
        u = e / d
        J = ca.dot(u, G)
        H = ca.dot(u, H_pin) + (ca.dot(G, G) - J**2) / d
        return d, J, H

    def evaluate(self, psi) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(d, J, H) (N,) each at the slew angles ψ (N,) [rad], one map of ``_function``."""
        psi = np.atleast_1d(np.asarray(psi, float))
        out = np.array(self._function.map(len(psi))(psi.reshape(1, -1)))
        return out[0], out[1], out[2]

    @cached_property
    def _function(self) -> ca.Function:
        """(d, J, H) (3,) of ψ [rad], built once per crank: the strokes' checks and the
        valve inverse evaluate it at every rest state and run (a build costs ~1.5 ms)."""
        x = ca.SX.sym("psi")
        return ca.Function("crank", [x], [ca.vertcat(*self.kinematics(x))])

    def dead_centres(self) -> tuple[float, float]:
        """(ψ_min, ψ_max) [rad, in (−π, π]]: the two dead centres, where the line passes
        through the slew axis and d is least (|P⊥| − |Q⊥|, pin towards the base) or most
        (|P⊥| + |Q⊥|, pin away from it); ⊥: the components across the axis, from S."""
        k = np.asarray(self.axis, float)
        p = np.asarray(self.base, float) - np.asarray(self.point, float)
        q = np.asarray(self.pin, float)
        p, q = p - k * (k @ p), q - k * (k @ q)
        ang = np.arctan2(k @ np.cross(q, p), q @ p)     # turns Q⊥ onto P⊥'s direction
        return float(ang), float(np.arctan2(np.sin(ang + np.pi), np.cos(ang + np.pi)))

    def extremes(self, lower: float, upper: float) -> tuple[float, float]:
        """(d_min, d_max) [m] over ψ in [lower, upper] [rad]: the ends and any dead centre
        inside (where d is extremal)."""
        ds = [self.kinematics(float(v))[0] for v in (lower, upper, *self.toggles(lower, upper))]
        return min(ds), max(ds)

    def toggles(self, lower: float, upper: float) -> tuple[float, ...]:
        """The dead centres strictly inside [lower, upper] [rad]: where J = 0."""
        out = []
        for c in self.dead_centres():
            for turn in (-2 * np.pi, 0.0, 2 * np.pi):
                if lower < c + turn < upper:
                    out.append(c + turn)
        return tuple(sorted(out))


@dataclass(frozen=True)
class CrankPair:
    """The two cylinders of a two-cylinder slew (``hydraulics/twin_cylinders.py``): their
    cranks, and the retracted length s_min [m] and stroke [m] both share."""

    cranks: tuple[Crank, Crank]
    s_min: float
    stroke: float

    def swallows(self, psi, area_cap: float, area_rod: float) -> tuple:
        """(a_A, a_B) [m^3/rad] at ψ [rad] (a number, (N,) or SX: the same shape): A1 J_1 −
        A2 J_2 and A2 J_1 − A1 J_2, the levers of ports A (cap 1 + rod 2) and B (rod 1 +
        cap 2) on the slew (``port_levers``)."""
        if isinstance(psi, (ca.SX, ca.MX)):
            j1, j2 = (c.kinematics(psi)[1] for c in self.cranks)
        else:
            j1, j2 = (c.evaluate(psi)[1] for c in self.cranks)
            if np.ndim(psi) == 0:
                j1, j2 = float(j1[0]), float(j2[0])
        return port_levers(j1, j2, area_cap, area_rod)

    def ports(self, psi, area_cap: float, area_rod: float, dead_cap: float,
              dead_rod: float) -> tuple[np.ndarray, ...]:
        """(a_A, a_B [m^3/rad], V_A, V_B [m^3]) (N,) at ψ (N,) [rad] inside the strokes:
        the port levers and the joined volumes cap 1 + rod 2, rod 1 + cap 2 (V1 = V01 + A1 x,
        V2 = V02 + A2 (stroke − x), x = d − s_min), for the valve inverse."""
        (d1, j1, _), (d2, j2, _) = (c.evaluate(psi) for c in self.cranks)
        x1, x2 = d1 - self.s_min, d2 - self.s_min
        v_a = dead_cap + area_cap * x1 + dead_rod + area_rod * (self.stroke - x2)
        v_b = dead_rod + area_rod * (self.stroke - x1) + dead_cap + area_cap * x2
        return (*port_levers(j1, j2, area_cap, area_rod), v_a, v_b)


def port_levers(j1, j2, area_cap, area_rod) -> tuple:
    """(a_A, a_B) = (A1 J_1 − A2 J_2, A2 J_1 − A1 J_2) [m^3/rad]: the levers of ports A (cap
    1 + rod 2) and B (rod 1 + cap 2) from the cranks' J_1, J_2 [m/rad] (numbers, arrays or
    SX) and the cylinders' areas A1, A2 [m^2]."""
    return area_cap * j1 - area_rod * j2, area_rod * j1 - area_cap * j2
