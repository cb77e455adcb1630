"""The MJCF export of machines with massless parts and four-bars (issue 22): MuJoCo loads
a file whose cylinders have no mass (each massless part written with MASSLESS_MASS, said
in the file), its accelerations are redyn's, and ``redyn export mjcf`` counts the bodies
and closed loops that the XML holds."""

from __future__ import annotations

import re

import numpy as np
import pytest

pytest.importorskip("mujoco")

import mujoco_runtime as mr  # noqa: E402
from commands import run_cli  # noqa: E402

import redyn  # noqa: E402
from redyn.export.mjcf import MASSLESS_MASS, to_mjcf  # noqa: E402


@pytest.mark.parametrize("name", ["double_rod_crane", "crane_circuit"])
def test_massless_cylinders_load_and_keep_the_dynamics(name):
    from matrix_cells import model
    m = model(name)
    text = to_mjcf(m)
    assert f"massless parts written with {MASSLESS_MASS:g} kg" in text
    mj, data = mr.load_mujoco(m)          # MuJoCo refused these before (mjMINVAL)
    rng = np.random.default_rng(3)
    lo = np.array([c.lower for c in m.mechanism.coordinates])
    hi = np.array([c.upper for c in m.mechanism.coordinates])
    for _ in range(5):
        q = lo + (hi - lo) * rng.uniform(0.1, 0.9, m.n)
        qd, f = rng.normal(0, 0.3, m.n), rng.normal(0, 3e3, len(m.actuator_names))
        ref = m.forward_dynamics(q, qd, f)
        got = mr.forward_dynamics(m, mj, data, q, qd, f)
        assert np.abs(got - ref).max() < 1e-7 * np.abs(ref).max(), (got, ref)


@pytest.mark.parametrize("name", ["knuckle_crane", "excavator", "forging_manipulator",
                                  "double_rod_crane"])
def test_cli_counts_what_the_xml_holds(tmp_path, name):
    out = tmp_path / "m.xml"
    r = run_cli("export", "mjcf", name, "--out", str(out), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    xml = out.read_text()
    bodies = len(re.findall(r"<body ", xml))
    connects = re.findall(r'<connect name="([^"]+)"', xml)
    dyads = sum(c.endswith("_inner") for c in connects)
    assert f"{bodies} bodies" in r.stdout
    assert f"{len(connects)} closed loop(s)" in r.stdout and f"{dyads} dyad" in r.stdout
    if name == "knuckle_crane":       # main, outer, load, rocker, coupler + 2 cylinders
        assert bodies == 9 and dyads == 1, r.stdout   # was "4 links, 0 loop(s)"
