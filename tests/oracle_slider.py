"""Independent oracle for planar linkages with slider coordinates (the loader crane).

Imports nothing of ``redyn``. It extends ``oracle_planar.PlanarOracle`` (natural
coordinates, pins and prismatic joints as constraints) by coordinates that are the
displacement of a prismatic joint: with the guide b (pose r_b, φ_b), its line's second
point G2 (s2 in b's frame) and direction t (t_b = A(φ_b) t, n_b = A(φ_b) n), and the
slider r's point P (s_r), the driver is the nonlinear function of x

    θ = t_b · Δ,  Δ = P_r − G2_b,
    θ_x:  r_r → t_b,  φ_r → t_b · B(φ_r) s_r,  r_b → −t_b,  φ_b → n_b · Δ − t_b · B(φ_b) s2
    θ̈ = θ_x ẍ − γ_θ,  γ_θ = φ̇_b² t_b·Δ − 2 φ̇_b n_b·Δ̇ + t_b·(A_r s_r φ̇_r² − A_b s2 φ̇_b²)

(written out by hand, as the constraints' γ). Positions come from Newton's method on
Φ(x) = 0, θ(x) = θ; velocities and accelerations from [Φ_x; θ_x]. ``from_crane_reference``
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
from oracle_planar import DATA, DEG, Body, Description, PlanarOracle, _A, _B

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

    def _newton(self, x, theta, tol=1e-13):
        for _ in range(50):
            Phi, Phi_x = self.constraints(x)
            val, D, _ = self.drive(x)
            res = np.concatenate([Phi, val - theta])
            if np.max(np.abs(res)) < tol:
                return x
            x = x - np.linalg.solve(np.vstack([Phi_x, D]), res)
        raise RuntimeError(f"Newton did not converge (residual {np.max(np.abs(res)):.3g})")

    @functools.lru_cache(maxsize=256)
    def _positions(self, key):
        theta = np.array(key)
        th0 = self.desc.theta_ref
        steps = max(1, int(np.ceil(np.max(np.abs(theta - th0) / self._scale) / 2)))
        x = self.x_ref.copy()
        for s in range(1, steps + 1):
            x = self._newton(x, th0 + (theta - th0) * s / steps)
        return x

    def _R(self, x):
        _, Phi_x = self.constraints(x)
        K = np.vstack([Phi_x, self.drive(x)[1]])
        rhs = np.zeros((K.shape[0], self.n))
        rhs[-self.n:] = np.eye(self.n)
        return np.linalg.solve(K, rhs), K

    def _state(self, theta, thetad):
        x = self.positions(theta)
        R, K = self._R(x)
        xd = R @ np.asarray(thetad, float)
        _, _, gam = self.constraints(x, xd)
        gam_d = self.drive(x, xd)[2]
        xdd0 = np.linalg.solve(K, np.concatenate([gam, gam_d]))
        return x, xd, R, xdd0

    def qddot(self, theta, thetad, f):
        x, xd, R, _ = self._state(theta, thetad)
        _, Phi_x, gam = self.constraints(x, xd)
        Qf = sum(fk * c[1] for fk, c in zip(f, self._cyl(x)))
        m = Phi_x.shape[0]
        K = np.block([[self.Mx, Phi_x.T], [Phi_x, np.zeros((m, m))]])
        sol = np.linalg.solve(K, np.concatenate([self.Qg + Qf, gam]))
        _, D, gam_d = self.drive(x, xd)
        return D @ sol[:3 * self.N] - gam_d

    def _guess(self, theta):
        """The parent's rough configuration, each slider body also placed on its guide at
        its coordinate (the parent places bodies by pins only)."""
        x = np.zeros(3 * self.N)
        angle, placed, links = {}, {-1}, len(self.desc.bodies)
        changed = True
        while changed:
            changed = False
            for i, si, j, sj in self.pins:
                for (a, sa, b, sb) in ((i, si, j, sj), (j, sj, i, si)):
                    if a in placed and b not in placed and b < links:
                        phi = self._angle_of(b, angle, theta)
                        if phi is None:
                            continue
                        x[3 * b:3 * b + 2] = self.point(x, a, sa) - _A(phi) @ sb
                        x[3 * b + 2] = angle[b] = phi
                        placed.add(b)
                        changed = True
            for c, (b, s2, r, sr, t) in self.slides.items():
                if b in placed and r not in placed:
                    pb = angle[b] if b >= 0 else 0.0
                    phi = pb + math.atan2(t[1], t[0])
                    P = self.point(x, b, s2) + _A(pb) @ t * theta[c]
                    x[3 * r:3 * r + 2] = P - _A(phi) @ sr
                    x[3 * r + 2] = angle[r] = phi
                    placed.add(r)
                    changed = True
            if not changed:
                changed = self._place_binary(x, placed, angle, links)
        missing = [self.bodies[k].name for k in range(links) if k not in placed]
        if missing:
            raise RuntimeError(f"cannot place {missing}")
        for name, base, eye, ib, ir in self.cyl:
            L, E = self.named(x, *base), self.named(x, *eye)
            phi = math.atan2(*(E - L)[::-1])
            for k, P in ((ib, L), (ir, E)):
                x[3 * k:3 * k + 2] = P - _A(phi) @ self._local(k, "pin")
                x[3 * k + 2] = phi
        return x

    def _angle_of(self, b, angle, theta):
        if any(r == b for _, _, r, _, _ in self.slides.values()):
            return None            # placed on its guide by _guess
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
    bodies = {}
    hints = {"rocker": 10.5}
    for name, t in links.items():
        hint = hints.get(name)
        bodies[name] = Body(name, float(t["mass"]), float(t["inertia"]),
                            np.asarray(t["com"], float),
                            {k: np.asarray(v, float) for k, v in t["points"].items()},
                            None if hint is None else hint * DEG)
    pins = [tuple(p) for p in cfg["topology"]["revolute"]]
    cyls = []
    for name, c in cfg["cylinders"].items():
        b, r = c["barrel"], c["rod"]
        cyls.append((name, (c["base"]["body"], c["base"]["point"]),
                     (c["eye"]["body"], c["eye"]["point"]),
                     (b["mass"], b["com_from_base"], b["inertia"]),
                     (r["mass"], r["com_from_eye"], r["inertia"])))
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


def from_redyn_sliding(path) -> Description:
    """A redyn joint-graph model file with slider coordinates (numbers only in the
    mechanical fields; no welds): coordinates ``pin`` + ``angle`` or ``slider``."""
    from oracle_planar import _bodies

    cfg = tomllib.loads(Path(path).read_text())
    pins = [tuple(p) for p in cfg["topology"]["revolute"]]
    cyls = []
    for name, c in cfg["actuators"].items():
        b, r = c["barrel"], c["rod"]
        cyls.append((name, (c["base"]["body"], c["base"]["point"]),
                     (c["eye"]["body"], c["eye"]["point"]),
                     (b["mass"], b["com"], b["inertia"]), (r["mass"], r["com"], r["inertia"])))
    coords, ref = [], []
    for c in cfg["coordinates"].values():
        if "slider" in c:
            coords.append(("slide", *c["slider"]))
            ref.append(float(c["reference"]))
        else:
            coords.append((c["angle"], *c["pin"]))
            ref.append(float(c["reference"]) * DEG)
    sliders = [(*s["guide"], *s["slider"]) for s in cfg["topology"].get("prismatic", [])]
    return Description(cfg["model"].get("gravity", 9.81), cfg.get("points", {}),
                       _bodies(cfg["links"]), pins, cyls, coords, np.array(ref),
                       {"config": cfg}, sliders)
