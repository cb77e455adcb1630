"""Independent spatial oracle for the slewing excavator (reference/slewing_excavator.toml).

This module deliberately imports nothing of ``redyn``. Absolute coordinates: each of the 12
bodies (carriage, boom, arm, bucket, rocker, coupler, barrel and rod of three cylinders)
has its pose (centre of mass c_b, rotation R_b) written from the reference's FRAMES text
(R_link = Rz(ψ) F0 Rn(φ); the four-bar's pin M by intersecting two circles; a cylinder's
axis through its pins) and its twist ẋ_b = (v_b, ω_b) in the base frame. The joints are
constraints on the twists, A ẋ = 0, and on the accelerations, A ẍ = γ, written out by hand:

    revolute i–j at P, axis k fixed in i (e_1, e_2 ⟂ k):
        a_i + α_i × r_i − a_j − α_j × r_j = −ω_i × (ω_i × r_i) + ω_j × (ω_j × r_j)
        e_a · (α_i − α_j) = −(ω_i × e_a) · (ω_i − ω_j)
    prismatic barrel b – rod r along u (e_1, e_2 ⟂ u fixed in b), Δ = E − L:
        α_r − α_b = 0
        α_b · (e_a × Δ) + e_a · (a_r + α_r × r_r − a_b − α_b × r_b)
            = −(ω_b × (ω_b × e_a)) · Δ − 2 (ω_b × e_a) · Δ̇
              − e_a · (ω_r × (ω_r × r_r) − ω_b × (ω_b × r_b))

(r = the point minus the body's com). The four planar loops make 12 of the 80 equations
redundant; they are consistent, so least squares gives the unique accelerations. Newton–Euler
per body, m a = F, I ω̇ + ω × I ω = τ, with the Lagrange multipliers eliminated on the
null space of A: with R = ∂ẋ/∂q̇ (A R = 0 and the coordinate rows D R = I; q̇_ψ = z·ω_c,
q̇_θ = n·(ω_child − ω_parent)) and ẍ₀ the accelerations at q̈ = 0,

    M = Rᵀ 𝕄 R,    C q̇ = Rᵀ (𝕄 ẍ₀ + b),    G = −Rᵀ F_g,    Jᵀ u = Rᵀ F_u

(𝕄 = blockdiag(m I, I_w), b = [0; ω × I_w ω]). q̈ solves M q̈ = Jᵀ u − C q̇ − G. Angles in
radians, SI units.
"""

from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REFERENCE = Path(__file__).resolve().parent / "data" / "reference_slewing_excavator.toml"
F0 = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
Z = np.array([0.0, 0.0, 1.0])


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _cross_m(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def _perp(k):
    """Two unit vectors perpendicular to the unit k."""
    a = np.array([1.0, 0, 0]) if abs(k[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(k, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(k, e1)


@dataclass
class Pose:
    c: np.ndarray        # com (3,)
    R: np.ndarray        # rotation (3, 3), columns = body axes in the base frame
    m: float
    I: np.ndarray        # tensor about the com in the body frame


class SlewingExcavator:
    """The oracle. ``terms(q, qd)`` → (M, Cqd, G, J); ``qddot(q, qd, u)``; ``points(q)``."""

    def __init__(self, path=REFERENCE, gravity=None):
        ref = tomllib.loads(Path(path).read_text())
        self.ref, self.g = ref, ref["model"]["gravity"]
        # g⃗ (3,) m/s² in the base frame (default along −Z): another direction stands for
        # the same machine on a slope
        self.gvec = np.array([0.0, 0.0, -self.g]) if gravity is None else np.asarray(gravity)
        L = ref["links"]
        self.pts = {k: {p: np.array(v, float) for p, v in L[k]["points"].items()} for k in L}
        self.link = L
        self.cyl = ref["cylinders"]
        fp = ref["front_plane"]
        self.O_U = np.array(fp["O"], float)
        self.check = ref["check"]

    # -- positions ---------------------------------------------------------------------
    def _front(self, q):
        """Planar (F) positions and absolute angles of the front at θ1..3."""
        t1, t2, t3 = q[1:]
        P = self.pts
        ang = {"boom": t1, "arm": t1 + t2, "bucket": t1 + t2 + t3}
        org = {"boom": np.zeros(2)}

        def rot(a, v):
            c, s = math.cos(a), math.sin(a)
            return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])
        org["arm"] = org["boom"] + rot(ang["boom"], P["boom"]["C"][:2])
        org["bucket"] = org["arm"] + rot(ang["arm"], P["arm"]["D"][:2])
        K = org["arm"] + rot(ang["arm"], P["arm"]["K"][:2])
        N = org["bucket"] + rot(ang["bucket"], P["bucket"]["N"][:2])
        a, b = P["rocker"]["M"][0], P["coupler"]["N"][0]
        dKN = N - K
        c = np.linalg.norm(dKN)
        x = (a * a - b * b + c * c) / (2 * c)
        h = math.sqrt(a * a - x * x)
        u = dKN / c
        cand = [K + x * u + s * h * np.array([-u[1], u[0]]) for s in (1, -1)]
        Mp = next(m for m in cand if (N - K)[0] * (m - K)[1] - (N - K)[1] * (m - K)[0] > 0)
        org["rocker"], org["coupler"] = K, Mp
        ang["rocker"] = math.atan2(*(Mp - K)[::-1])
        ang["coupler"] = math.atan2(*(N - Mp)[::-1])
        return ang, org, rot

    def poses(self, q):
        """{body: Pose} and {joint point name: base-frame position} at q (4,)."""
        psi = q[0]
        Rz = _rz(psi)
        ang, org, rot = self._front(q)
        RF = Rz @ F0                                   # plane frame (a, b, n) in base

        def world(p2, lateral=0.0):          # O + a x_U + b z_U + lateral n
            return Rz @ self.O_U + RF @ np.array([p2[0], p2[1], lateral])

        def Rn(phi):
            c, s = math.cos(phi), math.sin(phi)
            return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
        poses, points = {}, {}
        car = self.link["carriage"]
        poses["carriage"] = Pose(Rz @ np.array(car["com"], float), Rz, car["mass"],
                                 np.array(car["inertia"], float))
        for name, p in self.pts["carriage"].items():
            points[f"carriage.{name}"] = Rz @ p
        planar = {}
        for b in ("boom", "arm", "bucket", "rocker", "coupler"):
            L = self.link[b]
            com = np.array(L["com"], float)
            poses[b] = Pose(world(org[b] + rot(ang[b], com[:2]), com[2]), RF @ Rn(ang[b]),
                            L["mass"], np.array(L["inertia"], float))
            for name, p in self.pts[b].items():
                planar[f"{b}.{name}"] = org[b] + rot(ang[b], p[:2])
                points[f"{b}.{name}"] = world(planar[f"{b}.{name}"])
        A2 = self.ref["front_plane"]["planar"]["A"]
        planar["carriage.A"] = np.array(A2, float)
        for cname, cy in self.cyl.items():
            base = planar[f"{cy['base']['body']}.{cy['base']['point']}"]
            eye = planar[f"{cy['eye']['body']}.{cy['eye']['point']}"]
            d = np.linalg.norm(eye - base)
            phi = math.atan2(*(eye - base)[::-1])
            R = RF @ Rn(phi)
            u = R[:, 0]
            Lw, Ew = world(base), world(eye)
            for part, com, key in (("barrel", Lw + cy["barrel"]["com_from_base"] * u, "barrel"),
                                   ("rod", Ew - cy["rod"]["com_from_eye"] * u, "rod")):
                bd = cy[key]
                poses[f"{cname}.{part}"] = Pose(com, R, bd["mass"], np.diag(
                    [bd["inertia_axial"], bd["inertia"], bd["inertia"]]))
            points[f"{cname}.base"], points[f"{cname}.eye"] = Lw, Ew
            points[f"{cname}.d"] = d
        return poses, points

    # -- constraints -------------------------------------------------------------------
    def _joints(self):
        """(kind, body i, body j, point key) of every joint; i = None for the ground."""
        J = [("slew", None, "carriage", "carriage.S")]
        for a, pa, b, pb in self.ref["topology"]["revolute"]:
            J.append(("rev", a, b, f"{b}.{pb}"))
        for cname, cy in self.cyl.items():
            J.append(("rev", cy["base"]["body"], f"{cname}.barrel", f"{cname}.base"))
            J.append(("rev", cy["eye"]["body"], f"{cname}.rod", f"{cname}.eye"))
            J.append(("pri", f"{cname}.barrel", f"{cname}.rod", cname))
        return J

    def system(self, q, qd=None):
        """(bodies, 𝕄 (6B, 6B), A, γ (at the twists ẋ), D, R, points); R: ∂ẋ/∂q̇ and, with
        qd, the twists ẋ = R q̇ and γ."""
        poses, pts = self.poses(q)
        names = list(poses)
        idx = {b: k for k, b in enumerate(names)}
        nb = len(names)
        n_axis = _rz(q[0]) @ F0 @ np.array([0, 0, 1.0])
        rows = []

        def col(b):
            return 6 * idx[b]

        def point_rows(i, j, P):
            """Rows of (a_i + α_i × r_i) − (a_j + α_j × r_j) (3 rows)."""
            out = np.zeros((3, 6 * nb))
            for body, sgn in ((i, 1.0), (j, -1.0)):
                if body is None:
                    continue
                r = P - poses[body].c
                out[:, col(body):col(body) + 3] += sgn * np.eye(3)
                out[:, col(body) + 3:col(body) + 6] += sgn * -_cross_m(r)
            return out
        specs = []
        for kind, i, j, key in self._joints():
            if kind in ("slew", "rev"):
                P = pts[key]
                k = Z if kind == "slew" else n_axis
                rows.append(point_rows(i, j, P))
                specs.append(("pt", i, j, P))
                for e in _perp(k):
                    r = np.zeros((1, 6 * nb))
                    for body, sgn in ((i, 1.0), (j, -1.0)):
                        if body is not None:
                            r[0, col(body) + 3:col(body) + 6] += sgn * e
                    rows.append(r)
                    specs.append(("ax", i, j, e))
            else:
                b, rr = i, j
                R = poses[b].R
                u = R[:, 0]
                r = np.zeros((3, 6 * nb))
                r[:, col(rr) + 3:col(rr) + 6] = np.eye(3)
                r[:, col(b) + 3:col(b) + 6] = -np.eye(3)
                rows.append(r)
                specs.append(("rot", b, rr, None))
                L, E = pts[f"{key}.base"], pts[f"{key}.eye"]
                for e in _perp(u):
                    w = np.zeros((1, 6 * nb))
                    rb, r_r = L - poses[b].c, E - poses[rr].c
                    w[0, col(b) + 3:col(b) + 6] = np.cross(e, E - L) - np.cross(rb, e)
                    w[0, col(rr):col(rr) + 3] = e
                    w[0, col(rr) + 3:col(rr) + 6] = np.cross(r_r, e)
                    w[0, col(b):col(b) + 3] = -e
                    rows.append(w)
                    specs.append(("slide", b, rr, (e, L, E)))
        A = np.vstack(rows)
        # coordinate rows: ψ̇ = z·ω_carriage, θ̇ = n·(ω_child − ω_parent)
        D = np.zeros((4, 6 * nb))
        D[0, col("carriage") + 3:col("carriage") + 6] = Z
        for k, (child, parent) in enumerate((("boom", "carriage"), ("arm", "boom"),
                                             ("bucket", "arm")), start=1):
            D[k, col(child) + 3:col(child) + 6] += n_axis
            D[k, col(parent) + 3:col(parent) + 6] -= n_axis
        Rmap = np.linalg.lstsq(np.vstack([A, D]), np.vstack([np.zeros((len(A), 4)),
                                                             np.eye(4)]), rcond=1e-12)[0]
        Mbig = np.zeros((6 * nb, 6 * nb))
        for b, p in poses.items():
            Iw = p.R @ p.I @ p.R.T
            Mbig[col(b):col(b) + 3, col(b):col(b) + 3] = p.m * np.eye(3)
            Mbig[col(b) + 3:col(b) + 6, col(b) + 3:col(b) + 6] = Iw
        out = dict(poses=poses, pts=pts, names=names, idx=idx, A=A, D=D, R=Rmap, M=Mbig,
                   n=n_axis)
        if qd is not None:
            x = Rmap @ np.asarray(qd, float)
            out["xdot"] = x
            out["gamma"] = self._gamma(specs, poses, x, idx)
        return out

    @staticmethod
    def _gamma(specs, poses, x, idx):
        def tw(b):
            if b is None:
                return np.zeros(3), np.zeros(3)
            k = 6 * idx[b]
            return x[k:k + 3], x[k + 3:k + 6]
        g = []
        for kind, i, j, data in specs:
            if kind == "pt":
                P = data
                acc = np.zeros(3)
                for body, sgn in ((i, 1.0), (j, -1.0)):
                    if body is not None:
                        w = tw(body)[1]
                        r = P - poses[body].c
                        acc -= sgn * np.cross(w, np.cross(w, r))
                g.extend(acc)
            elif kind == "ax":
                e = data
                wi, wj = tw(i)[1], tw(j)[1]
                g.append(-np.cross(wi, e) @ (wi - wj))
            elif kind == "rot":
                g.extend(np.zeros(3))
            else:
                e, L, E = data
                b, r = i, j
                vb, wb = tw(b)
                vr, wr = tw(r)
                rb, rr = L - poses[b].c, E - poses[r].c
                dE = vr + np.cross(wr, rr)
                dL = vb + np.cross(wb, rb)
                de = np.cross(wb, e)
                g.append(-(np.cross(wb, np.cross(wb, e)) @ (E - L)) - 2 * de @ (dE - dL)
                         - e @ (np.cross(wr, np.cross(wr, rr)) - np.cross(wb, np.cross(wb, rb))))
        return np.array(g)

    # -- dynamics ----------------------------------------------------------------------
    def terms(self, q, qd):
        """(M (4, 4), C q̇ (4,), G (4,), J (4, 4)) at q, q̇ (rad, rad/s)."""
        s = self.system(np.asarray(q, float), np.asarray(qd, float))
        poses, names, R, Mb, x = s["poses"], s["names"], s["R"], s["M"], s["xdot"]
        nb = len(names)
        AD = np.vstack([s["A"], s["D"]])
        x0 = np.linalg.lstsq(AD, np.concatenate([s["gamma"], np.zeros(4)]), rcond=1e-12)[0]
        b = np.zeros(6 * nb)
        Fg = np.zeros(6 * nb)
        for k, name in enumerate(names):
            p = poses[name]
            w = x[6 * k + 3:6 * k + 6]
            Iw = p.R @ p.I @ p.R.T
            b[6 * k + 3:6 * k + 6] = np.cross(w, Iw @ w)
            Fg[6 * k:6 * k + 3] = p.m * self.gvec
        M = R.T @ Mb @ R
        return M, R.T @ (Mb @ x0 + b), -R.T @ Fg, self._J(s)

    def _J(self, s):
        """J = ∂d/∂q (4, 4): the actuators' generalized forces are Jᵀ u = Rᵀ F_u."""
        pts, poses, names, R = s["pts"], s["poses"], s["names"], s["R"]
        J = np.zeros((4, 4))
        J[0] = R[6 * names.index("carriage") + 3:6 * names.index("carriage") + 6].T @ Z
        for k, cname in enumerate(self.cyl, start=1):
            L, E = pts[f"{cname}.base"], pts[f"{cname}.eye"]
            u = (E - L) / np.linalg.norm(E - L)
            F = np.zeros(6 * len(names))
            for part, P, sgn in (("rod", E, 1.0), ("barrel", L, -1.0)):
                i = 6 * names.index(f"{cname}.{part}")
                F[i:i + 3] = sgn * u
                F[i + 3:i + 6] = np.cross(P - poses[f"{cname}.{part}"].c, sgn * u)
            J[k] = R.T @ F
        return J

    def qddot(self, q, qd, u):
        M, C, G, J = self.terms(q, qd)
        return np.linalg.solve(M, J.T @ np.asarray(u, float) - C - G)

    def lengths(self, q):
        _, pts = self.poses(np.asarray(q, float))
        return np.array([q[0]] + [pts[f"{c}.d"] for c in self.cyl])


@functools.lru_cache(maxsize=1)
def slewing_excavator() -> SlewingExcavator:
    return SlewingExcavator()
