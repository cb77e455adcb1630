"""Prismatic (slider) coordinates on machines other than the loader crane, against the
independent sliding oracle (tests/oracle_slider.py, natural coordinates; imports nothing of
redyn), and the errors of slider coordinates in the model file.

Machines (tests/data/sliders/): ``telescope2`` — two telescopic stages, each a slider on
the previous one, one driven directly (along), one through an offset cylinder;
``slider_fourbar`` — a four-bar (RRR dyad) and a jib downstream of a slider; ``gantry`` — a
carriage sliding on the frame (the guide is the ground), an arm pinned under it (this one
found a coordinate-index bug: a pin driver matched the slider of the same index).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import oracle_planar as op
import oracle_slider as osl
import pytest
from oracle_compare import worst_errors

import redyn
from redyn import ModelFileError

DATA = Path(__file__).resolve().parent / "data" / "sliders"
MACHINES = ("telescope2", "slider_fourbar", "gantry")
CRANE = Path(redyn.__file__).parent / "models" / "loader_crane.toml"


def _states(mech, n, seed):
    rng = np.random.default_rng(seed)
    lo = np.array([c.lower for c in mech.coordinates])
    hi = np.array([c.upper for c in mech.coordinates])
    for _ in range(n):
        yield rng.uniform(lo, hi), rng.uniform(-0.4, 0.4, mech.n), rng.uniform(-5e3, 5e3,
                                                                                 mech.n_act)


@pytest.fixture(scope="module", params=MACHINES)
def pair(request):
    path = DATA / f"{request.param}.toml"
    return redyn.load_model(path), osl.SlidingOracle(op.from_redyn(path))


def test_against_the_sliding_oracle(pair):
    model, o = pair
    worst = worst_errors(model, o, _states(model.mechanism, 10, 5))
    assert max(worst.values()) <= 1e-9, (model.name, worst)


def test_round_trip_and_hessians(pair):
    model, _ = pair
    h = 1e-5
    for q, qd, _ in _states(model.mechanism, 3, 6):
        d, dd = model.to_actuator(q, qd)
        q2, qd2 = model.from_actuator(d, dd)
        assert np.allclose(q2, q, rtol=0, atol=1e-11) and np.allclose(qd2, qd, atol=1e-10)
        for k, piece in enumerate(model.modules(q)):
            T = np.stack([(model.modules(q + h * e)[k].J - model.modules(q - h * e)[k].J)
                          / (2 * h) for e in np.eye(model.n)], axis=-1)
            sym = 0.5 * (T + T.transpose(0, 2, 1))
            scale = max(np.abs(piece.H).max(), np.abs(piece.J).max())
            assert np.abs(piece.H - sym).max() <= 1e-7 * scale, (model.name, piece.name)


def test_two_stages_chain_their_prismatic_joints():
    model = redyn.load_model(DATA / "telescope2.toml")
    chain = model.symbolic.placement.tree.chain("stage2")
    assert [j.kind for j in chain.joints] == ["R", "P", "P"]
    q = model.mechanism.q_reference
    d, J, _ = model.kinematics(q)
    assert abs(d[1] - (1.9 + q[1])) < 1e-12               # ext1 along: d = s1 + 1.9
    assert abs(d[2] - np.hypot(q[2] + 0.2, 0.1)) < 1e-12   # ext2 through its offset


# ------------------------------------------------------------------------------ errors
def _error(tmp_path, old, new, text=None) -> ModelFileError:
    text = CRANE.read_text() if text is None else text
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new))
    with pytest.raises(ModelFileError) as exc:
        redyn.load_model(path)
    assert str(path) in str(exc.value)
    return exc.value


def test_reference_outside_the_stroke(tmp_path):
    e = _error(tmp_path, "reference = 0.8                 # m", "reference = 1.7")
    assert e.field == "coordinates.s.reference" and "stroke" in e.reason


def test_initial_value_outside_the_stroke(tmp_path):
    e = _error(tmp_path, "theta2 = -70.0, s = 0.8 }", "theta2 = -70.0, s = 1.6 }")
    assert e.field == "experiment.initial.s" and "stroke" in e.reason


def test_stage_that_leaves_its_guide(tmp_path):
    e = _error(tmp_path, "range = [0.0, 1.5]", "range = [0.0, 2.1]")
    assert e.field == "coordinates.s.range" and "leaves its guide" in e.reason
    e = _error(tmp_path, "range = [0.0, 1.5]", "range = [-1.6, 1.5]")
    assert e.field == "coordinates.s.range" and "behind" in e.reason


def test_cylinder_not_along_the_slider_it_drives(tmp_path):
    e = _error(tmp_path, "H = [1.300, 0.080]", "H = [1.300, 0.060]")
    assert e.field == "actuators.extension.along" and "not along" in e.reason
    assert "20 mm" in e.reason


def test_along_names_a_slider_coordinate(tmp_path):
    e = _error(tmp_path, 'along = "s"', 'along = "theta2"')
    assert e.field == "actuators.extension.along" and "not a slider coordinate" in e.reason


def test_along_needs_pins_on_guide_and_stage(tmp_path):
    text = CRANE.read_text().replace('along = "s"', "")
    e = _error(tmp_path, 'base = { body = "ground", point = "A" }\neye = { body = "main", '
               'point = "B" }', 'base = { body = "ground", point = "A" }\neye = { body = '
               '"main", point = "B" }\nalong = "s"', text)
    assert e.field == "actuators.main.along" and "guide 'outer'" in e.reason


def test_slider_coordinate_names_a_slider(tmp_path):
    e = _error(tmp_path, 'slider = ["outer", "extension"]', 'slider = ["extension", "outer"]')
    assert e.field == "coordinates.s.slider" and 'write ["outer", "extension"]' in e.reason
    e = _error(tmp_path, 'slider = ["outer", "extension"]',
               'slider = ["outer", "extension"]\nangle = "relative"')
    assert e.field == "coordinates.s.angle"


def test_slider_on_a_dyad_body_matches_the_oracle(tmp_path):
    """A guide placed by a dyad (here the four-bar's coupler), refused until the stages of
    mechanics/stage.py ("which a dyad places"): a probe sliding on the coupler, with no
    cylinder of its own, against the sliding oracle in joint space."""
    text = (DATA / "slider_fourbar.toml").read_text()
    text = text.replace('[links.coupler]', '''[coordinates.u]
slider = ["coupler", "probe"]
reference = 0.1
range = [0.0, 0.2]

[links.probe]
points = { X = [0.0, 0.0] }
mass = 5.0
com = [0.03, 0.01]
inertia = 0.01

[links.coupler]''', 1)
    old = 'prismatic = [{ guide = ["boom", "O", "T"], slider = ["extension", "D"] }]'
    assert old in text
    text = text.replace(old, 'prismatic = [{ guide = ["boom", "O", "T"], slider = '
                        '["extension", "D"] }, { guide = ["coupler", "M", "N"], slider = '
                        '["probe", "X"] }]')
    path = tmp_path / "probe.toml"
    path.write_text(text)
    model, o = redyn.load_model(path), osl.SlidingOracle(op.from_redyn(path))
    assert [m.kind for m in model.mechanism.modules].count("stage") == 1
    for q, qd, f in _states(model.mechanism, 4, 7):
        M, Cqd, G = model.joint_space(q, qd)
        for a, b in ((M, o.M(q)), (Cqd, o.Cqdot(q, qd)), (G, o.G(q)),
                     (model.forward_dynamics(q, qd, f), o.qddot(q, qd, f))):
            assert np.linalg.norm(a - b) <= 1e-9 * np.linalg.norm(b)


def test_cli_prints_and_reads_slider_coordinates_in_metres(tmp_path):
    from commands import run_cli

    r = run_cli("model", "show", "loader_crane", "--q", "30,-60,1.2", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "coordinates (deg, m):" in r.stdout
    assert "s          reference    0.8000  range [0.0, 1.5] m" in r.stdout
    assert "at q = [ 30.  -60.    1.2] deg, m" in r.stdout
    assert "chain ground - main - outer = extension - payload" in r.stdout
    assert "extension slides on outer (prismatic joint, coordinate s in m)" in r.stdout
    r = run_cli("model", "draw", "loader_crane", "--q", "30,-60,1.6", "--out",
                str(tmp_path / "x.png"), cwd=tmp_path)
    assert r.returncode == 2 and "s = 1.6 m is outside its range [0, 1.5] m" in r.stderr


def test_sweep_gives_an_initial_slide_in_metres():
    from redyn.sweep.table import variable_unit

    units = {"theta1": "rad", "s": "m"}
    assert variable_unit("q0.s", {}, units) == "m"
    assert variable_unit("q0.theta1", {}, units) == "rad"
    assert variable_unit("q0.theta1", {}) == "rad"


def test_slide_joints_in_mujoco_and_pinocchio(pair):
    """The MJCF export (a slide joint per stage, on the frame, on a link or on another
    stage) and the Pinocchio tree (benchmarks/peers_pinocchio.py, prismatic joints) give
    redyn's q̈: MuJoCo's exact KKT and tight solution, Pinocchio's constrained dynamics."""
    mujoco = pytest.importorskip("mujoco")
    pytest.importorskip("pinocchio")
    import mujoco_runtime as mr
    from test_pinocchio import _peers

    model, _ = pair
    mj, data = mr.load_mujoco(model, tight=True)
    pm = _peers().build(model)
    assert any(mj.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE and mj.joint(j).name in
               model.mechanism.links for j in range(mj.njnt))
    for q, qd, f in _states(model.mechanism, 6, 8):
        ref = model.forward_dynamics(q, qd, f)
        scale = max(1.0, np.abs(ref).max())
        tight = mr.forward_dynamics(model, mj, data, q, qd, f)
        exact = mr.coordinate_accelerations(model, mj, mr.exact_constrained_qacc(mj, data))
        pin_ = pm.forward_dynamics(q, qd, f, method="cd")
        assert np.abs(exact - ref).max() <= 1e-12 * scale
        assert np.abs(tight - ref).max() <= 1e-8 * scale     # constraint softness
        assert np.abs(pin_ - ref).max() <= 1e-12 * scale


def test_cli_q_of_the_wrong_size_is_a_clear_error(tmp_path):
    from commands import run_cli

    r = run_cli("model", "show", "loader_crane", "--q", "1,2", cwd=tmp_path)
    assert r.returncode == 2 and "--q needs 3 values (theta1, theta2, s)" in r.stderr
    assert "Traceback" not in r.stderr
