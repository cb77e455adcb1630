"""Coordinates downstream of dyads (mechanics/stage.py): a slider whose guide is a body a
dyad places, and a relative pin on such a body, against the independent sliding oracle
(tests/oracle_slider.py: natural coordinates, pins and sliders as constraints, the
closures solved numerically; imports nothing of redyn).

Machine: tests/data/dyad_crane.toml — the loader crane's front with the bell crank's
angle as the coordinate, so that coupler and outer boom form an RRR dyad and the
telescopic extension slides on the dyad-placed outer boom, driven directly by its cylinder.
Its variant ``jib`` (built here by editing the file) pins the extension on the outer boom's
mouth instead: a revolute coordinate on a dyad body. Both refused before this change
("the guide of this slider is 'outer', which a dyad places"). Further variants: the payload
welded (or a [payload]) on the stage against the hand-merged extension, a second stage on
the stage, an RRR dyad between the stage and its host, forced [modules], and a probe sliding
on the slewing excavator's coupler (3-D) against MuJoCo.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import oracle_planar as op
import oracle_slider as osl
import pytest
from oracle_compare import worst_errors
from scipy.integrate import solve_ivp

import redyn
from redyn import ModelFileError

CRANE = Path(__file__).resolve().parent / "data" / "dyad_crane.toml"
N_STATES = 25


def _jib_text() -> str:
    """dyad_crane with the extension pinned at the outer boom's mouth T (coordinate s: its
    angle relative to the outer boom) and its cylinder through an offset eye."""
    text = CRANE.read_text()
    for old, new in (
            ('[coordinates.s]\ndescription = "extension beyond the outer boom\'s mouth T, '
             'along C -> T (0 = fully retracted)"\nslider = ["outer", "extension"]\n'
             'reference = 0.8                 # m\nrange = [0.0, 1.5]              # m, '
             'the extension\'s stroke',
             '[coordinates.s]\npin = ["outer", "extension"]\nangle = "relative"\n'
             'reference = 5.0\nrange = [-25.0, 30.0]'),
            ('prismatic = [\n  { guide = ["outer", "C", "T"], slider = ["extension", "P"], '
             'length = 2.0 },\n]', ''),
            ('  ["coupler", "N", "outer", "N"],\n]',
             '  ["coupler", "N", "outer", "N"],\n  ["outer", "T", "extension", "P"],\n]'),
            ('W = [-0.250, 0.080]', 'W = [0.400, 0.600]'),
            ('along = "s"                     # drives the slider directly: d = s + 1.95 m\n',
             ''),
            ('s_min = 1.950\nstroke = "3.450 - 1.950"', 's_min = 2.2\nstroke = 1.2'),
            ('theta2 = -24.5, s = 0.8 }', 'theta2 = -24.5, s = 5.0 }')):
        assert old in text, old
        text = text.replace(old, new)
    return text


@pytest.fixture(scope="module")
def jib_path(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("jib") / "dyad_jib.toml"
    path.write_text(_jib_text())
    return path


@pytest.fixture(scope="module", params=["slider", "jib"])
def pair(request, jib_path):
    path = CRANE if request.param == "slider" else jib_path
    return redyn.load_model(path), osl.SlidingOracle(op.from_redyn(path))


def _states(mech, n, seed):
    rng = np.random.default_rng(seed)
    lo = np.array([c.lower for c in mech.coordinates])
    hi = np.array([c.upper for c in mech.coordinates])
    for _ in range(n):
        yield (rng.uniform(lo, hi), rng.uniform(-0.4, 0.4, mech.n),
               rng.uniform(-5e4, 5e4, mech.n_act))


def test_the_stage_is_a_module_on_the_dyad_body(pair):
    model, _ = pair
    mods = {m.name: m for m in model.mechanism.modules}
    stage = next(m for m in mods.values() if m.kind == "stage")
    assert stage.links == ("extension",)
    assert mods["outer_coupler"].kind == "dyad"
    assert "outer" not in model.mechanism.links and "extension" not in model.mechanism.links
    # its chain: the outer boom's in the dyad's (main's R, the own R at C), then its own
    chain = model.symbolic.placement.carrier["extension"]
    kind = "P" if stage.name.endswith("_slide") else "R"
    assert [j.kind for j in chain.joints] == ["R", "R", kind]


def test_against_the_oracle_at_random_states(pair):
    """q̈, M, C q̇, G, d, J, q̇ᵀHq̇ and the actuator-space D_d, C_d ḋ, G_d at 25 states."""
    model, o = pair
    worst = worst_errors(model, o, _states(model.mechanism, N_STATES, 11))
    assert max(worst.values()) <= 1e-9, worst


def test_module_hessians_against_differences_of_their_jacobians(pair):
    model, _ = pair
    h = 1e-5
    for q, _, _ in _states(model.mechanism, 3, 12):
        for k, piece in enumerate(model.modules(q)):
            T = np.stack([(model.modules(q + h * e)[k].J - model.modules(q - h * e)[k].J)
                          / (2 * h) for e in np.eye(model.n)], axis=-1)
            sym = 0.5 * (T + T.transpose(0, 2, 1))
            scale = max(np.abs(piece.H).max(), np.abs(piece.J).max())
            assert np.abs(piece.H - sym).max() <= 1e-7 * scale, piece.name


def test_oracle_energy_conserved_along_unforced_frictionless_motion(pair):
    model, o = pair
    q0, qd0 = model.mechanism.q_reference, np.array([0.05, -0.08, 0.3])

    def rhs(t, y):     # cylinders free (f = 0), no friction; gravity on
        return np.concatenate([y[3:], model.forward_dynamics(y[:3], y[3:], np.zeros(3))])

    sol = solve_ivp(rhs, (0, 0.6), np.concatenate([q0, qd0]), method="DOP853", rtol=1e-12,
                    atol=1e-13, t_eval=np.linspace(0, 0.6, 5))
    assert sol.success
    E = [o.energy(y[:3], y[3:]) for y in sol.y.T]
    assert max(abs(e - E[0]) for e in E) <= 1e-8 * max(abs(E[0]), 1.0), E
    assert np.ptp(sol.y[2]) > 0.02          # the stage did move on its host


def test_round_trip_d_to_q(pair):
    model, _ = pair
    for q, qd, _ in _states(model.mechanism, 5, 13):
        d, dd = model.to_actuator(q, qd)
        q2, qd2 = model.from_actuator(d, dd)
        assert np.allclose(q2, q, rtol=0, atol=1e-11) and np.allclose(qd2, qd, atol=1e-10)


def test_cylinder_along_the_slider_on_the_dyad_body():
    model = redyn.load_model(CRANE)
    q = model.mechanism.q_reference
    d, J, H = model.kinematics(q)
    assert abs(d[2] - (q[2] + 1.95)) < 1e-12
    assert np.allclose(J[2], [0, 0, 1], atol=1e-12) and np.abs(H[2]).max() < 1e-12


# ------------------------------------------------------------------------------ errors
def test_absolute_pin_angle_on_a_dyad_body_is_refused(tmp_path, jib_path):
    text = jib_path.read_text().replace('pin = ["outer", "extension"]\nangle = "relative"',
                                        'pin = ["outer", "extension"]\nangle = "absolute"')
    path = tmp_path / "absolute.toml"
    path.write_text(text)
    with pytest.raises(ModelFileError) as exc:
        redyn.load_model(path)
    assert exc.value.field == "coordinates.s.angle" and "relative" in exc.value.reason


def test_reversed_pin_on_a_dyad_body_is_refused(tmp_path, jib_path):
    text = jib_path.read_text().replace('pin = ["outer", "extension"]',
                                        'pin = ["extension", "outer"]')
    path = tmp_path / "reversed.toml"
    path.write_text(text)
    with pytest.raises(ModelFileError) as exc:
        redyn.load_model(path)
    assert exc.value.field == "coordinates.s.pin" and '["outer", "extension"]' in exc.value.reason


def _welded_payload_text() -> str:
    """dyad_crane with the extension's own mass properties and the 1 t payload a link
    welded at its tip P (as models/loader_crane.toml writes it)."""
    text = CRANE.read_text()
    block = text[text.index("[links.extension]"):text.index("[links.rocker]")]
    return text.replace(block, '[links.extension]\npoints = { P = [0.0, 0.0], W = [-0.250, '
                        '0.080] }\nmass = 300.0\ncom = [-0.950, 0.0]\ninertia = 105.0\n\n'
                        '[links.payload]\npoints = { P = [0.0, 0.0] }\nmass = 1000.0\n'
                        'com = [0.0, 0.0]\ninertia = 0.0\n\n').replace(
        'prismatic = [', 'weld = [["extension", "P", "payload", "P"]]\nprismatic = [')


def test_a_body_welded_to_the_stage_equals_its_mass_merged_by_hand(tmp_path):
    """Welded onto a stage (refused before: "placed by a dyad: a body can be welded only to
    the frame or to a link explicit in q"), the payload rides on the stage's chain: the
    same M, C q̇, G as the file's hand-merged extension; MuJoCo's q̈ of the export (the
    payload a body without a joint) and the printed equations agree."""
    pytest.importorskip("mujoco")
    import mujoco
    import mujoco_runtime as mr
    from test_equations import compare_with_library

    from redyn.export.latex import explicit_equations

    path = tmp_path / "weld.toml"
    path.write_text(_welded_payload_text())
    welded, merged = redyn.load_model(path), redyn.load_model(CRANE)
    assert ("payload_weld", "stage", ("payload",)) in [
        (m.name, m.kind, m.links) for m in welded.mechanism.modules]
    assert welded.symbolic.placement.carrier["payload"] is \
        welded.symbolic.placement.carrier["extension"]
    mj, data = mr.load_mujoco(welded)
    eq = explicit_equations(welded)
    for q, qd, f in _states(merged.mechanism, 2, 20):
        for a, b in zip(welded.joint_space(q, qd), merged.joint_space(q, qd)):
            assert np.allclose(a, b, rtol=1e-12, atol=1e-9 * np.abs(b).max())
        mr.set_state(welded, mj, data, q, qd, f)
        mujoco.mj_forward(mj, data)
        qdd = mr.coordinate_accelerations(welded, mj, mr.exact_constrained_qacc(mj, data))
        ref = welded.forward_dynamics(q, qd, f)
        assert np.allclose(qdd, ref, rtol=1e-6, atol=1e-6 * np.abs(ref).max()), (qdd, ref)
        compare_with_library(welded, eq.evaluate(q, qd), q, qd, "printer terms")

def test_the_drawing_shows_the_stage_sliding_out_of_its_guide():
    from redyn.draw.geometry import Geometry, stage_outlines

    model = redyn.load_model(CRANE)
    box = stage_outlines(model.mechanism)["extension"]       # 2 m back from P, its frame
    assert np.allclose([p[0] for p in box], [0, 0, -2, -2]) and max(p[1] for p in box) > 0
    geo = Geometry.of_model(model)
    q = model.mechanism.q_reference
    a, b = geo.positions(q), geo.positions(q + [0, 0, 0.5])
    moved = np.linalg.norm(b - a, axis=1)
    assert np.isclose(moved.max(), 0.5) and np.count_nonzero(moved > 0.499) >= 4


def test_a_payload_on_the_stage_equals_its_mass_merged_by_hand(tmp_path):
    """The file merges the 1 t tip payload into the extension by hand (the parallel-axis
    sums); [payload] on the stage itself gives the same M, C q̇, G."""
    text = CRANE.read_text()
    block = text[text.index("[links.extension]"):text.index("[links.rocker]")]
    text = text.replace(block, '[links.extension]\npoints = { P = [0.0, 0.0], W = [-0.250, '
                        '0.080] }\nmass = 300.0\ncom = [-0.950, 0.0]\ninertia = 105.0\n\n'
                        '[payload]\nbody = "extension"\npoint = "P"\nmass = 1000.0\n\n')
    path = tmp_path / "payload.toml"
    path.write_text(text)
    carried, merged = redyn.load_model(path), redyn.load_model(CRANE)
    for q, qd, _ in _states(merged.mechanism, 3, 14):
        for a, b in zip(carried.joint_space(q, qd), merged.joint_space(q, qd)):
            assert np.allclose(a, b, rtol=1e-12, atol=1e-9 * np.abs(b).max())


def test_a_second_stage_on_the_stage(tmp_path):
    """A fly section sliding in the extension (a stage on a stage on the dyad body), no
    cylinder of its own: joint space against the oracle; its chain adds a second P."""
    text = CRANE.read_text().replace('[links.rocker]', '''[coordinates.s2]
slider = ["extension", "fly"]
reference = 0.3
range = [0.0, 0.6]

[links.fly]
points = { Q = [0.0, 0.0] }
mass = 80.0
com = [-0.4, 0.02]
inertia = 6.0

[links.rocker]''', 1).replace('prismatic = [', 'prismatic = [\n  { guide = ["extension", '
                              '"W", "P"], slider = ["fly", "Q"] },').replace(
        's = 0.8 }', 's = 0.8, s2 = 0.3 }')
    path = tmp_path / "fly.toml"
    path.write_text(text)
    model, o = redyn.load_model(path), osl.SlidingOracle(op.from_redyn(path))
    chain = model.symbolic.placement.carrier["fly"]
    assert [j.kind for j in chain.joints] == ["R", "R", "P", "P"]
    for q, qd, f in _states(model.mechanism, 4, 15):
        M, Cqd, G = model.joint_space(q, qd)
        for a, b in ((M, o.M(q)), (Cqd, o.Cqdot(q, qd)), (G, o.G(q)),
                     (model.forward_dynamics(q, qd, f), o.qddot(q, qd, f))):
            assert np.linalg.norm(a - b) <= 1e-9 * np.linalg.norm(b)


def test_printed_equations_evaluate_to_the_library():
    """The printed stage module (q_i = [the outer boom's chain, s]) and every other term,
    evaluated by the printer and parsed back from the plain text (redyn.expr)."""
    from test_equations import compare_with_library

    from redyn.export.latex import explicit_equations
    from redyn.expr import parse

    model = redyn.load_model(CRANE)
    eq = explicit_equations(model)
    assert any(s.title.startswith("Module extension_slide: stage extension on outer")
               for s in eq.sections)
    names = eq.names()
    parsed = [(d.id, parse(eq.text(d), names=names, where=d.id)) for d in eq.definitions()]
    for q, qd, _ in _states(model.mechanism, 2, 16):
        compare_with_library(model, eq.evaluate(q, qd), q, qd, "printer terms")
        values = dict(eq.base_values(q, qd))
        for id, expr in parsed:
            values[id] = float(expr.evaluate(**{k: values.get(k, 0.0) for k in expr.names}))
        compare_with_library(model, values, q, qd, "parsed text")


MODULES = """
[modules.boom]
links = ["main", "rocker"]
[modules.knuckle]
links = ["outer", "coupler"]
[modules.tele]
links = ["extension"]
[modules.c1]
actuator = "main"
[modules.c2]
actuator = "outer"
[modules.c3]
actuator = "extension"
"""


def test_forced_modules_name_the_stage_alone(tmp_path):
    path = tmp_path / "forced.toml"
    path.write_text(CRANE.read_text() + MODULES)
    forced, ref = redyn.load_model(path), redyn.load_model(CRANE)
    assert ("tele", "stage", ("extension",)) in [(m.name, m.kind, m.links)
                                                 for m in forced.mechanism.modules]
    q, qd = ref.mechanism.q_reference, np.array([0.1, -0.2, 0.3])
    for a, b in zip(forced.joint_space(q, qd), ref.joint_space(q, qd)):
        assert np.allclose(a, b, rtol=1e-12, atol=1e-9)
    bad = MODULES.replace('links = ["main", "rocker"]', 'links = ["main", "rocker", '
                          '"extension"]').replace('[modules.tele]\nlinks = ["extension"]\n', '')
    path.write_text(CRANE.read_text() + bad)
    with pytest.raises(ModelFileError) as exc:
        redyn.load_model(path)
    assert exc.value.field == "modules.boom.links" and "stage" in exc.value.reason


@pytest.mark.parametrize("variant", ["slider", "jib"])
def test_mujoco_of_the_export_has_redyns_accelerations(variant, jib_path):
    """MJCF: the stage a slide (or hinge) joint on the outer boom's body; MuJoCo's q̈ from
    the exported tree with its equality constraints equals redyn's at two states."""
    pytest.importorskip("mujoco")
    import mujoco
    import mujoco_runtime as mr

    from redyn.export.mjcf import to_mjcf

    m = redyn.load_model(CRANE if variant == "slider" else jib_path)
    xml = to_mjcf(m)
    kind = "slide" if variant == "slider" else "hinge"
    assert f'name="extension" type="{kind}"' in xml or f'type="{kind}" name="extension"' in xml
    mj, data = mr.load_mujoco(m)
    for q, qd, f in _states(m.mechanism, 2, 17):
        mr.set_state(m, mj, data, q, qd, f)
        mujoco.mj_forward(mj, data)
        qdd = mr.coordinate_accelerations(m, mj, mr.exact_constrained_qacc(mj, data))
        ref = m.forward_dynamics(q, qd, f)
        assert np.allclose(qdd, ref, rtol=1e-6, atol=1e-6 * np.abs(ref).max()), (qdd, ref)


def test_a_dyad_on_the_stage_and_its_host(tmp_path):
    """A lever pinned on the extension and a tie pinned on the outer boom, joined to each
    other: an RRR dyad whose chain (k) starts on the stage (its prefix the composed chain of
    stage.py), against the oracle in joint space."""
    text = CRANE.read_text().replace('[links.rocker]', '''[links.lever]
points = { X = [0.0, 0.0], Z = [0.806225774829855, 0.0] }
mass = 12.0
com = [0.4, 0.02]
inertia = 0.7
reference_angle = 85.0

[links.tie]
points = { Y = [0.0, 0.0], Z = [0.721110255092798, 0.0] }
mass = 8.0
com = [0.36, 0.0]
inertia = 0.35

[links.rocker]''', 1).replace('points = { P = [0.0, 0.0], W = [-0.250, 0.080] }',
                              'points = { P = [0.0, 0.0], W = [-0.250, 0.080], '
                              'X = [-0.5, 0.3] }').replace(
        'H = [1.300, 0.080] }', 'H = [1.300, 0.080], Y = [3.0, 0.4] }').replace(
        '  ["coupler", "N", "outer", "N"],\n]',
        '  ["coupler", "N", "outer", "N"],\n  ["extension", "X", "lever", "X"],\n'
        '  ["outer", "Y", "tie", "Y"],\n  ["lever", "Z", "tie", "Z"],\n]').replace(
        'range = [0.0, 1.5]              # m', 'range = [0.2, 1.2]              # m')
    path = tmp_path / "lever.toml"
    path.write_text(text)
    model, o = redyn.load_model(path), osl.SlidingOracle(op.from_redyn(path))
    kinds = [m.kind for m in model.mechanism.modules]
    assert kinds.count("dyad") == 2 and kinds.index("stage") < len(kinds) - 1
    lever = model.symbolic.placement.carrier["lever"]
    assert [j.kind for j in lever.joints] == ["R", "R", "P", "R"]
    worst = worst_errors(model, o, _states(model.mechanism, 6, 18))
    assert max(worst.values()) <= 1e-9, worst


def test_cli_shows_the_stage_and_refuses_an_absolute_angle_with_exit_2(tmp_path, jib_path):
    from commands import run_cli

    r = run_cli("model", "show", str(CRANE), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert ("extension_slide: stage extension on outer (placed by a dyad), q_i = "
            "[q_outer, s]") in r.stdout
    assert "chain ground - main - outer = extension; extension slides on outer C-T" in r.stdout
    bad = tmp_path / "absolute.toml"
    bad.write_text(jib_path.read_text().replace('angle = "relative"\nreference = 5.0',
                                                'angle = "absolute"\nreference = 5.0'))
    r = run_cli("model", "show", str(bad), cwd=tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert str(bad) in r.stderr and "coordinates.s.angle" in r.stderr


def test_a_stage_on_a_dyad_body_of_a_slewing_machine(tmp_path):
    """In 3-D: a probe sliding on the slewing excavator's coupler (its carrier carried by
    the slew, plane.SlewPlane); MuJoCo's q̈ of the export equals redyn's."""
    pytest.importorskip("mujoco")
    import mujoco
    import mujoco_runtime as mr

    src = (Path(redyn.__file__).parent / "models" / "slewing_excavator.toml").read_text()
    for old, new in (('[links.coupler]', '[coordinates.u]\nslider = ["coupler", "probe"]\n'
                      'reference = 0.3\nrange = [0.1, 0.6]\n\n[links.probe]\npoints = { X = '
                      '[0.0, 0.0] }\nmass = 25.0\ncom = [0.05, 0.02]\ninertia = 0.4\n\n'
                      '[links.coupler]'),
                     ('  ["coupler", "N", "bucket", "N"],\n]', '  ["coupler", "N", "bucket", '
                      '"N"],\n]\nprismatic = [{ guide = ["coupler", "M", "N"], slider = '
                      '["probe", "X"] }]'),
                     ('theta3 = -50.0 }', 'theta3 = -50.0, u = 0.3 }')):
        assert old in src
        src = src.replace(old, new, 1)
    path = tmp_path / "slewing_probe.toml"
    path.write_text(src)
    m = redyn.load_model(path)
    assert ("probe_slide", "stage") in [(x.name, x.kind) for x in m.mechanism.modules]
    mj, data = mr.load_mujoco(m)
    for q, qd, f in _states(m.mechanism, 2, 19):
        mr.set_state(m, mj, data, q, qd, f / 5)
        mujoco.mj_forward(mj, data)
        qdd = mr.coordinate_accelerations(m, mj, mr.exact_constrained_qacc(mj, data))
        ref = m.forward_dynamics(q, qd, f / 5)
        assert np.allclose(qdd, ref, rtol=1e-6, atol=1e-6 * np.abs(ref).max()), (qdd, ref)
