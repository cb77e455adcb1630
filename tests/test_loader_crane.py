"""The loader crane (src/redyn/models/loader_crane.toml, the numbers of
reference/loader_crane.toml): main boom, outer boom through the knuckle four-bar, and a
telescopic extension whose displacement s is a coordinate (a prismatic coordinate).

Independent reference: tests/oracle_slider.py (natural coordinates, pins and the slide as
constraints, the slider coordinate a nonlinear driver; it reads
tests/data/reference_loader_crane.toml and imports nothing of redyn).

* every [check] value of the reference file to its printed digits;
* >= 25 random states over the working box: d, J, q̇ᵀHq̇, M, C q̇, G, q̈ and D_d, C_d ḋ, G_d
  against the oracle (<= 1e-9 relative);
* every module's H_i against central differences of its J_i; the extension's prismatic
  joint in the explicit links' screw chain;
* the oracle's total energy conserved along redyn's unforced frictionless motion;
* d -> q -> d round trip, d3 = s + 1.95 exactly; the default experiment holds at rest and
  moves all three cylinders.
"""

from __future__ import annotations

import math

import numpy as np
import oracle_slider as osl
import pytest
from oracle_compare import worst_errors
from oracle_planar import check_table
from scipy.integrate import solve_ivp

import redyn

DEG = math.pi / 180
N_STATES = 25
CFG = osl.from_crane_reference().extra["config"]
CHECK = check_table(osl.REFERENCE_CRANE)
HOST = {"C": "main", "T": "outer", "P": "extension", "K": "main", "M": "rocker",
        "N": "coupler", "R": "rocker", "E": "main", "B": "main", "H": "outer", "W": "extension"}
LO = np.array([CFG["coordinates"]["theta1_range"][0] * DEG,
               CFG["coordinates"]["theta2_range"][0] * DEG, CFG["coordinates"]["s_range"][0]])
HI = np.array([CFG["coordinates"]["theta1_range"][1] * DEG,
               CFG["coordinates"]["theta2_range"][1] * DEG, CFG["coordinates"]["s_range"][1]])


@pytest.fixture(scope="module")
def model():
    return redyn.load_model("loader_crane")


def _states(n=N_STATES, seed=25):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield (rng.uniform(LO, HI), rng.uniform(-0.5, 0.5, 3),
               rng.uniform([-2e5, -2e5, -3e4], [2e5, 2e5, 3e4]))


def _q(v):
    return np.array([v[0] * DEG, v[1] * DEG, v[2]])


def redyn_values(m):
    """Every [check] quantity computed by redyn, by its key."""
    c, out = CFG["check"], {}
    for k in ("1", "2"):
        q, qd, f = _q(c[f"q_{k}"]), np.array(c[f"qdot_{k}"]), np.array(c[f"f_{k}"])
        d, J, H = m.kinematics(q)
        M, Cqd, G = m.joint_space(q, qd)
        qdd = m.forward_dynamics(q, qd, f)
        ds, dd = m.to_actuator(q, qd)
        D_d, Cd, G_d = m.actuator_space(ds, dd)
        out.update({f"q_{k}": c[f"q_{k}"], f"qdot_{k}": qd, f"f_{k}": f, f"d_{k}": d,
                    f"J_{k}": J, f"M_{k}": M, f"C_qdot_{k}": Cqd, f"G_{k}": G,
                    f"qddot_{k}": qdd, f"ddot_{k}": dd,
                    f"dddot_{k}": J @ qdd + np.einsum("i,kij,j->k", qd, H, qd),
                    f"D_d_{k}": D_d, f"Cd_ddot_{k}": Cd, f"G_d_{k}": G_d})
        pts = m.points(q)
        for p, body in HOST.items():
            out[f"pos_{p}_{k}"] = pts[f"{body}.{p}"]
    return out


@pytest.fixture(scope="module")
def values(model):
    return redyn_values(model)


@pytest.mark.parametrize("key", sorted(CHECK))
def test_check_table_to_its_printed_digits(values, key):
    got = np.asarray(values[key], float).ravel()
    for g, (ref, half) in zip(got, CHECK[key], strict=True):
        assert abs(g - ref) <= half * (1 + 1e-6) + 1e-12 * abs(ref), (key, g, ref)


def test_against_the_sliding_oracle(model):
    worst = worst_errors(model, osl.crane(), _states())
    assert max(worst.values()) <= 1e-9, worst


def test_module_hessians_are_derivatives_of_the_jacobians(model):
    h = np.array([1e-5, 1e-5, 1e-5])
    for q, _, _ in _states(5, seed=2):
        mods = model.modules(q)
        assert [p.kind for p in mods] == ["links", "cylinder", "cylinder", "dyad", "cylinder"]
        for k, piece in enumerate(mods):
            T = np.stack([(model.modules(q + hj * e)[k].J - model.modules(q - hj * e)[k].J)
                          / (2 * hj) for hj, e in zip(h, np.eye(3))], axis=-1)
            sym = 0.5 * (T + T.transpose(0, 2, 1))
            scale = max(np.abs(piece.H).max(), np.abs(piece.J).max())
            assert np.abs(piece.H - sym).max() <= 1e-8 * scale, (piece.name, q)


def test_the_extension_slides_in_the_screw_chain(model):
    """The extension is explicit in q: its chain is R (O), R (C), P (along C -> T)."""
    mech = model.mechanism
    link = mech.links["extension"]
    assert link.parent == "outer" and link.slide is not None
    assert np.allclose(link.slide.coeffs, [0, 0, 1]) and np.allclose(link.slide.axis, [1, 0])
    chain = model.symbolic.placement.tree.chain("extension")
    assert [j.kind for j in chain.joints] == ["R", "R", "P"]
    assert mech.coordinates[2].kind == "length" and mech.coordinates[2].unit == "m"


def test_extension_cylinder_is_s_plus_constant(model):
    for q, qd, _ in _states(5, seed=3):
        d, J, H = model.kinematics(q)
        assert abs(d[2] - (q[2] + 1.95)) < 1e-12
        assert np.allclose(J[2], [0, 0, 1], atol=1e-12) and np.abs(H[2]).max() < 1e-12


def test_oracle_energy_conserved_along_unforced_frictionless_motion(model):
    o = osl.crane()
    q0, qd0 = model.mechanism.q_reference, np.array([0.05, -0.08, 0.3])
    grav = model.mechanism.gravity

    def rhs(t, y):
        q, qd = y[:3], y[3:]
        # cylinders free: f = 0; gravity on (the oracle's energy holds the potential)
        return np.concatenate([qd, model.forward_dynamics(q, qd, np.zeros(3))])

    sol = solve_ivp(rhs, (0, 1.0), np.concatenate([q0, qd0]), method="DOP853", rtol=1e-12,
                    atol=1e-13, t_eval=np.linspace(0, 1.0, 6))
    assert sol.success and grav > 0
    E = [o.energy(y[:3], y[3:]) for y in sol.y.T]
    scale = max(abs(E[0]), 1.0)
    assert max(abs(e - E[0]) for e in E) <= 1e-8 * scale, E
    assert np.ptp(sol.y[2]) > 0.05      # the extension did slide


def test_round_trip_d_to_q(model):
    for q, qd, _ in _states(10, seed=4):
        d, dd = model.to_actuator(q, qd)
        q2, qd2 = model.from_actuator(d, dd)
        assert np.allclose(q2, q, rtol=0, atol=1e-12)
        assert np.allclose(qd2, qd, rtol=0, atol=1e-11)


def test_design_transmission_angle_of_the_extension(model):
    mu = model.transmission_angles(model.mechanism.q_reference)
    assert abs(mu["extension cylinder/extension"] - 90.0) < 1e-9
    assert set(mu) >= {"rocker/coupler", "rocker/outer cylinder", "outer/coupler"}


def test_holds_at_rest_in_static_balance(model):
    """Valves centred (closed-centre, overlapped), cap pressures from the static balance:
    only the internal leakage moves the cylinders (< 0.2 mm/s)."""
    r = redyn.simulate(model, inputs={a: "0" for a in model.actuator_names}, duration=1.0)
    assert not r.warnings
    assert np.abs(r.ddot).max() < 2e-4 and np.abs(r.d - r.d[0]).max() < 2e-4


def test_default_experiment_moves_all_three_cylinders(model):
    r = redyn.simulate(model)
    assert not r.warnings and np.all(np.isfinite(r.q))
    assert np.all(np.ptp(r.d, axis=0) > [0.05, 0.05, 0.3])     # the extension runs out
    assert r.q[:, 2].max() <= model.mechanism.coordinates[2].upper


def test_drawing_shows_the_extension_sliding(model):
    """The stage is drawn as its 2.0 m box from the tip back along the boom, and the box
    moves with s along the outer boom's axis."""
    from redyn.draw.geometry import Geometry

    geo = Geometry.of_model(model)
    q = model.mechanism.q_reference
    shapes = []
    for s in (0.2, 1.2):
        scene = geo.scene(np.array([q[0], q[1], s]))
        shapes.append(next(b for b in scene.bodies if b.name == "extension").outline)
    T = model.points(q)["outer.T"] - model.points(q)["outer.C"]
    u = T / np.linalg.norm(T)
    for outline in shapes:
        along = outline @ u
        assert np.ptp(along) == pytest.approx(2.0, abs=1e-9)
    shift = shapes[1].mean(axis=0) - shapes[0].mean(axis=0)
    assert np.allclose(shift, 1.0 * u, atol=1e-9)


def test_workspace_envelope_spans_the_extension_stroke(model):
    """The tip's working range reaches 4 + 3.5 + 1.5 = 9 m at ground level, with the
    extension fully out; its CSV gives s in m."""
    from redyn.draw.workspace import workspace, workspace_table

    ws = workspace(model, "extension.P", cells=60)
    value, p, q = ws.figures["maximum reach at ground level"]
    assert value == pytest.approx(9.0, abs=1e-6) and q[2] == pytest.approx(1.5, abs=1e-6)
    assert 8.99 < np.linalg.norm(ws.samples, axis=1).max() <= 9.0 + 1e-9   # grid samples
    assert "s [m]" in workspace_table(ws, model).splitlines()[1]


def test_run_csv_gives_the_slider_in_metres(model, tmp_path):
    r = redyn.simulate(model, duration=0.2)
    header = r.to_csv(tmp_path / "run.csv").read_text().splitlines()[1]
    for col in ("q_theta1 [rad]", "q_s [m]", "qdot_s [m/s]", "qddot_s [m/s^2]",
                "qdot_theta2 [rad/s]"):
        assert col in header


def test_warning_names_the_stroke_in_metres(model):
    r = redyn.simulate(model, inputs={"main": "0", "outer": "0", "extension": "10"},
                       duration=4.0)
    w = [x for x in r.warnings if x.startswith("s leaves its working range")]
    assert w and "[0, 1.5] m" in w[0] and "deg" not in w[0]
