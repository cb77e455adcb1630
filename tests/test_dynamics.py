"""The reduced dynamic model of both built-in machines against the independent oracle
(tests/oracle.py: whole-system Lagrangian by AD), its structural identities, energy
conservation, the canonical [check] values, the canonical parameters, the q <-> d maps and
the module pieces.
"""

from __future__ import annotations

import math
import re
import sys
import tomllib
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from redyn import RedynError, SingularConfigurationError

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import oracle  # noqa: E402

REFERENCE = oracle.FORGING_TOML
REF = tomllib.loads(REFERENCE.read_text())
DEG = math.pi / 180
N_STATES = 50


def rel(a, b):
    """Norm-wise relative difference ||a - b|| / ||b||."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    nb = np.linalg.norm(b)
    return np.linalg.norm(a - b) / (nb if nb > 0 else 1.0)


# ------------------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def forging_oracle():
    return oracle.build_forging(REFERENCE)


@pytest.fixture(scope="module")
def boom_oracle():
    return oracle.luffing_boom()


@pytest.fixture(scope="module")
def machines(forging, boom, forging_oracle, boom_oracle):
    return {"forging_manipulator": (forging, forging_oracle), "luffing_boom": (boom, boom_oracle)}


def sample_forging(model, rng, count):
    """Configurations from cylinder lengths uniform in each stroke, mapped by from_actuator.

    Part of the stroke box is outside the mechanism's reach (d1 < |GQ| - l6 = 1.127 m, or a
    long lift with a short horizontal cylinder): those draws must raise a clear error and
    are redrawn. Returns (q list, d list, rejected d list).
    """
    acts = list(model.mechanism.actuators.values())
    qs, ds, rejected = [], [], []
    while len(qs) < count:
        d = np.array([rng.uniform(a.s_min, a.s_min + a.stroke) for a in acts])
        try:
            q, _ = model.from_actuator(d, np.zeros(model.n_act))
        except SingularConfigurationError:
            rejected.append(d)
            assert len(rejected) < 10 * count
            continue
        assert np.all(np.isfinite(q))
        qs.append(q)
        ds.append(d)
    return qs, ds, rejected


def boom_theta1_interval(model, o):
    """The interval of theta1 (inside its range) where the cylinder stays inside its stroke."""
    act = model.mechanism.actuators["lift"]
    c = model.mechanism.coordinates[0]
    grid = np.linspace(c.lower, c.upper, 2001)
    ok = [g for g in grid if act.s_min <= o.d([g, 0.0])[0] <= act.s_min + act.stroke]
    assert ok and np.all(np.diff(ok) < 2 * (grid[1] - grid[0]))   # one interval
    return ok[0], ok[-1]


def sample_boom(model, o, rng, count):
    lo, hi = boom_theta1_interval(model, o)
    c2 = model.mechanism.coordinates[1]
    return [np.array([rng.uniform(lo, hi), rng.uniform(c2.lower, c2.upper)])
            for _ in range(count)]


@pytest.fixture(scope="module")
def states(machines):
    """N_STATES random states (q, qdot, f) per machine, fixed seed."""
    rng = np.random.default_rng(20200529)
    out = {}
    fm, fo = machines["forging_manipulator"]
    qs, ds, rejected = sample_forging(fm, rng, N_STATES)
    out["forging_manipulator"] = qs
    bm, bo = machines["luffing_boom"]
    out["luffing_boom"] = sample_boom(bm, bo, rng, N_STATES)
    full = {}
    for name, qs in out.items():
        m = machines[name][0]
        full[name] = [(q, rng.uniform(-0.3, 0.3, m.n), rng.uniform(-2e5, 2e5, m.n_act))
                      for q in qs]
    full["_forging_d"] = (ds, rejected)
    return full


MACHINES = ["forging_manipulator", "luffing_boom"]


# ------------------------------------------------------------------- against the oracle
def test_forging_states_span_both_strokes(forging, forging_oracle, states):
    """The forging sample covers most of each stroke (and never lands outside it); the
    draws from_actuator rejected are really out of reach (no q on the reference branch of
    the lift dyad, any theta2, gives them: least squares on the oracle's d(q))."""
    from scipy.optimize import least_squares

    ds, rejected = states["_forging_d"]
    ds = np.array(ds)
    for k, a in enumerate(forging.mechanism.actuators.values()):
        assert np.all(ds[:, k] >= a.s_min) and np.all(ds[:, k] <= a.s_min + a.stroke)
        assert np.ptp(ds[:, k]) > 0.5 * a.stroke
    t1s = _singular_q(forging)[0]          # the lift's branch: theta1 in (t1s, t1s + pi)
    rng = np.random.default_rng(12)
    for d in rejected:
        best = min(np.linalg.norm(least_squares(
            lambda q: forging_oracle.d(q) - d,
            [rng.uniform(t1s, t1s + math.pi), rng.uniform(-math.pi, math.pi)],
            bounds=([t1s, -2 * math.pi], [t1s + math.pi, 2 * math.pi])).fun) for _ in range(4))
        assert best > 1e-6, f"d = {d} is reachable (residual {best:.2g}) but was rejected"


@pytest.mark.parametrize("name", MACHINES)
def test_forward_dynamics_matches_oracle(name, machines, states):
    model, o = machines[name]
    for q, qd, f in states[name]:
        qdd = model.forward_dynamics(q, qd, f)
        ref = o.qddot(q, qd, f)
        assert rel(qdd, ref) <= 1e-9, f"{name} q={np.degrees(q)} qd={qd} f={f}: {qdd} vs {ref}"


@pytest.mark.parametrize("name", MACHINES)
def test_joint_space_terms_match_oracle(name, machines, states):
    model, o = machines[name]
    for q, qd, _ in states[name]:
        M, Cqd, G = model.joint_space(q, qd)
        assert M.shape == (model.n, model.n) and Cqd.shape == (model.n,) and G.shape == (model.n,)
        tag = f"{name} q={np.degrees(q)} deg qd={qd}"
        assert rel(M, o.M(q)) <= 1e-9, f"M {tag}"
        assert rel(Cqd, o.Cqdot(q, qd)) <= 1e-9, f"Cqdot {tag}"
        assert rel(G, o.G(q)) <= 1e-9, f"G {tag}"
        d, J, _ = model.kinematics(q)
        assert rel(d, o.d(q)) <= 1e-12 and rel(J, o.J(q)) <= 1e-10, f"d, J {tag}"


@pytest.mark.parametrize("name", MACHINES)
def test_equation_of_motion_residual(name, machines, states):
    """M qddot + C qdot + G = J^T f holds for redyn's own terms (internal consistency)."""
    model, _ = machines[name]
    for q, qd, f in states[name][:10]:
        M, Cqd, G = model.joint_space(q, qd)
        _, J, _ = model.kinematics(q)
        qdd = model.forward_dynamics(q, qd, f)
        assert rel(M @ qdd + Cqd + G, J.T @ f) <= 1e-10


# --------------------------------------------------------------- structural identities
def _christoffel(model):
    """C (Christoffel, from redyn's own symbolic M) and Mdot as functions of (q, qdot)."""
    s = model.symbolic
    q, qd, M, n = s.q, s.qdot, s.M, model.n
    dM = [ca.jacobian(M[:, j], q) for j in range(n)]   # dM[j][i, k] = dM_ij / dq_k
    C, Mdot = ca.SX.zeros(n, n), ca.SX.zeros(n, n)
    for i in range(n):
        for j in range(n):
            for k in range(n):
                C[i, j] += 0.5 * (dM[j][i, k] + dM[k][i, j] - dM[j][k, i]) * qd[k]
                Mdot[i, j] += dM[j][i, k] * qd[k]
    return ca.Function("C", [q, qd], [C, Mdot])


@pytest.mark.parametrize("name", MACHINES)
def test_mass_matrix_spd_and_skew_symmetry(name, machines, states):
    model, o = machines[name]
    fC = _christoffel(model)
    h = 1e-6
    for q, qd, _ in states[name]:
        M, Cqd, _ = model.joint_space(q, qd)
        C, Mdot = (np.array(x) for x in fC(q, qd))
        tag = f"{name} q={np.degrees(q)}"
        assert np.abs(M - M.T).max() <= 1e-12 * np.abs(M).max(), f"M symmetric {tag}"
        assert np.linalg.eigvalsh(M).min() > 0, f"M positive definite {tag}"
        N = Mdot - 2 * C
        scale = np.abs(Mdot).max() + np.abs(C).max()
        assert np.abs(N + N.T).max() <= 1e-10 * scale, f"Mdot - 2C skew {tag}"
        assert rel(C @ qd, Cqd) <= 1e-9, f"C qdot (Christoffel) == Cqdot {tag}"
        # Mdot by central differences of joint_space along qdot (second path).
        Mp, _, _ = model.joint_space(q + h * qd, qd)
        Mm, _, _ = model.joint_space(q - h * qd, qd)
        assert rel((Mp - Mm) / (2 * h), Mdot) <= 1e-6, f"Mdot FD {tag}"
        assert rel(C, o.C(q, qd)) <= 1e-9, f"C vs oracle {tag}"


# ------------------------------------------------------------------ energy conservation
@pytest.mark.parametrize("name", MACHINES)
def test_energy_conserved_in_free_motion(name, machines):
    """f = 0, no friction, gravity only: T + V (oracle's) stays constant over 5 s."""
    model, o = machines[name]
    rng = np.random.default_rng(1)
    q0 = np.array([rng.uniform(c.lower, c.upper) for c in model.mechanism.coordinates])
    qd0 = rng.uniform(-0.3, 0.3, model.n)
    f0 = np.zeros(model.n_act)
    n = model.n

    def rhs(t, x):
        return np.concatenate([x[n:], model.forward_dynamics(x[:n], x[n:], f0)])

    # Not an equilibrium: it accelerates.
    assert np.linalg.norm(rhs(0, np.concatenate([q0, qd0]))[n:]) > 0.1
    sol = solve_ivp(rhs, (0.0, 5.0), np.concatenate([q0, qd0]), method="DOP853",
                    rtol=1e-12, atol=1e-12)
    assert sol.success, sol.message
    E = np.array([o.energy(x[:n], x[n:]) for x in sol.y.T])
    T = np.array([o.kinetic(x[:n], x[n:]) for x in sol.y.T])
    scale = max(abs(E[0]), T.max())
    drift = np.abs(E - E[0]).max() / scale
    assert T.max() > 100 * T[0] or T.max() > 1e3   # it really moved (energy was exchanged)
    assert drift <= 1e-8, f"{name}: relative energy drift {drift:.3g}"


# ------------------------------------------------------------------------- [check] table
_NUM = re.compile(r"[-+]?\d+\.\d*(?:[eE][-+]?\d+)?|[-+]?\d+(?:[eE][-+]?\d+)?")


def check_table(path=REFERENCE):
    """{key: [(value, half a unit in the last printed digit), ...]} from the raw text."""
    sect = Path(path).read_text().split("[check]", 1)[1]
    out = {}
    for line in sect.splitlines():
        line = line.split("#", 1)[0].strip()
        if line.startswith("["):
            break
        if not line:
            continue
        key, val = (s.strip() for s in line.split("=", 1))
        items = []
        for tok in _NUM.findall(val):
            mant, _, e = tok.lower().partition("e")
            dec = len(mant.split(".")[1]) if "." in mant else 0
            items.append((float(tok), 0.5 * 10.0 ** ((int(e) if e else 0) - dec)))
        out[key] = items
    return out


def test_check_table_parser_self_check():
    chk = check_table()
    assert chk["d"][0] == (1.3021312615, pytest.approx(0.5e-10))
    assert chk["initial_cap_pressure"][0] == (4525993.56, pytest.approx(0.005))
    assert len(chk["M"]) == 4 and len(chk["qddot"]) == 2


def test_check_table_reproduced(forging):
    chk = check_table()
    mech = forging.mechanism
    q0 = mech.experiment.initial_q
    assert np.allclose(q0, np.radians([REF["experiment"]["initial_theta1"],
                                       REF["experiment"]["initial_theta2"]]), rtol=1e-15)
    d, J, _ = forging.kinematics(q0)
    M, Cqd, G = forging.joint_space(q0, np.zeros(2))
    D_d, Cd, G_d = forging.actuator_space(d, np.zeros(2))
    P2 = mech.experiment.initial_rod_pressure
    hyd = [a.hydraulics for a in mech.actuators.values()]
    cap = [(G_d[i] + h.area_rod * P2) / h.area_cap for i, h in enumerate(hyd)]
    # The second state is given in the comment of the [check] table.
    q1 = np.radians([-20.0, -70.0])
    qdd = forging.forward_dynamics(q1, [0.1, -0.2], [1.0e5, -2.0e4])
    values = {"d": d, "J": J, "M": M, "G": G, "D_actuator": D_d, "G_actuator": G_d,
              "initial_cap_pressure": cap, "qddot": qdd}
    assert set(values) == set(chk), "every [check] entry is covered"
    for key, items in chk.items():
        got = np.ravel(values[key])
        assert got.size == len(items), key
        for g, (want, half) in zip(got, items):
            assert abs(g - want) <= half, f"[check] {key}: {g!r} vs {want} (+-{half})"
    assert np.all(Cqd == 0) and np.all(Cd == 0)


# ----------------------------------------------------- built-in model == reference file
def _link_com(mech, name, q):
    """Base-frame com of a link from the mechanism data (origin chain, linear angles)."""
    def frame(ln):
        link = mech.links[ln]
        a, b = link.angle
        ang = float(a @ q + b)
        if link.parent is None:
            return np.asarray(link.origin, float), ang
        po, pa = frame(link.parent)
        return po + _rot(pa) @ link.origin, ang

    o, ang = frame(name)
    return o + _rot(ang) @ mech.links[name].body.com


def _rot(a):
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def test_builtin_geometry_is_reference(forging):
    mech, geo = forging.mechanism, REF["geometry"]
    for k in ("l1", "l2", "l3", "l4", "l5", "l6", "phi4", "phi5", "DT"):
        assert k in mech.parameters, k
        assert mech.parameters[k] == geo[k], k
    for k in ("G", "A", "Q", "L"):
        assert np.array_equal(mech.points[k], geo[k]), k
    assert mech.gravity == REF["hydraulics"]["gravity"]
    # The parameters really shape the mechanism: distances and angles at random q.
    rng = np.random.default_rng(2)
    po = oracle.build_forging(REFERENCE)
    names = {"rocker_GF.F": "F", "rocker_GF.H": "H", "rocker_GF.K": "K", "rocker_AB.B": "B",
             "rocker_AB.I": "I", "link_HI.I": "I", "suspension_FD.D": "D",
             "suspension_FD.E": "E", "gripper.C": "C", "link_BF.B": "B",
             "pitch_cylinder_BC.C": "C", "G": "G", "A": "A", "Q": "Q", "L": "L",
             # the joints of the links (the joint graph names each pin's point)
             "rocker_GF.G": "G", "rocker_AB.A": "A", "link_HI.H": "H", "suspension_FD.F": "F",
             "gripper.D": "D", "link_BF.F": "F", "pitch_cylinder_BC.B": "B"}
    qs = ca.SX.sym("q", 2)
    fp = ca.Function("P", [qs], list(oracle._forging_points(qs, geo).values()))
    keys = list(oracle._forging_points(qs, geo))
    for _ in range(10):
        q = np.array([rng.uniform(c.lower, c.upper) for c in mech.coordinates])
        pts = forging.points(q)
        ref = dict(zip(keys, (np.array(v).ravel() for v in fp(q))))
        assert set(pts) == set(names) | {"gripper.T"}
        for mk, rk in names.items():
            assert np.abs(pts[mk] - ref[rk]).max() <= 1e-12, (mk, q)
        assert np.abs(pts["gripper.T"] - (ref["D"] + [geo["DT"], 0.0])).max() <= 1e-12
        assert po.d(q) == pytest.approx(forging.kinematics(q)[0], abs=1e-12)


def test_builtin_bodies_are_reference(forging, forging_oracle):
    mech = forging.mechanism
    cyl = {"lift_barrel": ("lift", "barrel"), "lift_rod": ("lift", "rod"),
           "horiz_barrel": ("horizontal", "barrel"), "horiz_rod": ("horizontal", "rod")}
    assert set(REF["bodies"]) == set(mech.links) | set(cyl)
    rotates = {"rocker_GF": [1, 0], "rocker_AB": [1, 0], "suspension_FD": [1, 1],
               "pitch_cylinder_BC": [1, 1], "link_HI": [0, 0], "gripper": [0, 0],
               "link_BF": [0, 0]}
    rng = np.random.default_rng(4)
    qs = [np.array([rng.uniform(c.lower, c.upper) for c in mech.coordinates]) for _ in range(5)]
    for name, spec in REF["bodies"].items():
        if name in cyl:
            act = mech.actuators[cyl[name][0]]
            body = getattr(act, cyl[name][1])
        else:
            body = mech.links[name].body
            a, b = mech.links[name].angle
            assert np.array_equal(a, rotates[name]) and b == 0.0, name
        assert body.mass == spec["mass"], name
        assert body.inertia == spec["inertia"], name
        for q in qs:
            if name in cyl:
                act = mech.actuators[cyl[name][0]]
                L = act.barrel_pivot
                E = forging.points(q)[".".join(act.rod_eye)]
                u = (E - L) / np.linalg.norm(E - L)
                com = L + act.barrel.com * u if cyl[name][1] == "barrel" else E - act.rod.com * u
            else:
                com = _link_com(mech, name, q)
            assert np.abs(com - forging_oracle.com(name, q)).max() <= 1e-12, (name, q)


def test_builtin_actuators_and_hydraulics_are_reference(forging):
    mech = forging.mechanism
    assert list(mech.actuators) == list(REF["actuators"])
    pivots = {"lift": ("Q", ("rocker_GF", "K")), "horizontal": ("L", ("suspension_FD", "E"))}
    for name, spec in REF["actuators"].items():
        act = mech.actuators[name]
        assert np.array_equal(act.barrel_pivot, REF["geometry"][pivots[name][0]])
        assert act.rod_eye == pivots[name][1]
        for k, v in spec.items():
            got = getattr(act, k) if k in ("stroke", "s_min") else getattr(act.hydraulics, k)
            assert got == v, f"actuators.{name}.{k}: {got} vs {v}"
    sup, h = mech.supply, REF["hydraulics"]
    for k in ("supply_pressure", "tank_pressure", "compensator_dp", "density", "bulk_modulus"):
        assert getattr(sup, k) == h[k], k
    # p(sigma) = 0.3 sigma + 0.5 sigma^2 + 0.2 sigma^3, stated in a comment of the reference.
    text = REFERENCE.read_text()
    m = re.search(r"p\(sigma\) = ([\d.]+) sigma \+ ([\d.]+) sigma\^2 \+ ([\d.]+) sigma\^3", text)
    assert tuple(sup.flow_gain_polynomial) == tuple(float(x) for x in m.groups())


def test_builtin_experiment_is_reference(forging):
    exp, ref = forging.mechanism.experiment, REF["experiment"]
    assert exp.inputs == {"lift": ref["u_lift"], "horizontal": ref["u_horizontal"]}
    assert exp.duration == ref["duration"]
    assert exp.sample_period == ref["sample_period"]
    assert exp.initial_q == pytest.approx(
        [ref["initial_theta1"] * DEG, ref["initial_theta2"] * DEG], rel=1e-15)
    assert exp.initial_rod_pressure == ref["initial_rod_pressure"]


# ------------------------------------------------------------------------ q <-> d maps
def test_round_trip_q_d_q(forging):
    rng = np.random.default_rng(8)
    for _ in range(200):
        q = np.array([rng.uniform(c.lower, c.upper) for c in forging.mechanism.coordinates])
        qd = rng.uniform(-0.3, 0.3, 2)
        d, ddot = forging.to_actuator(q, qd)
        _, J, _ = forging.kinematics(q)
        assert np.allclose(ddot, J @ qd, rtol=0, atol=1e-15)
        q2, qd2 = forging.from_actuator(d, ddot)
        assert np.abs(q2 - q).max() <= 1e-12, (np.degrees(q), q2 - q)
        assert np.abs(qd2 - qd).max() <= 1e-12, (np.degrees(q), qd2 - qd)


def test_round_trip_d_q_d(forging, states):
    ds, _ = states["_forging_d"]
    rng = np.random.default_rng(9)
    for d in ds:
        ddot = rng.uniform(-0.1, 0.1, 2)
        q, qd = forging.from_actuator(d, ddot)
        d2, ddot2 = forging.to_actuator(q, qd)
        assert np.abs(d2 - d).max() <= 1e-12
        assert np.abs(ddot2 - ddot).max() <= 1e-12


def test_actuator_space_matches_joint_space(forging, forging_oracle, states):
    """D_d dd + C_d ddot + G_d = f reproduces the joint-space forward dynamics."""
    for q, qd, f in states["forging_manipulator"][:20]:
        d, ddot = forging.to_actuator(q, qd)
        D_d, Cd, G_d = forging.actuator_space(d, ddot)
        _, J, H = forging.kinematics(q)
        qdd = forging_oracle.qddot(q, qd, f)
        dd = J @ qdd + np.einsum("i,kij,j->k", qd, H, qd)
        assert rel(D_d @ dd + Cd + G_d, f) <= 1e-8, np.degrees(q)
        Da, Ga = oracle.actuator_space(forging_oracle, q)
        assert rel(D_d, Da) <= 1e-9 and rel(G_d, Ga) <= 1e-9


def _singular_q(model):
    """theta1 where K lies on the line GQ (lift cylinder aligned with GK), found numerically."""
    def j11(t1):
        return model.kinematics([t1, -60 * DEG])[1][0, 0]
    from scipy.optimize import brentq
    t1 = brentq(j11, -70 * DEG, -30 * DEG, xtol=1e-15)
    return np.array([t1, -60 * DEG])


def test_singular_configuration_raises(forging):
    q = _singular_q(forging)
    d, J, _ = forging.kinematics(q)
    assert np.linalg.svd(J, compute_uv=False).min() < 1e-10
    mech = forging.mechanism
    G, K, Q = (forging.points(q)[k] for k in ("G", "rocker_GF.K", "Q"))
    cross = (K - G)[0] * (Q - G)[1] - (K - G)[1] * (Q - G)[0]
    assert abs(cross) < 1e-10       # G, K, Q aligned: the geometric meaning of the singularity
    assert mech.actuators["lift"].s_min <= d[0] <= mech.actuators["lift"].s_min + 0.6
    with pytest.raises(SingularConfigurationError):
        forging.from_actuator(d, [0.0, 0.0])
    with pytest.raises(SingularConfigurationError):
        forging.actuator_space(d, [0.0, 0.0])


@pytest.mark.parametrize("d", [[1.0, 1.4], [0.95, 1.2], [1.3, 0.05], [5.0, 5.0], [1.3, 4.0]])
def test_unreachable_lengths_raise_clear_error(forging, d):
    with pytest.raises((RedynError, ValueError)) as exc:
        q, qd = forging.from_actuator(d, [0.0, 0.0])
        assert np.all(np.isfinite(q)), "never NaN"
    assert "d =" in str(exc.value) or "reach" in str(exc.value)
    with pytest.raises((RedynError, ValueError)):
        forging.actuator_space(d, [0.0, 0.0])


def test_underactuated_machine_has_no_actuator_space(boom):
    assert not boom.fully_actuated
    with pytest.raises(ValueError, match="not fully actuated"):
        boom.from_actuator([1.2], [0.0])
    with pytest.raises(ValueError):
        boom.actuator_space([1.2], [0.0])
    d, ddot = boom.to_actuator([0.3, -1.0], [0.1, 0.2])
    assert d.shape == (1,) and ddot.shape == (1,)


# ------------------------------------------------------------------------ module pieces
def _rp_cylinder(act, theta, d, g):
    """D, g, bias(qdot_i) of an R-P cylinder module written by hand (Lagrange in [theta, d])."""
    mb, rb, Ib = act.barrel.mass, act.barrel.com, act.barrel.inertia
    mr, rr, Ir = act.rod.mass, act.rod.com, act.rod.inertia
    D = np.diag([mb * rb**2 + Ib + mr * (d - rr) ** 2 + Ir, mr])
    gv = np.array([g * (mb * rb + mr * (d - rr)) * math.cos(theta), mr * g * math.sin(theta)])

    def bias(w):
        return np.array([2 * mr * (d - rr) * w[0] * w[1], -mr * (d - rr) * w[0] ** 2])

    return D, gv, bias


@pytest.mark.parametrize("name", MACHINES)
def test_module_pieces(name, machines, states):
    model, _ = machines[name]
    mech = model.mechanism
    n = model.n
    for q, qd, _ in states[name][:10]:
        mods = model.modules(q)
        assert [p.name for p in mods] == [m.name for m in mech.modules]
        M, Cqd, G = model.joint_space(q, qd)
        d, J, H = model.kinematics(q)
        Ms, Cs, Gs = np.zeros((n, n)), np.zeros(n), np.zeros(n)
        for p in mods:
            ni = p.D.shape[0]
            assert p.D.shape == (ni, ni) and p.H_C.shape == (ni, ni, ni) and p.g.shape == (ni,)
            assert p.J.shape == (ni, n) and p.H.shape == (ni, n, n)
            assert np.abs(p.D - p.D.T).max() <= 1e-12 * np.abs(p.D).max()
            for k in range(ni):
                assert np.allclose(p.H_C[k], p.H_C[k].T, atol=1e-12 * max(1, np.abs(p.H_C).max()))
                assert np.allclose(p.H[k], p.H[k].T, atol=1e-14)
            if p.kind == "links":
                assert ni == n
                assert np.array_equal(p.J, np.eye(n))
                assert np.all(p.H == 0)
            else:
                assert p.kind == "cylinder" and ni == 2
                act_name = next(m.actuator for m in mech.modules if m.name == p.name)
                k = list(mech.actuators).index(act_name)
                assert np.allclose(p.J[1], J[k], rtol=0, atol=1e-14)
                assert np.allclose(p.H[1], H[k], rtol=0, atol=1e-14)
                cl = model.symbolic.closures[act_name]
                th = float(ca.Function("t", [model.symbolic.q], [cl.theta])(q))
                D_rp, g_rp, bias_rp = _rp_cylinder(mech.actuators[act_name], th, d[k],
                                                   mech.gravity)
                w = p.J @ qd
                assert rel(p.D, D_rp) <= 1e-12, p.name
                assert rel(p.g, g_rp) <= 1e-12, p.name
                assert rel(np.einsum("i,kij,j->k", w, p.H_C, w), bias_rp(w)) <= 1e-12, p.name
            w = p.J @ qd
            Ms += p.J.T @ p.D @ p.J
            Gs += p.J.T @ p.g
            Cs += p.J.T @ (p.D @ np.einsum("i,kij,j->k", qd, p.H, qd)
                           + np.einsum("i,kij,j->k", w, p.H_C, w))
        assert rel(Ms, M) <= 1e-12, "sum J_i^T D_i J_i = M"
        assert rel(Gs, G) <= 1e-12, "sum J_i^T g_i = G"
        assert rel(Cs, Cqd) <= 1e-12, "sum J_i^T [D_i qd H_i qd + w H_Ci w] = C qdot"


@pytest.mark.parametrize("seed", [0, 3, 5, 8])
def test_module_dynamics_of_a_spatial_chain(seed):
    """modules.module_dynamics on a random SPATIAL chain (where the gyroscopic term
    omega x I omega and the rotational second order do not vanish) against the AD
    Lagrangian T = sum 1/2 m |v|^2 + 1/2 w^T I w, V = -sum m g.p of the same bodies."""
    from test_screw import RandomChain

    from redyn.mechanics.modules import BodyMotion, module_dynamics
    from redyn.mechanics.screw import influence

    ch = RandomChain(seed)
    phi, phid = ch.phi, ch.phidot
    joints = ch.joints()
    rng = np.random.default_rng(100 + seed)
    grav = ca.DM([0.3, -0.2, -9.81])
    bodies, T, V = [], 0, 0
    for link in range(1, ch.j + 1):
        R = ch.rotation(link)
        A = rng.normal(size=(3, 3))
        Ib = A @ A.T + 0.5 * np.eye(3)                   # random SPD body-frame inertia
        I = ca.mtimes([R, ca.DM(Ib), R.T])               # about the com, base frame
        p = ch.point(link)
        m = float(rng.uniform(1, 10))
        bodies.append(BodyMotion(f"b{link}", m, I, influence(joints, p, link=link)))
        v = ca.jtimes(p, phi, phid)
        Rd = ca.reshape(ca.jtimes(ca.vec(R), phi, phid), 3, 3)
        W = ca.mtimes(Rd, R.T)
        w = ca.vertcat(W[2, 1], W[0, 2], W[1, 0])
        T += 0.5 * m * ca.dot(v, v) + 0.5 * ca.mtimes([w.T, I, w])
        V -= m * ca.dot(grav, p)
    dyn = module_dynamics(bodies, grav)
    M_ad, dTdqd = ca.hessian(T, phid)
    bias_ad = ca.mtimes(ca.jacobian(dTdqd, phi), phid) - ca.gradient(T, phi)
    f = ca.Function("f", [phi, phid], [dyn.D, M_ad, dyn.bias(phid), bias_ad, dyn.g,
                                       ca.gradient(V, phi)])
    for _ in range(3):
        x, xd = ch.random_state()
        D, Mad, b, bad, g, gad = (np.array(y) for y in f(x, xd))
        assert rel(D, Mad) <= 1e-10, f"D seed {seed}"
        assert rel(b, bad) <= 1e-10, f"q^T H_C q seed {seed}"
        assert rel(g, gad) <= 1e-10, f"g seed {seed}"
