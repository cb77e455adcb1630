"""Payload weighing on the excavator's digging cycle (issue 24), end to end on the
synthetic rig: several payloads and machines (seeds), the rig's sensors at 0.2 mm and
50 kPa, its friction (and dead volumes, leakage) 20 % off the model file's. Target: within
0.5 % of a full-scale payload (2 t of soil in its ~1 m³ bucket) during motion, and the
reported standard error honest: the error within 2σ."""

from __future__ import annotations

import numpy as np
import pytest

import redyn
from redyn.errors import InputError, MeasurementError
from redyn.identification.synth import perturbed_parameters, synthesize
from redyn.identification.weigh import weigh
from redyn.identification.weigh_report import output_paths, write_outputs
from redyn.io.measurement import write_measurement

from commands import run_cli

FULL_SCALE = 2000.0          # kg
RIG = dict(perturbation=0.2, position_noise=2e-4, quantization=0.0, pressure_noise=5e4,
           initial_rod_pressure=8e6)


@pytest.fixture(scope="module")
def excavator():
    return redyn.load_model("excavator")


@pytest.fixture(scope="module")
def rigs(excavator):
    """{machine seed: (its true parameters, a tare record)}."""
    out = {}
    for machine in (1, 2, 3):
        truth = perturbed_parameters(excavator, machine, 0.2)
        out[machine] = truth, synthesize(excavator, seed=100 + machine, parameters=truth, **RIG)[0]
    return out


@pytest.fixture(scope="module")
def weighings(excavator, rigs):
    """(payload, result) of every machine and payload, weighed with and without tare."""
    out = []
    for machine, (truth, tare) in rigs.items():
        for payload in (0.0, 700.0, 1400.0, 2000.0):
            record, _ = synthesize(excavator, seed=10 * machine + int(payload) % 7,
                                   parameters=truth, payload=payload, **RIG)
            out += [(payload, weigh(excavator, record)), (payload, weigh(excavator, record, tare))]
    return out


def test_weighing_within_half_a_percent_of_full_scale(weighings):
    errors = np.array([r.mass - payload for payload, r in weighings])
    assert np.max(np.abs(errors)) <= 0.005 * FULL_SCALE, errors
    for payload, r in weighings:
        assert 0 < r.std_error < 0.005 * FULL_SCALE and r.std_error >= r.std_statistical
        assert r.samples > 0.3 * r.total_samples and np.any(np.isfinite(r.mass_running))


def test_the_standard_error_is_honest(weighings):
    """The errors in units of the reported σ: within 2σ (24 of 24 when measured), none
    beyond 3σ, their RMS near 1 (0.71 without tare, 1.19 with; 1 is ideal)."""
    z = np.array([(r.mass - payload) / r.std_error for payload, r in weighings])
    assert np.mean(np.abs(z) <= 2) >= 0.9, z
    assert np.max(np.abs(z)) <= 3, z
    assert np.sqrt(np.mean(z ** 2)) <= 1.5, z


def test_com_where_the_record_determines_it(excavator, rigs):
    truth, _ = rigs[1]
    record, _ = synthesize(excavator, seed=5, parameters=truth, payload=1500.0,
                           payload_com=(0.8, 0.3), **RIG)
    r = weigh(excavator, record, com=True)
    assert abs(r.mass - 1500.0) <= 2 * r.std_error + 1e-9
    assert r.com is not None
    assert np.all(np.abs(r.com - [0.8, 0.3]) <= 2 * r.com_std_error + 0.01), r.summary()
    empty, _ = synthesize(excavator, seed=6, parameters=truth, payload=0.0, **RIG)
    r0 = weigh(excavator, empty, com=True)      # no payload: no com to find
    assert r0.com is None and any("com" in n for n in r0.notes)


def test_report_and_cli(excavator, rigs, tmp_path):
    truth, tare = rigs[1]
    record, _ = synthesize(excavator, seed=2, parameters=truth, payload=900.0, **RIG)
    write_measurement(tmp_path / "load.csv", record)
    write_measurement(tmp_path / "tare.csv", tare)
    r = weigh(excavator, record, tare)
    paths = write_outputs(r, tmp_path / "lib", truth=900.0)
    assert [p.name for p in paths] == ["weigh.csv", "weigh_series.csv", "weigh.png", "weigh.svg"]
    table = (tmp_path / "lib" / "weigh.csv").read_text()
    assert "payload.mass," in table and "boom.coulomb_friction" in table
    with pytest.raises(FileExistsError):
        write_outputs(r, tmp_path / "lib")
    done = run_cli("weigh", "load.csv", "--tare", "tare.csv", "--out", "cli", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "payload on 'bucket'" in done.stdout and "tared" in done.stdout
    assert all(p.exists() for p in output_paths(tmp_path / "cli"))
    again = run_cli("weigh", "load.csv", "--out", "cli", cwd=tmp_path)
    assert again.returncode == 2 and "Traceback" not in again.stderr


def test_bad_input(excavator, tmp_path):
    m, _ = synthesize(excavator, seed=1, pressure_noise=None, duration=2.0, **{
        k: v for k, v in RIG.items() if k != "pressure_noise"})
    with pytest.raises(MeasurementError, match="pressures"):
        weigh(excavator, m)
    write_measurement(tmp_path / "nopressure.csv", m)
    done = run_cli("weigh", "nopressure.csv", "--out", "o", cwd=tmp_path)
    assert done.returncode == 2 and "pressures" in done.stderr and "Traceback" not in done.stderr
    with pytest.raises(InputError, match="payload"):
        weigh("forging_manipulator", m)
    with pytest.raises(InputError, match="payload"):
        synthesize("forging_manipulator", payload=100.0, duration=1.0)
    with pytest.raises(InputError, match="payload"):
        synthesize(excavator, payload=-5.0, duration=1.0)
    short, _ = synthesize(excavator, duration=0.3, payload=100.0, **RIG)
    with pytest.raises(MeasurementError, match="samples"):
        weigh(excavator, short)
    with pytest.raises(InputError, match="window"):
        weigh(excavator, short, window=float("nan"))
