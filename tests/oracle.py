"""Independent dynamics oracle for three planar machines.

This module deliberately does NOT use anything from ``redyn``.  For each machine the
position of every body's centre of mass and its orientation angle are written directly
as explicit functions of the independent coordinates q.  Everything else follows by
CasADi automatic differentiation of the whole-system Lagrangian:

    T = sum_i 1/2 m_i |v_i|^2 + 1/2 I_i w_i^2,  v_i = (dp_i/dq) qdot,  w_i = (dphi_i/dq) qdot
    V = sum_i m_i g z_i

    M(q)          = d^2 T / dqdot^2
    C(q,qdot)qdot = d/dq (dT/dqdot) qdot - dT/dq
    G(q)          = dV/dq
    tau           = J^T f,   J = dd/dq,  d = cylinder pin-to-pin lengths
    M qddot + C qdot + G = tau

``C(q, qdot)`` is the Christoffel-symbol matrix
    C_ij = sum_k 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) qdot_k
so that C(q,qdot) qdot equals ``Cqdot`` and Mdot - 2C is skew-symmetric.

Frame: planar O-YZ, Y horizontal, Z up, gravity -Z; angles CCW from +Y, radians in the
API (degrees only inside the TOML files).

API
---
``forging()`` / ``luffing_boom()`` / ``excavator_arm()`` return a cached
:class:`PlanarMachine` with methods ``d, J, M, Cqdot, C, G, qddot, energy, Mdot`` (plus
``kinetic, potential``) and attributes ``n, n_act, name``. The excavator (boom and arm,
arm cylinder pinned on the moving boom; numbers read from src/redyn/models/
excavator_arm.toml) is an :class:`ExcavatorMachine`, which adds the cylinder angles and
the AD Hessians of d and of the angles.  All inputs/outputs are numpy arrays.
"""

from __future__ import annotations

import functools
import math
import tomllib
from pathlib import Path

import casadi as ca
import numpy as np

# The canonical numbers of the forging manipulator (a copy of the project's reference file).
FORGING_TOML = Path(__file__).resolve().parent / "data" / "reference_forging_manipulator.toml"


# ----------------------------------------------------------------------------- helpers
def _dir(a):
    return ca.vertcat(ca.cos(a), ca.sin(a))


def _angle(v):
    """Orientation (CCW from +Y) of a planar vector v = (y, z)."""
    return ca.atan2(v[1], v[0])


def _unit(v):
    return v / ca.norm_2(v)


class _Body:
    """A rigid body: com position p(q) (2x1 SX), orientation phi(q) (SX scalar or None
    for a purely translating body), mass and centroidal inertia."""

    def __init__(self, name, mass, inertia, p, phi):
        self.name = name
        self.mass = float(mass)
        self.inertia = float(inertia)
        self.p = p
        self.phi = phi


class PlanarMachine:
    """Whole-system Lagrangian model built from explicit body kinematics in q."""

    def __init__(self, name, q, bodies, d, g):
        self.name = name
        self.n = int(q.shape[0])
        qd = ca.SX.sym("qd", self.n)
        f = ca.SX.sym("f", d.shape[0])
        self.n_act = int(d.shape[0])
        self.g = float(g)

        T = ca.SX(0)
        V = ca.SX(0)
        for b in bodies:
            v = ca.jtimes(b.p, q, qd)  # (dp/dq) qdot
            T += 0.5 * b.mass * ca.dot(v, v)
            if b.phi is not None:
                w = ca.jtimes(b.phi, q, qd)
                T += 0.5 * b.inertia * w**2
            V += b.mass * self.g * b.p[1]

        M, dTdqd = ca.hessian(T, qd)
        # hessian returns (H, gradient); gradient is dT/dqdot
        dTdq = ca.gradient(T, q)
        Cqd = ca.mtimes(ca.jacobian(dTdqd, q), qd) - dTdq
        Gv = ca.gradient(V, q)
        J = ca.jacobian(d, q)

        # Christoffel symbols of the first kind
        dM = [ca.jacobian(M[:, j], q) for j in range(self.n)]  # dM[j][i, k] = dM_ij/dq_k
        Cc = ca.SX.zeros(self.n, self.n)
        Md = ca.SX.zeros(self.n, self.n)
        for i in range(self.n):
            for j in range(self.n):
                s = 0
                sd = 0
                for k in range(self.n):
                    c = 0.5 * (dM[j][i, k] + dM[k][i, j] - dM[j][k, i])
                    s += c * qd[k]
                    sd += dM[j][i, k] * qd[k]
                Cc[i, j] = s
                Md[i, j] = sd

        tau = ca.mtimes(J.T, f)
        qdd = ca.solve(M, tau - Cqd - Gv)

        self._f_d = ca.Function("d", [q], [d])
        self._f_J = ca.Function("J", [q], [J])
        self._f_M = ca.Function("M", [q], [M])
        self._f_Cqd = ca.Function("Cqd", [q, qd], [Cqd])
        self._f_C = ca.Function("C", [q, qd], [Cc])
        self._f_G = ca.Function("G", [q], [Gv])
        self._f_qdd = ca.Function("qdd", [q, qd, f], [qdd])
        self._f_T = ca.Function("T", [q, qd], [T])
        self._f_V = ca.Function("V", [q], [V])
        self._f_Md = ca.Function("Mdot", [q, qd], [Md])
        self.body_names = [b.name for b in bodies]
        self._f_p = {b.name: ca.Function("p_" + b.name, [q], [b.p]) for b in bodies}

    # ----------------------------------------------------------------- evaluation API
    def _q(self, x):
        x = np.asarray(x, dtype=float).reshape(-1)
        assert x.size == self.n
        return x

    def d(self, q):
        return np.array(self._f_d(self._q(q))).reshape(-1)

    def J(self, q):
        return np.array(self._f_J(self._q(q))).reshape(self.n_act, self.n)

    def M(self, q):
        return np.array(self._f_M(self._q(q)))

    def Cqdot(self, q, qdot):
        return np.array(self._f_Cqd(self._q(q), self._q(qdot))).reshape(-1)

    def C(self, q, qdot):
        return np.array(self._f_C(self._q(q), self._q(qdot)))

    def G(self, q):
        return np.array(self._f_G(self._q(q))).reshape(-1)

    def Mdot(self, q, qdot):
        return np.array(self._f_Md(self._q(q), self._q(qdot)))

    def qddot(self, q, qdot, f):
        f = np.asarray(f, dtype=float).reshape(-1)
        assert f.size == self.n_act
        return np.array(self._f_qdd(self._q(q), self._q(qdot), f)).reshape(-1)

    def kinetic(self, q, qdot):
        return float(self._f_T(self._q(q), self._q(qdot)))

    def potential(self, q):
        return float(self._f_V(self._q(q)))

    def energy(self, q, qdot):
        return self.kinetic(q, qdot) + self.potential(q)

    def com(self, name, q):
        return np.array(self._f_p[name](self._q(q))).reshape(-1)

    def tau(self, q, f):
        return self.J(q).T @ np.asarray(f, dtype=float).reshape(-1)

    def __repr__(self):
        return f"PlanarMachine({self.name!r}, n={self.n}, n_act={self.n_act})"


# ------------------------------------------------------------------ forging manipulator
def load_forging_toml(path=FORGING_TOML):
    with open(path, "rb") as fh:
        return tomllib.load(fh)


def _forging_points(q, geo):
    """All mechanism points as explicit functions of q = [theta1, theta2] (radians)."""
    th1, th2 = q[0], q[1]
    deg = math.pi / 180.0
    l1, l2, l4, l5, l6 = (geo[k] for k in ("l1", "l2", "l4", "l5", "l6"))
    phi4 = geo["phi4"] * deg
    phi5 = geo["phi5"] * deg
    P = {k: ca.DM(geo[k]) for k in ("G", "A", "Q", "L")}
    P["F"] = P["G"] + l1 * _dir(th1)
    P["B"] = P["A"] + l1 * _dir(th1)
    P["H"] = P["G"] + l5 * _dir(th1 + phi4)
    P["I"] = P["A"] + l5 * _dir(th1 + phi4)
    P["K"] = P["G"] + l6 * _dir(th1 + phi5)
    P["D"] = P["F"] + l2 * _dir(th1 + th2)
    P["E"] = P["F"] + l4 * _dir(th1 + th2)
    P["C"] = P["B"] + l2 * _dir(th1 + th2)
    return P


def _body_from_spec(name, spec, P):
    com = spec["com"]
    if "along" in com:
        seg = com["along"]
        assert len(seg) == 2, seg
        a, b = P[seg[0]], P[seg[1]]
        u = _unit(b - a)
        p = a + com["distance"] * u
        phi = _angle(b - a)  # body rotates with the segment (cylinder axis for QK/KQ...)
    elif "from" in com:
        p = P[com["from"]] + ca.DM(com["offset"])
        phi = None  # translating body: no angular velocity
    else:  # pragma: no cover
        raise ValueError(f"unknown com spec for {name}: {com}")
    return _Body(name, spec["mass"], spec["inertia"], p, phi)


def build_forging(path=FORGING_TOML):
    cfg = load_forging_toml(path)
    geo = cfg["geometry"]
    q = ca.SX.sym("q", 2)
    P = _forging_points(q, geo)
    bodies = [_body_from_spec(nm, sp, P) for nm, sp in cfg["bodies"].items()]
    d = ca.vertcat(ca.norm_2(P["K"] - P["Q"]), ca.norm_2(P["E"] - P["L"]))
    m = PlanarMachine("forging_manipulator", q, bodies, d, cfg["hydraulics"]["gravity"])
    m.config = cfg
    m._f_points = ca.Function("points", [q], [ca.horzcat(*P.values())])
    m.point_names = list(P.keys())
    return m


@functools.lru_cache(maxsize=None)
def forging():
    return build_forging()


# ------------------------------------------------------------------ luffing boom crane
LUFFING = dict(
    g=9.81,
    O=(0.0, 0.0),
    boom_length=4.0,
    boom_mass=800.0, boom_com=1.8, boom_inertia=1100.0,
    B0=(0.8, -0.6),
    K_radius=1.5, K_angle_deg=-8.0,
    barrel_mass=60.0, barrel_com=0.4, barrel_inertia=4.0,
    rod_mass=30.0, rod_com=0.35, rod_inertia=2.0,
    pend_length=1.5, pend_mass=40.0, pend_com=0.75, pend_inertia=7.5,
    load_mass=1000.0, load_com=1.5, load_inertia=20.0,
)


def build_luffing_boom(par=LUFFING):
    p = par
    q = ca.SX.sym("q", 2)
    th1, th2 = q[0], q[1]  # both absolute angles
    O = ca.DM(p["O"])
    B0 = ca.DM(p["B0"])
    Tp = O + p["boom_length"] * _dir(th1)
    K = O + p["K_radius"] * _dir(th1 + p["K_angle_deg"] * math.pi / 180.0)
    u = _unit(K - B0)
    cyl = _angle(K - B0)
    bodies = [
        _Body("boom", p["boom_mass"], p["boom_inertia"], O + p["boom_com"] * _dir(th1), th1),
        _Body("barrel", p["barrel_mass"], p["barrel_inertia"], B0 + p["barrel_com"] * u, cyl),
        _Body("rod", p["rod_mass"], p["rod_inertia"], K - p["rod_com"] * u, cyl),
        _Body("pendulum", p["pend_mass"], p["pend_inertia"], Tp + p["pend_com"] * _dir(th2), th2),
        _Body("load", p["load_mass"], p["load_inertia"], Tp + p["load_com"] * _dir(th2), th2),
    ]
    d = ca.vertcat(ca.norm_2(K - B0))
    m = PlanarMachine("luffing_boom", q, bodies, d, p["g"])
    m.params = dict(p)
    return m


@functools.lru_cache(maxsize=None)
def luffing_boom():
    return build_luffing_boom()


# ------------------------------------------------------------ derived forging quantities
def actuator_space(machine, q):
    """D_actuator = J^-T M J^-1 and G_actuator = J^-T G (square, invertible J only)."""
    J = machine.J(q)
    Jinv = np.linalg.inv(J)
    return Jinv.T @ machine.M(q) @ Jinv, Jinv.T @ machine.G(q)


def initial_cap_pressure(machine, q, cfg=None):
    """Static balance A1 P1 - A2 P2 = G_actuator with P2 = initial_rod_pressure."""
    cfg = cfg or machine.config
    _, Ga = actuator_space(machine, q)
    P2 = cfg["experiment"]["initial_rod_pressure"]
    out = []
    for i, key in enumerate(("lift", "horizontal")):
        a = cfg["actuators"][key]
        out.append((Ga[i] + a["area_rod"] * P2) / a["area_cap"])
    return np.array(out)


# ------------------------------------------------------------------ excavator boom + arm
EXCAVATOR_TOML = (Path(__file__).resolve().parent.parent / "src" / "redyn" / "models"
                  / "excavator_arm.toml")


def load_excavator_toml(path=EXCAVATOR_TOML):
    with open(path, "rb") as fh:
        return tomllib.load(fh)


def _excavator_number(x, par):
    """A TOML number, or a bare name of [parameters] (the only expressions the file uses
    for the mechanics); anything else is refused rather than guessed."""
    if isinstance(x, (int, float)):
        return float(x)
    if isinstance(x, str) and x.strip() in par:
        return float(par[x.strip()])
    raise ValueError(f"oracle: cannot read {x!r} (number or parameter name expected)")


def _excavator_local(spec, par):
    """A link-frame point [x, y] or { r, angle (deg) } as a 2x1 DM."""
    if isinstance(spec, dict):
        r = _excavator_number(spec["r"], par)
        a = _excavator_number(spec["angle"], par) * math.pi / 180.0
        return ca.DM([r * math.cos(a), r * math.sin(a)])
    return ca.DM([_excavator_number(v, par) for v in spec])


def _rot2(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, -s), ca.horzcat(s, c))


class ExcavatorMachine(PlanarMachine):
    """PlanarMachine plus the cylinder angles and the second derivatives of the cylinder
    closures (for the checks of the moving-base closure)."""

    def __init__(self, name, q, bodies, d, g, theta, points):
        super().__init__(name, q, bodies, d, g)
        self._f_theta = ca.Function("theta", [q], [theta])
        self._f_thJ = ca.Function("theta_J", [q], [ca.jacobian(theta, q)])
        self._f_dH = ca.Function("d_H", [q], [ca.hessian(d[k], q)[0] for k in range(d.shape[0])])
        self._f_thH = ca.Function("theta_H", [q],
                                  [ca.hessian(theta[k], q)[0] for k in range(theta.shape[0])])
        self.point_names = list(points)
        self._f_points = ca.Function("points", [q], [ca.horzcat(*points.values())])

    def d_hessian(self, q):
        """(n_act, n, n): d^2 d_k / dq^2."""
        return np.array([np.array(h) for h in self._f_dH(self._q(q))])

    def cyl_angle(self, q):
        """Absolute angle (rad, CCW from +Y) of each cylinder axis, barrel pivot -> rod eye."""
        return np.array(self._f_theta(self._q(q))).reshape(-1)

    def cyl_angle_J(self, q):
        return np.array(self._f_thJ(self._q(q))).reshape(self.n_act, self.n)

    def cyl_angle_hessian(self, q):
        return np.array([np.array(h) for h in self._f_thH(self._q(q))])

    def points(self, q):
        return dict(zip(self.point_names, np.array(self._f_points(self._q(q))).T))


def build_excavator_arm(path=EXCAVATOR_TOML):
    """The excavator boom + arm of src/redyn/models/excavator_arm.toml.

    q = [theta1, theta2] (rad): boom absolute angle about O, arm angle relative to the
    boom (arm absolute angle theta1 + theta2); the bucket is rigid with the arm about T.
    Boom cylinder C0 (fixed) -> boom.K1; arm cylinder boom.A1 (on the moving boom) ->
    arm.K2. Every position is written out explicitly below; the file (a joint graph: each
    link's origin at its joint, the bucket welded to the arm at T) supplies numbers.
    """
    cfg = load_excavator_toml(path)
    par = cfg.get("parameters", {})
    links, acts = cfg["links"], cfg["actuators"]
    # The topology written out below must be the file's (fail loudly if the file changes).
    assert list(cfg["coordinates"]) == ["theta1", "theta2"], cfg["coordinates"]
    coords, top = cfg["coordinates"], cfg["topology"]
    assert [(coords[c]["pin"], coords[c]["angle"]) for c in coords] == [
        (["ground", "boom"], "absolute"), (["boom", "arm"], "relative")]
    assert top["revolute"] == [["ground", "O", "boom", "O"], ["boom", "B", "arm", "B"]]
    assert top["weld"] == [["arm", "T", "bucket", "T"]] and set(top) == {"revolute", "weld"}
    assert set(links) == {"boom", "arm", "bucket"}
    assert links["boom"]["points"]["O"] == links["arm"]["points"]["B"] == [0.0, 0.0]
    assert links["bucket"]["points"] == {"T": [0.0, 0.0]}     # frame parallel to the arm's
    ends = {k: (a["base"]["body"], a["base"]["point"], a["eye"]["body"], a["eye"]["point"])
            for k, a in acts.items()}
    assert ends == {"boom": ("ground", "C0", "boom", "K1"), "arm": ("boom", "A1", "arm", "K2")}
    assert list(acts) == ["boom", "arm"]
    assert "modules" not in cfg

    q = ca.SX.sym("q", 2)
    th1, th2 = q[0], q[1]
    a_boom, a_arm = th1, th1 + th2
    R1, R2 = _rot2(a_boom), _rot2(a_arm)
    O = ca.DM(cfg["points"]["O"])
    C0 = ca.DM(cfg["points"]["C0"])
    bp, ap = links["boom"]["points"], links["arm"]["points"]
    B = O + ca.mtimes(R1, _excavator_local(bp["B"], par))
    K1 = O + ca.mtimes(R1, _excavator_local(bp["K1"], par))
    A1 = O + ca.mtimes(R1, _excavator_local(bp["A1"], par))
    T = B + ca.mtimes(R2, _excavator_local(ap["T"], par))
    K2 = B + ca.mtimes(R2, _excavator_local(ap["K2"], par))
    origin = {"boom": (O, R1, a_boom), "arm": (B, R2, a_arm), "bucket": (T, R2, a_arm)}

    bodies = []
    for name, (org, R, ang) in origin.items():
        L = links[name]
        p = org + ca.mtimes(R, ca.DM([float(c) for c in L["com"]]))
        bodies.append(_Body(name, L["mass"], L["inertia"], p, ang))

    pins = {"boom": (C0, K1), "arm": (A1, K2)}
    ds, thetas = [], []
    for name, (Lp, E) in pins.items():
        a = acts[name]
        r = E - Lp
        u = _unit(r)
        th = _angle(r)
        bodies.append(_Body(f"{name}_barrel", a["barrel"]["mass"], a["barrel"]["inertia"],
                            Lp + a["barrel"]["com"] * u, th))
        bodies.append(_Body(f"{name}_rod", a["rod"]["mass"], a["rod"]["inertia"],
                            E - a["rod"]["com"] * u, th))
        ds.append(ca.norm_2(r))
        thetas.append(th)

    g = float(cfg["model"].get("gravity", 9.81))
    points = {"O": O, "C0": C0, "boom.B": B, "boom.K1": K1, "boom.A1": A1,
              "arm.T": T, "arm.K2": K2}
    m = ExcavatorMachine("excavator_arm", q, bodies, ca.vertcat(*ds), g,
                         ca.vertcat(*thetas), points)
    m.config = cfg
    return m


@functools.lru_cache(maxsize=None)
def excavator_arm():
    return build_excavator_arm()
