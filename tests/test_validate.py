"""Validation against a measured run (paper section V.C, Fig. 8) and the command-line
round trip synth -> identify -> validate."""

import pickle

import numpy as np
import pytest
from commands import run_command

from redyn.errors import OutputExistsError
from redyn.identification.identify import identify
from redyn.identification.synth import synthesize
from redyn.identification.validate import (
    PAPER_MAX_ERROR_PERCENT,
    tune_jerk_psd,
    validate,
    write_outputs,
)

pytestmark = pytest.mark.usefixtures("shared_cache")   # tests/conftest.py


@pytest.fixture(scope="module")
def data(forging, shared_cache):
    """The rig's run with its true velocities recorded (v_ columns) for reference."""
    return synthesize(forging, seed=1, include_velocity=True)


@pytest.fixture(scope="module")
def validated(forging, data):
    """The identified model (paper's structure) against the measurement."""
    fit = identify(forging, data[0], starts=1)
    return validate(forging, data[0], fit.parameters)


def window(result):
    t = result.t - result.t[0]
    return (t >= result.window[0]) & (t <= result.window[1])


def rms(e):
    return float(np.sqrt(np.mean(e**2)))


def test_identified_model_is_within_the_papers_12_percent(validated):
    r = validated
    assert r.max_position_error_percent < PAPER_MAX_ERROR_PERCENT
    assert r.max_velocity_error_percent < PAPER_MAX_ERROR_PERCENT
    assert r.max_error_percent == max(r.max_position_error_percent,
                                      r.max_velocity_error_percent)
    for m in r.metrics:
        assert np.isfinite([m.max_error, m.max_error_percent, m.rms, m.nrms_percent,
                            m.range, m.lag, m.correlation]).all()
        assert 0 <= m.rms <= m.max_error
    # positions: errors at the sensor's noise level
    for a in r.actuators:
        assert r.metric(a, "position").rms < 1e-3


def test_smoother_beats_filter_beats_differences(validated, data):
    """Against the rig's true velocities."""
    r, m = validated, data[0]
    w = window(r)
    for j in range(len(r.actuators)):
        e_rts = rms(r.rts.velocity[w, j] - m.v[w, j])
        e_kf = rms(r.kalman.velocity[w, j] - m.v[w, j])
        e_fd = rms(r.finite_difference[w, j] - m.v[w, j])
        assert e_rts < e_kf < e_fd


def test_lags(validated):
    """The Kalman estimate lags the model (the paper's observation) far more than the
    smoother; the horizontal cylinder shows the rig's spool lag (2ζ/ω = 28 ms)."""
    r = validated
    for a in r.actuators:
        assert r.metric(a, "velocity", "kalman_filter").lag > r.metric(a, "velocity").lag + 0.04
    assert 0.01 < r.metric("horizontal", "velocity").lag < 0.06


def test_the_result_is_plain_data(validated):
    """Arrays, numbers and names only (its simulation included): it pickles whole."""
    back = pickle.loads(pickle.dumps(validated))
    assert back.metrics == validated.metrics and back.noise == validated.noise
    np.testing.assert_array_equal(back.d_model, validated.d_model)
    np.testing.assert_array_equal(back.rts.velocity, validated.rts.velocity)
    np.testing.assert_array_equal(back.simulation.z, validated.simulation.z)


def test_jerk_density_is_tuned_to_the_motion(data):
    m = data[0]
    q = tune_jerk_psd(m.t, m.d, 0.5e-3, 1e-4)
    assert q.shape == (2,) and np.all((1e-7 <= q) & (q <= 1e-4))


def test_outputs_and_no_overwrite(validated, tmp_path):
    files = write_outputs(validated, tmp_path)
    assert all(f.exists() for f in files)
    lines = files[0].read_text().splitlines()
    assert lines[1].startswith("actuator,signal,reference,unit,max_error,max_error_percent")
    assert len(lines) == 2 + len(validated.metrics)
    with pytest.raises(OutputExistsError, match="exists"):
        write_outputs(validated, tmp_path)


def test_cli_round_trip(tmp_path, monkeypatch, capsys):
    """synth -> identify -> validate through the command line's parser, in process
    (tests/commands.py; `python -m redyn` itself is run in tests/test_cli_*.py): each
    writes its files, and a second run refuses to replace them. One start: the
    multi-start fit itself is tests/test_identify.py's."""
    monkeypatch.chdir(tmp_path)
    assert run_command(["synth", "--out", "data.csv", "--seed", "1"]) == 0
    assert "true parameters" in capsys.readouterr().out and (tmp_path / "data.csv").exists()
    with pytest.raises(OutputExistsError, match="exists"):
        run_command(["synth", "--out", "data.csv"])

    assert run_command(["identify", "data.csv", "--out", "id", "--starts", "1"]) == 0
    identified = tmp_path / "id" / "forging_manipulator_identified.toml"
    for f in ("identification.csv", "identification.md"):
        assert (tmp_path / "id" / f).exists()
    assert identified.exists() and "lift.dead_volume_rod" in capsys.readouterr().out
    with pytest.raises(OutputExistsError, match="exists"):
        run_command(["identify", "data.csv", "--out", "id"])

    assert run_command(["validate", str(identified), "data.csv", "--out", "val"]) == 0
    for f in ("validation.csv", "validation_series.csv", "validation.png", "validation.svg"):
        assert (tmp_path / "val" / f).exists()
    assert "positions" in capsys.readouterr().out
