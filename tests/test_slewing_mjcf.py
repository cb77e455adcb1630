"""The slewing excavator in MuJoCo (issue 26): the MJCF export in 3-D (the planar tree on
a welded plane body, on the carriage hinged about the slew axis, full inertia tensors)
loaded by MuJoCo gives redyn's q̈ to 1e-8 at random states with fast swings."""

from __future__ import annotations

import numpy as np
import pytest

import redyn

mujoco = pytest.importorskip("mujoco")
from mujoco_runtime import (  # noqa: E402
    coordinate_accelerations,
    exact_constrained_qacc,
    forward_dynamics,
    load_mujoco,
)
from test_slewing import _states  # noqa: E402


@pytest.fixture(scope="module")
def model():
    return redyn.load_model("slewing_excavator")


@pytest.fixture(scope="module")
def loaded(model):
    return load_mujoco(model)


def test_sites_where_redyn_puts_them(model, loaded):
    mj, data = loaded
    for q, qd, u in _states(3, seed=2):
        forward_dynamics(model, mj, data, q, qd, u)
        pts = model.positions(q)
        for s in range(mj.nsite):
            name = mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_SITE, s)
            if name in pts:
                np.testing.assert_allclose(data.site_xpos[s], pts[name], atol=1e-12, err_msg=name)
    assert mj.nu == 4 and mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_ACTUATOR, 0) == "swing"


def test_mujoco_accelerations_equal_redyn(model, loaded):
    """q̈ of mj_forward within 1e-8 (measured 4.4e-10); the hard-constrained KKT from
    MuJoCo's own M, bias, Jacobians and J̇ v to round-off (3e-14)."""
    mj, data = loaded
    worst = worst_exact = 0.0
    for q, qd, u in _states(10):
        ref = model.forward_dynamics(q, qd, u)
        got = forward_dynamics(model, mj, data, q, qd, u)
        exact = coordinate_accelerations(model, mj, exact_constrained_qacc(mj, data))
        worst = max(worst, np.linalg.norm(got - ref) / np.linalg.norm(ref))
        worst_exact = max(worst_exact, np.linalg.norm(exact - ref) / np.linalg.norm(ref))
    assert worst <= 1e-8
    assert worst_exact <= 1e-12


def test_cli_export(tmp_path):
    from commands import run_cli
    done = run_cli("export", "mjcf", "slewing_excavator", "--out", "m.xml", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    mj = mujoco.MjModel.from_xml_path(str(tmp_path / "m.xml"))
    assert mj.njnt == 12 and mj.jnt_type[0] == mujoco.mjtJoint.mjJNT_HINGE
    np.testing.assert_allclose(mj.jnt_axis[0], [0, 0, 1])
