"""The excavator boom and arm (src/redyn/models/excavator_arm.toml): the arm cylinder's
barrel is pinned on the moving boom (boom.A1), so its loop closes through a moving base.

Independent reference: the whole-system Lagrangian of tests/oracle.py
(``oracle.excavator_arm()``: every com and angle written out explicitly in q, CasADi AD
for everything else; it reads only numbers from the TOML file, never redyn).

* the oracle's own sanity (M SPD, Mdot - 2C skew, power balance, AD derivatives against
  finite differences, potential energy by hand);
* redyn against the oracle: d, J, H, M, C qdot, G, forward dynamics at >= 40 states drawn
  from cylinder lengths uniform in both strokes; the moving-base closure's J and H;
* q -> d -> q and d -> q -> d round trips, actuator space;
* energy conservation of redyn's forward dynamics in free motion;
* the file's experiment (12 s), actuator against joint coordinates.

Every redyn test skips while ``redyn.load_model("excavator_arm")`` raises (the engine
support for a barrel pivot on a moving link is being added); the oracle tests always run.
"""

from __future__ import annotations

import math
import re

import casadi as ca
import numpy as np
import oracle
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

import redyn
from redyn import SingularConfigurationError

DEG = math.pi / 180
N_STATES = 40
CFG = oracle.load_excavator_toml()
ACTS = list(CFG["actuators"])                      # ["boom", "arm"]
Q_LO = np.array([c["range"][0] for c in CFG["coordinates"].values()]) * DEG
Q_HI = np.array([c["range"][1] for c in CFG["coordinates"].values()]) * DEG
Q_REF = np.array([c["reference"] for c in CFG["coordinates"].values()]) * DEG
S_MIN = np.array([CFG["actuators"][a]["s_min"] for a in ACTS])
S_MAX = S_MIN + np.array([CFG["actuators"][a]["stroke"] for a in ACTS])

_UNITS = {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "bar": 1e5, "cm^2": 1e-4, "mm^2": 1e-6,
          "m^2": 1.0, "L": 1e-3, "N": 1.0, "kN": 1e3}


def si(x):
    """A number, or a "<number> <unit>" string of this file, in SI (only where needed)."""
    if isinstance(x, (int, float)):
        return float(x)
    m = re.fullmatch(r"\s*([-+0-9.eE]+)\s*(\S+)\s*", x)
    return float(m.group(1)) * _UNITS[m.group(2)]


def rel(a, b):
    """Norm-wise relative difference ||a - b|| / ||b||."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    nb = np.linalg.norm(b)
    return np.linalg.norm(a - b) / (nb if nb > 0 else 1.0)


def tag(q):
    return f"q = {np.degrees(q)} deg"


# ------------------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def o():
    return oracle.excavator_arm()


@pytest.fixture(scope="module")
def model():
    try:
        return redyn.load_model("excavator_arm")
    except Exception as exc:   # the engine does not support a moving barrel pivot yet
        pytest.skip(f"redyn.load_model('excavator_arm') raises {type(exc).__name__}: {exc}")


@pytest.fixture(scope="module")
def d_extremes(o):
    """Reachable interval of each cylinder length: d1 depends on theta1 only and d2 on
    theta2 only (A1 and K2 are both fixed in the boom frame once theta2 is given); each
    is a smooth 2 pi-periodic function with one minimum and one maximum per turn."""
    out = []
    for k in range(2):
        def dk(t, k=k, s=1.0):
            q = np.zeros(2)
            q[k] = t
            return s * o.d(q)[k]
        grid = np.linspace(-math.pi, math.pi, 721)
        vals = np.array([dk(t) for t in grid])
        lo_t, hi_t = grid[vals.argmin()], grid[vals.argmax()]
        lo = minimize_scalar(dk, bracket=(lo_t - 0.01, lo_t, lo_t + 0.01), tol=1e-12)
        hi = minimize_scalar(lambda t: dk(t, s=-1.0), bracket=(hi_t - 0.01, hi_t, hi_t + 0.01),
                             tol=1e-12)
        out.append((lo.fun, -hi.fun, lo.x, hi.x))
    return out


@pytest.fixture(scope="module")
def states(model, o):
    """N_STATES states (q, qdot, f): d uniform in each stroke, mapped by from_actuator;
    the draws it rejects are kept to be checked (part of the arm stroke is out of reach)."""
    rng = np.random.default_rng(20240611)
    qs, ds, rejected = [], [], []
    while len(qs) < N_STATES:
        d = rng.uniform(S_MIN, S_MAX)
        try:
            q, _ = model.from_actuator(d, np.zeros(2))
        except SingularConfigurationError as exc:
            rejected.append((d, exc))
            assert len(rejected) < 2 * N_STATES, "too many rejected draws"
            continue
        assert np.all(np.isfinite(q))
        qs.append(q)
        ds.append(d)
    full = [(q, rng.uniform(-0.4, 0.4, 2), rng.uniform(-3e5, 3e5, 2)) for q in qs]
    return full, np.array(ds), rejected


def _oracle_states(k=12, seed=3):
    rng = np.random.default_rng(seed)
    for _ in range(k):
        yield (rng.uniform(Q_LO, Q_HI), rng.uniform(-1.0, 1.0, 2), rng.uniform(-2e5, 2e5, 2))


# ------------------------------------------------------------------ the oracle's sanity
def test_oracle_M_spd_and_skew_symmetry(o):
    assert (o.n, o.n_act) == (2, 2)
    for q, qd, _ in _oracle_states():
        M = o.M(q)
        assert np.allclose(M, M.T, rtol=0, atol=1e-12 * np.abs(M).max())
        assert np.linalg.eigvalsh(M).min() > 0, tag(q)
        C, Md = o.C(q, qd), o.Mdot(q, qd)
        scale = np.abs(Md).max() + np.abs(C).max() + 1.0
        S = Md - 2 * C
        assert np.abs(S + S.T).max() <= 1e-10 * scale, tag(q)
        assert rel(C @ qd, o.Cqdot(q, qd)) <= 1e-10, tag(q)
        h = 1e-6
        fd = (o.M(q + h * qd) - o.M(q - h * qd)) / (2 * h)
        assert rel(Md, fd) <= 1e-6, tag(q)


def test_oracle_power_balance_and_derivatives(o):
    h = 1e-6
    for q, qd, f in _oracle_states():
        J = o.J(q)
        E = np.eye(2)
        Jfd = np.column_stack([(o.d(q + h * e) - o.d(q - h * e)) / (2 * h) for e in E])
        assert np.allclose(J, Jfd, rtol=1e-7, atol=1e-9), tag(q)
        # Hessians of d and of the cylinder angles against differences of the AD jacobians
        for H, Jf in ((o.d_hessian(q), o.J), (o.cyl_angle_hessian(q), o.cyl_angle_J)):
            Hfd = np.stack([(Jf(q + h * e) - Jf(q - h * e)) / (2 * h) for e in E], axis=2)
            assert np.allclose(H, Hfd, rtol=1e-6, atol=1e-8), tag(q)
        th = o.cyl_angle(q)
        thfd = np.column_stack([(o.cyl_angle(q + h * e) - o.cyl_angle(q - h * e)) / (2 * h)
                                for e in E])
        assert np.allclose(o.cyl_angle_J(q), thfd, rtol=1e-7, atol=1e-9), tag(q)
        P = o.points(q)
        for k, (L, Ep) in enumerate((("C0", "boom.K1"), ("boom.A1", "arm.K2"))):
            r = P[Ep] - P[L]
            assert o.d(q)[k] == pytest.approx(np.linalg.norm(r), rel=1e-14)
            assert th[k] == pytest.approx(math.atan2(r[1], r[0]), abs=1e-14)
        qdd = o.qddot(q, qd, f)
        tau = o.M(q) @ qdd + o.Cqdot(q, qd) + o.G(q)
        assert rel(tau, J.T @ f) <= 1e-9, tag(q)
        dE = qd @ (o.M(q) @ qdd + 0.5 * o.Mdot(q, qd) @ qd + o.G(q))
        assert dE == pytest.approx(qd @ J.T @ f, rel=1e-9, abs=1e-6)
        dt = 1e-6
        Ep = o.energy(q + dt * qd + 0.5 * dt**2 * qdd, qd + dt * qdd)
        Em = o.energy(q - dt * qd + 0.5 * dt**2 * qdd, qd - dt * qdd)
        assert (Ep - Em) / (2 * dt) == pytest.approx(qd @ J.T @ f, rel=1e-5, abs=1e-2)


def test_oracle_by_hand_at_the_reference(o):
    """Potential energy, d and one mass-matrix entry written out with plain math."""
    t1, t2 = Q_REF
    a2 = t1 + t2
    g = 9.81

    def R(a, p):
        return np.array([math.cos(a) * p[0] - math.sin(a) * p[1],
                         math.sin(a) * p[0] + math.cos(a) * p[1]])

    B = R(t1, [5.0, 0.0])
    K1 = R(t1, [2.0 * math.cos(-12 * DEG), 2.0 * math.sin(-12 * DEG)])
    A1 = R(t1, [2.6, 0.45])
    T = B + R(a2, [2.8, 0.0])
    K2 = B + R(a2, [-0.5, 0.35])
    C0 = np.array([0.6, -0.8])
    u1 = (K1 - C0) / np.linalg.norm(K1 - C0)
    u2 = (K2 - A1) / np.linalg.norm(K2 - A1)
    z = {"boom": R(t1, [2.3, 0.0])[1], "arm": (B + R(a2, [1.2, 0.0]))[1],
         "bucket": (T + R(a2, [0.3, -0.2]))[1],
         "boom_barrel": (C0 + 0.5 * u1)[1], "boom_rod": (K1 - 0.45 * u1)[1],
         "arm_barrel": (A1 + 0.5 * u2)[1], "arm_rod": (K2 - 0.45 * u2)[1]}
    mass = {"boom": 1200, "arm": 600, "bucket": 800, "boom_barrel": 80, "boom_rod": 40,
            "arm_barrel": 70, "arm_rod": 35}
    V = g * sum(mass[k] * z[k] for k in mass)
    assert o.potential(Q_REF) == pytest.approx(V, rel=1e-12)
    assert o.d(Q_REF) == pytest.approx([np.linalg.norm(K1 - C0), np.linalg.norm(K2 - A1)],
                                       rel=1e-13)
    # d1 depends on theta1 only, d2 on theta2 only
    J = o.J(Q_REF)
    assert J[0, 1] == 0.0 and abs(J[1, 0]) < 1e-14
    # M22: arm + bucket about B, plus the arm cylinder (its angle and length move with
    # theta2 only relative to the boom; at theta1 rates zero, only theta2 contributes)
    h = 1e-6
    def cyl_ke(mb, rb, Ib, mr, rr, Ir):
        # kinetic energy of the arm cylinder for qdot = [0, 1], by differences in theta2
        def coms(t):
            q = np.array([t1, t])
            P = o.points(q)
            L, E = P["boom.A1"], P["arm.K2"]
            u = (E - L) / np.linalg.norm(E - L)
            return L + rb * u, E - rr * u, math.atan2(u[1], u[0])
        (bp, rp, ap), (bm, rm, am) = coms(t2 + h), coms(t2 - h)
        vb, vr, w = (bp - bm) / (2 * h), (rp - rm) / (2 * h), (ap - am) / (2 * h)
        return mb * vb @ vb + Ib * w**2 + mr * vr @ vr + Ir * w**2
    Tb = (150.0 + 800 * np.linalg.norm([2.8 + 0.3, -0.2]) ** 2)
    M22 = 500.0 + 600 * 1.2**2 + Tb + cyl_ke(70, 0.5, 7.0, 35, 0.45, 3.5)
    assert o.M(Q_REF)[1, 1] == pytest.approx(M22, rel=1e-8)


# -------------------------------------------------------------------- the model file
def test_file_numbers_read_by_redyn(model, o):
    mech = model.mechanism
    assert model.n == 2 and model.n_act == 2 and model.actuator_names == ACTS
    assert model.fully_actuated
    assert mech.gravity == o.g == 9.81
    for name in ACTS:
        a, spec = mech.actuators[name], CFG["actuators"][name]
        assert (a.s_min, a.stroke) == (spec["s_min"], spec["stroke"])
        for k in ("area_cap", "area_rod", "dead_volume_cap", "coulomb_friction"):
            assert getattr(a.hydraulics, k) == pytest.approx(si(spec[k]), rel=1e-12), (name, k)
    h = CFG["hydraulics"]
    assert mech.supply.supply_pressure == pytest.approx(si(h["supply_pressure"]), rel=1e-12)
    assert mech.supply.tank_pressure == pytest.approx(si(h["tank_pressure"]), rel=1e-12)
    assert np.allclose(mech.q_reference, Q_REF, rtol=1e-15)


# ------------------------------------------------------------------- against the oracle
def test_states_span_both_strokes(model, o, states, d_extremes):
    """The sample covers most of each stroke; every accepted q gives the drawn d back in
    the oracle, on the reference branch; every rejected draw is really out of reach (or
    at the fold of the arm's d2(theta2), where J is singular)."""
    full, ds, rejected = states
    for k in range(2):
        assert np.all(ds[:, k] >= S_MIN[k]) and np.all(ds[:, k] <= S_MAX[k])
        assert np.ptp(ds[:, k]) > 0.6 * (S_MAX[k] - S_MIN[k]), ACTS[k]
    J_ref = o.J(Q_REF)
    for (q, _, _), d in zip(full, ds):
        assert np.abs(o.d(q) - d).max() <= 1e-12, (tag(q), o.d(q) - d)
        Jq = o.J(q)
        # the reference branch: each length keeps the sign of its slope
        assert Jq[0, 0] * J_ref[0, 0] > 0 and Jq[1, 1] * J_ref[1, 1] > 0, tag(q)
    for d, exc in rejected:
        out = [not (lo - 1e-9 <= d[k] <= hi + 1e-9)
               for k, (lo, hi, _, _) in enumerate(d_extremes)]
        near_fold = [abs(d[k] - hi) < 1e-6 or abs(d[k] - lo) < 1e-6
                     for k, (lo, hi, _, _) in enumerate(d_extremes)]
        assert any(out) or any(near_fold), (
            f"d = {d} is reachable (intervals {[(lo, hi) for lo, hi, _, _ in d_extremes]}) "
            f"but from_actuator raised {exc!r}")


def test_points_match_oracle(model, o, states):
    for q, _, _ in states[0][:10]:
        pts, ref = model.points(q), o.points(q)
        for k, v in ref.items():
            assert np.abs(pts[k] - v).max() <= 1e-12, (k, tag(q), pts[k], v)


def test_kinematics_match_oracle(model, o, states):
    for q, _, _ in states[0]:
        d, J, H = model.kinematics(q)
        assert rel(d, o.d(q)) <= 1e-12, f"d {tag(q)}: {d} vs {o.d(q)}"
        assert rel(J, o.J(q)) <= 1e-9, f"J {tag(q)}: {J} vs {o.J(q)}"
        assert rel(H, o.d_hessian(q)) <= 1e-9, f"H {tag(q)}: {H} vs {o.d_hessian(q)}"


def test_joint_space_terms_match_oracle(model, o, states):
    for q, qd, _ in states[0]:
        M, Cqd, G = model.joint_space(q, qd)
        t = f"{tag(q)} qd = {qd}"
        assert rel(M, o.M(q)) <= 1e-9, f"M {t}: {M} vs {o.M(q)}"
        assert rel(Cqd, o.Cqdot(q, qd)) <= 1e-9, f"C qdot {t}: {Cqd} vs {o.Cqdot(q, qd)}"
        assert rel(G, o.G(q)) <= 1e-9, f"G {t}: {G} vs {o.G(q)}"


def test_forward_dynamics_matches_oracle(model, o, states):
    for q, qd, f in states[0]:
        qdd, ref = model.forward_dynamics(q, qd, f), o.qddot(q, qd, f)
        assert rel(qdd, ref) <= 1e-9, f"{tag(q)} qd = {qd} f = {f}: {qdd} vs {ref}"
        # and the equation of motion with redyn's own terms
        M, Cqd, G = model.joint_space(q, qd)
        _, J, _ = model.kinematics(q)
        assert rel(M @ qdd + Cqd + G, J.T @ f) <= 1e-10, tag(q)


# The link carrying each barrel pivot, and its absolute angle's slope in q (the oracle's
# conventions: boom angle theta1; the boom cylinder's barrel is on the frame).
BARREL_BASE = {"boom": (None, np.zeros(2)), "arm": ("boom", np.array([1.0, 0.0]))}


@pytest.mark.parametrize("k", [0, 1], ids=ACTS)
def test_closure_rows_match_oracle_AD(model, o, states, k):
    """closures[name].J, .H: the last row (the length d) and the one before (the cylinder
    angle: absolute for a barrel on the frame, relative to the carrying link for a barrel on
    a moving link) equal the AD jacobian and hessian of the oracle's d(q) and angle(q).
    For the moving base the module coordinates start with q itself: J = [I; .], H = 0."""
    s = model.symbolic
    name = ACTS[k]
    cl = s.closures[name]
    base, base_slope = BARREL_BASE[name]
    n_dep = 0 if base is None else model.n
    assert cl.J.shape == (n_dep + 2, model.n) and len(cl.H) == n_dep + 2, (name, cl.J.shape)
    f = ca.Function("cl", [s.q], [cl.J, *cl.H, cl.d, cl.theta])
    for q, _, _ in states[0]:
        Jc, *Hs, dc, thc = (np.array(x) for x in f(q))
        t = f"{name} {tag(q)}"
        if n_dep:
            assert np.array_equal(Jc[:n_dep], np.eye(n_dep)), f"J_k = [I; .] {t}: {Jc}"
            assert all(np.all(h == 0) for h in Hs[:n_dep]), f"H_k[:n] = 0 {t}"
        assert dc.item() == pytest.approx(o.d(q)[k], rel=1e-13), t
        assert rel(Jc[-1], o.J(q)[k]) <= 1e-8, f"J_d {t}: {Jc[-1]} vs {o.J(q)[k]}"
        assert rel(Hs[-1], o.d_hessian(q)[k]) <= 1e-8, f"H_d {t}: {Hs[-1]} vs {o.d_hessian(q)[k]}"
        th_ref = o.cyl_angle(q)[k]                       # absolute, CCW from +Y
        dth = (thc.item() - th_ref + math.pi) % (2 * math.pi) - math.pi
        assert abs(dth) <= 1e-12, f"theta {t}: {thc.item()} vs {th_ref}"
        Jth = o.cyl_angle_J(q)[k] - base_slope             # relative to the carrying link
        Hth = o.cyl_angle_hessian(q)[k]                   # base angle linear in q
        assert rel(Jc[-2], Jth) <= 1e-8, f"J_theta {t}: {Jc[-2]} vs {Jth}"
        assert rel(Hs[-2], Hth) <= 1e-8, f"H_theta {t}: {Hs[-2]} vs {Hth}"


# ------------------------------------------------------------------------ q <-> d maps
def test_round_trip_q_d_q(model):
    rng = np.random.default_rng(8)
    for _ in range(200):
        q = rng.uniform(Q_LO, Q_HI)
        qd = rng.uniform(-0.3, 0.3, 2)
        d, ddot = model.to_actuator(q, qd)
        _, J, _ = model.kinematics(q)
        assert np.allclose(ddot, J @ qd, rtol=0, atol=1e-15)
        q2, qd2 = model.from_actuator(d, ddot)
        assert np.abs(q2 - q).max() <= 1e-12, (tag(q), q2 - q)
        assert np.abs(qd2 - qd).max() <= 1e-12, (tag(q), qd2 - qd)


def test_round_trip_d_q_d(model, states):
    rng = np.random.default_rng(9)
    for d in states[1]:
        ddot = rng.uniform(-0.1, 0.1, 2)
        q, qd = model.from_actuator(d, ddot)
        d2, ddot2 = model.to_actuator(q, qd)
        assert np.abs(d2 - d).max() <= 1e-12, (d, d2 - d)
        assert np.abs(ddot2 - ddot).max() <= 1e-12, (d, ddot2 - ddot)


def test_actuator_space_matches_oracle(model, o, states):
    """D_d, G_d = J^-T M J^-1, J^-T G of the oracle, and D_d dd + C_d ddot + G_d = f with
    the oracle's accelerations."""
    for q, qd, f in states[0]:
        d, ddot = model.to_actuator(q, qd)
        D_d, Cd, G_d = model.actuator_space(d, ddot)
        Da, Ga = oracle.actuator_space(o, q)
        assert rel(D_d, Da) <= 1e-9, f"D_d {tag(q)}: {D_d} vs {Da}"
        assert rel(G_d, Ga) <= 1e-9, f"G_d {tag(q)}: {G_d} vs {Ga}"
        qdd = o.qddot(q, qd, f)
        dd = o.J(q) @ qdd + np.einsum("i,kij,j->k", qd, o.d_hessian(q), qd)
        assert rel(D_d @ dd + Cd + G_d, f) <= 1e-8, tag(q)


# ------------------------------------------------------------------ energy conservation
def test_energy_conserved_in_free_motion(model, o):
    """f = 0, gravity only, 3 s: the oracle's T + V stays constant along redyn's motion."""
    rng = np.random.default_rng(1)
    q0 = rng.uniform(Q_LO, Q_HI)
    qd0 = rng.uniform(-0.3, 0.3, 2)
    f0 = np.zeros(2)

    def rhs(t, x):
        return np.concatenate([x[2:], model.forward_dynamics(x[:2], x[2:], f0)])

    assert np.linalg.norm(rhs(0, np.concatenate([q0, qd0]))[2:]) > 0.1
    sol = solve_ivp(rhs, (0.0, 3.0), np.concatenate([q0, qd0]), method="DOP853",
                    rtol=1e-12, atol=1e-12)
    assert sol.success, sol.message
    E = np.array([o.energy(x[:2], x[2:]) for x in sol.y.T])
    T = np.array([o.kinetic(x[:2], x[2:]) for x in sol.y.T])
    scale = max(abs(E[0]), T.max())
    drift = np.abs(E - E[0]).max() / scale
    assert T.max() > 1e3, "it really moved"
    assert drift <= 1e-8, f"relative energy drift {drift:.3g} (q0 = {np.degrees(q0)} deg)"


# --------------------------------------------------------------------- the experiment
@pytest.fixture(scope="module")
def experiment(model, shared_cache):
    return redyn.simulate(model)


def test_experiment_stays_inside_strokes(model, o, experiment):
    r = experiment
    assert r.status == "ok", r.message
    assert r.actuators == tuple(ACTS)
    assert r.t[-1] == 12.0 and len(r.t) == 1201     # default output_period 0.01 s
    p_s, p_t = si(CFG["hydraulics"]["supply_pressure"]), si(CFG["hydraulics"]["tank_pressure"])
    for k, a in enumerate(ACTS):
        assert S_MIN[k] < r.d[:, k].min() and r.d[:, k].max() < S_MAX[k], (
            a, r.d[:, k].min(), r.d[:, k].max())
        assert np.all(r.end_stop[:, k] == 0), a
        assert np.ptp(r.d[:, k]) > 0.01, f"{a} really moves"
        for series in (r.p_cap[:, k], r.p_rod[:, k]):
            assert p_t < series.min() and series.max() < p_s, a
    for key in ("d", "ddot", "p_cap", "p_rod", "q", "z"):
        assert np.isfinite(getattr(r, key)).all(), key
    # starts at rest at the file's initial q, statically balanced (oracle: J^-T G)
    q0 = np.array([CFG["experiment"]["initial"][c] for c in CFG["coordinates"]]) * DEG
    assert np.abs(r.q[0] - q0).max() <= 1e-12
    np.testing.assert_allclose(r.pressure_force[0], oracle.actuator_space(o, q0)[1],
                               rtol=1e-8)
    # the trajectory is the mechanism's: q and d consistent with the oracle
    for i in range(0, len(r.t), 50):
        assert np.abs(o.d(r.q[i]) - r.d[i]).max() <= 1e-9, r.t[i]


def test_joint_and_actuator_coordinates_agree(model, experiment):
    joint = redyn.simulate(model, coordinates="joint")
    assert joint.status == "ok", joint.message
    assert joint.state_names[:4] == ("theta1", "theta2", "theta1_dot", "theta2_dot")
    assert np.array_equal(joint.t, experiment.t)
    dev = np.abs(joint.d - experiment.d).max()
    assert dev < 1e-6, f"d(t) differs by {dev:.3g} m"
    assert np.abs(joint.q - experiment.q).max() < 1e-6
