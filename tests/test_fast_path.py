"""Model's methods from compiled code (mechanics/fast_path.py) against the same methods in
CasADi's virtual machine (the independent path): values, errors, threads."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import casadi as ca
import numpy as np
import pytest

import redyn
from redyn.errors import InputError, SingularConfigurationError, UnreachableError
from redyn.mechanics.fast_path import NAMES, WARM_CALLS, lever_ratio_sx
from redyn.mechanics.singularity import lever_ratio
from redyn.native.cache import compiler

pytestmark = pytest.mark.skipif(compiler() is None, reason="needs a C compiler")


def _pair(name):
    """(compiled, virtual machine) models of one machine, every fast call built."""
    fast, slow = redyn.load_model(name), redyn.load_model(name)
    for f in NAMES:
        if f in ("from_actuator", "actuator_space") and not fast.fully_actuated:
            continue
        assert fast._fast.build(f) is not None
    slow._fast._calls = dict.fromkeys(NAMES)            # never compiled
    return fast, slow


@pytest.fixture(scope="module")
def forging_pair():
    return _pair("forging_manipulator")


def _states(model, k, seed=0):
    rng = np.random.default_rng(seed)
    lo = np.array([c.lower for c in model.mechanism.coordinates])
    hi = np.array([c.upper for c in model.mechanism.coordinates])
    return [(rng.uniform(lo, hi), rng.normal(0, 0.3, model.n), rng.normal(0, 1e5, model.n_act))
            for _ in range(k)]


def _close(a, b):
    a, b = (x if isinstance(x, tuple) else (x,) for x in (a, b))
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert x.shape == y.shape
        np.testing.assert_allclose(x, y, rtol=1e-11, atol=1e-11 * (np.abs(y).max() + 1e-300))


@pytest.mark.parametrize("name", ["forging_manipulator", "luffing_boom", "excavator",
                                  "wheel_loader", "loader_crane"])
def test_compiled_methods_equal_the_virtual_machine(name):
    fast, slow = _pair(name)
    for q, qd, f in _states(fast, 40):
        for method, args in (("kinematics", (q,)), ("to_actuator", (q, qd)),
                             ("joint_space", (q, qd)), ("forward_dynamics", (q, qd, f))):
            _close(getattr(fast, method)(*args), getattr(slow, method)(*args))
        if fast.fully_actuated:
            d, dd = slow.to_actuator(q, qd)
            try:
                ref = slow.from_actuator(d, dd)
            except SingularConfigurationError:
                with pytest.raises(SingularConfigurationError):
                    fast.from_actuator(d, dd)
                continue
            _close(fast.from_actuator(d, dd), ref)
            _close(fast.actuator_space(d, dd), slow.actuator_space(d, dd))


def test_the_fast_path_switches_on_after_warm_calls():
    model = redyn.load_model("forging_manipulator")
    q = model.mechanism.q_reference
    for _ in range(WARM_CALLS):
        model.forward_dynamics(q, np.zeros(2), np.zeros(2))
    assert "forward_dynamics" not in model._fast._calls
    model.forward_dynamics(q, np.zeros(2), np.zeros(2))
    assert model._fast._calls["forward_dynamics"] is not None


def test_outputs_are_fresh_arrays(forging_pair):
    fast, _ = forging_pair
    q = fast.mechanism.q_reference
    d1, J1, _ = fast.kinematics(q)
    d1_copy = d1.copy()
    fast.kinematics(q + 0.1)
    np.testing.assert_array_equal(d1, d1_copy)            # not overwritten by the next call
    J1[0, 0] = 99.0
    assert fast.kinematics(q)[1][0, 0] != 99.0


@pytest.mark.parametrize("method, args, match", [
    ("kinematics", ([0.1, 0.2, 0.3],), r"q must have shape \(2,\), got \(3,\)"),
    ("kinematics", (0.1,), r"q must have shape \(2,\), got \(\)"),
    ("kinematics", ([[0.1, 0.2]],), r"q must have shape \(2,\), got \(1, 2\)"),
    ("kinematics", ([np.nan, 0.2],), r"q contains NaN or inf"),
    ("forward_dynamics", ([0.1, 0.2], [0, 0], [1.0, np.inf]), r"f contains NaN or inf"),
    ("joint_space", ([0.1, 0.2], [0, 0, 0]), r"qdot must have shape \(2,\)"),
    ("from_actuator", ([1.3, np.nan], [0, 0]), r"d contains NaN or inf"),
    ("actuator_space", ([1.3, 1.4], [0]), r"ddot must have shape \(2,\)"),
])
def test_bad_input_is_refused_as_by_the_virtual_machine(forging_pair, method, args, match):
    for model in forging_pair:
        with pytest.raises(InputError, match=match):
            getattr(model, method)(*args)


def test_unreachable_and_singular_configurations(forging_pair):
    fast, slow = forging_pair
    for model in (fast, slow):
        with pytest.raises(UnreachableError, match="cannot be reached"):
            model.from_actuator([5.0, 5.0], [0.0, 0.0])
        with pytest.raises(UnreachableError):
            model.actuator_space([0.1, 5.0], [0.0, 0.0])


def test_lever_ratio_in_closed_form_equals_numpy():
    """The symbolic lever ratio (one or two cylinders) against singularity.lever_ratio on
    random J, near-singular ones and rank-deficient ones."""
    rng = np.random.default_rng(2)
    for m, n in ((1, 1), (1, 3), (2, 2), (2, 3), (2, 5)):
        J, J_ref = ca.SX.sym("J", m, n), rng.normal(size=(m, n))
        f = ca.Function("ratio", [J], [lever_ratio_sx(J, J_ref)])
        for k in range(50):
            A = rng.normal(size=(m, n))
            if k % 5 == 0 and m == 2:
                A[1] = A[0] * 2 + (1e-9 if k % 10 else 0.0)      # near and at a toggle
            assert float(f(A)) == pytest.approx(float(lever_ratio(A, J_ref)), rel=1e-7,
                                                abs=1e-12)
    # three cylinders: the closed form of test_toggles.py; four: NumPy's SVD
    assert lever_ratio_sx(ca.SX.sym("J", 3, 3), np.eye(3)) is not None
    assert lever_ratio_sx(ca.SX.sym("J", 4, 4), np.eye(4)) is None


def test_threads_give_the_serial_results(forging_pair):
    fast, _ = forging_pair
    states = _states(fast, 200, seed=4)
    serial = [(fast.kinematics(q), fast.forward_dynamics(q, qd, f)) for q, qd, f in states]
    with ThreadPoolExecutor(8) as pool:
        parallel = list(pool.map(lambda s: (fast.kinematics(s[0]),
                                            fast.forward_dynamics(*s)), states * 3))
    for i, (kin, fd) in enumerate(parallel):
        ref_kin, ref_fd = serial[i % len(states)]
        for a, b in zip(kin, ref_kin):
            assert np.array_equal(a, b)
        assert np.array_equal(fd, ref_fd)
