"""Model files: every defect raises ModelFileError naming the file and the dotted field;
units are converted at the boundary; a new machine needs a file, no code.

Bad files are mutated copies of the built-in forging model written to tmp_path. Each
mutation asserts that the text it replaces exists, so a change of the built-in file makes
these tests fail loudly instead of silently testing nothing.
"""

from __future__ import annotations

import math
import sys
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import redyn
from redyn import ModelFileError

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import oracle  # noqa: E402

FORGING_TEXT = (resources.files("redyn.models") / "forging_manipulator.toml").read_text()


def mutate(text: str, old: str, new: str, count: int = 1) -> str:
    assert text.count(old) == count, f"{old!r} occurs {text.count(old)} times, not {count}"
    return text.replace(old, new)


def write(tmp_path, text: str, name="machine.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def expect_error(path, field: str | None, *words) -> ModelFileError:
    with pytest.raises(ModelFileError) as exc:
        redyn.load_model(str(path))
    e = exc.value
    # The first line names the file and the field (expression errors may add a caret line).
    msg = str(e).splitlines()[0]
    assert str(path) in msg, msg
    assert e.path == str(path)
    if field is not None:
        assert field in msg, msg
        assert e.field is not None and e.field.startswith(field), (e.field, field)
    for w in words:
        assert w in str(e), str(e)
    return e


GRIPPER_MASS = "mass = 2500.0"
LIFT_STROKE = "stroke = 0.6\ns_min = 0.902"

# (id, old text, new text, expected dotted field, words expected in the message)
BAD = [
    ("missing-mass", GRIPPER_MASS + "\n", "", "links.gripper.mass", ["missing"]),
    ("typo-masss", GRIPPER_MASS, "masss = 2500.0", "links.gripper.mass", []),
    ("extra-field-masss", GRIPPER_MASS, GRIPPER_MASS + "\nmasss = 1.0", "links.gripper.masss",
     ["unknown"]),
    ("mass-string", GRIPPER_MASS, 'mass = "heavy"', "links.gripper.mass", []),
    ("mass-list", GRIPPER_MASS, "mass = [2500.0, 1.0]", "links.gripper.mass", []),
    ("mass-bool", GRIPPER_MASS, "mass = true", "links.gripper.mass", []),
    ("stroke-pressure-unit", LIFT_STROKE, 'stroke = "0.6 MPa"\ns_min = 0.902',
     "actuators.lift.stroke", ["MPa"]),
    ("mass-length-unit", GRIPPER_MASS, 'mass = "2500 mm"', "links.gripper.mass", []),
    ("negative-mass", GRIPPER_MASS, "mass = -2500.0", "links.gripper.mass", []),
    ("zero-mass", GRIPPER_MASS, "mass = 0.0", "links.gripper.mass", []),
    ("negative-inertia", "inertia = 900.0", "inertia = -900.0", "links.gripper.inertia", []),
    ("negative-rod-mass", "rod = { mass = 45.0,", "rod = { mass = -45.0,",
     "actuators.lift.rod.mass", []),
    ("negative-stroke", LIFT_STROKE, "stroke = -0.6\ns_min = 0.902", "actuators.lift.stroke", []),
    ("open-parallelogram", "A = [-0.424264, 0.424264]", "A = [-0.424264, 0.524264]",
     "links.rocker_AB", ["parallelogram"]),
    ("cylinder-s_min", LIFT_STROKE, "stroke = 0.6\ns_min = 1.40", "actuators.lift", ["stroke"]),
    ("cylinder-short-stroke", LIFT_STROKE, "stroke = 0.3\ns_min = 0.902", "actuators.lift",
     ["stroke"]),
    ("unknown-rod-eye", 'eye = { body = "rocker_GF", point = "K" }',
     'eye = { body = "rocker_GF", point = "X" }', "actuators.lift.eye", ["'X'"]),
    ("unknown-barrel-pivot", 'base = { body = "ground", point = "Q" }',
     'base = { body = "ground", point = "QQ" }', "actuators.lift.base", ["QQ"]),
    ("unknown-body-of-a-cylinder", 'base = { body = "ground", point = "Q" }',
     'base = { body = "gruond", point = "Q" }', "actuators.lift.base", ["gruond"]),
    ("unknown-joint-point", '["rocker_GF", "F", "suspension_FD", "F"]',
     '["rocker_GF", "Z", "suspension_FD", "F"]', "topology.revolute[4]", ["'Z'"]),
    ("unknown-redundant-link", 'redundant = ["link_HI"]', 'redundant = ["link_HIx"]',
     "topology.redundant[0]", ["link_HIx"]),
    ("redundant-link-not-binary", 'redundant = ["link_HI"]', 'redundant = ["rocker_AB"]',
     "topology.redundant[0]", ["two pins"]),
    ("redundant-link-that-locks", "points = { H = [0.0, 0.0], I = [-0.424264, 0.424264] }",
     "points = { H = [0.0, 0.0], I = [-0.424264, 0.454264] }", "topology.redundant[0]",
     ["lock"]),
    ("missing-redundant", 'redundant = ["link_HI"]\n', "", "coordinates",
     ["mobility 1", "2 coordinate(s)", "redundant"]),
    ("coordinate-angle-kind", 'angle = "absolute"\nreference = -10.0',
     'angle = "absolut"\nreference = -10.0', "coordinates.theta1.angle", []),
    ("coordinate-pin-missing", 'pin = ["ground", "rocker_GF"]', 'pin = ["ground", "gripper"]',
     "coordinates.theta1.pin", ["no pin"]),
    ("coordinate-on-the-wrong-pin", 'pin = ["rocker_GF", "suspension_FD"]',
     'pin = ["rocker_AB", "link_HI"]', "topology", ["left over: suspension_FD"]),
    ("pin-on-itself", '["rocker_AB", "B", "pitch_cylinder_BC", "B"]',
     '["pitch_cylinder_BC", "C", "pitch_cylinder_BC", "B"]', "topology.revolute[7]",
     ["itself"]),
    ("pinned-twice", '["rocker_GF", "F", "link_BF", "F"]', '["rocker_GF", "H", "link_HI", "I"]',
     "topology.revolute[5]", ["already joined"]),
    ("legacy-joint-in-a-link", "[links.gripper]", '[links.gripper]\njoint = "suspension_FD.D"',
     "links.gripper.joint", ["legacy form"]),
    ("link-in-two-modules", "[modules.II]",
     '[modules.IV]\nlinks = ["gripper"]\n\n[modules.II]', "modules.IV.links", ["gripper"]),
    ("actuator-in-two-modules", "[modules.II]",
     '[modules.IV]\nactuator = "lift"\n\n[modules.II]', "modules.II.actuator", ["lift", "IV"]),
    ("link-in-no-module", '"link_BF",\n         "pitch_cylinder_BC"]', '"link_BF"]', "modules",
     ["pitch_cylinder_BC"]),
    ("unknown-link-in-module", '"gripper", "link_BF"', '"gripperr", "link_BF"',
     "modules.I.links", ["gripperr"]),
    ("legacy-module-kind", 'actuator = "lift"', 'kind = "cylinder"\nactuator = "lift"',
     "modules.II.kind", ["not needed"]),
    ("module-with-links-and-actuator", 'actuator = "lift"',
     'actuator = "lift"\nlinks = ["gripper"]', "modules.II", ["either"]),
    ("missing-model-name", 'name = "forging_manipulator"\n', "", "model.name", ["missing"]),
    ("reference-outside-range", "reference = -10.0", "reference = -50.0",
     "coordinates.theta1", []),
    ("unknown-actuator-input", 'inputs = { lift = ', 'inputs = { lfit = ',
     "experiment.inputs.lfit", []),
    ("deadband", "deadband = 0.15", "deadband = 1.5", "actuators.lift.deadband", []),
    ("missing-hydraulic-field", "area_cap = 0.015708", "", "actuators.horizontal.area_cap",
     ["missing"]),
    ("unknown-top-level-table", "[hydraulics]", "[hydraulic]\nx = 1\n[hydraulics]", "hydraulic",
     ["unknown"]),
    ("table-is-a-number", "points = { H = [0.0, 0.0], I = [-0.424264, 0.424264] }",
     "points = 5", "links.link_HI.points", ["table"]),

]


@pytest.mark.parametrize("old,new,field,words", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_model_file(tmp_path, old, new, field, words):
    path = write(tmp_path, mutate(FORGING_TEXT, old, new))
    expect_error(path, field, *words)


def test_singular_reference_configuration(tmp_path, forging):
    """Reference where G, K, Q are aligned (J loses rank), both cylinders inside the stroke."""
    t1 = math.degrees(math.atan2(-1.65, 0.30)) + 30.0        # angle of GQ minus phi5
    q = np.radians([t1, -40.0])
    d, J, _ = forging.kinematics(q)
    for k, a in enumerate(forging.mechanism.actuators.values()):
        assert a.s_min < d[k] < a.s_min + a.stroke          # so only the singularity is wrong
    assert np.linalg.cond(J) > 1e8
    text = mutate(FORGING_TEXT, "reference = -10.0\nrange = [-40.0, 20.0]",
                  f"reference = {t1!r}\nrange = [-60.0, 20.0]")
    text = mutate(text, "reference = -80.0", "reference = -40.0")
    expect_error(write(tmp_path, text), "coordinates", "singular")


def test_missing_coordinates(tmp_path):
    text = mutate(FORGING_TEXT, "[coordinates.theta1]", "[coordinatez.theta1]")
    text = mutate(text, "[coordinates.theta2]", "[coordinatez.theta2]")
    expect_error(write(tmp_path, text), "coordinates", "missing")


def test_loop_that_closes_only_at_the_reference(tmp_path):
    """ABFG and AIHG with a rocker AB 0.1 m longer than GF and A moved so that B and I still
    coincide at theta1 = -10 deg: the 'parallelograms' would open by 35 mm at theta1 = +10
    deg. ABFG is then a general four-bar and link_HI locks it: the file must be rejected,
    with or without an assembly chosen for the four-bar."""
    l1, l1p, th = 1.2, 1.3, math.radians(-10.0)
    A = np.array([-0.424264, 0.424264]) + (l1 - l1p) * np.array([math.cos(th), math.sin(th)])
    I = 0.5 * np.array([math.cos(math.radians(60)), math.sin(math.radians(60))])
    I = I + (l1p - l1) * np.array([1.0, 0.0])
    text = mutate(FORGING_TEXT, "A = [-0.424264, 0.424264]", f"A = [{float(A[0])!r}, {float(A[1])!r}]")
    text = mutate(text, 'points = { A = [0.0, 0.0], B = ["l1", 0.0], I = { r = "l5", angle = "phi4" } }',
                  f"points = {{ A = [0.0, 0.0], B = [{l1p!r}, 0.0], I = [{float(I[0])!r}, "
                  f"{float(I[1])!r}] }}")
    expect_error(write(tmp_path, text), "links.rocker_AB", "not a parallelogram")
    hinted = mutate(text, "inertia = 42.0", "inertia = 42.0\nreference_angle = -10.0")
    expect_error(write(tmp_path, hinted, "hinted.toml"), "topology.redundant[0]", "link_HI",
                 "parallelogram")


LEGACY_MINI = """
[model]
name = "mini_boom"
[coordinates.theta]
reference = 30.0
[points]
O = [0.0, 0.0]
[links.boom]
joint = "O"
angle = "theta"
points = { K = [1.0, 0.0] }
mass = 500.0
com = [1.5, 0.0]
inertia = 400.0
"""


def test_legacy_form_says_what_to_change(tmp_path):
    e = expect_error(write(tmp_path, LEGACY_MINI), "links.boom.joint", "legacy form",
                     "[topology] revolute", "pin = [body, body]", "base = { body, point }",
                     "redundant", "weld")
    assert "docs/model-format.md" in e.reason


def test_invalid_toml_syntax(tmp_path):
    path = write(tmp_path, mutate(FORGING_TEXT, GRIPPER_MASS, "mass = = 2500.0"))
    e = expect_error(path, None, "TOML")
    assert e.field is None


def test_missing_file(tmp_path):
    path = tmp_path / "no_such_machine.toml"
    expect_error(path, None)


def test_unknown_builtin_name():
    with pytest.raises(ModelFileError) as exc:
        redyn.load_model("no_such_machine")
    assert "no_such_machine" in str(exc.value) and "forging_manipulator" in str(exc.value)


def test_not_a_utf8_file(tmp_path):
    path = tmp_path / "binary.toml"
    path.write_bytes(b"\xff\xfe\x00garbage")
    expect_error(path, None)


# ---------------------------------------------------------------------- accepted values
def test_units_accepted_and_converted(tmp_path, forging):
    text = mutate(FORGING_TEXT, LIFT_STROKE, 'stroke = "600 mm"\ns_min = "90.2 cm"')
    text = mutate(text, GRIPPER_MASS, 'mass = "2.5 t"')
    text = mutate(text, "supply_pressure = 16.0e6", 'supply_pressure = "160 bar"')
    text = mutate(text, "reference = -80.0", 'reference = "-1.3962634015954636 rad"')
    m = redyn.load_model(str(write(tmp_path, text)))
    mech = m.mechanism
    assert mech.actuators["lift"].stroke == pytest.approx(0.6, rel=1e-15)
    assert mech.actuators["lift"].s_min == pytest.approx(0.902, rel=1e-15)
    assert mech.links["gripper"].body.mass == pytest.approx(2500.0, rel=1e-15)
    assert mech.supply.supply_pressure == pytest.approx(16.0e6, rel=1e-15)
    assert mech.coordinates[1].reference == pytest.approx(math.radians(-80.0), rel=1e-15)
    q = forging.mechanism.q_reference
    assert np.allclose(m.joint_space(q, [0.1, 0.2])[0], forging.joint_space(q, [0.1, 0.2])[0],
                       rtol=1e-13, atol=0)


def test_parameter_expressions_accepted(tmp_path, forging):
    """A numeric field may be an expression of the parameters (here com = l1/2)."""
    text = mutate(FORGING_TEXT, "com = [0.6, 0.0]\ninertia = 48.0",
                  'com = ["l1/2", 0.0]\ninertia = 48.0')
    m = redyn.load_model(str(write(tmp_path, text)))
    assert np.allclose(m.mechanism.links["rocker_GF"].body.com, [0.6, 0.0], rtol=1e-15)


def test_builtin_file_is_valid_and_unchanged_by_copy(tmp_path, forging):
    """A verbatim copy loads and gives the same dynamics (the mutation base is sound)."""
    m = redyn.load_model(str(write(tmp_path, FORGING_TEXT)))
    assert m.mechanism.source == str(tmp_path / "machine.toml")
    q = np.radians([-20.0, -70.0])
    assert np.array_equal(m.forward_dynamics(q, [0.1, -0.2], [1e5, -2e4]),
                          forging.forward_dynamics(q, [0.1, -0.2], [1e5, -2e4]))


# ---------------------------------------------------------------- a new machine, no code
MINI = """
# a single boom raised by one cylinder
[model]
name = "mini_boom"

[coordinates.theta]
pin = ["ground", "boom"]
angle = "absolute"
reference = 30.0
range = [0.0, 70.0]

[points]
O = [0.0, 0.0]
P = [0.6, -0.4]

[links.boom]
points = { O = [0.0, 0.0], K = [1.0, 0.0], T = [3.0, 0.0] }
mass = 500.0
com = [1.5, 0.0]
inertia = 400.0

[topology]
revolute = [["ground", "O", "boom", "O"]]

[actuators.cyl]
base = { body = "ground", point = "P" }
eye = { body = "boom", point = "K" }
barrel = { mass = 40.0, com = 0.3, inertia = 2.0 }
rod = { mass = 20.0, com = 0.25, inertia = 1.0 }
stroke = 1.0
s_min = 0.6
"""


def _mini_oracle():
    """Whole-system Lagrangian of MINI, written by hand with the oracle's machinery."""
    q = ca.SX.sym("q", 1)
    th = q[0]
    u_boom = ca.vertcat(ca.cos(th), ca.sin(th))
    P = ca.DM([0.6, -0.4])
    K = 1.0 * u_boom
    u = (K - P) / ca.norm_2(K - P)
    phi = ca.atan2(u[1], u[0])
    bodies = [oracle._Body("boom", 500.0, 400.0, 1.5 * u_boom, th),
              oracle._Body("barrel", 40.0, 2.0, P + 0.3 * u, phi),
              oracle._Body("rod", 20.0, 1.0, K - 0.25 * u, phi)]
    return oracle.PlanarMachine("mini", q, bodies, ca.vertcat(ca.norm_2(K - P)), 9.81)


def test_new_machine_from_a_file(tmp_path):
    m = redyn.load_model(str(write(tmp_path, MINI, "mini.toml")))
    assert (m.n, m.n_act, m.fully_actuated) == (1, 1, True)
    assert m.name == "mini_boom"
    assert [(x.name, x.kind) for x in m.mechanism.modules] == [("links", "links"),
                                                               ("cyl", "cylinder")]
    o = _mini_oracle()
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = np.array([rng.uniform(0.0, 70.0 * math.pi / 180)])
        qd, f = rng.uniform(-0.5, 0.5, 1), rng.uniform(-5e4, 5e4, 1)
        M, Cqd, G = m.joint_space(q, qd)
        assert np.allclose(M, o.M(q), rtol=1e-12, atol=0)
        assert np.allclose(Cqd, o.Cqdot(q, qd), rtol=1e-10, atol=1e-10)
        assert np.allclose(G, o.G(q), rtol=1e-12, atol=0)
        assert np.allclose(m.forward_dynamics(q, qd, f), o.qddot(q, qd, f), rtol=1e-10, atol=0)
        d, ddot = m.to_actuator(q, qd)
        assert np.allclose(d, o.d(q), rtol=1e-14, atol=0)
        q2, qd2 = m.from_actuator(d, ddot)
        assert abs(q2[0] - q[0]) <= 1e-12 and abs(qd2[0] - qd[0]) <= 1e-12
        D_d, _, G_d = m.actuator_space(d, ddot)
        J = o.J(q)
        assert np.allclose(D_d, o.M(q) / J[0, 0] ** 2, rtol=1e-10)
        assert np.allclose(G_d, o.G(q) / J[0, 0], rtol=1e-10)
