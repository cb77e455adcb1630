"""The slewing machine's dynamics in the plane's own frame (mechanics/plane.py,
``SlewPlane(carriage_frame=True)``): the double-angle tensor ``in_plane`` against the
product R_plane I R_planeᵀ, and the frame's sparsity: a front point is its planar
(lateral, Y, Z) itself, the pins' axis (1, 0, 0). The dynamics themselves are checked
against the spatial oracle in tests/test_slewing.py."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import redyn
from redyn.mechanics.plane import SlewPlane, half_turn, in_plane, plane_frame


def test_in_plane_is_the_rotated_tensor():
    rng = np.random.default_rng(4)
    for _ in range(20):
        A = rng.normal(size=(3, 3))
        I = A @ A.T + np.eye(3)
        phi = rng.uniform(-4, 4)
        P = np.array(ca.DM(plane_frame(np.cos(phi), np.sin(phi))))
        got = np.array(ca.DM(in_plane(ca.SX(ca.DM(I)), np.cos(phi), np.sin(phi))))
        np.testing.assert_allclose(got, P @ I @ P.T, rtol=0, atol=1e-13 * np.abs(I).max())


@pytest.fixture(scope="module")
def slew():
    return redyn.load_model("slewing_excavator").mechanism.slew


def test_plane_frame_keeps_the_planar_numbers(slew):
    q = ca.SX.sym("q", 4)
    dyn, base = SlewPlane(slew, q, carriage_frame=True), SlewPlane(slew, q)
    p = ca.DM([0.03, 2.75, 0.42])
    assert np.array_equal(np.array(ca.DM(dyn.point(p))), np.array(p))
    assert ca.DM(dyn.gravity(ca.DM([0, 0, -9.81]))).full().ravel().tolist() == [0, 0, -9.81]
    # the carriage's pin O is the plane's origin; its points map as the base frame's at ψ = 0
    O = ca.DM(dyn.carriage_point(slew.points["O"]))
    assert np.abs(np.array(O)).max() < 1e-15
    F, A = np.asarray(slew.frame), slew.points["A"]
    base_A, base_O = (np.array(x).ravel() for x in
                      ca.Function("at0", [q], [base.carriage_point(A), base.O])(np.zeros(4)))
    in_plane_A = np.array(ca.DM(dyn.carriage_point(A))).ravel()
    np.testing.assert_allclose(base_O + F @ in_plane_A, base_A, atol=1e-14)


def test_half_turn_is_the_rod_frame():
    """A rod's frame is its barrel's turned by π about n: its tensor turned into the
    barrel's frame (``half_turn``) rotates in the plane with the barrel's (c, s) exactly as
    the rod's own tensor with (−c, −s) — the identity that lets a cylinder's two parts
    share one rotational term (symbolic._cylinder_module)."""
    rng = np.random.default_rng(9)
    for _ in range(20):
        A = rng.normal(size=(3, 3))
        I = A @ A.T + np.eye(3)
        phi = rng.uniform(-4, 4)
        c, s = np.cos(phi), np.sin(phi)
        P = np.array(ca.DM(plane_frame(-c, -s)))
        got = np.array(ca.DM(in_plane(half_turn(ca.SX(ca.DM(I))), c, s)))
        np.testing.assert_allclose(got, P @ I @ P.T, rtol=0, atol=1e-13 * np.abs(I).max())



def _parts_turned_apart(act, cl, gravity, params, plane):
    """The cylinder module of a slewing machine with each part's tensor turned by its own
    frame (barrel (c, s), rod (−c, −s)): the reference for the shared term."""
    from redyn.mechanics.kinematics import X_AXIS, BodyChain
    from redyn.mechanics.modules import module_dynamics
    from redyn.mechanics.plane import tensor
    from redyn.mechanics.symbolic import _com, _part_com
    u, bodies = cl.u, []
    perp = ca.vertcat(0, -u[2], u[1])
    for k, (name, part) in enumerate(((f"{act.name}.barrel", act.barrel),
                                      (f"{act.name}.rod", act.rod))):
        m, I = params[name][:2]
        a, b, c = _part_com(_com(params, name, part.com))
        sign, origin = (1, cl.L) if k == 0 else (-1, cl.L + cl.d * u)
        com = origin + sign * (a * u + b * perp) + c * X_AXIS
        bc = plane.carried(BodyChain(cl.chain, cl.n_base + 1 + k, cl.J, cl.H, cl.eta))
        bodies.append(plane.body(name, m, tensor(None, I), plane.point(com), bc,
                                 sign * u[1], sign * u[2]))
    return module_dynamics(bodies, gravity), (bc.J, bc.H, bc.eta)


def test_cylinder_parts_share_their_rotational_terms(monkeypatch):
    """Each cylinder's barrel and rod turn together, so they carry one tensor
    (symbolic._cylinder_module): the slewing excavator's q̈ in fewer operations than with
    each part turned apart (1807 instructions before), and M, C q̇, G equal to those of
    the parts turned apart — with general tensors (identification's standard parameters:
    xz, yz entries of every rod and barrel ≠ 0, which the file's cylinders lack; the
    file's q̈ against the spatial oracle is tests/test_slewing.py's)."""
    from redyn.mechanics import symbolic
    from redyn.mechanics.inertial_spatial import body_names, standard_bodies
    model = redyn.load_model("slewing_excavator")
    assert model._fd.n_instructions() <= 1740
    mech = model.mechanism
    rng = np.random.default_rng(3)
    pi = []
    for _ in body_names(mech):
        A = rng.normal(size=(3, 3))
        I = A @ A.T + 3 * np.eye(3)
        pi += [rng.uniform(5, 50), *rng.normal(size=3), I[0, 0], I[1, 1], I[2, 2],
               I[0, 1], I[0, 2], I[1, 2]]
    bodies, payload = standard_bodies(mech, ca.SX(ca.DM(pi)))

    def terms():
        s = symbolic.build(mech, bodies=bodies, payload=payload)
        return ca.Function("t", [s.q, s.qdot], [s.M, s.Cqd, s.G])

    shared = terms()
    monkeypatch.setattr(symbolic, "_cylinder_module", _parts_turned_apart)
    apart = terms()
    for _ in range(5):
        q, qd = rng.uniform(-0.5, 0.5, 4) + [0, 0.4, -1.2, -0.8], 2 * rng.normal(size=4)
        for a, b in zip(shared(q, qd), apart(q, qd)):
            a, b = np.array(a), np.array(b)
            assert np.linalg.norm(a - b) <= 1e-12 * np.linalg.norm(b)


def test_carriage_has_no_velocity_terms():
    """The carriage turns about the fixed slew axis with a constant inertia about it, so
    its velocity products Gᵀ m a + Gωᵀ (I α + ω × I ω) — which the model skips
    (``velocity_terms=False``) — cancel exactly: evaluated anyway, they are round-off at
    fast swings, with the file's full carriage tensor (xz entry) and com off the axis."""
    from dataclasses import replace

    from redyn.mechanics.modules import ModuleDynamics
    model = redyn.load_model("slewing_excavator")
    links = next(t for t in model.symbolic.modules if t.name == "links")
    carriage = next(b for b in links.dynamics.bodies if b.name == "carriage")
    assert not carriage.velocity_terms
    alive = replace(carriage, velocity_terms=True)
    qd = ca.SX.sym("qd", 4)
    one = ModuleDynamics(ca.SX.eye(4), [], ca.SX.zeros(4), (alive,))
    f = ca.Function("c", [model.symbolic.q, qd], [one.bias(qd)])
    rng = np.random.default_rng(5)
    scale = carriage.mass * 9.0 + 1e4          # m r² ψ̇² and I ψ̇² at ψ̇ ~ 3 rad/s
    for _ in range(5):
        out = np.array(f(rng.normal(size=4), 3 * rng.normal(size=4))).ravel()
        assert np.abs(out).max() <= 1e-12 * scale
    skipped = ModuleDynamics(ca.SX.eye(4), [], ca.SX.zeros(4), (carriage,))
    assert skipped.bias(qd).is_zero()
