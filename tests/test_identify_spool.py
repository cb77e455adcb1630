"""What is written is what was fitted (issue 22, point 7): ``identify --spool-frequency``
fits with a second-order spool on every valve, and the identified model file carries it
— the written file simulates exactly as the fitted model (the original file with the
fit's SystemOptions and values)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from commands import run_cli

import redyn
from redyn.hydraulics import SpoolDynamics
from redyn.identification.model_update import write_model
from redyn.identification.spool_update import with_spool
from redyn.io.measurement import write_measurement
from redyn.plant.system import SystemOptions

SPOOL = SpoolDynamics(2 * math.pi * 8.0, 0.7)


def _same_run(written, original, fitted: dict, duration=1.0):
    a = redyn.simulate(written, duration=duration, rtol=1e-9)
    b = redyn.simulate(original, duration=duration, rtol=1e-9, parameters=fitted,
                       options=redyn.SystemOptions(spool=SPOOL))
    assert np.abs(a.d - b.d).max() < 1e-9
    assert np.abs(a.p_cap - b.p_cap).max() < 1.0           # Pa
    assert np.ptp(a.d[:, 0]) > 1e-3                         # it moved


def _valves(model):
    return {a: act.hydraulics.valve for a, act in model.mechanism.actuators.items()}


def test_cli_identify_writes_the_spool_it_fitted_with(tmp_path):
    forging = redyn.load_model("forging_manipulator")
    m, _ = redyn.synthesize(forging, seed=1, duration=1.5, sample_period=0.02)
    write_measurement(tmp_path / "m.csv", m)
    r = run_cli("identify", "m.csv", "--model", "forging_manipulator", "--param",
                "lift.coulomb_friction", "lift.deadband", "--spool-frequency", "8",
                "--starts", "1", "--out", "fit", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    path = tmp_path / "fit" / "forging_manipulator_identified.toml"
    text = path.read_text()
    assert "second order, 8 Hz, damping 0.7" in text
    written = redyn.load_model(path)
    for a, v in _valves(written).items():      # was: the paper's valve, no spool at all
        assert v is not None and v.data["spool_order"] == 2, a
        assert v.values["spool_bandwidth"] == pytest.approx(8.0, rel=1e-12)
        assert v.values["spool_damping"] == pytest.approx(0.7, rel=1e-12)
    ident = {}
    for line in (tmp_path / "fit" / "identification.csv").read_text().splitlines()[1:]:
        cells = line.split(",")
        if cells[0] in ("lift.coulomb_friction", "lift.deadband"):
            ident[cells[0]] = float(cells[3])
    p = dict(zip(redyn.HydraulicSystem(written).parameter_names,
                 redyn.HydraulicSystem(written).parameter_vector()))
    assert p["lift.coulomb_friction"] == pytest.approx(ident["lift.coulomb_friction"], rel=1e-6)
    assert p["lift.valve.deadband"] == pytest.approx(ident["lift.deadband"], rel=1e-6)
    _same_run(written, forging, {"lift.coulomb_friction": p["lift.coulomb_friction"],
                                 "lift.deadband": p["lift.valve.deadband"]})


def test_a_file_spool_is_replaced_by_the_fitted_one(tmp_path):
    """The knuckle crane's valves have their own spools (second order 15 Hz, first order
    20 Hz): fitted with an 8 Hz spool everywhere, the written file has 8 Hz everywhere."""
    crane = redyn.load_model("knuckle_crane")
    m, _ = redyn.synthesize(crane, seed=2, duration=1.0, sample_period=0.02, spool=SPOOL)
    fit = redyn.identify(crane, m, fit=["main.coulomb_friction"], starts=1,
                         max_evaluations=10, options=redyn.SystemOptions(spool=SPOOL))
    assert fit.spool == (SPOOL.natural_frequency, SPOOL.damping)
    path = write_model(fit, tmp_path / "crane_identified.toml", crane)
    written = redyn.load_model(path)
    assert path.read_text().count('spool = "second_order"') == 2
    for a, v in _valves(written).items():
        assert v.kind == "4/3" and v.data["spool_order"] == 2, a
        assert v.values["spool_bandwidth"] == pytest.approx(8.0, rel=1e-12)
    p = dict(zip(redyn.HydraulicSystem(written).parameter_names,
                 redyn.HydraulicSystem(written).parameter_vector()))
    assert p["main.coulomb_friction"] == pytest.approx(fit.parameters["main.coulomb_friction"],
                                                       rel=1e-6)
    _same_run(written, crane, {"main.coulomb_friction": p["main.coulomb_friction"]})


def test_with_spool_refuses_a_missing_cylinder_table():
    with pytest.raises(redyn.InputError, match=r"\[actuators\.lift\]"):
        with_spool("[hydraulics]\ntank_pressure = 1\n", ["lift"], (50.0, 0.7), "f.toml")


def test_refusals_name_every_parameter_in_the_way():
    """One message lists all the parameters that cannot be written or are unknown (issue
    22, point 6), not the first of them."""
    from redyn.identification.model_update import updated_model_text
    from redyn.identification.sensitivities import Problem

    with pytest.raises(redyn.InputError) as exc:
        updated_model_text("[model]\nname = 'x'\n", {"lift.leakage": 1e-13,
                                                     "horizontal.leakage": 2e-13}, "x.toml")
    assert "'lift.leakage'" in str(exc.value) and "'horizontal.leakage'" in str(exc.value)
    forging = redyn.load_model("forging_manipulator")
    m, _ = redyn.synthesize(forging, seed=1, duration=0.5, sample_period=0.05, spool=None)
    with pytest.raises(redyn.InputError) as exc:
        Problem(forging, m, ["lift.leakag", "lift.leakage", "horizontal.frction"])
    assert "'lift.leakag'" in str(exc.value) and "'horizontal.frction'" in str(exc.value)


def test_an_inadequate_fit_names_the_spool_of_the_records_header(tmp_path):
    """A new user's machine (tests/data/palletizer.toml, 15 Hz spools in its file) fitted
    to the rig's record (8 Hz spools, said in the header): the fit misses the data and now
    says what to try, with the number; with that spool the hint is gone."""
    path = Path(__file__).parent / "data" / "palletizer.toml"
    m, _ = redyn.synthesize(path, seed=2, duration=3.0)
    fit = ["lift.coulomb_friction", "tilt.coulomb_friction"]
    r = redyn.identify(path, m, fit=fit, starts=1)
    assert any("misses the data" in w for w in r.warnings), r.warnings
    hint = [w for w in r.warnings if "header says its valves had" in w]
    assert hint and "--spool-frequency 8`" in hint[0] and "model file's valves" in hint[0]
    spool = SystemOptions(spool=SpoolDynamics(2 * math.pi * 8.0, 0.7))
    r8 = redyn.identify(path, m, fit=fit, starts=1, options=spool)
    assert not [w for w in r8.warnings if "header says its valves had" in w], r8.warnings
