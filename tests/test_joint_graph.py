"""The joint-graph form of the model file: decomposition, branches, toggles and every
malformed graph as a ModelFileError naming the file and the field."""

from __future__ import annotations

import math
import re
from pathlib import Path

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


# ------------------------------------------------------------------ [modules]: forced
MODULES = """
[modules.front]
links = ["boom", "arm", "bucket"]
[modules.linkage]
links = ["coupler", "rocker"]
[modules.c1]
actuator = "boom"
[modules.c2]
actuator = "arm"
[modules.c3]
actuator = "bucket"
"""


def test_forced_modules_are_used_and_change_nothing(tmp_path):
    ref = redyn.load_model("excavator")
    m, _ = _load(tmp_path, BASE + MODULES)
    assert [(x.name, x.kind, x.links, x.actuator) for x in m.mechanism.modules] == [
        ("front", "links", ("boom", "arm", "bucket"), None),
        ("linkage", "dyad", ("rocker", "coupler"), None), ("c1", "cylinder", (), "boom"),
        ("c2", "cylinder", (), "arm"), ("c3", "cylinder", (), "bucket")]
    # the explicit links may also be split: each part is a module in q (J_i = I)
    split = MODULES.replace('[modules.front]\nlinks = ["boom", "arm", "bucket"]',
                            '[modules.front]\nlinks = ["boom"]\n[modules.tip]\n'
                            'links = ["bucket", "arm"]')
    m2, _ = _load(tmp_path, BASE + split, "split.toml")
    assert [x.name for x in m2.mechanism.modules][:2] == ["front", "tip"]
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = ref.mechanism.q_reference + rng.uniform(-0.2, 0.2, 3)
        qd, f = rng.uniform(-0.5, 0.5, 3), rng.uniform(-1e5, 1e5, 3)
        want = ref.forward_dynamics(q, qd, f)
        for mm in (m, m2):
            assert np.allclose(mm.forward_dynamics(q, qd, f), want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("old,new,field,words", [
    ('links = ["coupler", "rocker"]', 'links = ["coupler", "rocker", "bucket"]',
     "modules.linkage.links", ["bucket", "already in module 'front'"]),
    ('links = ["boom", "arm", "bucket"]', 'links = ["boom", "arm", "bucket", "rocker"]',
     "modules.linkage.links", ["rocker", "already in module 'front'"]),
    ('links = ["boom", "arm", "bucket"]', 'links = ["boom", "arm"]', "modules",
     ["bucket", "no module"]),
    ('[modules.c3]\nactuator = "bucket"\n', "", "modules", ["actuator 'bucket'", "no module"]),
    ('actuator = "arm"', 'actuator = "stick"', "modules.c2.actuator", ["stick"]),
    ('links = ["coupler", "rocker"]', 'links = ["coupler", "rockr"]', "modules.linkage.links",
     ["rockr"]),
    ('links = ["boom", "arm", "bucket"]\n[modules.linkage]\nlinks = ["coupler", "rocker"]',
     'links = ["boom", "arm", "bucket", "rocker"]\n[modules.linkage]\nlinks = ["coupler"]',
     "modules.front.links", ["rocker forms a dyad with coupler"]),
    ('links = ["boom", "arm", "bucket"]\n[modules.linkage]\nlinks = ["coupler", "rocker"]',
     'links = ["boom", "arm"]\n[modules.linkage]\nlinks = ["coupler", "rocker", "bucket"]',
     "modules.linkage.links", ["rocker and coupler form a dyad", "nothing else"]),
    ('[modules.c1]\nactuator = "boom"', '[modules.c1]\nkind = "cylinder"\nactuator = "boom"',
     "modules.c1.kind", ["not needed"]),
    ('[modules.c1]\nactuator = "boom"', '[modules.c1]\nactuator = "boom"\nlinks = ["boom"]',
     "modules.c1", ["either"]),
    ('links = ["coupler", "rocker"]', "links = []", "modules.linkage.links", ["non-empty"]),
], ids=["link-in-two-modules", "dyad-body-in-two-modules", "link-in-no-module",
        "cylinder-in-no-module", "unknown-actuator", "unknown-link", "dyad-split",
        "dyad-mixed", "legacy-kind", "links-and-actuator", "empty"])
def test_malformed_modules(tmp_path, old, new, field, words):
    assert MODULES.count(old) == 1, old
    e = _error(tmp_path, BASE + MODULES.replace(old, new))
    assert e.field == field, (e.field, e.reason)
    for w in words:
        assert w in e.reason, e.reason


def test_forced_modules_choose_the_dyad(tmp_path):
    """The forging manipulator closes ABFG by rocker_AB and link_BF (link_HI redundant);
    declared redundant the other way round and grouped as [modules] says, the same
    parallelograms close through the other pair: the dynamics are the same."""
    ref = redyn.load_model("forging_manipulator")
    text = Path(model_path("forging_manipulator")).read_text()
    text = text.replace('redundant = ["link_HI"]', 'redundant = ["link_BF"]')
    text = text.replace('[modules.I]\nlinks = ["rocker_GF", "rocker_AB", "link_HI", '
                        '"suspension_FD", "gripper", "link_BF",\n         "pitch_cylinder_BC"]',
                        '[modules.I]\nlinks = ["rocker_GF", "suspension_FD", "gripper", '
                        '"pitch_cylinder_BC", "link_BF"]\n[modules.AIHG]\n'
                        'links = ["rocker_AB", "link_HI"]')
    m, _ = _load(tmp_path, text)
    assert [x.name for x in m.mechanism.modules] == ["I", "AIHG", "II", "III"]
    loops = {name for name, _, _ in m.mechanism.loops}
    assert loops == {"rocker_AB-link_HI", "link_BF-rocker_AB", "gripper-pitch_cylinder_BC"}
    for q in (ref.mechanism.q_reference, np.radians([-35.0, -120.0]), np.radians([15.0, -45.0])):
        a, b = m.joint_space(q, [0.2, -0.1]), ref.joint_space(q, [0.2, -0.1])
        for x, y in zip(a, b):
            assert np.allclose(x, y, rtol=1e-12, atol=1e-9)


# ------------------------------------------------------------------ welds
TOOL = "[links.tool]\npoints = { T = [0.0, 0.0] }\nmass = 10.0\ncom = [0.1, 0.0]\ninertia = 0.5\n\n"


def test_a_welded_body_moves_with_its_host(tmp_path):
    text = BASE.replace("[links.rocker]", TOOL + "[links.rocker]")
    text = text.replace('  ["coupler", "N", "bucket", "N"],\n]',
                        '  ["coupler", "N", "bucket", "N"],\n]\nweld = [["bucket", "tip", "tool", "T"]]')
    m, _ = _load(tmp_path, text)
    tool = m.mechanism.links["tool"]
    assert tool.parent == "bucket" and np.array_equal(tool.angle[0],
                                                      m.mechanism.links["bucket"].angle[0])
    q = m.mechanism.q_reference + np.radians([3.0, -4.0, 5.0])
    assert np.allclose(m.points(q)["tool.T"], m.points(q)["bucket.tip"], atol=1e-14)
    ref = redyn.load_model("excavator")
    assert m.joint_space(q, [0.1, 0.2, 0.3])[0][2, 2] > ref.joint_space(q, [0.1, 0.2, 0.3])[0][2, 2]


def test_a_body_welded_to_a_dyad_body_is_its_mass_merged_by_hand(tmp_path):
    """Welded onto the four-bar's rocker (a dyad body; refused until mechanics/stage.py),
    the tool rides on the rocker's chain: the same dynamics as the rocker with the tool's
    mass properties merged into it by hand (parallel axes), in the rocker's frame."""
    text = BASE.replace("[links.rocker]", TOOL + "[links.rocker]")
    text = text.replace('  ["coupler", "N", "bucket", "N"],\n]',
                        '  ["coupler", "N", "bucket", "N"],\n]\nweld = [["rocker", "M", "tool", "T"]]')
    m, _ = _load(tmp_path, text)
    assert "tool" not in m.mechanism.links and ("tool_weld", "stage") in [
        (x.name, x.kind) for x in m.mechanism.modules]
    mr, cr, Ir, mt, It = 40.0, np.array([0.3715, 0.0]), 1.9, 10.0, 0.5
    ct = np.array([0.743 + 0.1, 0.0])                       # M + the tool's com, rocker frame
    mass = mr + mt
    com = (mr * cr + mt * ct) / mass
    inertia = Ir + mr * (cr - com) @ (cr - com) + It + mt * (ct - com) @ (ct - com)
    old = "mass = 40.0\ncom = [0.3715, 0.0]\ninertia = 1.9"
    assert old in BASE
    ref, _ = _load(tmp_path, BASE.replace(old, f"mass = {float(mass)!r}\ncom = "
                                          f"[{float(com[0])!r}, 0.0]\ninertia = "
                                          f"{float(inertia)!r}"), "merged.toml")
    for q in (ref.mechanism.q_reference, ref.mechanism.q_reference + np.radians([5, -8, 12])):
        for x, y in zip(m.joint_space(q, [0.2, -0.1, 0.3]), ref.joint_space(q, [0.2, -0.1, 0.3])):
            assert np.allclose(x, y, rtol=1e-12, atol=1e-9 * np.abs(y).max())
    assert np.allclose(m.points(q)["tool.T"], m.points(q)["rocker.M"], atol=1e-14)


@pytest.mark.parametrize("weld,field,words", [
    ('weld = [["bucket", "tip", "tool", "T"], ["arm", "D", "tool", "T"]]', "coordinates",
     ["mobility 0", "3 x 2 welds"]),
    ('weld = [["bucket", "tip", "tool", "X"]]', "topology.weld[0]", ["no point 'X'"]),
    ('weld = [["tool", "T", "tool", "T"]]', "topology.weld[0]", ["itself"]),
], ids=["welded-twice", "unknown-point", "onto-itself"])
def test_malformed_welds(tmp_path, weld, field, words):
    text = BASE.replace("[links.rocker]", TOOL + "[links.rocker]")
    text = text.replace('  ["coupler", "N", "bucket", "N"],\n]', f'  ["coupler", "N", "bucket", "N"],\n]\n{weld}')
    e = _error(tmp_path, text)
    assert e.field == field, (e.field, e.reason)
    for w in words:
        assert w in e.reason, e.reason
