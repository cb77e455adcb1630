"""``redyn.weigh(parameters=)`` and ``redyn weigh --param``: the run-time parameters the
record's machine has (as ``simulate(parameters=)``) — a rack's pinion radius in the swing's
lever, the empty machine's inertial parameters. Before, weigh had no ``parameters`` and
used the model file's. tests/data/slewing_rack.toml, a record synthesized on the changed
machine (the radius 0.31 m for the file's 0.25 m, the bucket 150 kg heavier)."""

from __future__ import annotations

from pathlib import Path

import pytest

import redyn
from redyn.cli.app import main
from redyn.errors import InputError
from redyn.identification.synth import synthesize
from redyn.identification.weigh import weigh
from redyn.io.measurement import write_measurement
from redyn.plant.system import nominal_parameters

pytestmark = pytest.mark.usefixtures("shared_cache")   # tests/conftest.py

RACK = Path(__file__).parent / "data" / "slewing_rack.toml"
PAYLOAD = 1500.0


@pytest.fixture(scope="module")
def rig():
    model = redyn.load_model(RACK)
    bucket = nominal_parameters(model)["links.bucket.mass"]
    changed = {"swing.pinion_radius": 0.31, "links.bucket.mass": bucket + 150.0}
    record, _ = synthesize(model, seed=3, perturbation=0.0, position_noise=2e-4,
                           quantization=0.0, pressure_noise=5e4, initial_rod_pressure=8e6,
                           parameters=changed, payload=PAYLOAD, duration=8.0)
    return model, changed, record, weigh(model, record, parameters=changed), weigh(model, record)


def test_the_payload_is_recovered_with_the_machines_parameters(rig):
    _, _, _, given, plain = rig
    assert abs(given.mass - PAYLOAD) <= 2 * given.std_error, (given.mass, given.std_error)
    assert abs(plain.mass - PAYLOAD) > 2 * plain.std_error, (plain.mass, plain.std_error)


def test_the_rack_lever_takes_the_run_time_radius(rig):
    """The swing's torque r (A1 p1 − A2 p2) with the record's r: its residual halves and its
    fitted viscous friction is positive (with the file's r it came out negative)."""
    model, _, _, given, plain = rig
    i = model.actuator_names.index("swing")
    assert given.residual_rms[i] < 0.6 * plain.residual_rms[i]
    assert given.friction["swing.viscous_friction"] > 0 > plain.friction[
        "swing.viscous_friction"]


def test_parameters_are_checked_as_simulate_checks_them(rig):
    model, _, record, _, _ = rig
    for bad, words in [({"swing.pinion_radius": 0.0}, "swing.pinion_radius"),
                       ({"links.bucket.mass": 0.0}, "links.bucket.mass"),
                       ({"no.such": 1.0}, "unknown parameter 'no.such'")]:
        with pytest.raises(InputError, match=words):
            weigh(model, record, parameters=bad)


def test_cli_weigh_param(rig, tmp_path, capsys):
    model, changed, record, given, _ = rig
    data = write_measurement(tmp_path / "record.csv", record)
    argv = ["weigh", str(data), "--model", str(RACK), "--out", str(tmp_path / "o")]
    assert main(argv + [f"--param={k}={v!r}" for k, v in changed.items()]) == 0
    assert f"{given.mass:.1f} kg" in capsys.readouterr().out
    assert main(argv + ["--param", "swing.pinion_radius=x", "--force"]) == 2
    assert "--param needs NAME=NUMBER" in capsys.readouterr().err
