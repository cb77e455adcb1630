"""Payload weighing on the slewing excavator's trench-and-swing cycle (issue 24 on issue 26's
machines): dig, swing 90°, dump, swing back, on the synthetic rig (0.2 mm / 50 kPa, friction
and the other hydraulic parameters 20 % off the file's), the swing motor's pressures among
the record's. Target: within 0.5 % of a 2 t full-scale payload, errors within 2σ."""

from __future__ import annotations

import numpy as np
import pytest

import redyn
from redyn.errors import InputError
from redyn.identification import weigh as weighing
from redyn.identification import weigh_record as samples
from redyn.identification.synth import perturbed_parameters, synthesize
from redyn.io.measurement import write_measurement

from commands import run_cli

FULL_SCALE = 2000.0
RIG = dict(perturbation=0.2, position_noise=2e-4, quantization=0.0, pressure_noise=5e4,
           initial_rod_pressure=8e6)
PAYLOADS = (0.0, 1000.0, 2000.0)


@pytest.fixture(scope="module")
def model():
    return redyn.load_model("slewing_excavator")


@pytest.fixture(scope="module")
def truths(model):
    return {machine: perturbed_parameters(model, machine, 0.2) for machine in (1, 2)}


@pytest.fixture(scope="module")
def records(model, truths):
    """{(machine, payload): record}, and machine 1's tare (payload None)."""
    out = {(1, None): synthesize(model, seed=101, parameters=truths[1], **RIG)[0]}
    for machine, truth in truths.items():
        for payload in PAYLOADS:
            out[machine, payload] = synthesize(model, seed=10 * machine + int(payload) % 7,
                                               parameters=truth, payload=payload, **RIG)[0]
    return out


@pytest.fixture(scope="module")
def weighings(model, records):
    out = []
    for (machine, payload), record in records.items():
        if payload is None:
            continue
        out.append((payload, weighing.weigh(model, record)))
        if machine == 1:
            out.append((payload, weighing.weigh(model, record, records[1, None])))
    return out


def test_within_half_a_percent_of_full_scale(weighings):
    """Measured: errors within 6.0 kg (0.3 %), σ 4.3-18.0 kg (the statistical error and
    the method's spread over the filter windows, about equal)."""
    errors = np.array([r.mass - payload for payload, r in weighings])
    assert np.max(np.abs(errors)) <= 0.005 * FULL_SCALE, errors
    for _, r in weighings:
        assert 0 < r.std_error < 0.015 * FULL_SCALE and r.std_error >= r.std_statistical
        assert r.samples > 0.3 * r.total_samples


def test_the_standard_error_is_honest(weighings):
    z = np.array([(r.mass - payload) / r.std_error for payload, r in weighings])
    assert np.mean(np.abs(z) <= 2) >= 0.85, z
    assert np.max(np.abs(z)) <= 3, z


def test_the_swing_drive_is_weighed_while_its_brake_is_released(model, records, truths):
    """The swing motor's torque η a (p_A − p_B) is an equation while the swing is commanded
    (the brake released) and only then; its friction is fitted from it."""
    record = records[1, 1000.0]
    rec = samples.record(model, record, weighing.DEFAULT_WINDOW,
                         weighing.DEFAULT_STROKE_MARGIN)
    swing = rec.rows[:, 0]
    assert 0.05 * len(swing) < swing.sum() < 0.6 * len(swing)
    assert rec.rows[:, 1:].all()
    t_on = rec.t[swing]                      # commanded over 3-5 s and 9-11 s
    assert np.all(((t_on > 3.0) & (t_on < 5.0)) | ((t_on > 9.0) & (t_on < 11.0)))
    held = samples.brake_holds(model.mechanism, "swing", record.u[:, 0])
    assert held[record.t < 2.9].all() and not held[(record.t > 3.2) & (record.t < 4.8)].any()
    # the swing's torque balances the spatial dynamics (the front's motion included)
    A1, A2 = samples.areas(model.mechanism, record.d)
    hyd = model.mechanism.actuators["swing"].hydraulics
    assert A1[0, 0] == pytest.approx(hyd.extra["gear_ratio"] * hyd.extra["displacement"]
                                  / (2 * np.pi))


def test_com_where_the_record_determines_it(model, truths):
    record, _ = synthesize(model, seed=5, parameters=truths[1], payload=1500.0,
                           payload_com=(0.8, 0.3), **RIG)
    r = weighing.weigh(model, record, com=True)
    assert abs(r.mass - 1500.0) <= 2 * r.std_error + 1e-9
    assert r.com is not None
    assert np.all(np.abs(r.com - [0.8, 0.3]) <= 2 * r.com_std_error + 0.01), r.summary()


def test_cli(model, records, tmp_path):
    write_measurement(tmp_path / "load.csv", records[1, 1000.0])
    write_measurement(tmp_path / "tare.csv", records[1, None])
    done = run_cli("weigh", "load.csv", "--model", "slewing_excavator", "--tare", "tare.csv",
                   "--out", "cli", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "payload on 'bucket' of slewing_excavator" in done.stdout and "tared" in done.stdout
    assert "swing.coulomb_friction" in (tmp_path / "cli" / "weigh.csv").read_text()


def test_a_record_of_another_machine_is_refused(model, records):
    with pytest.raises(redyn.errors.MeasurementError, match="cylinders"):
        weighing.weigh("excavator", records[1, 1000.0])
    with pytest.raises(InputError, match="payload"):
        weighing.weigh("forging_manipulator", records[1, 1000.0])
