"""Influence coefficients of screw theory (paper Table 2) against automatic differentiation.

* Random SPATIAL serial chains (3-6 joints, random mix of R and P, random axes and points):
  the forward kinematics is written independently as a product of exponentials (Rodrigues
  rotations about the home axes, translations along the home directions) explicitly in the
  joint variables phi. ``redyn.mechanics.screw.influence`` evaluated on the joints moved to the
  current configuration must give G = dP/dphi, H[c] = Hessian of P_c, Gw phidot = omega
  (from Rdot R^T) and phidot^T Hw phidot = d(Gw phidot)/dphi phidot.
* The ``link=`` argument: a point rigid with an intermediate link.
* Central finite differences as a second path (G from P, H from the screw G itself).
* The cylinder closures of both built-in machines (J_k, H_k of q_k = [theta, d]) against
  AD of theta(q) = atan2(E - L) and d(q) = |E - L| written independently.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from redyn.mechanics.screw import (
    PRISMATIC,
    REVOLUTE,
    ScrewJoint,
    congruence,
    influence,
    quadratic,
    star,
)

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import oracle  # noqa: E402

REFERENCE = oracle.FORGING_TOML
TOL = 1e-8


def assert_close(a, b, tol=TOL, what=""):
    """|a - b| <= tol * max(1, |b|) elementwise: relative for large, absolute for small."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape, f"{what}: shape {a.shape} != {b.shape}"
    err = np.abs(a - b) / np.maximum(1.0, np.abs(b))
    assert np.all(np.isfinite(a)), f"{what}: not finite {a}"
    assert err.max(initial=0.0) <= tol, f"{what}: max rel/abs error {err.max():.3g}\n{a}\n{b}"


# ---------------------------------------------------------------- random spatial chains
def _skew(s):
    return ca.vertcat(ca.horzcat(0, -s[2], s[1]), ca.horzcat(s[2], 0, -s[0]),
                      ca.horzcat(-s[1], s[0], 0))


def _rodrigues(s, phi):
    """Rotation matrix of angle phi about the unit axis s (explicit in phi)."""
    K = _skew(s)
    return ca.SX.eye(3) + ca.sin(phi) * K + (1 - ca.cos(phi)) * ca.mtimes(K, K)


class RandomChain:
    """A spatial chain given by its home configuration (phi = 0) and explicit POE kinematics.

    Joint n (1-based) has kind, home axis s0[n], home point r0[n]. Its rigid motion is
    g_n(x) = Rot(s0_n, phi_n) (x - r0_n) + r0_n  (R)  or  x + s0_n phi_n  (P).
    A point of link l with home position p0 is at g_1(g_2(... g_l(p0))).
    """

    def __init__(self, seed: int):
        rng = np.random.default_rng(seed)
        self.j = int(rng.integers(3, 7))
        kinds = list(rng.choice([REVOLUTE, PRISMATIC], size=self.j))
        # Make sure every chain of the set mixes both kinds and starts with either.
        if REVOLUTE not in kinds:
            kinds[int(rng.integers(self.j))] = REVOLUTE
        if PRISMATIC not in kinds and seed % 2:
            kinds[int(rng.integers(self.j))] = PRISMATIC
        self.kinds = kinds
        s = rng.normal(size=(self.j, 3))
        self.s0 = s / np.linalg.norm(s, axis=1, keepdims=True)
        self.r0 = rng.uniform(-1, 1, size=(self.j, 3))
        self.p0 = rng.uniform(-1, 1, size=(self.j, 3))   # one point per link
        self.phi = ca.SX.sym("phi", self.j)
        self.phidot = ca.SX.sym("phidot", self.j)
        self.rng = rng

    def _move(self, x, upto: int):
        """Apply g_1 ... g_upto (joints 1..upto) to the point x (home coordinates)."""
        for n in reversed(range(upto)):
            if self.kinds[n] == REVOLUTE:
                r = ca.DM(self.r0[n])
                x = ca.mtimes(_rodrigues(ca.DM(self.s0[n]), self.phi[n]), x - r) + r
            else:
                x = x + ca.DM(self.s0[n]) * self.phi[n]
        return x

    def rotation(self, upto: int):
        """Orientation of link ``upto``: the product of the revolute rotations before it."""
        R = ca.SX.eye(3)
        for n in range(upto):
            if self.kinds[n] == REVOLUTE:
                R = ca.mtimes(R, _rodrigues(ca.DM(self.s0[n]), self.phi[n]))
        return R

    def point(self, link: int):
        """Position of the random point of link ``link`` (1-based) as SX in phi."""
        return self._move(ca.DM(self.p0[link - 1]), link)

    def joints(self):
        """Current-configuration joints: axes rotated, points moved by the earlier joints."""
        out = []
        for n in range(self.j):
            axis = ca.mtimes(self.rotation(n), ca.DM(self.s0[n]))
            point = self._move(ca.DM(self.r0[n]), n)
            out.append(ScrewJoint(self.kinds[n], axis, point))
        return out

    def random_state(self):
        return self.rng.uniform(-math.pi, math.pi, self.j), self.rng.uniform(-2, 2, self.j)


def _omega(R, phi, phidot):
    """Angular velocity from Rdot R^T (Rdot by AD)."""
    Rdot = ca.reshape(ca.jtimes(ca.vec(R), phi, phidot), 3, 3)
    W = ca.mtimes(Rdot, R.T)
    return ca.vertcat(W[2, 1], W[0, 2], W[1, 0]), W


SEEDS = list(range(12))


@pytest.mark.parametrize("seed", SEEDS)
def test_random_spatial_chain_against_ad(seed):
    ch = RandomChain(seed)
    phi, phidot = ch.phi, ch.phidot
    joints = ch.joints()
    for link in range(1, ch.j + 1):
        P = ch.point(link)
        inf = influence(joints, P, link=None if link == ch.j else link)
        G_ad = ca.jacobian(P, phi)
        H_ad = [ca.hessian(P[c], phi)[0] for c in range(3)]
        omega_ad, W = _omega(ch.rotation(link), phi, phidot)
        Gwqd = ca.mtimes(inf.Gw, phidot)
        quad_w_ad = ca.mtimes(ca.jacobian(Gwqd, phi), phidot)
        quad_v_ad = ca.mtimes(ca.jacobian(ca.mtimes(inf.G, phidot), phi), phidot)
        f = ca.Function("f", [phi, phidot],
                        [inf.G, G_ad, *inf.H, *H_ad, Gwqd, omega_ad, W,
                         quadratic(inf.Hw, phidot), quad_w_ad,
                         quadratic(inf.H, phidot), quad_v_ad, *inf.Hw, inf.Gw])
        for _ in range(3):
            x, xd = ch.random_state()
            out = [np.array(v) for v in f(x, xd)]
            G, Gad = out[0], out[1]
            H, Had = out[2:5], out[5:8]
            w, wad, Wn = out[8], out[9], out[10]
            qw, qwad, qv, qvad = out[11:15]
            Hw, Gw = out[15:18], out[18]
            tag = f"seed {seed} kinds {''.join(ch.kinds)} link {link}"
            assert G.shape == (3, ch.j)
            assert_close(G, Gad, what=f"G {tag}")
            for c in range(3):
                assert_close(H[c], Had[c], what=f"H[{c}] {tag}")
                assert_close(H[c], H[c].T, tol=1e-14, what=f"H[{c}] symmetric {tag}")
                assert_close(Hw[c], Hw[c].T, tol=1e-14, what=f"Hw[{c}] symmetric {tag}")
            assert_close(Wn + Wn.T, np.zeros((3, 3)), what="Rdot R^T skew (test self-check)")
            assert_close(w, wad, what=f"Gw qdot = omega {tag}")
            assert_close(qw, qwad, what=f"qdot^T Hw qdot {tag}")
            assert_close(qv, qvad, what=f"qdot^T H qdot {tag}")
            # Joints beyond the link contribute nothing.
            assert np.all(G[:, link:] == 0) and np.all(Gw[:, link:] == 0)
            for n, kind in enumerate(ch.kinds[:link]):
                if kind == PRISMATIC:
                    assert np.all(Gw[:, n] == 0), f"Gw of a prismatic joint {tag}"
            for c in range(3):
                assert np.all(H[c][link:, :] == 0) and np.all(H[c][:, link:] == 0)
                assert np.all(Hw[c][link:, :] == 0) and np.all(Hw[c][:, link:] == 0)


def test_chain_set_covers_every_joint_pair():
    """The random set really exercises RR, RP, PR and PP pairs and both first kinds."""
    pairs, first = set(), set()
    for seed in SEEDS:
        k = RandomChain(seed).kinds
        first.add(k[0])
        pairs.update((k[m], k[n]) for m in range(len(k)) for n in range(m + 1, len(k)))
    assert pairs == {("R", "R"), ("R", "P"), ("P", "R"), ("P", "P")}
    assert first == {"R", "P"}


def test_link_argument_zero_columns_and_intermediate_body():
    """A point rigid with link 2 of a 5-joint chain: only the first 2 columns are non-zero,
    and the values equal those of the chain truncated after joint 2."""
    ch = next(c for c in map(RandomChain, range(101, 200)) if c.j >= 4)
    joints = ch.joints()
    P = ch.point(2)
    full = influence(joints, P, link=2)
    trunc = influence(joints[:2], P)
    f = ca.Function("f", [ch.phi], [full.G, full.Gw, *full.H, *full.Hw,
                                    trunc.G, trunc.Gw, *trunc.H, *trunc.Hw,
                                    ca.jacobian(P, ch.phi)])
    x, _ = ch.random_state()
    o = [np.array(v) for v in f(x)]
    assert o[0].shape == (3, ch.j)
    assert np.all(o[0][:, 2:] == 0) and np.all(o[1][:, 2:] == 0)
    assert_close(o[0][:, :2], o[8], what="G link=2 vs truncated chain")
    assert_close(o[1][:, :2], o[9], what="Gw link=2 vs truncated chain")
    for c in range(6):
        assert np.all(o[2 + c][2:, :] == 0) and np.all(o[2 + c][:, 2:] == 0)
        assert_close(o[2 + c][:2, :2], o[10 + c], what=f"H/Hw[{c}] link=2 vs truncated")
    assert_close(o[0], o[16], what="G link=2 vs AD")
    assert np.linalg.norm(o[0][:, :2]) > 0.1   # not trivially zero


def test_finite_differences_second_path():
    """Central differences: G from P(phi), and H from the screw-theory G(phi) itself."""
    ch = RandomChain(7)
    assert REVOLUTE in ch.kinds and PRISMATIC in ch.kinds
    joints = ch.joints()
    P = ch.point(ch.j)
    inf = influence(joints, P)
    fP = ca.Function("P", [ch.phi], [P])
    fG = ca.Function("G", [ch.phi], [inf.G])
    fH = ca.Function("H", [ch.phi], inf.H)
    x, _ = ch.random_state()
    G = np.array(fG(x))
    H = [np.array(h) for h in fH(x)]
    h1, h2 = 1e-6, 1e-5
    G_fd = np.zeros_like(G)
    H_fd = [np.zeros((ch.j, ch.j)) for _ in range(3)]
    for k in range(ch.j):
        e = np.zeros(ch.j)
        e[k] = 1.0
        G_fd[:, k] = (np.array(fP(x + h1 * e)) - np.array(fP(x - h1 * e))).ravel() / (2 * h1)
        dG = (np.array(fG(x + h2 * e)) - np.array(fG(x - h2 * e))) / (2 * h2)
        for c in range(3):
            H_fd[c][:, k] = dG[c, :]
    assert_close(G, G_fd, tol=1e-8, what="G vs central differences of P")
    for c in range(3):
        assert_close(H[c], H_fd[c], tol=1e-7, what=f"H[{c}] vs central differences of G")


def test_planar_chain_has_no_rotational_second_order():
    """All axes parallel (a planar chain): Hw vanishes, Gw is the axis for R, 0 for P."""
    x = ca.DM([1.0, 0, 0])
    joints = [ScrewJoint("R", x, ca.DM([0, 0.2, 0.1])), ScrewJoint("P", ca.DM([0, 0.6, 0.8]),
                                                                  ca.DM([0, 1, 1])),
              ScrewJoint("R", x, ca.DM([0, -0.3, 0.5]))]
    inf = influence(joints, ca.DM([0, 1.0, 2.0]))
    for c in range(3):
        assert np.all(np.array(ca.evalf(inf.Hw[c])) == 0)
    assert_close(np.array(ca.evalf(inf.Gw)), np.array([[1, 0, 1], [0, 0, 0], [0, 0, 0]]))


def test_quadratic_star_congruence_helpers():
    rng = np.random.default_rng(3)
    Hs = [rng.normal(size=(4, 4)) for _ in range(3)]
    Hs = [h + h.T for h in Hs]
    qd = rng.normal(size=4)
    P = rng.normal(size=(2, 3))
    J = rng.normal(size=(4, 2))
    q = np.array(ca.evalf(quadratic([ca.SX(ca.DM(h)) for h in Hs], ca.SX(ca.DM(qd))))).ravel()
    assert_close(q, [qd @ h @ qd for h in Hs], tol=1e-13)
    st = [np.array(ca.evalf(s)) for s in star(ca.SX(ca.DM(P)), [ca.SX(ca.DM(h)) for h in Hs])]
    assert len(st) == 2
    assert_close(np.array(st), np.einsum("kl,lij->kij", P, np.array(Hs)), tol=1e-13)
    co = [np.array(ca.evalf(c)) for c in congruence([ca.SX(ca.DM(h)) for h in Hs],
                                                    ca.SX(ca.DM(J)))]
    assert_close(np.array(co), np.array([J.T @ h @ J for h in Hs]), tol=1e-13)


# ----------------------------------------------------------------------- cylinder closures
def _independent_cylinders(machine: str, q):
    """{actuator: (L, E)} as explicit SX functions of q, written without redyn."""
    if machine == "forging_manipulator":
        cfg = oracle.load_forging_toml(REFERENCE)
        P = oracle._forging_points(q, cfg["geometry"])
        return {"lift": (P["Q"], P["K"]), "horizontal": (P["L"], P["E"])}
    p = oracle.LUFFING
    th1 = q[0]
    K = ca.DM(p["O"]) + p["K_radius"] * ca.vertcat(ca.cos(th1 + math.radians(p["K_angle_deg"])),
                                                   ca.sin(th1 + math.radians(p["K_angle_deg"])))
    return {"lift": (ca.DM(p["B0"]), K)}


@pytest.mark.parametrize("machine", ["forging_manipulator", "luffing_boom"])
def test_cylinder_closure_against_ad(machine, forging, boom):
    model = forging if machine == "forging_manipulator" else boom
    s = model.symbolic
    q = ca.SX.sym("qi", model.n)
    cyl = _independent_cylinders(machine, q)
    assert set(cyl) == set(s.closures)
    rng = np.random.default_rng(11)
    coords = model.mechanism.coordinates
    for name, cl in s.closures.items():
        L, E = cyl[name]
        r = E - L
        theta, d = ca.atan2(r[1], r[0]), ca.norm_2(r)
        qk = ca.vertcat(theta, d)
        f_ind = ca.Function("ind", [q], [qk, ca.jacobian(qk, q), ca.hessian(theta, q)[0],
                                         ca.hessian(d, q)[0]])
        assert cl.J.shape == (2, model.n) and len(cl.H) == 2
        f_red = ca.Function("red", [s.q], [ca.vertcat(cl.theta, cl.d), cl.J, cl.H[0], cl.H[1]])
        for _ in range(20):
            x = np.array([rng.uniform(c.lower, c.upper) for c in coords])
            ind = [np.array(v) for v in f_ind(x)]
            red = [np.array(v) for v in f_red(x)]
            tag = f"{machine}.{name} at q = {np.degrees(x)} deg"
            dth = (red[0][0, 0] - ind[0][0, 0] + math.pi) % (2 * math.pi) - math.pi
            assert abs(dth) <= 1e-12, f"theta {tag}"
            assert_close(red[0][1], ind[0][1], tol=1e-12, what=f"d {tag}")
            assert_close(red[1], ind[1], what=f"J_k {tag}")
            assert_close(red[2], ind[2], what=f"H_k[theta] {tag}")
            assert_close(red[3], ind[3], what=f"H_k[d] {tag}")
            # The model's d, J, H are the closure's second row.
            k = list(s.closures).index(name)
            dm, Jm, Hm = model.kinematics(x)
            assert_close(dm[k], ind[0][1, 0], tol=1e-12, what=f"kinematics d {tag}")
            assert_close(Jm[k], ind[1][1], what=f"kinematics J {tag}")
            assert_close(Hm[k], ind[3], what=f"kinematics H {tag}")


def test_closure_d_matches_oracle(forging, boom):
    """d and J of the kinematics against the oracle's d(q), J(q) (another independent path)."""
    rng = np.random.default_rng(5)
    for model, o in ((forging, oracle.build_forging(REFERENCE)), (boom, oracle.luffing_boom())):
        for _ in range(10):
            x = np.array([rng.uniform(c.lower, c.upper) for c in model.mechanism.coordinates])
            d, J, _ = model.kinematics(x)
            assert_close(d, o.d(x), tol=1e-12)
            assert_close(J, o.J(x), tol=1e-10)
