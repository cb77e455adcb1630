"""The MJCF export carries the ``[payload]`` (a point mass welded to its body): MuJoCo's
q̈ equals redyn's with a payload on a link of a parallelogram (tests/data/palletizer.toml),
on a dyad body (the excavator's bucket) and on a slewing front (out of the plane too);
``redyn export mjcf`` names it in its count, and a link called ``tie_rod`` is not counted
as a cylinder's rod."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")

import mujoco_runtime as mr  # noqa: E402

import redyn  # noqa: E402
from redyn.export.mjcf import describe_mjcf, to_mjcf  # noqa: E402
from redyn.io.load import model_path  # noqa: E402

DATA = Path(__file__).parent / "data"


def _with_payload(tmp_path, name, block):
    text = Path(model_path(name)).read_text()
    old = text[text.index("\n[payload]\n") + 1:]
    old = old[:old.index("\n\n")]
    path = tmp_path / f"{name}.toml"
    path.write_text(text.replace(old, block))
    return redyn.load_model(path)


def _agree(m, states=4, seed=5):
    mj, data = mr.load_mujoco(m)
    rng = np.random.default_rng(seed)
    lo = np.array([c.lower for c in m.mechanism.coordinates])
    hi = np.array([c.upper for c in m.mechanism.coordinates])
    for _ in range(states):
        q = lo + (hi - lo) * rng.uniform(0.2, 0.8, m.n)
        qd, f = rng.normal(0, 0.2, m.n), rng.normal(0, 3e3, len(m.actuator_names))
        ref = m.forward_dynamics(q, qd, f)
        got = mr.forward_dynamics(m, mj, data, q, qd, f)
        assert np.abs(got - ref).max() < 1e-6 * np.abs(ref).max(), (got, ref)


def test_a_payload_on_a_parallelogram_link():
    m = redyn.load_model(DATA / "palletizer.toml")
    assert m.mechanism.payload.mass == 200.0
    _agree(m)
    text = describe_mjcf(to_mjcf(m))
    assert "9 bodies (4 links and dyad bodies, 4 cylinder barrels and rods, the payload)" \
        in text, text


def test_a_payload_on_a_dyad_body(tmp_path):
    m = _with_payload(tmp_path, "excavator",
                      '[payload]\nbody = "bucket"\ncom = [0.700, 0.350]\nmass = 800.0')
    _agree(m)


def test_a_payload_on_a_slewing_front_off_its_plane(tmp_path):
    m = _with_payload(tmp_path, "slewing_excavator",
                      '[payload]\nbody = "bucket"\ncom = [0.700, 0.350, 0.2]\nmass = 800.0')
    _agree(m, states=3)
