"""Slewing machines in the model file (issue 26): [slew], [front_plane], the carriage's 3-D
points, 3-D body data; each defect a ModelFileError naming the file and the field, and
clear messages where a spatial feature is written where it is not supported."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest
from commands import run_cli
from test_modelfile import expect_error, mutate, write

import redyn

SLEWING = (resources.files("redyn.models") / "slewing_excavator.toml").read_text()
EXCAVATOR = (resources.files("redyn.models") / "excavator.toml").read_text()
BOOM_INERTIA = "inertia = [[360.0, 150.0, -12.0], [150.0, 4960.0, 5.0], [-12.0, 5.0, 5200.0]]"

# (id, old text, new text, field, words)
BAD = [
    ("pin off the plane", "A = [0.604, -0.30, 0.617]", "A = [0.604, -0.25, 0.617]",
     "links.carriage.points.A", ("front plane does not contain", "0.05 m off")),
    ("slew axis zero", "axis = [0.0, 0.0, 1.0]          # the slew axis: vertical",
     "axis = [0.0, 0.0, 0.0]", "slew.axis", ("zero length",)),
    ("plane axis zero", "axis_z = [0.0, 0.0, 1.0]", "axis_z = [0.0, 0.0, 0.0]",
     "front_plane.axis_z", ("zero length",)),
    ("plane axes oblique", "axis_z = [0.0, 0.0, 1.0]", "axis_z = [0.2, 0.0, 1.0]",
     "front_plane.axis_z", ("perpendicular",)),
    ("not symmetric", BOOM_INERTIA,
     "inertia = [[360.0, 150.0, -12.0], [151.0, 4960.0, 5.0], [-12.0, 5.0, 5200.0]]",
     "links.boom.inertia", ("not symmetric", "[0][1] = 150", "[1][0] = 151")),
    ("not positive definite", BOOM_INERTIA,
     "inertia = [[-360.0, 150.0, -12.0], [150.0, 4960.0, 5.0], [-12.0, 5.0, 5200.0]]",
     "links.boom.inertia", ("not positive definite",)),
    ("triangle inequality", BOOM_INERTIA,
     "inertia = [[360.0, 0.0, 0.0], [0.0, 400.0, 0.0], [0.0, 0.0, 5200.0]]",
     "links.boom.inertia", ("triangle inequality", "360 + 400 < 5200")),
    ("carriage tensor", "inertia = [[12410.0, -900.0, 1800.0]", "inertia = [[12410.0, -900.0]",
     "links.carriage.inertia[0]", ("3 numbers",)),
    ("not a tensor", BOOM_INERTIA, 'inertia = [1.0, 2.0, 3.0]', "links.boom.inertia",
     ("3 x 3 inertia tensor",)),
    ("3-D point of a front link", "C = [5.700, 0.0], B", "C = [5.700, 0.0, 0.1], B",
     "links.boom.points.C", ("lie in its plane", "carriage of a slewing base")),
    ("front pinned to the ground", '["carriage", "O", "boom", "O"]', '["ground", "O", "boom", "O"]',
     "topology.revolute[0]", ("carried by the carriage",)),
    ("cylinder on the ground", 'base = { body = "carriage", point = "A" }',
     'base = { body = "ground", point = "A" }', "actuators.boom.base.body",
     ("carried by the carriage",)),
    ("unknown carriage point", '["carriage", "O", "boom", "O"]', '["carriage", "Q", "boom", "O"]',
     "topology.revolute[0]", ("no point 'Q'",)),
    ("no swing drive", SLEWING[SLEWING.index("[actuators.swing]"):
                               SLEWING.index("[actuators.boom]")], "", "actuators",
     ("exactly one swing drive",)),
    ("swing kind", 'kind = "swing"', 'kind = "slew"', "actuators.swing.kind", ('"swing"',)),
    ("slew coordinate with a pin", 'description = "slew angle',
     'pin = ["ground", "carriage"]\ndescription = "slew angle', "coordinates.psi.pin",
     ("coordinate of [slew]",)),
    ("unknown slew coordinate", 'coordinate = "psi"', 'coordinate = "phi"', "slew.coordinate",
     ("unknown coordinate 'phi'",)),
    ("no carriage table", 'carriage = "carriage"\npoint', 'carriage = "upper"\npoint',
     "slew.carriage", ("no link 'upper'",)),
]


@pytest.mark.parametrize("old,new,field,words", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_slewing_files(tmp_path, old, new, field, words):
    expect_error(write(tmp_path, mutate(SLEWING, old, new)), field, *words)


def test_spatial_features_in_a_planar_file(tmp_path):
    """A planar machine: a 3-D fixed point, a front plane without a slew, a swing drive
    without a slewing base — each says what 3-D needs, not "expected a list of 2 numbers"."""
    bad = mutate(EXCAVATOR, "O = [0.0, 0.0]                  # boom foot pin",
                 "O = [0.0, 0.0, 0.0]")
    expect_error(write(tmp_path, bad), "points.O", "slewing machine", "[slew]")
    bad = EXCAVATOR + "\n[front_plane]\norigin = [0.0, 0.0, 0.0]\n"
    expect_error(write(tmp_path, bad, "b.toml"), "front_plane", "[slew]")
    bad = EXCAVATOR + '\n[actuators.swing]\nkind = "swing"\n'
    expect_error(write(tmp_path, bad, "c.toml"), "actuators.swing.kind", "[slew]")


def test_planar_machines_may_carry_3d_body_data(tmp_path):
    """A lateral com offset and a full tensor change nothing in planar motion: the planar
    excavator with the slewing one's 3-D data has the same M, C q̇, G."""
    text = mutate(EXCAVATOR, "com = [2.750, 0.420]", "com = [2.750, 0.420, 0.030]")
    text = mutate(text, "inertia = 5200.0", BOOM_INERTIA)
    a, b = redyn.load_model("excavator"), redyn.load_model(str(write(tmp_path, text)))
    q, qd = a.mechanism.q_reference + 0.1, np.array([0.3, -0.2, 0.4])
    for x, y in zip(a.joint_space(q, qd), b.joint_space(q, qd)):
        np.testing.assert_allclose(x, y, rtol=1e-13, atol=1e-9)


def test_cli_model_show_and_bad_file(tmp_path):
    done = run_cli("model", "show", "slewing_excavator", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "psi" in done.stdout and "swing" in done.stdout
    path = write(tmp_path, mutate(SLEWING, BOOM_INERTIA,
                                  "inertia = [[-360.0, 150.0, -12.0], [150.0, 4960.0, 5.0], "
                                  "[-12.0, 5.0, 5200.0]]"))
    done = run_cli("model", "show", str(path), cwd=tmp_path)
    assert done.returncode == 2
    assert "links.boom.inertia" in done.stderr and "Traceback" not in done.stderr
