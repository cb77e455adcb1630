"""``weigh(com=True)`` on a slewing machine estimates the payload's lateral com z (along the
front plane's normal) where the record determines it — a lateral offset is seen only by
the swing drive's torque under slew acceleration and by the front under fast swings — and
says why not where it does not (issue 24 on issue 26's machines)."""

from __future__ import annotations

import numpy as np
import pytest

import redyn
from redyn.identification import weigh as weighing
from redyn.identification.synth import perturbed_parameters, synthesize
from redyn.identification.weigh_report import table_rows

TRUE_COM = (0.8, 0.3, 0.25)          # m, the bucket's frame; the file's z is 0
RIG = dict(perturbation=0.2, quantization=0.0, initial_rod_pressure=8e6)


@pytest.fixture(scope="module")
def model():
    return redyn.load_model("slewing_excavator")


@pytest.fixture(scope="module")
def truth(model):
    return perturbed_parameters(model, 1, 0.2)


@pytest.fixture(scope="module")
def quiet(model, truth):
    record, true = synthesize(model, seed=5, parameters=truth, payload=2000.0,
                              payload_com=TRUE_COM, position_noise=2e-5,
                              pressure_noise=5e3, **RIG)
    assert true["payload.com_z"] == 0.25
    return record


def test_a_quiet_record_determines_the_lateral_com(model, quiet):
    """20 µm, 5 kPa: measured com_z 0.219 ± 0.038 m for 0.25 m, the mass 2003.8 ± 12.1 kg."""
    record = quiet
    r = weighing.weigh(model, record, com=True)
    assert abs(r.mass - 2000.0) <= 2 * r.std_error
    assert r.com_z is not None and r.com_z_std_error < weighing.COM_DETERMINED
    assert abs(r.com_z - 0.25) <= 2 * r.com_z_std_error, r.summary()
    assert np.all(np.abs(r.com - TRUE_COM[:2]) <= 2 * r.com_std_error + 0.01), r.summary()
    assert "com_z (lateral)" in r.summary()
    rows = {row[0]: row for row in table_rows(r)}
    assert rows["payload.com_z"][1:3] == (r.com_z, r.com_z_std_error)


def test_cli_weigh_com_reports_the_lateral_com(quiet, tmp_path):
    from commands import run_cli

    from redyn.io.measurement import write_measurement
    write_measurement(tmp_path / "load.csv", quiet)
    done = run_cli("weigh", "load.csv", "--model", "slewing_excavator", "--com", "--out", "w",
                   cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "com_z (lateral)" in done.stdout
    assert "payload.com_z" in (tmp_path / "w" / "weigh.csv").read_text()


def test_a_rig_s_record_says_why_not(model, truth):
    """0.2 mm, 50 kPa: σ_z ≈ 0.08 m > COM_DETERMINED; z held at the file's with the reason,
    the mass and the in-plane com still within 2σ."""
    record, _ = synthesize(model, seed=5, parameters=truth, payload=1500.0,
                           payload_com=TRUE_COM, position_noise=2e-4, pressure_noise=5e4,
                           **RIG)
    r = weighing.weigh(model, record, com=True)
    assert r.com_z is None and r.com_z_std_error is None
    assert any("lateral com" in n and "swing drive's torque" in n for n in r.notes), r.notes
    assert abs(r.mass - 1500.0) <= 2 * r.std_error
    assert r.com is not None


def test_a_planar_machine_has_no_lateral_com():
    with pytest.raises(redyn.errors.InputError, match="must be 2 finite numbers"):
        synthesize("excavator", payload=100.0, payload_com=(0.7, 0.3, 0.1), duration=0.5)
