"""``redyn control-demo`` on a machine other than the paper's (it asked every machine for
the forging manipulator's cylinders 'lift' and 'horizontal' and exited 2): its default
motion strokes each cylinder from the experiment's start, ``--reference`` replaces it, and
on the paper's machine the motion is still ``DEMANDING``. And two messages a new user met:
a reference named after a coordinate, a unit of the wrong kind ("expected a area")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from commands import run_cli

import redyn
from redyn.control.demo import DEMANDING, demanding_reference
from redyn.control.trajectory import trajectory
from redyn.errors import InputError
from redyn.io.units import to_si
from redyn.plant.inputs import ExpressionInput

PALLETIZER = Path(__file__).parent / "data" / "palletizer.toml"


def test_the_paper_machine_keeps_its_motion():
    assert demanding_reference(redyn.load_model("forging_manipulator")) == DEMANDING


def test_another_machine_strokes_each_cylinder_from_its_start_inside_the_stroke():
    m = redyn.load_model(PALLETIZER)
    ref = demanding_reference(m)
    assert set(ref) == {"lift", "tilt"}
    d0 = m.kinematics(m.mechanism.experiment.initial_q)[0]
    t = np.linspace(0, 6, 601)
    for k, (name, act) in enumerate(m.mechanism.actuators.items()):
        d = ExpressionInput.parse(ref[name]).evaluate(t)
        assert abs(d[0] - d0[k]) < 1e-12
        assert 0.039 < np.ptp(d) <= 0.04 + 1e-12
        assert d.min() > act.s_min and d.max() < act.s_min + act.stroke


def test_control_demo_runs_on_a_users_machine(tmp_path):
    r = run_cli("control-demo", str(PALLETIZER), "--duration", "1.5", "--out", "demo",
                cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    rows = [line.split("|")[1:-1] for line in r.stdout.splitlines()
            if line.startswith("| pi") or line.startswith("| model-based")]
    assert [(c.strip(), a.strip()) for c, a, *_ in rows] == [
        ("pi", "lift"), ("pi", "tilt"), ("model-based", "lift"), ("model-based", "tilt")]
    err = {(c.strip(), a.strip()): float(mx) for c, a, mx, _ in rows}
    for a in ("lift", "tilt"):          # the paper's claim, on this machine too
        assert err[("model-based", a)] < err[("pi", a)] < 20.0
    assert (tmp_path / "demo" / "tracking.csv").exists()
    bad = run_cli("control-demo", str(PALLETIZER), "--reference", "lft=1.06", "--duration",
                  "0.5", "--out", "demo2", cwd=tmp_path)
    assert bad.returncode == 2 and "the cylinders of 'palletizer' are lift, tilt" in bad.stderr
    assert "Traceback" not in bad.stderr


def test_a_reference_named_after_a_coordinate_says_what_a_reference_is():
    m = redyn.load_model(PALLETIZER)
    with pytest.raises(InputError, match=r"'theta1' is a coordinate: a reference is a "
                       r"cylinder's length in m"):
        trajectory(m, {"theta1": "1.3"})


def test_a_unit_of_the_wrong_kind_reads_as_english():
    with pytest.raises(ValueError, match=r"unit 'mm' is a length, expected an area \("):
        to_si(5.0, "mm", "area")
    with pytest.raises(ValueError, match=r"unit 'MPa' is a pressure, expected a length \("):
        to_si(5.0, "MPa", "length")


def test_an_unknown_unit_reads_as_english():
    with pytest.raises(ValueError, match=r"unit 'furlong' is an unknown unit, expected an "
                       r"angle \(deg, rad\)"):
        to_si(5.0, "furlong", "angle")
