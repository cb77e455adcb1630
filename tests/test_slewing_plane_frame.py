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
from redyn.mechanics.plane import SlewPlane, in_plane, plane_frame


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
