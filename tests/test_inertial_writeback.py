"""Every inertial parameter identify fits is written back into the model file (issue 24
point 4): coms as elements of ``com = [x, y]`` (a 3-D com keeps its lateral offset, a
payload at a point gets com = [x, y]), inertias about the com as the file states them (a
tensor's I_zz); the written file, loaded again, has the fitted parameter vector bit for bit
and the same torques Y π at random states."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import redyn
from redyn.errors import InputError
from redyn.identification.model_update import updated_model_text
from redyn.mechanics.inertial import inertial_parameters
from redyn.mechanics.regressor import random_states
from redyn.plant.system import HydraulicSystem

MODELS = Path(redyn.__file__).parent / "models"


@pytest.fixture(scope="module")
def excavator():
    return redyn.load_model("excavator")


def _perturbed(mech, seed=4):
    """Every inertial parameter moved: masses and inertias by ±20 %, coms by ±0.1 m (a
    cylinder part's com stays ≥ 0)."""
    rng = np.random.default_rng(seed)
    out = {}
    for n, v in inertial_parameters(mech).items():
        kind = n.rsplit(".", 1)[1]
        if kind in ("com_x", "com_y", "com"):
            out[n] = v + rng.uniform(0.02, 0.1) * rng.choice([-1, 1]) if kind != "com" \
                else v * rng.uniform(0.8, 1.2)
        else:
            out[n] = (v * rng.uniform(0.8, 1.2) if v else
                      rng.uniform(200.0, 900.0) if n == "payload.mass" else v)
    return out


def _written(model, values, tmp_path, name, text=None):
    mech = model.mechanism
    text = Path(mech.source).read_text(encoding="utf-8") if text is None else text
    path = tmp_path / f"{name}.toml"
    path.write_text(updated_model_text(text, values, str(mech.source),
                                       current=inertial_parameters(mech)), encoding="utf-8")
    return redyn.load_model(str(path))


def test_the_written_file_has_the_fitted_dynamics(excavator, tmp_path):
    values = _perturbed(excavator.mechanism)
    back = _written(excavator, values, tmp_path, "all_inertial")
    got = inertial_parameters(back.mechanism)
    for n, v in values.items():
        assert got[n] == v, n                       # exact: repr round-trips
    # The compiled plant's whole parameter vector is the fitted one, so are its dynamics.
    fitted = HydraulicSystem(excavator).parameter_vector(values)
    written = HydraulicSystem(back).parameter_vector()
    assert np.array_equal(fitted, written)
    # And the torques Y π at random states, both machines' regressors (≤ 1e-12).
    pi_fit = excavator.inertial_vector(values)
    pi_back = back.inertial_vector()
    for q, qd, qdd in zip(*random_states(excavator.mechanism, 5, seed=2)):
        tau_fit = excavator.regressor(q, qd, qdd) @ pi_fit
        tau_back = back.regressor(q, qd, qdd) @ pi_back
        assert np.max(np.abs(tau_fit - tau_back)) <= 1e-12 * np.max(np.abs(tau_fit))


def test_a_payload_at_a_point_gets_its_com_written(excavator, tmp_path):
    text = Path(excavator.mechanism.source).read_text(encoding="utf-8")
    text = text.replace("com = [0.700, 0.350]\nmass = 0.0", 'point = "tip"\nmass = 0.0')
    assert 'point = "tip"' in text
    out = updated_model_text(text, {"payload.com_y": 0.25, "payload.mass": 700.0},
                             current={"payload.com_x": 1.45, "payload.com_y": 0.0})
    path = tmp_path / "point.toml"
    path.write_text(out, encoding="utf-8")
    got = inertial_parameters(redyn.load_model(str(path)).mechanism)
    assert (got["payload.com_x"], got["payload.com_y"], got["payload.mass"]) == (1.45, 0.25, 700.0)
    assert 'was point = "tip"' in out
    with pytest.raises(InputError, match="payload.com_x"):      # the other coordinate
        updated_model_text(text, {"payload.com_y": 0.25})


def test_a_slewing_machine_keeps_its_lateral_com_and_tensor(tmp_path):
    model = redyn.load_model("slewing_excavator")
    values = {"links.boom.com_x": 2.8125, "links.boom.com_y": 0.4, "links.boom.inertia": 5300.0}
    back = _written(model, values, tmp_path, "slewing")
    got = inertial_parameters(back.mechanism)
    assert all(got[n] == v for n, v in values.items())
    boom = back.mechanism.graph.links["boom"].body
    old = model.mechanism.graph.links["boom"].body
    assert boom.lateral == old.lateral == pytest.approx(0.030)
    T, T0 = np.array(boom.tensor), np.array(old.tensor)
    assert T[2, 2] == 5300.0 and np.array_equal(np.delete(T.ravel(), 8), np.delete(T0.ravel(), 8))


def test_a_com_that_cannot_be_written_is_named(excavator):
    with pytest.raises(InputError, match="links.nothing.com_x"):
        updated_model_text("[model]\nname = 'x'\n", {"links.nothing.com_x": 0.5})


def test_cli_identify_fits_and_writes_centres_of_mass(excavator, tmp_path):
    """synth -> ``redyn identify --param links.bucket.com_x links.arm.com_y ...`` (was: a
    refusal before the fit): the coms found within 2σ of the rig's, the written file holds
    exactly the identified values."""
    from commands import run_cli

    from redyn.identification.synth import perturbed_parameters, synthesize
    from redyn.io.measurement import write_measurement

    friction = [f"{a}.coulomb_friction" for a in ("boom", "arm", "bucket")]
    truth = {**perturbed_parameters(excavator, 2, 0.3, names=friction),
             "links.bucket.com_x": 0.65 + 0.08, "links.arm.com_y": 0.12 - 0.05}
    m, _ = synthesize(excavator, seed=2, duration=2.0, spool=None, parameters=truth)
    write_measurement(tmp_path / "m.csv", m)
    fitted = ["links.bucket.com_x", "links.arm.com_y", *friction]
    r = run_cli("identify", "m.csv", "--model", "excavator", "--param", *fitted,
                "--starts", "1", "--out", "fit", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    lines = (tmp_path / "fit" / "identification.csv").read_text().splitlines()
    cols = lines[0].split(",")
    rows = {c[0]: dict(zip(cols, c)) for c in (line.split(",") for line in lines[1:])}
    for n in ("links.bucket.com_x", "links.arm.com_y"):
        row = rows[n]
        assert row["determined"] == "true", row
        assert abs(float(row["identified"]) - truth[n]) <= 2 * float(row["std_error"]), row
    back = redyn.load_model(str(tmp_path / "fit" / "excavator_identified.toml"))
    got = inertial_parameters(back.mechanism)
    for n in ("links.bucket.com_x", "links.arm.com_y"):
        assert got[n] == float(rows[n]["identified"])
    assert "com_x identified" in (tmp_path / "fit" / "excavator_identified.toml").read_text()


def test_a_slewing_machine_s_3d_parameters_are_written(tmp_path):
    """Every 3-D inertial parameter of a slewing machine (mechanics/inertial_spatial.py):
    a lateral com, tensor entries (symmetric: both places), the carriage's, a part's
    inertia_axial; a body given only its planar moment gets its whole tensor. The written
    file has them all exactly, the others unchanged."""
    text = (MODELS / "slewing_excavator.toml").read_text(encoding="utf-8")
    tensor = "inertia = [[1.64, -0.05, 0.0], [-0.05, 4.16, 0.0], [0.0, 0.0, 2.8]]"
    assert tensor in text
    path = tmp_path / "planar_coupler.toml"
    path.write_text(text.replace(tensor, "inertia = 2.8"), encoding="utf-8")
    model = redyn.load_model(str(path))
    cur = inertial_parameters(model.mechanism)
    assert cur["links.coupler.inertia_xx"] == 0.0
    carriage = f"links.{model.mechanism.slew.carriage}"
    values = {"links.boom.com_z": 0.045, "links.boom.inertia_xy": 160.0,
              "links.boom.inertia_xx": 365.0, f"{carriage}.inertia_yz": -310.0,
              f"{carriage}.com_y": 0.12, "links.coupler.inertia_xx": 1.5,
              "links.coupler.inertia_yy": 4.0, "boom.barrel.inertia_axial": 1.25}
    back = _written(model, values, tmp_path, "slewing3d")
    got = inertial_parameters(back.mechanism)
    for n, v in cur.items():
        assert got[n] == values.get(n, v), n
    # the payload's lateral com: com = [x, y, z] (tests/test_payload_lateral.py)
    assert updated_model_text("[payload]\ncom = [0.5, 0.1]\n", {"payload.com_z": 0.1}, current={
        "payload.com_x": 0.5, "payload.com_y": 0.1}) == "[payload]\ncom = [0.5, 0.1, 0.1]\n"
