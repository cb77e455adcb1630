"""redyn's machines in Pinocchio (benchmarks/peers_pinocchio.py): a kinematic tree of
the links and the cylinder bodies with the loop closures as rigid point constraints.
Pinocchio's accelerations agree with redyn's forward dynamics to 1e-9 relative.

Measured (pin 4.1.0, 60 states each; error = max |Δq̈| / max |q̈|): forging manipulator,
explicit KKT solve from crba / rnea / frame Jacobians / J̇ v 7.5e-14, pin.constraintDynamics
(proximal, mu 1e-12, 3 iterations) 5.3e-14; the luffing boom, built by the same code,
3.2e-15 and 4.3e-15; the excavator (bucket four-bar: one RRR dyad, barrels on the boom and
the arm) 1.1e-14 and 1.2e-14; the wheel loader (Z-bar) 1.3e-14 and 8.1e-15; the slewing
excavator (3-D: the carriage on a slew joint, full tensors) 3.8e-15 and 5.2e-15 at 10 states.
Tolerance: 1e-9 (the requirement).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from sampling import in_stroke  # noqa: E402  (tests/sampling.py)

import redyn  # noqa: E402

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"
TOL = 1e-9


def _peers():
    spec = importlib.util.spec_from_file_location("_peers_pinocchio",
                                                  BENCHMARKS / "peers_pinocchio.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module          # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def peers():
    return _peers()


@pytest.fixture(scope="module", params=["forging_manipulator", "luffing_boom", "excavator",
                                        "wheel_loader", "loader_crane",
                                        "slewing_excavator"])
def machine(request, peers):
    model = redyn.load_model(request.param)
    return model, peers.build(model)


def states(model, count, seed=0):
    """Random states: every cylinder inside its stroke, q̇ of both signs, forces ±300 kN."""
    rng = np.random.default_rng(seed)
    return [(q, rng.uniform(-0.8, 0.8, model.n), rng.uniform(-3e5, 3e5, model.n_act))
            for _, q in zip(range(count), in_stroke(model, rng))]


def rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def test_tree_and_constraints(machine):
    model, m = machine
    mech = model.mechanism
    total = sum(l.body.mass for l in mech.links.values()) + sum(
        a.barrel.mass + a.rod.mass for a in mech.cylinders.values()) + sum(
        b.body.mass for dy in mech.dyads for b in dy.bodies) + (
        mech.slew.body.mass if mech.slew is not None else 0.0)
    assert sum(i.mass for i in m.pm.inertias) == pytest.approx(total, rel=1e-12)
    assert len(m.contact_models) == len(mech.loops) + len(mech.cylinders) + len(mech.dyads)
    assert all(cm.type == pin.ContactType.CONTACT_3D for cm in m.contact_models)
    # redyn's state closes every constraint, at position and velocity level
    for q, qd, _ in states(model, 5, seed=1):
        qp, v = m.state(q, qd)
        pin.forwardKinematics(m.pm, m.data, qp, v)
        pin.updateFramePlacements(m.pm, m.data)
        for _, fa, fb in m.constraints:
            gap = m.data.oMf[fa].translation - m.data.oMf[fb].translation
            dv = (pin.getFrameVelocity(m.pm, m.data, fa, pin.LOCAL_WORLD_ALIGNED).linear
                  - pin.getFrameVelocity(m.pm, m.data, fb, pin.LOCAL_WORLD_ALIGNED).linear)
            assert np.max(np.abs(gap)) < 1e-12 and np.max(np.abs(dv)) < 1e-12
        np.testing.assert_allclose(m.coordinates(v), qd, atol=1e-14)
        pts = model.positions(q)                   # (0, Y, Z) for a planar machine
        for name, fid in m.frames.items():
            if name in pts:
                np.testing.assert_allclose(m.data.oMf[fid].translation, pts[name],
                                           atol=1e-12)


@pytest.mark.parametrize("method", ["kkt", "constraint_dynamics"])
def test_accelerations_agree_with_redyn(machine, method):
    model, m = machine
    errs = []
    for q, qd, f in states(model, 60):
        errs.append(rel(m.forward_dynamics(q, qd, f, method), model.forward_dynamics(q, qd, f)))
    print(f"{model.name} {method}: max relative error {max(errs):.2e}")
    assert max(errs) < TOL


def test_constraint_dynamics_has_converged(peers):
    """3 proximal iterations give the accelerations of 50 (the settings are not a truncation)."""
    model = redyn.load_model("forging_manipulator")
    m = peers.build(model)
    for q, qd, f in states(model, 10, seed=2):
        qp, v = m.state(q, qd)
        tau = m.tau(f)
        a3 = np.array(m.constraint_dynamics(qp, v, tau))
        m.prox = pin.ProximalSettings(peers.PROX_ACCURACY, peers.PROX_MU, 50)
        a50 = np.array(m.constraint_dynamics(qp, v, tau))
        m.prox = pin.ProximalSettings(peers.PROX_ACCURACY, peers.PROX_MU, peers.PROX_MAX_ITER)
        assert rel(a3, a50) < 1e-12
