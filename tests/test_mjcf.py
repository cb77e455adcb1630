"""The MuJoCo export (redyn.export.mjcf): the XML loads, the loops close at qpos0, and MuJoCo's
accelerations of the independent coordinates agree with redyn's forward dynamics.

Errors are max |q̈_MuJoCo − q̈_redyn| / max(1, max |q̈_redyn|) over the states below (fixed
seeds; cylinder lengths anywhere in both cylinders' strokes, extending and retracting,
random forces ±300 kN). Measured with mujoco 4.0.1 (MJCF's tightest settings, see the
notes in redyn/mjcf.py):

    model                 MJCF as loaded      load_mujoco(tight)    exact KKT from MuJoCo
    forging_manipulator   1.85e-2             5.6e-9                1.3e-13
    luffing_boom          7.3e-5              5.8e-10               3.0e-15
    excavator_arm         1.85e-4             7.7e-10               4.6e-15
    excavator             7.6e-4              4.8e-9                1.4e-14
    wheel_loader          4.8e-4              5.3e-9                8.8e-15
    luffing_boom, links not merged (10 states, tendon coupling):   2.1e-9   4.5e-14

(over 300 states of the same kind: forging 3.6e-2 / 1.6e-8, luffing 3.5e-4 / 8.3e-9,
excavator 4.8e-4 / 8.0e-10.) The excavator's arm cylinder has its barrel on the boom: its
barrel body is a child of the boom body, hinged at the pivot. The excavator's bucket
four-bar and the wheel loader's Z-bar are RRR dyads: each dyad body hinged at its outer pin
on its host, the inner pin a connect equality (one more per dyad).

As loaded, the error is MuJoCo's constraint softness (impedance clamped at 0.9999,
regulariser from the tree's body_invweight0); shrinking body_invweight0 (load_mujoco) brings
it to ~1e-8; the KKT solve from MuJoCo's own M, bias, Jacobians and J̇ v shows the exported
machine itself equals redyn's to round-off. Each tolerance below sits a little above the
measured figure.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import mujoco_runtime  # noqa: E402  (tests/mujoco_runtime.py)
from commands import run_command  # noqa: E402
from sampling import in_stroke  # noqa: E402  (tests/sampling.py)

import redyn  # noqa: E402
from redyn.export import mjcf

MODELS = ("forging_manipulator", "luffing_boom", "excavator_arm", "excavator", "wheel_loader",
          "loader_crane")
N_STATES = 40
# Tolerances, a little above the figures measured with these states (table above).
TOL_AS_LOADED = {"forging_manipulator": 2.5e-2, "luffing_boom": 1e-4,   # measured 1.85e-2, 7.3e-5,
                 "excavator_arm": 2.5e-4,                               #          1.85e-4,
                 "excavator": 1e-3, "wheel_loader": 6e-4,               #   7.6e-4, 4.8e-4
                 "loader_crane": 4e-4}                                  #   2.1e-4 (a slide)
TOL_TIGHT = {"forging_manipulator": 1e-8, "luffing_boom": 1e-9,         # measured 5.6e-9, 5.8e-10,
             "excavator_arm": 1e-9,                                     #          7.7e-10,
             "excavator": 1e-8, "wheel_loader": 1e-8,                   #   4.8e-9, 5.3e-9
             "loader_crane": 3e-9}                                      #   8.8e-10
TOL_UNMERGED = 3e-9                                                     # measured 2.1e-9
TOL_EXACT = 1e-12                                                       # measured 1.3e-13


@pytest.fixture(scope="module", params=MODELS)
def model(request):
    return redyn.load_model(request.param)


def states(model, count: int, seed: int = 0):
    """(q, q̇, f) with every cylinder length inside its stroke; every other state at rest."""
    rng = np.random.default_rng(seed)
    out = []
    for k, q in zip(range(count), in_stroke(model, rng)):
        qd = rng.uniform(-0.5, 0.5, model.n) if k % 2 else np.zeros(model.n)
        out.append((q, qd, rng.uniform(-3e5, 3e5, model.n_act)))
    return out


def relative_error(a, b) -> float:
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def errors(model, mj, data, count=N_STATES):
    soft, exact = [], []
    for q, qd, f in states(model, count):
        ref = model.forward_dynamics(q, qd, f)
        soft.append(relative_error(mujoco_runtime.forward_dynamics(model, mj, data, q, qd, f), ref))
        kkt = mujoco_runtime.coordinate_accelerations(model, mj, mujoco_runtime.exact_constrained_qacc(mj, data))
        exact.append(relative_error(kkt, ref))
    return np.array(soft), np.array(exact)


def test_xml_loads_and_describes_the_machine(model):
    text = mjcf.to_mjcf(model)
    root = ET.fromstring(text)
    assert root.tag == "mujoco"
    mj = mujoco.MjModel.from_xml_string(text)
    mech = model.mechanism
    assert mj.nu == mech.n_act
    assert mj.opt.gravity[2] == pytest.approx(-mech.gravity)
    assert mj.neq == len(mech.loops) + mech.n_act + len(mech.dyads)
    # masses: every link, dyad and cylinder body, nothing else
    total = sum(l.body.mass for l in mech.links.values()) + sum(
        a.barrel.mass + a.rod.mass for a in mech.actuators.values()) + sum(
        b.body.mass for dy in mech.dyads for b in dy.bodies)
    assert mj.body_mass.sum() == pytest.approx(total, rel=1e-12)
    # every hinge about the plane normal, every slide along a barrel
    for j in range(mj.njnt):
        axis = mj.jnt_axis[j]
        if mj.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            np.testing.assert_allclose(axis, [1, 0, 0])
        else:
            assert mj.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE
            np.testing.assert_allclose(axis, [0, 1, 0])
    # a barrel on the frame is a root body; one on a link hangs from that link's body
    for name, act in mech.actuators.items():
        parent = mj.body(mj.body(f"{name}_barrel").parentid[0]).name
        assert parent == (act.barrel_link or "world")
    # the slide joints carry the motors
    for k, name in enumerate(mech.actuators):
        assert mj.joint(mj.actuator_trnid[k, 0]).name == f"{name}_stroke"
        assert mj.actuator_gear[k, 0] == 1.0


def test_loops_close_at_qpos0_and_qpos0_is_the_reference(model):
    mj = mujoco.MjModel.from_xml_string(mjcf.to_mjcf(model))
    data = mujoco.MjData(mj)
    mujoco.mj_forward(mj, data)
    assert data.nefc == 3 * mj.neq
    assert np.max(np.abs(data.efc_pos)) < 1e-12
    q0 = model.mechanism.q_reference
    qpos, qvel = mujoco_runtime.mujoco_state(model, mj, q0, np.zeros(model.n))
    np.testing.assert_allclose(qpos, mj.qpos0, atol=1e-12)
    np.testing.assert_allclose(mj.key("reference").qpos, mj.qpos0, atol=1e-12)
    # the sites sit on redyn's points
    pts = model.points(q0)
    for s in range(mj.nsite):
        name = mj.site(s).name
        if name in pts:
            np.testing.assert_allclose(data.site_xpos[s], [0, *pts[name]], atol=1e-12)


def test_mujoco_state_satisfies_the_constraints(model):
    mj, data = mujoco_runtime.load_mujoco(model)
    for q, qd, f in states(model, 10, seed=3):
        mujoco_runtime.set_state(model, mj, data, q, qd + 0.3, f)
        mujoco.mj_forward(mj, data)
        assert np.max(np.abs(data.efc_pos)) < 1e-12
        assert np.max(np.abs(data.efc_vel)) < 1e-12
        np.testing.assert_allclose(mujoco_runtime.coordinate_map(model, mj) @ data.qvel, qd + 0.3,
                                   atol=1e-13)
        # the slide joints are the cylinder lengths
        d, _, _ = model.kinematics(q)
        for k, name in enumerate(model.mechanism.actuators):
            assert data.qpos[mj.joint(f"{name}_stroke").qposadr[0]] == pytest.approx(d[k])


def test_accelerations_as_loaded_agree_within_constraint_softness(model):
    mj = mujoco.MjModel.from_xml_string(mjcf.to_mjcf(model))
    soft, exact = errors(model, mj, mujoco.MjData(mj))
    print(f"{model.name}: MJCF as loaded, max relative error {soft.max():.3e} "
          f"(tolerance {TOL_AS_LOADED[model.name]:g}); exact KKT {exact.max():.1e}")
    assert soft.max() < TOL_AS_LOADED[model.name]
    assert exact.max() < TOL_EXACT


def test_accelerations_tight_agree(model):
    mj, data = mujoco_runtime.load_mujoco(model, tight=True)
    soft, exact = errors(model, mj, data)
    print(f"{model.name}: load_mujoco(tight), max relative error {soft.max():.3e} "
          f"(tolerance {TOL_TIGHT[model.name]:g}); exact KKT {exact.max():.1e}")
    assert soft.max() < TOL_TIGHT[model.name]
    assert exact.max() < TOL_EXACT


def test_unmerged_links_coupled_by_tendons():
    """Without welding the hook load to the pendulum, a fixed-tendon equality ties them."""
    model = redyn.load_model("luffing_boom")
    text = mjcf.to_mjcf(model, merge_rigid=False)
    assert "<tendon" in text
    mj, data = mujoco_runtime.load_mujoco(model, tight=True, merge_rigid=False)
    assert mj.njnt == mujoco.MjModel.from_xml_string(mjcf.to_mjcf(model)).njnt + 1
    soft, exact = errors(model, mj, data, count=10)
    assert soft.max() < TOL_UNMERGED and exact.max() < TOL_EXACT


def test_dyad_bodies_hinged_at_outer_pins_inner_pin_connected():
    """Each dyad body hangs from the body carrying its outer pin; its inner pin is a connect
    between the two bodies' sites, and MuJoCo puts those sites on redyn's placed pins."""
    for name in ("excavator", "wheel_loader"):
        model = redyn.load_model(name)
        mj = mujoco.MjModel.from_xml_string(mjcf.to_mjcf(model))
        data = mujoco.MjData(mj)
        for dyad in model.mechanism.dyads:
            for body, (host, _, _) in zip(dyad.bodies, dyad.outer):
                parent = mj.body(mj.body(body.name).parentid[0]).name
                assert parent == (host if host != "ground" else "world")
            eq = mj.equality(f"{dyad.name}_inner")
            assert eq.type[0] == mujoco.mjtEq.mjEQ_CONNECT
        # away from the reference too: the state closes every connect, at the placed pins
        for q, qd, f in states(model, 5, seed=7):
            mujoco_runtime.set_state(model, mj, data, q, qd, f)
            mujoco.mj_forward(mj, data)
            assert np.max(np.abs(data.efc_pos)) < 1e-12
            pts = model.points(q)
            for dyad in model.mechanism.dyads:
                for body in dyad.bodies:
                    for p in body.points:
                        s = mj.site(f"{body.name}.{p}").id
                        np.testing.assert_allclose(data.site_xpos[s],
                                                   [0, *pts[f"{body.name}.{p}"]], atol=1e-12)


def test_a_short_simulation_keeps_the_loops_closed():
    model = redyn.load_model("forging_manipulator")
    mj, data = mujoco_runtime.load_mujoco(model, tight=True)
    mujoco.mj_resetDataKeyframe(mj, data, mj.key("reference").id)
    _, _, G = model.joint_space(model.mechanism.q_reference, np.zeros(2))
    _, J, _ = model.kinematics(model.mechanism.q_reference)
    data.ctrl[:] = np.linalg.solve(J.T, G) * 0.9      # not quite holding: it sinks
    for _ in range(2000):                               # 0.2 s
        mujoco.mj_step(mj, data)
    mujoco.mj_forward(mj, data)
    assert np.all(np.isfinite(data.qpos))
    assert np.max(np.abs(data.efc_pos)) < 1e-6


def test_write_mjcf_never_overwrites(tmp_path):
    model = redyn.load_model("luffing_boom")
    path = mjcf.write_mjcf(model, tmp_path / "boom.xml")
    assert mujoco.MjModel.from_xml_path(str(path)).nu == 1
    with pytest.raises(FileExistsError):
        mjcf.write_mjcf(model, path)
    mjcf.write_mjcf(model, path, overwrite=True)


def test_cli_export_mjcf(tmp_path, capsys):
    out = tmp_path / "fm.xml"
    assert run_command(["export", "mjcf", "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    mj = mujoco.MjModel.from_xml_path(str(out))
    assert mj.nu == 2 and mj.neq == 5
    with pytest.raises(redyn.RedynError, match="--force"):
        run_command(["export", "mjcf", "--out", str(out)])
    assert run_command(["export", "mjcf", "luffing_boom", "--out", str(out), "--force"]) == 0
    assert mujoco.MjModel.from_xml_path(str(out)).nu == 1
    capsys.readouterr()
    assert run_command(["export", "mjcf", "luffing_boom", "--out", "-"]) == 0
    assert capsys.readouterr().out.lstrip().startswith("<mujoco")
    assert run_command(["export", "mjcf", "excavator", "--out", "-"]) == 0
    text = capsys.readouterr().out
    assert mujoco.MjModel.from_xml_string(text).neq == 4     # 3 rod eyes, 1 four-bar pin


def test_cli_export_registered_in_redyn_cli(tmp_path):
    """``redyn export mjcf`` through the main parser and its error handling."""
    from redyn import cli
    out = tmp_path / "x.xml"
    assert cli.main(["export", "mjcf", "--out", str(out)]) == 0
    assert out.exists()
    assert math.isfinite(mujoco.MjModel.from_xml_path(str(out)).body_mass.sum())
