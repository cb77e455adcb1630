"""Independent oracle for planar linkages with slider coordinates (the loader crane).

Imports nothing of ``redyn``. It extends ``oracle_planar.PlanarOracle`` (natural
coordinates, pins and prismatic joints as constraints) by coordinates that are the
displacement of a prismatic joint: with the guide b (pose r_b, φ_b), its line's second
point G2 (s2 in b's frame) and direction t (t_b = A(φ_b) t, n_b = A(φ_b) n), and the
slider r's point P (s_r), the driver is the nonlinear function of x

    θ = t_b · Δ,  Δ = P_r − G2_b,
    θ_x:  r_r → t_b,  φ_r → t_b · B(φ_r) s_r,  r_b → −t_b,  φ_b → n_b · Δ − t_b · B(φ_b) s2
    θ̈ = θ_x ẍ − γ_θ,  γ_θ = φ̇_b² t_b·Δ − 2 φ̇_b n_b·Δ̇ + t_b·(A_r s_r φ̇_r² − A_b s2 φ̇_b²)

(written out by hand, as the constraints' γ), which the parent's Newton iteration,
velocity map [Φ_x; θ_x] and accelerations use through ``drive``. ``from_crane_reference``
reads the shared reference/loader_crane.toml layout (a copy in tests/data): the payload, a
point mass at the tip, is merged into the extension's mass properties here (redyn's file
welds it on as a body of its own).
"""

from __future__ import annotations

import functools
import math
import tomllib
from pathlib import Path

import numpy as np
from oracle_planar import (
    DATA,
    DEG,
    Description,
    PlanarOracle,
    _A,
    _B,
    _bodies,
    reference_cylinders,
)

REFERENCE_CRANE = DATA / "reference_loader_crane.toml"


class SlidingOracle(PlanarOracle):
    """PlanarOracle whose coordinates may be of kind "slide" (guide, slider)."""

    def __init__(self, desc: Description):
        super().__init__(desc)
        self.slides = {}             # coordinate -> (b, s2, r, s_r, t)
        for c, (kind, i, j) in enumerate(self.drivers):
            if kind != "slide":
                continue
            guide, g1, g2, slider, sp = next(s for s in desc.sliders
                                             if s[0] == desc.coordinates[c][1]
                                             and s[3] == desc.coordinates[c][2])
            b, s1, r, sr = self._pin(guide, g1, slider, sp)
            _, s2, _, _ = self._pin(guide, g2, slider, sp)
            self.slides[c] = (b, s2, r, sr, (s2 - s1) / np.linalg.norm(s2 - s1))
        self._scale = np.array([1.0 if k == "slide" else DEG for k, _, _ in self.drivers])

    def driver_matrix(self):
        D = super().driver_matrix()
        for c in self.slides:
            D[c] = 0.0
        return D

    def drive(self, x, xd=None):
        """θ(x) (n,), θ_x (n, 3N) and, with ẋ, γ_θ (n,)."""
        D = self.driver_matrix()
        val, gam = D @ x, np.zeros(self.n)
        for c, (b, s2, r, sr, t) in self.slides.items():
            pb = x[3 * b + 2] if b >= 0 else 0.0
            pr = x[3 * r + 2]
            tb, nb = _A(pb) @ t, _A(pb) @ np.array([-t[1], t[0]])
            delta = self.point(x, r, sr) - self.point(x, b, s2)
            val[c] = tb @ delta
            D[c, 3 * r:3 * r + 2] = tb
            D[c, 3 * r + 2] = tb @ _B(pr) @ sr
            if b >= 0:
                D[c, 3 * b:3 * b + 2] = -tb
                D[c, 3 * b + 2] = nb @ delta - tb @ _B(pb) @ s2
            if xd is not None:
                wb, wr = (xd[3 * b + 2] if b >= 0 else 0.0), xd[3 * r + 2]
                vdelta = xd[3 * r:3 * r + 2] + _B(pr) @ sr * wr
                if b >= 0:
                    vdelta = vdelta - xd[3 * b:3 * b + 2] - _B(pb) @ s2 * wb
                gam[c] = (wb ** 2 * (tb @ delta) - 2 * wb * (nb @ vdelta)
                          + tb @ (_A(pr) @ sr * wr ** 2 - _A(pb) @ s2 * wb ** 2))
        return val, D, gam

    def step_scale(self):
        return np.where(self._scale == 1.0, 0.02, 2 * DEG)     # 2 cm per step for a slide

    def _place_more(self, x, placed, angle, theta):
        """Each slider body on its placed guide, at its coordinate (the parent places
        bodies by pins only)."""
        changed = False
        for c, (b, s2, r, sr, t) in self.slides.items():
            if b in placed and r not in placed:
                pb = angle[b] if b >= 0 else 0.0
                phi = pb + math.atan2(t[1], t[0])
                P = self.point(x, b, s2) + _A(pb) @ t * theta[c]
                x[3 * r:3 * r + 2] = P - _A(phi) @ sr
                x[3 * r + 2] = angle[r] = phi
                placed.add(r)
                changed = True
        return changed

    def _angle_of(self, b, angle, theta):
        if any(r == b for _, _, r, _, _ in self.slides.values()):
            return None            # placed on its guide by _place_more
        return super()._angle_of(b, angle, theta)


def from_crane_reference(path=REFERENCE_CRANE) -> Description:
    """The shared reference/loader_crane.toml layout: q = [theta1 (main, absolute), theta2
    (outer relative to main), s (the extension's slide, m)], reference q_1 of [check]."""
    cfg = tomllib.loads(Path(path).read_text())
    links = {k: dict(v) for k, v in cfg["links"].items()}
    pay = cfg["payload"]
    ext = links[pay["body"]]
    m0, m1 = float(ext["mass"]), float(pay["mass"])
    c0, c1 = np.asarray(ext["com"], float), np.asarray(ext["points"][pay["point"]], float)
    com = (m0 * c0 + m1 * c1) / (m0 + m1)
    ext["inertia"] = (float(ext["inertia"]) + m0 * float((c0 - com) @ (c0 - com))
                      + m1 * float((c1 - com) @ (c1 - com)))
    ext["mass"], ext["com"] = m0 + m1, com
    bodies = _bodies(links, {"rocker": 10.5})
    pins = [tuple(p) for p in cfg["topology"]["revolute"]]
    cyls = reference_cylinders(cfg)
    sliders = [(s["guide"], *s["axis"], s["slider"], s["point"])
               for s in cfg["topology"]["prismatic"]]
    coords = [("absolute", "ground", "main"), ("relative", "main", "outer"),
              ("slide", "outer", "extension")]
    q1 = cfg["check"]["q_1"]
    ref = np.array([q1[0] * DEG, q1[1] * DEG, q1[2]])
    return Description(cfg["model"]["gravity"], cfg["ground"], bodies, pins, cyls, coords,
                       ref, {"config": cfg}, sliders)


@functools.lru_cache(maxsize=None)
def crane() -> SlidingOracle:
    return SlidingOracle(from_crane_reference())

