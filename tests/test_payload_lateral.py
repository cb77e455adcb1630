"""``[payload] com = [x, y, z]`` on a slewing machine (issue 24 on issue 26's machines): z the
lateral offset along the front plane's normal, as a link's com_z. Read into
"payload.com_z", in the compiled dynamics (against the regressor and the run-time
parameter), validated with errors naming the file and field, written back by the model
writer and read again; refused on planar machines."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import redyn
from redyn.errors import ModelFileError
from redyn.identification.model_update import updated_model_text
from redyn.mechanics.inertial import inertial_parameters
from redyn.mechanics.regressor import random_states

SLEWING = Path(redyn.load_model("slewing_excavator").mechanism.source)
PLANAR = Path(redyn.load_model("excavator").mechanism.source)
OLD = "com = [0.700, 0.350]\nmass = 0.0"


def _variant(tmp_path, source: Path, payload: str, name: str = "m.toml") -> Path:
    text = source.read_text(encoding="utf-8")
    assert OLD in text
    path = tmp_path / name
    path.write_text(text.replace(OLD, payload), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def lateral(tmp_path_factory):
    path = _variant(tmp_path_factory.mktemp("lateral"), SLEWING,
                    "com = [0.700, 0.350, 0.250]\nmass = 1500.0")
    return redyn.load_model(str(path))


def test_the_lateral_offset_is_read_and_in_the_dynamics(lateral):
    """The file's z is "payload.com_z"; the compiled M q̈ + C q̇ + G of that file equal
    Y π of it and Y π of the plain file with payload.com_z = 0.25 m at run time, and differ
    from z = 0 (in the swing torque: the lateral com is seen by the slew)."""
    from redyn.plant.system import nominal_parameters
    got = inertial_parameters(lateral.mechanism)
    assert got["payload.com_z"] == 0.25 and got["payload.com_x"] == 0.7
    # the plant's nominal p: simulate's default and the FMU's start values
    assert nominal_parameters(lateral)["payload.com_z"] == 0.25
    plain = redyn.load_model("slewing_excavator")
    run_time = plain.inertial_vector({"payload.mass": 1500.0, "payload.com_z": 0.25})
    flat = plain.inertial_vector({"payload.mass": 1500.0})
    assert np.array_equal(lateral.inertial_vector(), run_time)
    for q, qd, qdd in zip(*random_states(lateral.mechanism, 4, seed=3)):
        M, Cqd, G = lateral.joint_space(q, qd)
        tau = M @ qdd + Cqd + G
        Y = plain.regressor(q, qd, qdd)
        assert np.max(np.abs(tau - Y @ run_time)) <= 1e-10 * np.max(np.abs(tau))
        assert abs((Y @ flat)[0] - tau[0]) > 1e-3 * np.max(np.abs(tau))


def test_a_lateral_payload_com_is_validated(tmp_path):
    bad = _variant(tmp_path, SLEWING, 'com = [0.7, 0.35, "left"]\nmass = 0.0', "bad.toml")
    with pytest.raises(ModelFileError, match=r"bad\.toml, field 'payload\.com\[2\]'"):
        redyn.load_model(str(bad))
    four = _variant(tmp_path, SLEWING, "com = [0.7, 0.35, 0.1, 0.2]\nmass = 0.0", "four.toml")
    with pytest.raises(ModelFileError, match=r"four\.toml, field 'payload\.com'.*\[x, y, z\]"):
        redyn.load_model(str(four))
    planar = _variant(tmp_path, PLANAR, "com = [0.7, 0.35, 0.1]\nmass = 0.0", "planar.toml")
    with pytest.raises(ModelFileError, match=r"planar\.toml, field 'payload\.com'.*slewing "):
        redyn.load_model(str(planar))


def test_the_writer_writes_the_lateral_offset(tmp_path):
    """"payload.com_z" written into com = [x, y] as its third element (was: refused, "its
    lateral offset cannot be written"), and into a point-placed payload as com = [x, y, z]."""
    model = redyn.load_model("slewing_excavator")
    current = inertial_parameters(model.mechanism)
    text = SLEWING.read_text(encoding="utf-8")
    new = updated_model_text(text, {"payload.com_z": -0.125, "payload.mass": 800.0},
                             current=current)
    path = tmp_path / "w.toml"
    path.write_text(new, encoding="utf-8")
    back = inertial_parameters(redyn.load_model(str(path)).mechanism)
    assert back["payload.com_z"] == -0.125 and back["payload.mass"] == 800.0
    assert back["payload.com_x"] == current["payload.com_x"]
    tip = text.replace(OLD, 'point = "tip"\nmass = 0.0')
    assert 'point = "tip"' in tip
    p2 = tmp_path / "tip.toml"
    p2.write_text(tip, encoding="utf-8")
    cur = inertial_parameters(redyn.load_model(str(p2)).mechanism)
    p3 = tmp_path / "tip_w.toml"
    p3.write_text(updated_model_text(tip, {"payload.com_z": 0.05}, current=cur),
                  encoding="utf-8")
    got = inertial_parameters(redyn.load_model(str(p3)).mechanism)
    assert got["payload.com_z"] == 0.05 and got["payload.com_x"] == cur["payload.com_x"]
