"""A slider coordinate on a slewing machine (the merge of branches sliders and spatial):
the loader crane's front, telescopic extension included, carried by a slewing carriage.
With the swing at rest about a vertical axis, the front's M, C q̇ and G are the planar
crane's (its bodies planar: no lateral offsets or tensors); the slider keeps its unit m,
its prismatic joint, and a guide on the carriage becomes the front plane's ground."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import redyn
from redyn.errors import ModelFileError

CRANE = Path(redyn.__file__).parent / "models" / "loader_crane.toml"

SLEW = '''
[slew]
coordinate = "psi"
carriage = "carriage"
point = [0.0, 0.0, 0.0]
axis = [0.0, 0.0, 1.0]

[front_plane]
origin = [0.4, 0.2, 2.0]
axis_y = [1.0, 0.0, 0.0]
axis_z = [0.0, 0.0, 1.0]

[links.carriage]
points = { S = [0.0, 0.0, 0.0], O = [0.4, 0.2, 2.0], A = [1.05, 0.2, -0.35] }
mass = 3000.0
com = [-0.3, 0.0, 0.8]
inertia = [[2500.0, 0.0, 0.0], [0.0, 2600.0, 0.0], [0.0, 0.0, 3000.0]]
'''

SWING = '''
[actuators.swing]
kind = "swing"
displacement = "80 cm^3"
gear_ratio = 120.0
dead_volume_cap = "1.0 L"
dead_volume_rod = "1.0 L"
leakage = 1.0e-12
coulomb_friction = "1 kN m"
viscous_friction = "5 kN m s/rad"

[actuators.swing.valve]
kind = "4/3"
valve_gain = 0.1
discharge_coefficient = 0.65
PA = { area = "8 mm^2", overlap = 0.02 }
AT = { area = "8 mm^2", overlap = 0.02 }
PB = { area = "8 mm^2", overlap = 0.02 }
BT = { area = "8 mm^2", overlap = 0.02 }
'''


def _slewing_crane(text: str) -> str:
    head, tail = text.split("[coordinates.theta1]", 1)
    text = (head + '[coordinates.psi]\ndescription = "slew"\nreference = 10.0\n'
            'range = [-180.0, 180.0]\n\n[coordinates.theta1]' + tail)
    text = text.replace('pin = ["ground", "main"]', 'pin = ["carriage", "main"]')
    text = text.replace('["ground", "O", "main", "O"]', '["carriage", "O", "main", "O"]')
    text = text.replace('base = { body = "ground", point = "A" }',
                        'base = { body = "carriage", point = "A" }')
    text = text.replace('[points]\nO = [0.0, 0.0]', '[links.carriage_x]\npoints = {}')
    head, tail = text.split("[links.carriage_x]", 1)
    tail = tail.split("\n\n", 1)[1]
    text = head + tail
    text = text.replace("[topology]", SLEW.strip() + "\n\n[topology]")
    text = text.replace("[actuators.main]", SWING.strip() + "\n\n[actuators.main]")
    return text.replace("initial = { theta1", "initial = { psi = 10.0, theta1")


@pytest.fixture(scope="module")
def machines(tmp_path_factory):
    path = tmp_path_factory.mktemp("slewing_crane") / "slewing_crane.toml"
    path.write_text(_slewing_crane(CRANE.read_text(encoding="utf-8")), encoding="utf-8")
    return redyn.load_model(str(path)), redyn.load_model("loader_crane"), path


def test_the_front_is_the_planar_crane(machines):
    slewing, planar, _ = machines
    assert slewing.mechanism.slew is not None
    assert [c.unit for c in slewing.mechanism.coordinates] == ["rad", "rad", "rad", "m"]
    rng = np.random.default_rng(7)
    for _ in range(3):
        qf = np.array([rng.uniform(c.lower, c.upper) for c in planar.mechanism.coordinates])
        qdf = rng.normal(size=3)
        q, qd = np.r_[rng.uniform(-3, 3), qf], np.r_[0.0, qdf]
        M, C, G = slewing.joint_space(q, qd)
        M0, C0, G0 = planar.joint_space(qf, qdf)
        assert np.allclose(np.asarray(M)[1:, 1:], M0, rtol=1e-12, atol=1e-9)
        assert np.allclose(np.ravel(C)[1:], np.ravel(C0), rtol=1e-10, atol=1e-8)
        assert np.allclose(np.ravel(G)[1:], np.ravel(G0), rtol=1e-12, atol=1e-8)
        assert np.ravel(G)[0] == pytest.approx(0.0, abs=1e-8)   # a vertical slew axis
        d = slewing.kinematics(q)[0]
        assert d[0] == pytest.approx(q[0]) and np.allclose(d[1:], planar.kinematics(qf)[0])


def test_a_slider_of_the_front_on_the_ground_is_refused(machines, tmp_path):
    _, _, path = machines
    text = path.read_text(encoding="utf-8").replace(
        '{ guide = ["outer", "C", "T"], slider = ["extension", "P"], length = 2.0 }',
        '{ guide = ["ground", "O", "A"], slider = ["extension", "P"] }')
    bad = tmp_path / "bad.toml"
    bad.write_text(text, encoding="utf-8")
    with pytest.raises(ModelFileError, match="prismatic joint slides a link of the front"):
        redyn.load_model(str(bad))
