"""RRP dyads (sliders) in the joint graph: tests/data/slider_machine.toml has a slider-crank
on a fixed guide (a cylinder pushes the slider, so the inverse closes an RRP dyad too) and a
carriage on the guide of a moving arm, held by a rod pinned to the frame.

Independent reference: tests/oracle_planar.py reading the same file as plain TOML (natural
coordinates, the slider a prismatic constraint, acceleration level; nothing of redyn).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import oracle_planar as op
import pytest
from oracle_compare import worst_errors
from sampling import in_stroke
from scipy.integrate import solve_ivp

import redyn
from redyn import ModelFileError, SingularConfigurationError
from redyn.io.modelfile import read_model
from redyn.mechanics.model import Model

PATH = Path(__file__).resolve().parent / "data" / "slider_machine.toml"
TEXT = PATH.read_text()
N_STATES = 30


@pytest.fixture(scope="module")
def model():
    return redyn.load_model(str(PATH))


def _states(model, n=N_STATES, seed=7):
    rng = np.random.default_rng(seed)
    for _, q in zip(range(n), in_stroke(model, rng)):
        yield q, rng.uniform(-0.8, 0.8, 2), rng.uniform(-3e4, 3e4, 2)


def _error(tmp_path, text) -> ModelFileError:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ModelFileError) as exc:
        Model(read_model(path))
    assert exc.value.path == str(path) and str(path) in str(exc.value)
    return exc.value


def _mutate(old, new, text=TEXT):
    assert text.count(old) == 1, old
    return text.replace(old, new)


def test_decomposition(model):
    mech = model.mechanism
    assert list(mech.links) == ["crank", "arm"]
    assert [(d.name, d.kind, d.guide) for d in mech.dyads] == [
        ("rod1_slider1", "RRP", ("G1", "G2")), ("rod2_carriage", "RRP", ("G1", "G2"))]
    assert [(m.name, m.kind) for m in mech.modules] == [
        ("links", "links"), ("lift", "cylinder"), ("rod1_slider1", "dyad"),
        ("push", "cylinder"), ("rod2_carriage", "dyad")]
    assert model.fully_actuated
    # the moving guide's dyad has q_i = [q (the arm's chain), s, phi_rod]
    sizes = {p.name: p.D.shape[0] for p in model.modules(mech.q_reference)}
    assert sizes["rod1_slider1"] == 2 and sizes["rod2_carriage"] == 4


def test_against_the_natural_coordinate_oracle(model):
    o = op.redyn_model("slider_machine")
    worst = worst_errors(model, o, list(_states(model)))
    for th, _, _ in _states(model):
        pts = model.points(th)
        for body, point in (("slider1", "S"), ("carriage", "S"), ("rod2", "E")):
            assert np.abs(pts[f"{body}.{point}"] - o.pin_position(th, body, point)).max() < 1e-12
    assert max(worst.values()) <= 1e-9, worst


def test_module_hessians_and_mass_matrix(model):
    h = 1e-5
    for th, td, _ in _states(model, 6, seed=3):
        M, _, _ = model.joint_space(th, td)
        assert np.allclose(M, M.T, rtol=0, atol=1e-12 * abs(M).max())
        assert np.linalg.eigvalsh(M).min() > 0
        for k, piece in enumerate(model.modules(th)):
            T = np.stack([(model.modules(th + h * e)[k].J - model.modules(th - h * e)[k].J)
                          / (2 * h) for e in np.eye(2)], axis=-1)
            sym = 0.5 * (T + T.transpose(0, 2, 1))
            scale = max(np.abs(piece.H).max(), np.abs(piece.J).max())
            assert np.abs(piece.H - sym).max() <= 1e-8 * scale, (piece.name, th)


def test_energy_conserved_unforced_frictionless():
    mech = read_model(PATH)
    m = Model(replace(mech, gravity=0.0))
    y0 = np.concatenate([mech.q_reference, [0.03, -0.02]])   # stays in the working range

    def energy(y):
        M, _, _ = m.joint_space(y[:2], y[2:])
        return 0.5 * y[2:] @ M @ y[2:]

    sol = solve_ivp(lambda t, y: np.concatenate([y[2:], m.forward_dynamics(y[:2], y[2:],
                                                                             np.zeros(2))]),
                    (0, 5), y0, method="DOP853", rtol=1e-12, atol=1e-13,
                    t_eval=np.linspace(0, 5, 11))
    assert sol.success
    E = [energy(y) for y in sol.y.T]
    assert max(abs(e - E[0]) for e in E) <= 1e-8 * E[0]


def test_round_trip_native_code_and_equations(model):
    for th, td, f in _states(model, 8, seed=5):
        d, dd = model.to_actuator(th, td)
        q, qd = model.from_actuator(d, dd)
        assert np.allclose(q, th, rtol=0, atol=1e-12) and np.allclose(qd, td, atol=1e-11)
        ref = model.forward_dynamics(th, td, f)
        assert np.abs(model.native_forward_dynamics(th, td, f) - ref).max() <= 1e-12 * max(
            1.0, np.abs(ref).max())
    from redyn.export.latex.equations import explicit_equations
    eq = explicit_equations(model)
    th, td, _ = next(_states(model, 1, seed=11))
    vals = eq.evaluate(th, td)
    M, Cqd, G = model.joint_space(th, td)
    assert abs(vals["M_12"] - M[0, 1]) <= 1e-10 * abs(M).max()
    assert abs(vals["Cqd_2"] - Cqd[1]) <= 1e-9 * max(1.0, abs(Cqd).max())
    assert abs(vals["G_1"] - G[0]) <= 1e-10 * abs(G).max()


def test_mjcf_slides_the_slider(model):
    mujoco = pytest.importorskip("mujoco")
    import mujoco_runtime

    from redyn.export import mjcf
    mj = mujoco.MjModel.from_xml_string(mjcf.to_mjcf(model))
    data = mujoco.MjData(mj)
    assert mj.joint("slider1").type == mujoco.mjtJoint.mjJNT_SLIDE
    assert mj.body(mj.body("carriage").parentid[0]).name == "arm"    # on the moving guide
    for th, td, f in _states(model, 10, seed=2):
        ref = model.forward_dynamics(th, td, f)
        mujoco_runtime.forward_dynamics(model, mj, data, th, td, f)
        kkt = mujoco_runtime.coordinate_accelerations(
            model, mj, mujoco_runtime.exact_constrained_qacc(mj, data))
        assert np.abs(kkt - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max())


def test_the_other_branch_is_kept_when_asked(tmp_path, model):
    q = model.mechanism.q_reference
    P = model.points(q)
    C, E = P["rod1.C"], P["rod1.E"]
    mirror = np.array([2 * C[0] - E[0], E[1]])            # the other crossing of the line
    other = math.degrees(math.atan2(*(mirror - C)[::-1]))
    text = _mutate("reference_angle = -27.0", f"reference_angle = {other!r}")
    text = text.replace("P0 = [3.2, 0.0]", "P0 = [-3.2, 0.0]")   # the push cylinder follows
    text = text.replace("stroke = 1.1", "stroke = 2.0")
    path = tmp_path / "other.toml"
    path.write_text(text)
    m = redyn.load_model(str(path))
    assert np.allclose(m.points(q)["rod1.E"], mirror, atol=1e-12)
    q2 = q + np.radians([8.0, 3.0])
    P2 = m.points(q2)
    assert P2["rod1.E"][0] < P2["crank.C"][0]                    # kept on that side
    assert abs(np.linalg.norm(P2["rod1.E"] - P2["crank.C"]) - 1.6) < 1e-12
    assert abs(P2["slider1.S"][1] + 0.3) < 1e-12                 # on the guide


def test_toggle_raises(model):
    name = "rod2/carriage"
    # lowering the arm turns its guide until the rod stands perpendicular to it (the rod's
    # circle touches the line): the last configuration where the dyad closes
    grid = np.arange(-15.0, -40.0, -0.001)
    mu = np.array([model.transmission_angles(np.radians([60.0, t]))[name] for t in grid[::100]])
    last = grid[::100][np.flatnonzero(np.isfinite(mu))[-1]]
    fine = grid[(grid <= last) & (grid > last - 0.1)]
    mus = [model.transmission_angles(np.radians([60.0, t]))[name] for t in fine]
    k = int(np.flatnonzero(np.isfinite(mus))[-1])
    assert mus[k] < 1.0
    with pytest.raises(SingularConfigurationError, match="toggle"):
        model.check_toggle(np.radians([60.0, fine[k]]))
    model.check_toggle(model.mechanism.q_reference)
    assert model.transmission_angles(model.mechanism.q_reference)[name] > 60.0


@pytest.mark.parametrize("old,new,field,words", [
    ("points = { P = [0.0, 0.0], E = [1.1, 0.0] }", "points = { P = [0.0, 0.0], E = [0.3, 0.0] }",
     "links.rod2", ["cannot close", "slider's line"]),
    ("reference_angle = -27.0\n", "", "links.rod1", ["reference_angle of rod1"]),
    ('guide = ["ground", "G1", "G2"]', 'guide = ["ground", "G1", "G1"]',
     "topology.prismatic[0].guide", ["coincide"]),
    ('guide = ["ground", "G1", "G2"]', 'guide = ["ground", "G1", "G3"]',
     "topology.prismatic[0].guide", ["no point 'G3'"]),
    ('slider = ["carriage", "S"]', 'slider = ["carriage"]', "topology.prismatic[1].slider", []),
    ('guide = ["arm", "G1", "G2"]', 'guide = ["carriage", "S", "E"]', "topology.prismatic[1]",
     ["itself"]),
    ('guide = ["arm", "G1", "G2"]', 'guide = ["rod2", "P", "E"]', "topology.prismatic[1]",
     ["already joined"]),
    ('{ guide = ["arm", "G1", "G2"], slider = ["carriage", "S"] }',
     '{ guide = ["arm", "G1", "G2"], slider = ["carriage", "S"], angle = 3 }',
     "topology.prismatic[1].angle", ["unknown"]),
], ids=["cannot-close", "no-hint", "guide-without-direction", "unknown-guide-point",
        "malformed-slider", "slider-on-itself", "joined-twice", "unknown-field"])
def test_malformed_sliders(tmp_path, old, new, field, words):
    e = _error(tmp_path, _mutate(old, new))
    assert e.field == field, (e.field, str(e))
    for w in words:
        assert w in e.reason, e.reason


def test_a_hint_on_the_slider_alone_does_not_choose(tmp_path):
    # the slider turns with its guide in both assemblies: only the rod's angle chooses
    text = _mutate("reference_angle = -27.0\n", "")
    text = _mutate("mass = 120.0\ncom = [0.1, 0.05]\ninertia = 2.0\n",
                   "mass = 120.0\ncom = [0.1, 0.05]\ninertia = 2.0\nreference_angle = 0.0\n",
                   text)
    e = _error(tmp_path, text)
    assert e.field == "links.rod1" and "reference_angle of rod1" in e.reason


def test_an_extra_slider_is_a_wrong_mobility(tmp_path):
    text = _mutate('  { guide = ["arm", "G1", "G2"], slider = ["carriage", "S"] },',
                   '  { guide = ["arm", "G1", "G2"], slider = ["carriage", "S"] },\n'
                   '  { guide = ["crank", "O", "C"], slider = ["carriage", "S"] },')
    e = _error(tmp_path, text)
    assert e.field == "coordinates" and "mobility 0" in e.reason and "2 x 3 sliders" in e.reason
