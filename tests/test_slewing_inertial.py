"""Inertial parameters (mechanics/inertial.py, inertial_spatial.py) on a slewing machine:
the planar ones and the 3-D ones (lateral coms, full tensors, the carriage, inertia_axial)
as entries of p, the payload in 3-D (the regressor: tests/test_slewing_regressor.py)."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import redyn
from redyn.errors import InputError
from redyn.mechanics.inertial import build_arguments, inertial_parameters
from redyn.mechanics.symbolic import build

FILE = Path(redyn.__file__).parent / "models" / "slewing_excavator.toml"


@pytest.fixture(scope="module")
def model():
    return redyn.load_model("slewing_excavator")


def _variant(tmp_path, name, old, new, extra=""):
    text = FILE.read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / f"{name}.toml"
    path.write_text(text.replace(old, new) + extra, encoding="utf-8")
    return redyn.load_model(str(path))


def _state(model, seed=3):
    rng = np.random.default_rng(seed)
    c = model.mechanism.coordinates
    q = np.array([rng.uniform(x.lower, x.upper) for x in c])
    return q, rng.normal(size=len(c))


def _terms(mech, values):
    bodies, payload = build_arguments(mech, values)
    s = build(mech, bodies, payload=payload)
    return ca.Function("t", [s.q, s.qdot], [s.M, s.Cqd, s.G])


def test_parameters_include_the_3d_fields(model):
    values = inertial_parameters(model.mechanism)
    assert {"links.boom.mass", "links.boom.com_x", "links.boom.com_y", "links.boom.inertia",
            "links.rocker.mass", "boom.rod.com", "links.boom.com_z", "links.boom.inertia_xy",
            "links.carriage.mass", "links.carriage.inertia_xz", "boom.rod.inertia_axial"
            } <= set(values)
    assert not any(n.startswith("swing.") for n in values)
    assert values["links.boom.inertia"] == 5200.0 and values["links.boom.com_z"] == 0.03
    assert values["links.carriage.inertia_xy"] == -900.0
    assert values["links.carriage.com_y"] == 0.10 and values["arm.barrel.inertia_axial"] == 1.4


def test_parameters_at_the_file_values_and_changed_equal_the_file(model, tmp_path):
    """Masses and planar coms as symbols of p: at the file's values the compiled dynamics;
    a changed boom mass and com equal a model file with those numbers (the boom's lateral
    com offset and full tensor kept)."""
    q, qd = _state(model)
    f0 = _terms(model.mechanism, {})
    for got, want in zip(f0(q, qd), model.joint_space(q, qd)):
        assert np.allclose(np.array(got, float).ravel(), np.ravel(want), rtol=1e-12,
                           atol=1e-9)
    changed = _variant(tmp_path, "heavier_boom", "mass = 1800.0\ncom = [2.750, 0.420, 0.030]",
                       "mass = 2300.0\ncom = [2.950, 0.380, 0.030]")
    f1 = _terms(model.mechanism, {"links.boom.mass": 2300.0, "links.boom.com_x": 2.95,
                                  "links.boom.com_y": 0.38})
    _same_as_edited_file(f1(q, qd), changed, model, q, qd)


def test_payload_in_3d(model, tmp_path):
    """A 500 kg payload at the bucket's tip: M and G gain m J_pᵀ J_p and m g ∂z_p/∂q, J_p
    the central differences of the tip's true 3-D position (slew turned)."""
    loaded = _variant(tmp_path, "payload", 'com = [0.700, 0.350]\nmass = 0.0',
                      'point = "tip"\nmass = 500.0')
    q, qd = _state(model, 5)
    h = 1e-6
    Jp = np.column_stack([
        (loaded.positions(q + h * e)["bucket.tip"] - loaded.positions(q - h * e)["bucket.tip"])
        / (2 * h) for e in np.eye(len(q))])
    M1, _, G1 = loaded.joint_space(q, qd)
    M0, _, G0 = model.joint_space(q, qd)
    assert np.allclose(np.asarray(M1) - M0, 500.0 * Jp.T @ Jp, rtol=1e-6, atol=1e-5)
    g = model.mechanism.gravity
    assert np.allclose(np.ravel(G1) - np.ravel(G0), 500.0 * g * Jp[2], rtol=1e-6, atol=1e-4)
    # the payload's mass as an entry of p: zero is the unloaded machine
    f = _terms(loaded.mechanism, {"payload.mass": 0.0})
    assert np.allclose(np.array(f(q, qd)[0], float), M0, rtol=1e-12, atol=1e-9)


def test_fmu_bad_arguments_listed_before_anything_is_written(model, tmp_path):
    """FMU export of a slewing machine (tests/test_fmu_slewing.py) refuses bad arguments
    in the one message that lists every one (main's rule), before anything is written;
    the swing drive itself is no longer among the problems."""
    from redyn.export.fmu import export_fmu

    with pytest.raises(InputError) as err:
        export_fmu(model, tmp_path / "x.fmu", fmi_version=4, kind="all")
    text = str(err.value)
    assert "FMI version must be 2 or 3" in text and "kind must be one of" in text
    assert "swing" not in text
    assert not list(tmp_path.iterdir())


def test_other_assemblies_and_from_actuator_with_a_reference(model):
    """The assemblies of toggles and from_actuator's reference (main's mechanics/
    assemblies.py) on a slewing machine: the swing drive's d is the slew angle, the
    bucket four-bar's other branch a second candidate (was a KeyError of the slew's
    coordinate)."""
    q = np.array(model.mechanism.experiment.initial_q, float)
    q[0] = 0.7
    d = model.kinematics(q)[0]
    others = model._other_assemblies
    assert others
    for f in others:
        qo = np.array(f(d), float).ravel()
        assert qo[0] == pytest.approx(0.7)
    got = model.from_actuator(d, np.zeros(model.n), reference=q)
    assert np.allclose(got[0], q, atol=1e-9)


def test_3d_fields_as_parameters_equal_the_file(model, tmp_path):
    """The lateral com, tensor entries, the carriage's com and tensor and a rod's axial
    inertia as symbols of p: changed, they equal a model file with those numbers."""
    text = FILE.read_text(encoding="utf-8")
    edits = [("com = [2.750, 0.420, 0.030]", "com = [2.750, 0.420, 0.080]"),
             ("[[360.0, 150.0, -12.0], [150.0, 4960.0, 5.0]",
              "[[360.0, 120.0, -12.0], [120.0, 4960.0, 5.0]"),
             ("com = [-0.85, 0.10, 1.10]", "com = [-0.95, 0.10, 1.10]"),
             ("[[12410.0, -900.0, 1800.0], [-900.0, 40000.0, -300.0], [1800.0, -300.0, 44410.0]]",
              "[[12410.0, -900.0, 1500.0], [-900.0, 40000.0, -300.0], [1500.0, -300.0, 45000.0]]"),
             ("com = 0.850, inertia = 28.5, inertia_axial = 0.12",
              "com = 0.850, inertia = 28.5, inertia_axial = 0.5")]
    for old, new in edits:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    path = tmp_path / "moved.toml"
    path.write_text(text, encoding="utf-8")
    changed = redyn.load_model(str(path))
    f = _terms(model.mechanism, {"links.boom.com_z": 0.08, "links.boom.inertia_xy": 120.0,
                                 "links.carriage.com_x": -0.95,
                                 "links.carriage.inertia_xz": 1500.0,
                                 "links.carriage.inertia": 45000.0,
                                 "boom.rod.inertia_axial": 0.5})
    q, qd = _state(model, 7)
    qd[0] = 2.5                                     # a fast swing: the cross terms count
    _same_as_edited_file(f(q, qd), changed, model, q, qd)


def test_sweep_codegen_and_fmu_take_the_3d_parameters(model, tmp_path):
    """A sweep over the carriage's moment about the slew axis in one library (the swing
    lags or leads the middle run by over 0.01 rad, its motor's peak pressure grows with
    the inertia); the exported C
    names the 3-D entries of its p; the FMU's rules and texts know their kinds."""
    from redyn.export.c import export_c
    from redyn.export.fmu.variables import _parameter_text, rule
    s = redyn.sweep(model, parameters={"links.carriage.inertia": "30000:50000:3"},
                    duration=4.0, workers=0)
    assert list(s["status"]) == ["ok"] * 3
    error = np.array(s["max_error_swing"], float)        # against the middle run
    assert error[1] == 0 and np.all(error[[0, 2]] > 1e-2), error
    assert np.all(np.diff(np.array(s["peak_p_cap_swing"], float)) > 0)
    c_path, h_path = export_c(model, tmp_path)
    text = c_path.read_text() + h_path.read_text()
    for name in ("links.boom.com_z", "links.carriage.inertia_xy", "boom.rod.inertia_axial",
                 "payload.com_z"):
        assert f'"{name}"' in text, name
    assert rule("links.boom.inertia_xy") == "any" and rule("links.boom.com_z") == "any"
    assert rule("links.boom.inertia_xx") == "non_negative"
    assert "tensor entry xz" in _parameter_text("links.carriage.inertia_xz")


def test_a_tensor_no_body_has_is_refused_by_name(model):
    with pytest.raises(InputError, match="links.carriage.*triangle"):
        redyn.simulate(model, duration=0.1, parameters={"links.carriage.inertia": 60000.0})
    with pytest.raises(InputError, match="links.boom.inertia_xx.*≥ 0"):
        redyn.simulate(model, duration=0.1, parameters={"links.boom.inertia_xx": -1.0})


def _same_as_edited_file(terms, changed, model, q, qd) -> None:
    """The joint-space terms on the run-time parameters equal the edited file's model's
    (M, C q̇, G), and differ from the unchanged model's in at least one."""
    moved = False
    for got, want, before in zip(terms, changed.joint_space(q, qd), model.joint_space(q, qd)):
        got = np.array(got, float).ravel()
        assert np.allclose(got, np.ravel(want), rtol=1e-12, atol=1e-9)
        moved |= not np.allclose(got, np.ravel(before), rtol=1e-6)
    assert moved
