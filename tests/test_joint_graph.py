"""The joint-graph form of the model file: decomposition, branches, toggles and every
malformed graph as a ModelFileError naming the file and the field."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import redyn
from redyn import ModelFileError, SingularConfigurationError
from redyn.io.load import model_path
from redyn.io.modelfile import read_model
from redyn.mechanics.model import Model

BASE = open(model_path("excavator")).read()


def _load(tmp_path, text, name="m.toml"):
    path = tmp_path / name
    path.write_text(text)
    return Model(read_model(path)), str(path)


def _error(tmp_path, text) -> ModelFileError:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ModelFileError) as exc:
        Model(read_model(path))
    assert exc.value.path == str(path)
    assert str(path) in str(exc.value)
    return exc.value


def test_dangling_pin_unknown_body(tmp_path):
    e = _error(tmp_path, BASE.replace('["coupler", "N", "bucket", "N"]',
                                      '["coupler", "N", "stick", "N"]'))
    assert e.field == "topology.revolute[5]" and "dangling pin" in e.reason and "stick" in e.reason


def test_dangling_pin_unknown_point(tmp_path):
    e = _error(tmp_path, BASE.replace('["arm", "K", "rocker", "K"]', '["arm", "Z", "rocker", "K"]'))
    assert e.field == "topology.revolute[3]" and "no point 'Z'" in e.reason


def test_dangling_link(tmp_path):
    text = BASE.replace("[links.coupler]", "[links.spare]\npoints = { P = [0.0, 0.0] }\n"
                        "mass = 1.0\ncom = [0.0, 0.0]\ninertia = 0.1\n\n[links.coupler]")
    e = _error(tmp_path, text)
    assert e.field == "links.spare" and "dangling link" in e.reason


def test_wrong_mobility_gives_both_numbers(tmp_path):
    e = _error(tmp_path, BASE.replace('  ["coupler", "N", "bucket", "N"],\n', ""))
    assert e.field == "coordinates"
    assert "mobility 5" in e.reason and "3 coordinate(s)" in e.reason


def test_loop_that_cannot_close_at_the_reference(tmp_path):
    e = _error(tmp_path, BASE.replace("points = { M = [0.0, 0.0], N = [0.730, 0.0] }",
                                      "points = { M = [0.0, 0.0], N = [3.0, 0.0] }"))
    assert e.field == "links.rocker" and "cannot close at the reference" in e.reason


def test_branch_needs_a_reference_angle(tmp_path):
    text = re.sub(r"reference_angle = 23.5[^\n]*\n", "", BASE)
    e = _error(tmp_path, text)
    assert e.field == "links.rocker" and "reference_angle" in e.reason


def test_reference_angle_far_from_both_assemblies(tmp_path):
    e = _error(tmp_path, BASE.replace("reference_angle = 23.5", "reference_angle = -120.0"))
    assert e.field == "links.rocker.reference_angle"


def test_the_other_branch_is_kept_when_asked(tmp_path):
    ref = redyn.load_model("excavator")
    q = ref.mechanism.q_reference
    M_pin = ref.points(q)["rocker.M"]
    K, N = ref.points(q)["arm.K"], ref.points(q)["bucket.N"]
    # the mirror assembly of the rocker about the line K -> N
    u = (N - K) / np.linalg.norm(N - K)
    v = M_pin - K
    mirror = K + 2 * (v @ u) * u - v
    other = math.degrees(math.atan2(*(mirror - K)[::-1]))
    text = BASE.replace("reference_angle = 23.5", f"reference_angle = {other}")
    text = text.replace('stroke = "2.536 - 1.429"', 'stroke = "3.0 - 1.429"')   # reaches it
    m, _ = _load(tmp_path, text)
    assert np.allclose(m.points(q)["rocker.M"], mirror, atol=1e-12)
    q2 = q + np.radians([5.0, -3.0, 7.0])
    P = m.points(q2)
    assert np.linalg.norm(P["rocker.M"] - P["coupler.M"]) < 1e-12
    cross = lambda a, b: a[0] * b[1] - a[1] * b[0]  # noqa: E731
    assert cross(P["bucket.N"] - P["arm.K"], P["rocker.M"] - P["arm.K"]) < 0   # kept


def test_not_decomposable_names_the_links_left_over(tmp_path):
    # A class-III Assur group (a triad): ternary link T and three binary links.
    text = """
[model]
name = "triad"
[coordinates.phi]
pin = ["ground", "crank"]
angle = "absolute"
reference = 30.0
[points]
O = [0.0, 0.0]
P1 = [2.0, 0.0]
P2 = [4.0, 0.0]
[links.crank]
points = { O = [0.0, 0.0], C = [1.0, 0.0] }
mass = 1.0
com = [0.5, 0.0]
inertia = 0.1
[links.l1]
points = { a = [0.0, 0.0], b = [1.5, 0.0] }
mass = 1.0
com = [0.7, 0.0]
inertia = 0.1
[links.l2]
points = { a = [0.0, 0.0], b = [1.5, 0.0] }
mass = 1.0
com = [0.7, 0.0]
inertia = 0.1
[links.l3]
points = { a = [0.0, 0.0], b = [1.5, 0.0] }
mass = 1.0
com = [0.7, 0.0]
inertia = 0.1
[links.t]
points = { x = [0.0, 0.0], y = [1.0, 0.0], z = [0.5, 0.8] }
mass = 1.0
com = [0.5, 0.3]
inertia = 0.1
[topology]
revolute = [["ground", "O", "crank", "O"], ["ground", "P1", "l1", "a"],
            ["ground", "P2", "l2", "a"], ["crank", "C", "l3", "a"],
            ["l1", "b", "t", "x"], ["l2", "b", "t", "y"], ["l3", "b", "t", "z"]]
"""
    e = _error(tmp_path, text)
    assert e.field == "topology" and "left over: l1, l2, l3, t" in e.reason


def test_legacy_field_in_the_graph_form(tmp_path):
    e = _error(tmp_path, BASE.replace("[links.rocker]", '[links.rocker]\njoint = "arm.K"'))
    assert e.field == "links.rocker.joint" and "legacy form" in e.reason


def test_coordinate_pin_must_exist(tmp_path):
    e = _error(tmp_path, BASE.replace('pin = ["arm", "bucket"]', 'pin = ["boom", "bucket"]'))
    assert e.field == "coordinates.theta3.pin"


def test_toggle_raises():
    m = redyn.load_model("excavator")
    q = np.radians([20.0, -80.0, 120.0])          # bucket cylinder in line with the rocker
    assert m.transmission_angles(q)["rocker/bucket cylinder"] < 2.5
    with pytest.raises(SingularConfigurationError):
        m.check_toggle(_toggle_state(m))
    m.check_toggle(m.mechanism.q_reference)       # far from any toggle: no error


def _toggle_state(m):
    from scipy.optimize import minimize_scalar
    r = minimize_scalar(lambda t: m.transmission_angles(np.radians([20.0, -80.0, t]))[
        "rocker/bucket cylinder"], bounds=(110, 130), method="bounded")
    return np.radians([20.0, -80.0, r.x])
