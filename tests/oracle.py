"""Independent dynamics oracle for two planar machines.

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
API (degrees only inside the TOML file of the forging manipulator).

API
---
``forging()`` / ``luffing_boom()`` return a cached :class:`PlanarMachine` with methods
``d, J, M, Cqdot, C, G, qddot, energy, Mdot`` (plus ``kinetic, potential``) and
attributes ``n, n_act, name``.  All inputs/outputs are numpy arrays.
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
