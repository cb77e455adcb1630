"""The synthetic rig: seeded perturbation, sensor model, metadata, file round trip."""

import math
from pathlib import Path

import numpy as np
import pytest

import redyn
from redyn.errors import InputError, MeasurementError
from redyn.identification.measurements import true_parameters
from redyn.identification.synth import PERTURBED, perturbed_parameters, synthesize
from redyn.io.measurement import read_measurement, write_measurement
from redyn.plant.system import nominal_parameters

pytestmark = pytest.mark.usefixtures("shared_cache")   # tests/conftest.py


@pytest.fixture(scope="module")
def run(forging, shared_cache):
    return synthesize(forging, seed=1)


def test_perturbation_is_seeded_and_within_bounds(forging):
    nominal = nominal_parameters(forging)
    a = perturbed_parameters(forging, seed=1, perturbation=0.3)
    assert a == perturbed_parameters(forging, seed=1, perturbation=0.3)
    assert a != perturbed_parameters(forging, seed=2, perturbation=0.3)
    assert set(a) == {f"{c}.{k}" for c in forging.actuator_names for k in PERTURBED}
    for name, value in a.items():
        assert 0.7 <= value / nominal[name] <= 1.3, name


def test_measurement_layout_and_sensor_model(run, forging):
    m, true = run
    exp = forging.mechanism.experiment
    assert m.actuators == tuple(forging.actuator_names)
    assert np.allclose(np.diff(m.t), exp.sample_period)
    assert m.t[-1] <= exp.duration < m.t[-1] + exp.sample_period
    # positions quantized to 0.1 mm, pressures present, no velocities by default
    steps = m.d / 1e-4
    assert np.max(np.abs(steps - np.round(steps))) < 1e-6
    assert m.p_cap is not None and m.p_rod is not None and m.v is None
    # the measured inputs are the experiment's
    assert np.allclose(m.u[:, 0], -(0.5 * np.sin(np.pi * m.t / 3) + 3.8))


def test_metadata_marks_it_synthetic_with_the_truth(run):
    m, true = run
    meta = m.metadata
    assert meta["source"] == "synthetic"
    assert meta["seed"] == "1"
    assert math.isclose(float(meta["spool_natural_frequency"]), 2 * math.pi * 8)
    assert float(meta["position_noise"]) == 0.5e-3
    assert float(meta["quantization"]) == 0.1e-3
    assert float(meta["pressure_noise"]) == 0.05e6
    assert true_parameters(m) == true


def test_noise_level_matches_the_sensor_model(run):
    """Second differences of the samples: white noise of 0.5 mm (+ quantization) and
    0.05 MPa dominate the smooth motion."""
    m, _ = run
    e = np.diff(m.d, 2, axis=0)[40:]            # after the start-up transient
    sd = np.std(e, axis=0) / math.sqrt(6)
    assert np.all((0.4e-3 < sd) & (sd < 0.65e-3))
    ep = np.diff(m.p_rod, 2, axis=0)[60:]
    sp = np.std(ep, axis=0) / math.sqrt(6)
    assert np.all((0.04e6 < sp) & (sp < 0.07e6))


def test_file_round_trip_and_no_overwrite(run, tmp_path):
    m, _ = run
    path = write_measurement(tmp_path / "run.csv", m)
    back = read_measurement(path)
    assert np.array_equal(back.d, m.d) and np.array_equal(back.u, m.u)
    assert back.metadata == m.metadata
    with pytest.raises(MeasurementError, match="exists"):
        write_measurement(path, m)


def test_bad_arguments(forging):
    with pytest.raises(InputError, match="perturbation"):
        synthesize(forging, perturbation=1.5)
    with pytest.raises(InputError, match="samples"):
        synthesize(forging, duration=0.2)
    with pytest.raises(InputError, match="noise"):
        synthesize(forging, position_noise=-1.0)


def test_a_step_between_samples_is_applied_as_the_record_holds_it(boom):
    """The rig applies what its record says (identify and validate read u linear between
    the samples): a step at a sample instant is the record's ramp over the period before
    it, so a run of the record's u reproduces the noise-free rig; a sinusoid is applied
    as given. (Before: the rig stepped 5 ms after the record's ramp, and the loader
    crane's identification put the difference into the Coulomb friction.)"""
    from redyn.plant.inputs import TableInput
    from redyn.plant.simulate import simulate

    meas, _ = synthesize(boom, spool=None, position_noise=0.0, quantization=0.0,
                         pressure_noise=None, sample_period=0.01, duration=0.6,
                         inputs={"lift": "2 + 5*step(t - 0.3)"}, parameters={})
    assert "applied as recorded" in meas.metadata["input.lift"]
    replay = simulate(boom, {"lift": TableInput(meas.t, meas.u[:, 0], "the record")}, 0.6,
                      rtol=1e-8, atol=1e-8, output_period=0.01)
    moved = np.ptp(meas.d[:, 0])
    assert moved > 5e-3
    assert np.abs(replay.d[:, 0] - meas.d[:, 0]).max() < 1e-6


def test_no_spool_keeps_the_files_spools_and_says_so():
    """``spool=None`` (``redyn synth --no-spool``) records with the model file's valves: a
    file whose [valve] tables give spool dynamics keeps them (the rig equals ``simulate``
    of the file), and the header says "the model file's", not "none"."""
    path = Path(__file__).parent / "data" / "palletizer.toml"
    m = redyn.load_model(path)
    meas, _ = redyn.synthesize(m, spool=None, perturbation=0.0, position_noise=0.0,
                               quantization=0.0, pressure_noise=None, duration=1.0)
    assert meas.metadata["spool_natural_frequency"] == "the model file's"
    assert meas.metadata["spool_damping"] == "the model file's"
    r = redyn.simulate(m, duration=1.0)
    assert np.abs(np.interp(meas.t, r.t, r.d[:, 0]) - meas.d[:, 0]).max() < 2e-6
    ideal, _ = redyn.synthesize("forging_manipulator", spool=None, duration=1.0)
    assert ideal.metadata["spool_natural_frequency"] == "none"
