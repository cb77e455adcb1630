"""The native (ctypes) fast path agrees with the library and never returns NaN silently."""

import numpy as np
import pytest


def test_native_call_and_batch_agree_with_forward_dynamics(forging):
    fd = forging.native_forward_dynamics
    rng = np.random.default_rng(3)
    Q = np.radians([-10.0, -80.0]) + 0.2 * rng.standard_normal((200, 2))
    QD = 0.3 * rng.standard_normal((200, 2))
    F = 2e5 * rng.standard_normal((200, 2))
    ref = np.array([forging.forward_dynamics(q, qd, f) for q, qd, f in zip(Q, QD, F)])
    one = np.array([fd(q, qd, f) for q, qd, f in zip(Q, QD, F)])
    np.testing.assert_allclose(one, ref, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(fd.batch(Q, QD, F), ref, rtol=1e-13, atol=1e-12)
    # each call returns a fresh array, not a view of the internal buffer
    a = fd(Q[0], QD[0], F[0])
    fd(Q[1], QD[1], F[1])
    np.testing.assert_array_equal(a, one[0])


def test_native_rejects_nan_and_bad_shapes(forging):
    fd = forging.native_forward_dynamics
    with pytest.raises(ValueError, match="NaN or infinite"):
        fd([np.nan, 0.0], [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="NaN or infinite"):
        fd.batch(np.array([[0.0, np.inf]]), np.zeros((1, 2)), np.zeros((1, 2)))
    with pytest.raises(ValueError):
        fd([0.0, 0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="shape"):
        fd.batch(np.zeros((3, 2)), np.zeros((2, 2)), np.zeros((3, 2)))
