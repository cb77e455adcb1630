"""Inertial parameters at run time, the regressor and the base parameters (issue 24).

Independent paths: a model file with the changed mass properties (a different machine,
compiled anew) for the run-time parameters; the natural-coordinate oracle
(tests/oracle_planar.py, nothing of redyn) run on random mass properties for the
regressor; fresh random states for the base parameters.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import redyn
from redyn.errors import InputError, ModelFileError
from redyn.mechanics.inertial import from_standard, inertial_parameters
from redyn.mechanics.regressor import random_states
from redyn.plant.system import HydraulicSystem

from oracle_planar import PlanarOracle, from_redyn

MODELS = Path(redyn.__file__).parent / "models"
EXCAVATOR_TEXT = (MODELS / "excavator.toml").read_text()


@pytest.fixture(scope="module")
def excavator():
    return redyn.load_model("excavator")


@pytest.fixture(scope="module")
def forging():
    return redyn.load_model("forging_manipulator")


def test_inertial_parameters_are_named_parameters(excavator):
    names = HydraulicSystem(excavator).parameter_names
    for name in ("links.bucket.mass", "links.bucket.com_x", "links.rocker.inertia",
                 "boom.rod.com", "arm.barrel.mass", "payload.mass", "payload.com_y"):
        assert name in names
    values = inertial_parameters(excavator.mechanism)
    assert values["links.bucket.mass"] == 700.0 and values["payload.mass"] == 0.0
    # in the file's frame (the engine moves an explicit link's frame to its joint)
    assert np.allclose([values["links.bucket.com_x"], values["links.bucket.com_y"]], [0.65, 0.3])
    with pytest.raises(InputError, match="links.bucket.mass"):
        HydraulicSystem(excavator).parameter_vector({"links.bucket.mass": -1.0})


def _short(model, **kw):
    return redyn.simulate(model, duration=0.6, output_period=0.05, initial_rod_pressure=8e6, **kw)


def test_masses_at_run_time_match_a_file_with_them(excavator, tmp_path):
    """payload 0 is the plain run; a heavier bucket and a payload as parameters equal the
    model file written with them (compiled as a machine of its own)."""
    plain, zero = _short(excavator), _short(excavator, parameters={"payload.mass": 0.0})
    assert np.array_equal(plain.d, zero.d)
    changed = {"links.bucket.mass": 900.0, "payload.mass": 800.0, "payload.com_x": 0.9,
               "boom.rod.com": 0.8}
    run = _short(excavator, parameters=changed)
    assert np.max(np.abs(run.d - plain.d)) > 1e-4          # the masses matter
    text = (EXCAVATOR_TEXT.replace("mass = 700.0", "mass = 900.0")
            .replace("com = [0.700, 0.350]\nmass = 0.0", "com = [0.900, 0.350]\nmass = 800.0")
            .replace("rod = { mass = 95.0, com = 0.850", "rod = { mass = 95.0, com = 0.800"))
    path = tmp_path / "heavy.toml"
    path.write_text(text)
    heavy = redyn.load_model(path)
    assert inertial_parameters(heavy.mechanism)["payload.mass"] == 800.0
    ref = _short(heavy)
    assert np.max(np.abs(run.d - ref.d)) < 1e-9
    assert np.max(np.abs(run.p_cap - ref.p_cap)) < 1e-2      # Pa


@pytest.mark.parametrize("old, new, field", [
    ('body = "bucket"\ncom', 'body = "bucket_x"\ncom', "payload.body"),
    ("com = [0.700, 0.350]\nmass = 0.0", 'com = [0.7, 0.35]\npoint = "tip"', "payload.point"),
    ("com = [0.700, 0.350]\nmass = 0.0", 'point = "nowhere"', "payload.point"),
    ("com = [0.700, 0.350]\nmass = 0.0", "com = [0.7, 0.35]\nmass = -1", "payload.mass"),
])
def test_bad_payload(tmp_path, old, new, field):
    path = tmp_path / "bad.toml"
    assert old in EXCAVATOR_TEXT
    path.write_text(EXCAVATOR_TEXT.replace(old, new, 1))
    with pytest.raises(ModelFileError) as exc:
        redyn.load_model(path)
    assert exc.value.field == field and str(path) in str(exc.value)


def test_payload_at_a_point(tmp_path):
    path = tmp_path / "tip.toml"
    path.write_text(EXCAVATOR_TEXT.replace("com = [0.700, 0.350]\nmass = 0.0",
                                           'point = "tip"\nmass = 250', 1))
    values = inertial_parameters(redyn.load_model(path).mechanism)
    assert (values["payload.com_x"], values["payload.com_y"], values["payload.mass"]) == (
        1.45, 0.0, 250.0)


@pytest.mark.parametrize("name", ["excavator", "forging_manipulator", "wheel_loader"])
def test_regressor_equals_the_compiled_dynamics(name):
    model = redyn.load_model(name)
    pi = model.inertial_vector({"payload.mass": 600.0} if name == "excavator" else None)
    params = {"payload.mass": 600.0} if name == "excavator" else {}
    system = HydraulicSystem(model)
    p = system.parameter_vector(params)
    for q, qd, qdd in zip(*random_states(model.mechanism, 4, seed=3)):
        Y = model.regressor(q, qd, qdd)
        M, C, G = (model.joint_space(q, qd) if not params else _joint_on(system, p, q, qd))
        tau = M @ qdd + C + G
        assert np.max(np.abs(Y @ pi - tau)) <= 1e-10 * np.max(np.abs(tau))
    if model.fully_actuated:
        q, qd, _ = random_states(model.mechanism, 1, seed=4)
        d, dd = model.to_actuator(q[0], qd[0])
        ddd = np.full(model.n_act, 0.05)
        D, C, G = model.actuator_space(d, dd)
        if not params:
            f = D @ ddd + C + G
            assert np.max(np.abs(model.actuator_regressor(d, dd, ddd) @ pi - f)) <= 1e-10 * np.max(np.abs(f))


def _joint_on(system, p, q, qd):
    import casadi as ca
    s = system.symbolic
    f = ca.Function("j", [s.q, s.qdot, system.p], [s.M, s.Cqd, s.G])
    M, C, G = (np.array(x) for x in f(q, qd, p))
    return M, C.ravel(), G.ravel()


def test_regressor_against_the_oracle_at_random_mass_properties(excavator):
    """Y π = τ of the natural-coordinate oracle built on random masses, coms and
    inertias (the payload folded into the bucket by the parallel-axis theorem)."""
    mech = excavator.mechanism
    rng = np.random.default_rng(7)
    base = inertial_parameters(mech)
    values = {}
    for k, v in base.items():
        kind = k.rsplit(".", 1)[1]
        values[k] = (v * rng.uniform(0.5, 1.5) + (200.0 if k == "payload.mass" else 0.0)
                     if kind in ("mass", "inertia") else v + rng.uniform(-0.2, 0.2))
    pi = excavator.inertial_vector(values)
    phys = from_standard(mech, pi)                    # round trip π → named values
    for k in values:
        assert phys[k] == pytest.approx(values[k], rel=1e-12, abs=1e-12)
    desc = from_redyn(MODELS / "excavator.toml")
    for name, body in desc.bodies.items():
        body.mass, body.inertia = values[f"links.{name}.mass"], values[f"links.{name}.inertia"]
        body.com = np.array([values[f"links.{name}.com_x"], values[f"links.{name}.com_y"]])
    b = desc.bodies["bucket"]                         # the payload is a point mass on it
    mp, cp = values["payload.mass"], np.array([values["payload.com_x"], values["payload.com_y"]])
    com = (b.mass * b.com + mp * cp) / (b.mass + mp)
    b.inertia += b.mass * np.sum((b.com - com) ** 2) + mp * np.sum((cp - com) ** 2)
    b.mass, b.com = b.mass + mp, com
    desc.cylinders = [(n, base_, eye, tuple(values[f"{n}.barrel.{k}"] for k in ("mass", "com", "inertia")),
                       tuple(values[f"{n}.rod.{k}"] for k in ("mass", "com", "inertia")))
                      for n, base_, eye, _, _ in desc.cylinders]
    oracle = PlanarOracle(desc)
    for q, qd, qdd in zip(*random_states(mech, 2, seed=5)):
        tau = oracle.M(q) @ qdd + oracle.Cqdot(q, qd) + oracle.G(q)
        Y = excavator.regressor(q, qd, qdd)
        assert np.max(np.abs(Y @ pi - tau)) <= 1e-8 * np.max(np.abs(tau))


@pytest.mark.parametrize("name", ["excavator", "forging_manipulator", "luffing_boom"])
def test_base_parameters_reproduce_the_torques(name):
    model = redyn.load_model(name)
    bp = model.base_parameters()
    pi = model.inertial_vector()
    beta = bp.values(pi)
    assert np.allclose(bp.matrix(len(pi)) @ pi, beta, rtol=1e-14, atol=0)
    reg = model._regressor
    Y = reg.batch(*random_states(model.mechanism, 40, seed=11))    # states not used by the QR
    W = Y.reshape(-1, Y.shape[2])
    tau = W @ pi
    assert np.max(np.abs(W[:, bp.independent] @ beta - tau)) <= 1e-10 * np.max(np.abs(tau))
    # rank: what the stacked regressor spans, and the base columns are independent
    norms = np.linalg.norm(W, axis=0)        # columns at round-off are zero columns
    scaled = W / np.where(norms > 1e-10 * norms.max(), norms, 1)
    assert bp.rank == np.linalg.matrix_rank(scaled, tol=1e-8 * np.linalg.norm(scaled, 2))
    assert np.linalg.matrix_rank(W[:, bp.independent] / np.linalg.norm(
        W[:, bp.independent], axis=0)) == bp.rank
    assert len(bp.names) == bp.rank and bp.rank < len(pi)


def test_excavator_base_parameters_have_the_payload_with_the_bucket(excavator):
    """A point mass on the bucket adds to the bucket's m c and I_O: those three base
    parameters carry the payload with coefficient 1; the cylinders' lateral coms (none
    in the model) are in no base parameter."""
    bp = excavator.base_parameters()
    names = excavator.inertial_names
    with_payload = [n for n in bp.names if "+1 payload.mc_x" in n or "+1 payload.mc_y" in n
                    or "+1 payload.I_O" in n]
    assert len(with_payload) == 3 and all(n.startswith("links.bucket.") for n in with_payload)
    lateral = {names.index(f"{a}.{part}.mc_y") for a in excavator.actuator_names
               for part in ("barrel", "rod")}
    assert not lateral & set(bp.independent.tolist())
    assert bp.rank == 23


def test_payload_sweep_and_codegen_take_the_inertial_parameters(excavator, tmp_path):
    """A sweep over payload.mass in one compiled library (the boom's peak cap pressure
    grows with it), and the exported C names the inertial entries of its p."""
    from redyn.export.c import export_c
    s = redyn.sweep(excavator, parameters={"payload.mass": "0:2000:3", "p_rod0": 8e6},
                    duration=0.3, workers=0)
    assert list(s["status"]) == ["ok"] * 3
    assert np.all(np.diff(s["peak_p_cap_boom"]) > 0)
    c_path, h_path = export_c(excavator, tmp_path)
    text = c_path.read_text() + h_path.read_text()
    for name in ("payload.mass", "links.bucket.com_x", "boom.rod.inertia"):
        assert f'"{name}"' in text, name


def test_simulate_command_takes_parameters(tmp_path):
    from commands import run_cli
    ok = run_cli("simulate", "excavator", "--param", "payload.mass=1200", "--rod-pressure",
                 "8e6", "--duration", "0.2", "--out", "a", cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr
    assert (tmp_path / "a" / "simulation.csv").exists()
    for spec, words in (("payload.mass=abc", "NAME=NUMBER"), ("payload.mas=3", "unknown parameter"),
                        ("payload.mass=-3", "payload.mass")):
        bad = run_cli("simulate", "excavator", "--param", spec, "--duration", "0.2", "--out",
                      "b", cwd=tmp_path)
        assert bad.returncode == 2 and words in bad.stderr and "Traceback" not in bad.stderr


def test_closed_loop_with_a_heavier_gripper(forging):
    """A closed loop runs on the parameters' masses: a heavier gripper (no recompilation,
    one plant) needs a higher lift cap pressure to hold the same reference."""
    from redyn.control import PIController, simulate_closed_loop
    from redyn.plant.compile import Plant
    plant = Plant(HydraulicSystem(forging))
    d0 = HydraulicSystem(forging).experiment_state()[[0, 4]]
    hold = {"lift": float(d0[0]), "horizontal": float(d0[1])}
    runs = [simulate_closed_loop(forging, PIController(), 1e-3, hold, duration=0.5, plant=plant,
                                 parameters={"links.gripper.mass": m}) for m in (2500.0, 3500.0)]
    for r in runs:
        assert np.max(np.abs(r.d[-1] - d0)) < 2e-3
    assert runs[1].p_cap[-1, 0] > runs[0].p_cap[-1, 0] + 1e5
