"""Independent oracle for planar linkages in natural (absolute) coordinates.

This module deliberately imports nothing of ``redyn``. Every moving body b has absolute
coordinates x_b = (Y_c, Z_c, φ): its centre of mass and the angle of its own x axis. A
cylinder is two bodies (barrel, rod). Pins and prismatic joints are algebraic constraints
Φ(x) = 0 with exact Jacobians Φ_x and the acceleration terms γ = −(Φ_x ẋ)_x ẋ written out
by hand:

    pin i–j:        Φ = r_i + A(φ_i) s_i − r_j − A(φ_j) s_j,
                    γ = A(φ_i) s_i φ̇_i² − A(φ_j) s_j φ̇_j²
    prismatic b–r:  Φ = [φ_r − φ_b − α,  n_b · (P_r − P_b)],  t_b = A(φ_b) t, n_b = A(φ_b) n,
                    γ = [0,  n_b·Δ φ̇_b² + 2 φ̇_b t_b·Δ̇ + n_b·(A_r s_r φ̇_r² − A_b s_b φ̇_b²)]
                    (t: the line's direction in b's frame, n = t turned by 90°, α = angle of
                    t; a cylinder has t = e_x; b may be the ground: φ_b = 0, nothing moves)

The equations of motion are solved at the acceleration level,

    [ M   Φ_xᵀ ] [ ẍ ]   [ Q_g + Q_f ]
    [ Φ_x  0   ] [ λ ] = [ γ         ],

with Q_f = f ∂d/∂x for the cylinder forces f (positive extending, d = pin-to-pin length).
The independent coordinates θ are pin angles (absolute, or relative: φ_j − φ_i); positions
come from Newton's method on Φ(x) = 0, D(x) = θ, continued in small steps from the
reference configuration so that every loop keeps its assembly. The joint-space terms are
projections with R = ∂x/∂θ = [Φ_x; D]⁻¹ [0; I]:

    M_θ = Rᵀ M R,   C θ̇ = Rᵀ M ẍ₀,   G = −Rᵀ Q_g,   J = ∂d/∂x R

where ẍ₀ is the acceleration at θ̈ = 0. Two readers: ``from_reference`` (the shared
reference/excavator.toml layout) and ``from_redyn`` (redyn's joint-graph model files, plain
numbers only). Units SI, angles in radians in the API.
"""

from __future__ import annotations

import functools
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

DEG = math.pi / 180
DATA = Path(__file__).resolve().parent / "data"
REFERENCE_EXCAVATOR = DATA / "reference_excavator.toml"
MODELS = Path(__file__).resolve().parents[1] / "src" / "redyn" / "models"
_NUM = re.compile(r"[-+]?\d+\.\d*(?:[eE][-+]?\d+)?|[-+]?\d+(?:[eE][-+]?\d+)?")


def _A(phi):
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s], [s, c]])


def _B(phi):
    """dA/dφ."""
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[-s, -c], [c, -s]])


@dataclass
class Body:
    name: str
    mass: float
    inertia: float
    com: np.ndarray                       # (2,) in the body frame
    points: dict                          # name -> (2,) in the body frame
    hint: float | None = None             # approximate absolute angle at the reference, rad


@dataclass
class Description:
    """A planar machine: bodies, ground points, pins, cylinders, coordinates."""

    gravity: float
    ground: dict                          # name -> (2,) base frame
    bodies: dict                          # name -> Body (links only)
    pins: list                            # (body, point, body, point); body "ground" allowed
    cylinders: list                       # (name, (body, point), (body, point), barrel, rod)
    coordinates: list                     # (kind, body_i, body_j): "absolute" or "relative"
    theta_ref: np.ndarray                 # (n,) rad
    extra: dict = field(default_factory=dict)
    # sliders: (guide body, guide point 1, guide point 2, slider body, slider point); the
    # slider's x axis runs along the line point 1 -> point 2
    sliders: list = field(default_factory=list)


class PlanarOracle:
    """Natural-coordinate multibody model of a Description."""

    def __init__(self, desc: Description):
        self.desc = desc
        self.names = list(desc.bodies)
        bodies = [desc.bodies[k] for k in self.names]
        self.cyl = []
        for name, base, eye, barrel, rod in desc.cylinders:
            ib, ir = len(bodies), len(bodies) + 1
            bodies.append(Body(f"{name}.barrel", barrel[0], barrel[2],
                               np.array([barrel[1], 0.0]), {"pin": np.zeros(2)}))
            bodies.append(Body(f"{name}.rod", rod[0], rod[2],
                               np.array([-rod[1], 0.0]), {"pin": np.zeros(2)}))
            self.cyl.append((name, base, eye, ib, ir))
        self.bodies = bodies
        self.index = {b.name: i for i, b in enumerate(bodies)}
        self.N = len(bodies)
        self.n = len(desc.coordinates)
        self.n_act = len(self.cyl)
        # pins as (i, s_i, j, s_j); i or j = -1 for the ground (s = base-frame point)
        self.pins = [self._pin(*p) for p in desc.pins]
        self.prismatic = []          # (b, s_b, r, s_r, t (2,) in b's frame)
        for name, base, eye, ib, ir in self.cyl:
            self.pins.append(self._pin(base[0], base[1], f"{name}.barrel", "pin"))
            self.pins.append(self._pin(eye[0], eye[1], f"{name}.rod", "pin"))
            self.prismatic.append((ib, self._local(ib, "pin"), ir, self._local(ir, "pin"),
                                   np.array([1.0, 0.0])))
        for guide, g1, g2, slider, sp in desc.sliders:
            b, sb, _, _ = self._pin(guide, g1, guide, g1)
            _, s2, r, sr = self._pin(guide, g2, slider, sp)
            t = (s2 - sb) / np.linalg.norm(s2 - sb)
            self.prismatic.append((b, sb, r, sr, t))
        self.drivers = [(kind, -1 if i == "ground" else self.index[i], self.index[j])
                        for kind, i, j in desc.coordinates]
        mass = np.zeros(3 * self.N)
        for k, b in enumerate(bodies):
            mass[3 * k:3 * k + 3] = (b.mass, b.mass, b.inertia)
        self.Mx = np.diag(mass)
        self.Qg = np.zeros(3 * self.N)
        self.Qg[1::3] = -mass[0::3] * desc.gravity
        self._x_ref = None

    # -- geometry -----------------------------------------------------------------------
    def _local(self, k, point):
        """A body point relative to the body's com, in the body frame."""
        b = self.bodies[k]
        return np.asarray(b.points[point], float) - b.com

    def _pin(self, bi, pi, bj, pj):
        def side(b, p):
            if b == "ground":
                return -1, np.asarray(self.desc.ground[p], float)
            k = self.index[b]
            return k, self._local(k, p)
        return (*side(bi, pi), *side(bj, pj))

    def _pose(self, x, k):
        return x[3 * k:3 * k + 2], x[3 * k + 2]

    def point(self, x, k, s):
        if k < 0:
            return s
        r, phi = self._pose(x, k)
        return r + _A(phi) @ s

    def named(self, x, body, point):
        """Base-frame position of a named point of a body (or the ground)."""
        if body == "ground":
            return np.asarray(self.desc.ground[point], float)
        k = self.index[body]
        return self.point(x, k, self._local(k, point))

    # -- constraints --------------------------------------------------------------------
    def constraints(self, x, xd=None):
        """Φ (m,), Φ_x (m, 3N) and, with ẋ, γ (m,) of the pins and prismatic joints."""
        rows, jac, gam = [], [], []
        for i, si, j, sj in self.pins:
            J = np.zeros((2, 3 * self.N))
            g = np.zeros(2)
            for k, s, sign in ((i, si, 1.0), (j, sj, -1.0)):
                if k < 0:
                    continue
                _, phi = self._pose(x, k)
                J[:, 3 * k:3 * k + 2] = sign * np.eye(2)
                J[:, 3 * k + 2] = sign * _B(phi) @ s
                if xd is not None:
                    g += sign * _A(phi) @ s * xd[3 * k + 2] ** 2
            rows.append(self.point(x, i, si) - self.point(x, j, sj))
            jac.append(J)
            gam.append(g)
        for b, sb, r, sr, t in self.prismatic:
            pb = self._pose(x, b)[1] if b >= 0 else 0.0
            _, pr = self._pose(x, r)
            n = np.array([-t[1], t[0]])
            nb, tb = _A(pb) @ n, _A(pb) @ t
            alpha = math.atan2(t[1], t[0])
            delta = self.point(x, r, sr) - self.point(x, b, sb)
            J = np.zeros((2, 3 * self.N))
            J[0, 3 * r + 2] = 1.0
            J[1, 3 * r:3 * r + 2] = nb
            J[1, 3 * r + 2] = nb @ _B(pr) @ sr
            if b >= 0:
                J[0, 3 * b + 2] = -1.0
                J[1, 3 * b:3 * b + 2] = -nb
                J[1, 3 * b + 2] = -tb @ delta - nb @ _B(pb) @ sb
            rows.append(np.array([pr - pb - alpha, nb @ delta]))
            jac.append(J)
            if xd is not None:
                wb, wr = (xd[3 * b + 2] if b >= 0 else 0.0), xd[3 * r + 2]
                vdelta = xd[3 * r:3 * r + 2] + _B(pr) @ sr * wr
                if b >= 0:
                    vdelta = vdelta - xd[3 * b:3 * b + 2] - _B(pb) @ sb * wb
                g1 = (nb @ delta * wb ** 2 + 2 * wb * (tb @ vdelta)
                      + nb @ (_A(pr) @ sr * wr ** 2 - _A(pb) @ sb * wb ** 2))
                gam.append(np.array([0.0, g1]))
        Phi, Phi_x = np.concatenate(rows), np.vstack(jac)
        return (Phi, Phi_x) if xd is None else (Phi, Phi_x, np.concatenate(gam))

    def driver_matrix(self):
        """D (n, 3N): θ = D x (relative or absolute body angles)."""
        D = np.zeros((self.n, 3 * self.N))
        for c, (kind, i, j) in enumerate(self.drivers):
            D[c, 3 * j + 2] = 1.0
            if kind == "relative" and i >= 0:
                D[c, 3 * i + 2] = -1.0
        return D

    # -- positions ----------------------------------------------------------------------
    def drive(self, x, xd=None):
        """θ(x) (n,), θ_x (n, 3N) and γ_θ (n,) with θ̈ = θ_x ẍ − γ_θ: linear here (D x,
        γ_θ = 0); tests/oracle_slider.py adds slider coordinates."""
        D = self.driver_matrix()
        return D @ x, D, np.zeros(self.n)

    def _newton(self, x, theta, tol=1e-13):
        for _ in range(50):
            Phi, Phi_x = self.constraints(x)
            val, D, _ = self.drive(x)
            res = np.concatenate([Phi, val - theta])
            if np.max(np.abs(res)) < tol:
                return x
            x = x - np.linalg.solve(np.vstack([Phi_x, D]), res)
        raise RuntimeError(f"Newton did not converge (residual {np.max(np.abs(res)):.3g})")

    def _guess(self, theta):
        """A rough configuration: bodies placed from the ground outwards by their pins,
        driven bodies by their coordinates, the others by their hint angle."""
        x = np.zeros(3 * self.N)
        angle = {}
        placed = {-1}
        links = len(self.desc.bodies)
        changed = True
        while changed:
            changed = False
            for i, si, j, sj in self.pins:
                for (a, sa, b, sb) in ((i, si, j, sj), (j, sj, i, si)):
                    if a in placed and b not in placed and b < links:
                        phi = self._angle_of(b, angle, theta)
                        if phi is None:
                            continue
                        P = self.point(x, a, sa)
                        x[3 * b:3 * b + 2] = P - _A(phi) @ sb
                        x[3 * b + 2] = phi
                        angle[b] = phi
                        placed.add(b)
                        changed = True
            changed = self._place_more(x, placed, angle, theta) or changed
            if not changed:                         # a link between two placed bodies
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

    def _place_more(self, x, placed, angle, theta):
        """A hook for bodies placed otherwise than by pins (tests/oracle_slider.py: slider
        coordinates); True if one was placed."""
        return False

    def _place_binary(self, x, placed, angle, links):
        """Place one unplaced link that has two pins on placed bodies (its angle from the
        two pin positions); True if one was placed."""
        for b in range(links):
            if b in placed:
                continue
            ends = [(sb, self.point(x, a, sa)) for i, si, j, sj in self.pins
                    for (a, sa, bb, sb) in ((i, si, j, sj), (j, sj, i, si))
                    if bb == b and a in placed]
            if len(ends) >= 2:
                (s1, P1), (s2, P2) = ends[:2]
                phi = math.atan2(*(P2 - P1)[::-1]) - math.atan2(*(s2 - s1)[::-1])
                x[3 * b:3 * b + 2] = P1 - _A(phi) @ s1
                x[3 * b + 2] = phi
                angle[b] = phi
                placed.add(b)
                return True
        return False

    def _angle_of(self, b, angle, theta):
        for (kind, i, j), th in zip(self.drivers, theta):
            if j == b:
                if kind == "absolute" or i < 0:
                    return th
                return angle[i] + th if i in angle else None
        for g, _, r, _, t in self.prismatic[len(self.cyl):]:
            if r == b:
                base = 0.0 if g < 0 else angle.get(g)
                return None if base is None else base + math.atan2(t[1], t[0])
        return self.bodies[b].hint

    @property
    def x_ref(self):
        if self._x_ref is None:
            th = self.desc.theta_ref
            self._x_ref = self._newton(self._guess(th), th)
        return self._x_ref

    @functools.lru_cache(maxsize=256)
    def _positions(self, key):
        theta = np.array(key)
        th0 = self.desc.theta_ref
        steps = max(1, int(np.ceil(np.max(np.abs(theta - th0) / self.step_scale()))))
        x = self.x_ref.copy()
        for s in range(1, steps + 1):
            x = self._newton(x, th0 + (theta - th0) * s / steps)
        return x

    def step_scale(self):
        """(n,) the continuation step of each coordinate (2°; tests/oracle_slider.py: m)."""
        return np.full(self.n, 2 * DEG)

    def positions(self, theta):
        """x (3N,) at θ (n,), on the assembly of the reference configuration."""
        return self._positions(tuple(np.round(np.asarray(theta, float), 15)))

    # -- velocity and acceleration level ------------------------------------------------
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
        xdd0 = np.linalg.solve(K, np.concatenate([gam, self.drive(x, xd)[2]]))
        return x, xd, R, xdd0

    def _cyl(self, x, xd=None, xdd=None):
        """Per cylinder: d, ∂d/∂x (3N,), and with ẋ, ẍ also ḋ and d̈."""
        out = []
        for name, base, eye, ib, ir in self.cyl:
            sb, sr = self._local(ib, "pin"), self._local(ir, "pin")
            Pb, Pr = self.point(x, ib, sb), self.point(x, ir, sr)
            r = Pr - Pb
            d = float(np.linalg.norm(r))
            u = r / d
            g = np.zeros(3 * self.N)
            for k, s, sign in ((ir, sr, 1.0), (ib, sb, -1.0)):
                g[3 * k:3 * k + 2] += sign * u
                g[3 * k + 2] += sign * u @ (_B(x[3 * k + 2]) @ s)
            item = [d, g]
            if xd is not None:
                def vel(k, s):
                    return xd[3 * k:3 * k + 2] + _B(x[3 * k + 2]) @ s * xd[3 * k + 2]

                def acc(k, s):
                    w, al = xd[3 * k + 2], xdd[3 * k + 2]
                    return (xdd[3 * k:3 * k + 2] + _B(x[3 * k + 2]) @ s * al
                            - _A(x[3 * k + 2]) @ s * w ** 2)
                v = vel(ir, sr) - vel(ib, sb)
                a = acc(ir, sr) - acc(ib, sb)
                item += [u @ v, u @ a + (v @ v - (u @ v) ** 2) / d]
            out.append(item)
        return out

    # -- public API ---------------------------------------------------------------------
    def d(self, theta):
        return np.array([c[0] for c in self._cyl(self.positions(theta))])

    def J(self, theta):
        x = self.positions(theta)
        R, _ = self._R(x)
        return np.array([c[1] @ R for c in self._cyl(x)])

    def dd_bias(self, theta, thetad):
        """q̇ᵀ H q̇ (m,): d̈ at θ̈ = 0."""
        x, xd, R, xdd0 = self._state(theta, thetad)
        return np.array([c[3] for c in self._cyl(x, xd, xdd0)])

    def M(self, theta):
        R, _ = self._R(self.positions(theta))
        return R.T @ self.Mx @ R

    def G(self, theta):
        R, _ = self._R(self.positions(theta))
        return -R.T @ self.Qg

    def Cqdot(self, theta, thetad):
        x, xd, R, xdd0 = self._state(theta, thetad)
        return R.T @ self.Mx @ xdd0

    def qddot(self, theta, thetad, f):
        """θ̈ from the augmented (Lagrange multiplier) system at the acceleration level."""
        x, xd, R, _ = self._state(theta, thetad)
        _, Phi_x, gam = self.constraints(x, xd)
        Qf = sum(fk * c[1] for fk, c in zip(f, self._cyl(x)))
        m = Phi_x.shape[0]
        K = np.block([[self.Mx, Phi_x.T], [Phi_x, np.zeros((m, m))]])
        sol = np.linalg.solve(K, np.concatenate([self.Qg + Qf, gam]))
        _, D, gam_d = self.drive(x, xd)
        return D @ sol[:3 * self.N] - gam_d

    def energy(self, theta, thetad):
        x = self.positions(theta)
        R, _ = self._R(x)
        xd = R @ np.asarray(thetad, float)
        return 0.5 * xd @ self.Mx @ xd - self.Qg @ x

    def actuator_space(self, theta, thetad):
        """(D_d, C_d ḋ, G_d, ḋ) at θ, θ̇ (eq. 15 of the paper, computed here directly)."""
        M, G, J = self.M(theta), self.G(theta), self.J(theta)
        Ji = np.linalg.inv(J)
        Cq, b = self.Cqdot(theta, thetad), self.dd_bias(theta, thetad)
        return Ji.T @ M @ Ji, Ji.T @ (Cq - M @ Ji @ b), Ji.T @ G, J @ thetad

    def pin_position(self, theta, body, point):
        return self.named(self.positions(theta), body, point)

    def body_angle(self, theta, body):
        return self.positions(theta)[3 * self.index[body] + 2]


# ------------------------------------------------------------------------------- readers
def _bodies(links, hints=None):
    out = {}
    for name, t in links.items():
        hint = (hints or {}).get(name, t.get("reference_angle"))
        out[name] = Body(name, float(t["mass"]), float(t["inertia"]),
                         np.asarray(t["com"], float),
                         {k: np.asarray(v, float) for k, v in t["points"].items()},
                         None if hint is None else float(hint) * DEG)
    return out


def reference_cylinders(cfg) -> list:
    """The [cylinders] of a shared reference file as Description.cylinders."""
    cyls = []
    for name, c in cfg["cylinders"].items():
        b, r = c["barrel"], c["rod"]
        cyls.append((name, (c["base"]["body"], c["base"]["point"]),
                     (c["eye"]["body"], c["eye"]["point"]),
                     (b["mass"], b["com_from_base"], b["inertia"]),
                     (r["mass"], r["com_from_eye"], r["inertia"])))
    return cyls


def from_reference(path=REFERENCE_EXCAVATOR, hints=None) -> Description:
    """The shared reference layout (reference/excavator.toml): q = boom absolute, arm and
    bucket relative. ``hints``: approximate absolute angles (deg) of the closed-loop links."""
    cfg = tomllib.loads(Path(path).read_text())
    hints = hints or {"rocker": 20.0, "coupler": -90.0}
    pins = [tuple(p) for p in cfg["topology"]["revolute"]]
    cyls = reference_cylinders(cfg)
    coords = [("absolute", "ground", "boom"), ("relative", "boom", "arm"),
              ("relative", "arm", "bucket")]
    return Description(cfg["model"]["gravity"], cfg["ground"], _bodies(cfg["links"], hints),
                       pins, cyls, coords, np.array(cfg["check"]["theta_ref"]) * DEG,
                       {"config": cfg})


def from_redyn(path) -> Description:
    """A redyn joint-graph model file (numbers only in the mechanical fields)."""
    cfg = tomllib.loads(Path(path).read_text())
    pins = [tuple(p) for p in cfg["topology"]["revolute"]]
    cyls = []
    for name, c in cfg["actuators"].items():
        b, r = c["barrel"], c["rod"]
        cyls.append((name, (c["base"]["body"], c["base"]["point"]),
                     (c["eye"]["body"], c["eye"]["point"]),
                     (b["mass"], b["com"], b["inertia"]), (r["mass"], r["com"], r["inertia"])))
    coords, ref = [], []
    for name, c in cfg["coordinates"].items():
        if "slider" in c:          # a slider coordinate (m): tests/oracle_slider.py
            coords.append(("slide", c["slider"][0], c["slider"][1]))
            ref.append(float(c["reference"]))
        else:
            coords.append((c["angle"], c["pin"][0], c["pin"][1]))
            ref.append(float(c["reference"]) * DEG)
    sliders = [(*s["guide"], *s["slider"]) for s in cfg["topology"].get("prismatic", [])]
    return Description(cfg["model"].get("gravity", 9.81), cfg.get("points", {}),
                       _bodies(cfg["links"]), pins, cyls, coords, np.array(ref),
                       {"config": cfg}, sliders)


@functools.lru_cache(maxsize=None)
def reference_excavator() -> PlanarOracle:
    return PlanarOracle(from_reference())


@functools.lru_cache(maxsize=None)
def redyn_model(name: str) -> PlanarOracle:
    """The oracle of a built-in redyn model file, or of tests/data/NAME.toml (read as a
    file, not through redyn)."""
    path = MODELS / f"{name}.toml"
    return PlanarOracle(from_redyn(path if path.exists() else DATA / f"{name}.toml"))


def check_table(path=REFERENCE_EXCAVATOR):
    """{key: [(value, half a unit of the last printed digit), ...]} of the [check] table."""
    out = {}
    for line in Path(path).read_text().split("\n[check]", 1)[1].splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or "=" not in line:
            continue
        key, val = (s.strip() for s in line.split("=", 1))
        items = []
        for tok in _NUM.findall(val):
            mant, _, exp = tok.lower().partition("e")
            dec = len(mant.split(".")[1]) if "." in mant else 0
            items.append((float(tok), 0.5 * 10.0 ** (int(exp or 0) - dec)))
        out[key] = items
    return out
