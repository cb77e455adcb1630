"""The MJCF payload body's name is unique by construction and ``describe_mjcf`` knows it
by the note ``to_mjcf`` writes, not by its name: before, links called ``payload``,
``payload_mass`` and ``payload_point`` made the export raise a bare StopIteration, and a
welded link called ``payload_frame`` was counted as the payload."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import redyn
from redyn.export.mjcf import describe_mjcf, to_mjcf
from redyn.io.load import model_path

DATA = Path(__file__).parent / "data"
# the palletizer's four links renamed to what the payload body used to be called
RENAME = {"lower": "payload", "crank": "payload_mass", "tie_rod": "payload_point",
          "upper": "payload_frame"}


def _renamed(tmp_path, source, names) -> redyn.Model:
    text = Path(source).read_text()
    for old, new in names.items():
        text = re.sub(rf'(?<=")({old})(?=")|(?<=\[links\.)({old})(?=\])', new, text)
    path = tmp_path / Path(source).name
    path.write_text(text)
    return redyn.load_model(path)


@pytest.fixture(scope="module")
def palletizer(tmp_path_factory):
    return _renamed(tmp_path_factory.mktemp("pl"), DATA / "palletizer.toml", RENAME)


def test_links_named_like_the_payload(palletizer):
    assert set(RENAME.values()) <= set(palletizer.mechanism.links)
    text = to_mjcf(palletizer)
    names = [b.get("name") for b in ET.fromstring(text).iter("body")]
    assert len(names) == len(set(names)) and "payload_2" in names
    assert "9 bodies (4 links and dyad bodies, 4 cylinder barrels and rods, the payload)" \
        in describe_mjcf(text)


def test_the_payload_body_carries_the_mass(palletizer):
    body = next(b for b in ET.fromstring(to_mjcf(palletizer)).iter("body")
                if b.get("name") == "payload_2")
    assert body.find("joint") is None
    assert float(body.find("inertial").get("mass")) == palletizer.mechanism.payload.mass


def test_a_welded_link_called_payload_frame_is_a_link(tmp_path):
    m = _renamed(tmp_path, model_path("excavator_arm"), {"bucket": "payload_frame"})
    assert m.mechanism.payload is None
    root = ET.fromstring(to_mjcf(m))
    frame = next(b for b in root.iter("body") if b.get("name") == "payload_frame")
    assert frame.find("joint") is None and frame.find("inertial") is not None
    text = describe_mjcf(to_mjcf(m))
    assert "the payload" not in text
    assert text == describe_mjcf(to_mjcf("excavator_arm")), text


def test_mujoco_agrees_with_the_renamed_palletizer(palletizer):
    pytest.importorskip("mujoco")
    import mujoco_runtime as mr

    mj, data = mr.load_mujoco(palletizer)
    q = np.array([c.lower + 0.4 * (c.upper - c.lower) for c in palletizer.mechanism.coordinates])
    qd, f = np.array([0.1, -0.2]), np.array([2e3, -1e3])
    ref = palletizer.forward_dynamics(q, qd, f)
    got = mr.forward_dynamics(palletizer, mj, data, q, qd, f)
    assert np.abs(got - ref).max() < 1e-6 * np.abs(ref).max(), (got, ref)
