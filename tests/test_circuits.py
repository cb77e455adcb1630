"""A hydraulic circuit written entirely in a model file, against an independent model.

tests/data/crane_circuit.toml: a two-DOF crane (boom, jib) with double-rod symmetric
cylinders without dead volume and without mass, 4/3 valves with per-edge areas (linear,
polynomial, tabulated, an underlapped edge), a first-order spool, a pressure-dependent
bulk modulus given as a formula, Stribeck and viscous friction, both chamber pressures
given at the start. ``hand_rhs`` below writes the same machine and circuit in plain NumPy
from the textbook equations (a 2R arm's Lagrangian, the orifice equation per edge,
continuity per chamber), sharing nothing with redyn but the documented regularizations
(the laminar core of the orifice root, the tanh of the Coulomb force).
"""

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import redyn
from redyn.plant.system import HydraulicSystem

FILE = Path(__file__).parent / "data" / "crane_circuit.toml"

# --- the crane, by hand -------------------------------------------------------------------
G = 9.81
L1, M1, LC1, I1 = 2.5, 150.0, 1.2, 80.0           # boom: length O-T, mass, com, inertia
M2, LC2, I2 = 120.0, 1.0, 30.0                   # jib
B0, K, C, E = (np.array(v) for v in ([0.4, -0.6], [1.0, -0.15], [0.9, 0.25], [0.35, 0.25]))
T = np.array([L1, 0.0])
S = np.array([[0.0, -1.0], [1.0, 0.0]])           # d/da R(a) = R(a) S
P_S, P_T, RHO, DP_LAM, V_S = 16e6, 2e5, 870.0, 1e5, 1e-3
CYL = [{"A": 21e-4, "s_min": 0.84, "stroke": 0.52, "Ct": 2e-13, "Fc": 300.0, "Fs": 450.0, "vst": 0.01,
            "beta": 2e3, "kv": 0.1, "Cd": 0.6},
       {"A": 12e-4, "s_min": 1.85, "stroke": 0.25, "Ct": 1e-13, "Fc": 0.0, "beta": 1.5e3, "kv": 0.1, "Cd": 0.65}]
OMEGA_SPOOL = 2 * np.pi * 20.0


def rot(a):
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def kinematics(q):
    """Cylinder lengths d (2,) and J = dd/dq (2, 2) of the crane, by hand."""
    t1, t2 = q
    R1, R2 = rot(t1), rot(t1 + t2)
    r1 = R1 @ K - B0
    r2 = R1 @ T + R2 @ E - R1 @ C
    d = np.array([np.linalg.norm(r1), np.linalg.norm(r2)])
    dr1 = np.column_stack([R1 @ S @ K, np.zeros(2)])
    dr2 = np.column_stack([R1 @ S @ (T - C) + R2 @ S @ E, R2 @ S @ E])
    return d, np.vstack([r1 @ dr1 / d[0], r2 @ dr2 / d[1]])


def beta(p):
    return 1.8e9 * (1 - 0.9 * np.exp(-max(p, 0.0) / 5e6))


def root(dp):
    """sign(dp) sqrt(|dp|) with the laminar core below DP_LAM (orifice.py's documented law)."""
    if abs(dp) < DP_LAM:
        r = dp / DP_LAM
        return np.sqrt(DP_LAM) * r * (5 - r * r) / 4
    return np.sign(dp) * np.sqrt(abs(dp))


def clip(x):
    return min(max(x, 0.0), 1.0)


def edges(i, x):
    """Opening areas (PA, AT, PB, BT) [m²] of cylinder i's valve at spool position x."""
    if i == 0:
        a = 6e-6
        pa = a * clip((x - 0.02) / 0.98)
        s = clip((-x - 0.02) / 0.98)
        at = a * (0.5 * s + 0.5 * s * s)
        pb = np.interp(-x, [0.0, 0.02, 0.5, 1.0], [0.0, 0.0, 2.5e-6, 6e-6])
        bt = a * clip((x + 0.01) / 1.01)
        return pa, at, pb, bt
    a = 4e-6
    return a * clip(x), a * clip(-x), a * clip(-x), a * clip(x)


def valve_flows(i, x, p1, p2):
    """(q_a, q_b) into cap and rod chamber [m³/s]: C_d A sqrt(2/rho) root(dp) per edge."""
    k = CYL[i]["Cd"] * np.sqrt(2 / RHO)
    pa, at, pb, bt = edges(i, x)
    return (k * (pa * root(P_S - p1) - at * root(p1 - P_T)),
            k * (pb * root(P_S - p2) - bt * root(p2 - P_T)))


def friction(i, v):
    c = CYL[i]
    f = c["Fc"] * np.tanh(v / 1e-3) + c["beta"] * v
    if i == 0:
        f += (c["Fs"] - c["Fc"]) * np.exp(-(v / c["vst"]) ** 2) * np.tanh(v / 1e-3)
    return f


def mechanics(q, qd, tau):
    """q̈ of the 2R arm: M q̈ + C q̇ + G = tau (textbook closed form)."""
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    m11 = I1 + M1 * LC1**2 + I2 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2)
    m12 = I2 + M2 * (LC2**2 + L1 * LC2 * c2)
    m22 = I2 + M2 * LC2**2
    h = M2 * L1 * LC2 * s2
    cqd = np.array([-h * (2 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])
    g = np.array([(M1 * LC1 + M2 * L1) * G * np.cos(q[0]) + M2 * LC2 * G * np.cos(q[0] + q[1]),
                  M2 * LC2 * G * np.cos(q[0] + q[1])])
    return np.linalg.solve(np.array([[m11, m12], [m12, m22]]), tau - cqd - g)


def hand_rhs(z, u):
    """ż of z = [θ1, θ2, θ̇1, θ̇2, P1, P2 (lift), P1, P2 (jib), x_v (jib)], u (2,) V."""
    q, qd, p, xs = z[:2], z[2:4], z[4:8], z[8]
    d, J = kinematics(q)
    dd = J @ qd
    f, pdot = np.zeros(2), []
    for i, c in enumerate(CYL):
        p1, p2 = p[2 * i], p[2 * i + 1]
        x = c["kv"] * u[0] if i == 0 else xs
        qa, qb = valve_flows(i, x, p1, p2)
        v1, v2 = c["A"] * (d[i] - c["s_min"]), c["A"] * (c["s_min"] + c["stroke"] - d[i])
        leak = c["Ct"] * (p1 - p2)
        pdot += [beta(p1) / v1 * (qa - c["A"] * dd[i] - leak),
                 beta(p2) / v2 * (qb + c["A"] * dd[i] + leak)]
        f[i] = c["A"] * p1 - c["A"] * p2 - friction(i, dd[i])
    qdd = mechanics(q, qd, J.T @ f)
    return np.concatenate([qd, qdd, pdot, [OMEGA_SPOOL * (CYL[1]["kv"] * u[1] - xs)]])


# --- the tests ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def crane():
    return redyn.load_model(FILE)


@pytest.fixture(scope="module")
def joint(crane):
    return HydraulicSystem(crane, "joint")


def random_states(n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = np.radians([rng.uniform(15, 45), rng.uniform(-95, -45)])
        z = np.concatenate([q, rng.uniform(-0.3, 0.3, 2), rng.uniform(0.3e6, 18e6, 4),
                            [rng.uniform(-1, 1)]])
        yield z, rng.uniform(-10, 10, 2)


def test_the_file_chooses_every_part(joint):
    assert joint.state_names() == ["theta1", "theta2", "theta1_dot", "theta2_dot",
                                   "p_cap_lift", "p_rod_lift", "p_cap_jib", "p_rod_jib",
                                   "x_v_jib"]
    for name in ("fluid.density", "supply.pressure", "lift.valve.discharge_coefficient",
                 "lift.valve.PA.area", "lift.valve.BT.overlap", "lift.static_friction",
                 "jib.valve.spool_bandwidth", "lift.dead_volume_cap"):
        assert name in joint.parameter_names
    assert "jib.coulomb_friction" not in joint.parameter_names      # viscous friction
    assert "lift.valve.PB.area" not in joint.parameter_names        # a tabulated edge


def test_rhs_matches_the_hand_written_circuit_at_random_states(joint):
    p = joint.parameter_vector()
    worst = 0.0
    for z, u in random_states(40):
        ours = np.array(joint.rhs(0.0, z, u, p)).ravel()
        ref = hand_rhs(z, u)
        worst = max(worst, np.max(np.abs(ours - ref) / np.maximum(np.abs(ref), 1e-6)))
    assert worst < 1e-9, worst


def test_exact_jacobian_matches_differences_of_the_hand_written_circuit(joint):
    p = joint.parameter_vector()
    for z, u in random_states(4, seed=1):
        jac = np.array(joint.jacobian(0.0, z, u, p))
        h = np.maximum(np.abs(z), [1, 1, 1, 1, 1e6, 1e6, 1e6, 1e6, 1]) * 1e-7
        fd = np.column_stack([(hand_rhs(z + h[k] * np.eye(9)[k], u)
                               - hand_rhs(z - h[k] * np.eye(9)[k], u)) / (2 * h[k])
                              for k in range(9)])
        scale = np.max(np.abs(fd), axis=1, keepdims=True) + 1e-12
        assert np.max(np.abs(jac - fd) / scale) < 1e-5


def test_simulation_matches_scipy_on_the_hand_written_circuit(crane):
    r = redyn.simulate(crane, rtol=1e-9, output_period=0.01)
    assert r.status == "ok"
    assert not [w for w in r.warnings if "cavitation" in w or "end stop" in w]
    exp = crane.mechanism.experiment
    z0 = np.concatenate([exp.initial_q, [0, 0], np.ravel(np.column_stack(
        exp.initial_pressures)), [0.0]])
    assert np.allclose(z0[4:8], [8e6, 2e6, 3e6, 4e6])

    def u(t):
        return np.array([3 * np.sin(np.pi * t), -2 * np.sin(2 * np.pi * t)])

    atol = np.array([1e-10] * 4 + [1e-3] * 4 + [1e-10])
    sol = solve_ivp(lambda t, z: hand_rhs(z, u(t)), (0, 2.0), z0, method="LSODA",
                    t_eval=r.t, rtol=1e-10, atol=atol)
    assert sol.success
    d_ref = np.array([kinematics(q)[0] for q in sol.y[:2].T])
    err = np.max(np.abs(r.d - d_ref))
    assert err < 1e-5, err                                   # < 0.01 mm
    assert np.max(np.abs(r.p_cap[:, 0] - sol.y[4])) < 1e3    # Pa
    assert np.ptp(r.d[:, 0]) > 0.02 and np.ptp(r.d[:, 1]) > 0.01   # it moved


def test_new_parameters_are_identified_by_name(crane, tmp_path):
    """A run of the crane at rest start with a changed discharge coefficient and edge area
    (the model's ideal sensors, as the rig records them) gives them back by name."""
    text = FILE.read_text().replace(
        'initial_pressures = { lift = { cap = "8 MPa", rod = "2 MPa" }, jib = { cap = "3 MPa",'
        ' rod = "4 MPa" } }', 'initial_rod_pressure = "2 MPa"')
    path = tmp_path / "rest.toml"
    path.write_text(text)
    model = redyn.load_model(path)
    true = {"lift.valve.discharge_coefficient": 0.66, "jib.valve.PA.area": 4.4e-6}
    m, _ = redyn.synthesize(model, seed=1, spool=None, parameters=true)
    fit = redyn.identify(model, m, fit=list(true), starts=1)
    assert fit.status == "ok"
    for name, value in zip(fit.names, fit.values):
        assert value == pytest.approx(true[name], rel=2e-3), name
    lo, hi = fit.lower[0], fit.upper[0]
    assert 0 < lo and hi == 1.0            # a discharge coefficient's bounds stop at 1


def test_printed_hydraulic_formulas_agree_with_the_circuit(crane):
    """The LaTeX section of the hydraulics: each printed formula's plain twin, evaluated by
    redyn.expr, equals the hand-written part; the LaTeX parses with mathtext."""
    from matplotlib.mathtext import MathTextParser

    from redyn.export.latex import equations_latex
    from redyn.export.latex.hydraulics import formulas
    from redyn.expr import parse

    parser, checked = MathTextParser("agg"), 0
    for f in formulas(crane):
        parser.parse(f"${f.latex}$")
        if not f.plain:             # a table: printed as its knots
            continue
        e = parse(f.plain, names=f.names)
        for x in np.linspace(-1.2, 1.2, 25):
            arg = abs(x) * 1e7 if f.key == "fluid" else x    # the law for p >= 0
            value = float(e.evaluate(**dict.fromkeys(f.names, arg)))
            if f.key == "fluid":
                ref = beta(arg)
            elif f.key == "jib.spool":           # x_v' = w (k_v u - x_v), u = x_v = arg
                ref = OMEGA_SPOOL * (CYL[1]["kv"] * arg - arg)
            elif f.key.endswith("friction"):
                ref = friction(0 if f.key.startswith("lift") else 1, x)
            else:
                i, edge = (0 if f.key.startswith("lift") else 1), f.key[-2:]
                ref = edges(i, x)[("PA", "AT", "PB", "BT").index(edge)]
            assert value == pytest.approx(ref, rel=1e-12, abs=1e-18), (f.key, x)
            checked += 1
    assert checked == 25 * 11
    assert r"\section{Hydraulic drives}" in equations_latex(crane)


def test_initial_state_full_and_at_rest(crane, tmp_path):
    """[experiment]: both chamber pressures with initial velocities is a full state; the
    rest form balances the load; both start simulate."""
    s = HydraulicSystem(crane)
    text = FILE.read_text().replace(
        "sample_period = 0.01", "sample_period = 0.01\n"
        'initial_velocity = { theta1 = "2 deg/s", theta2 = -3.0 }')
    path = tmp_path / "moving.toml"
    path.write_text(text)
    moving = HydraulicSystem(redyn.load_model(path))
    q0 = np.radians([30, -70])
    qd0 = np.radians([2, -3])
    z = moving.experiment_state()
    assert np.allclose(z, s.state(q0, qd0, [8e6, 3e6], [2e6, 4e6]), rtol=1e-14)
    _, J = kinematics(q0)
    assert np.allclose(z[[1, 5]], J @ qd0, rtol=1e-12)       # ḋ = J q̇, by hand
    rest = HydraulicSystem(crane).equilibrium(q0, 2e6)
    zdot = np.array(s.rhs(0, rest, [0, 0], s.parameter_vector())).ravel()
    assert abs(zdot[1]) < 1e-9 and abs(zdot[5]) < 1e-9      # held: no acceleration
