"""The one-C-call entries (native/function.py ``direct``) behind Model's compiled methods
and the compiled linearize: equal to their checked Python fallback bit for bit, every
other case handed to that fallback (same results, same errors), fresh arrays, no leaks."""

from __future__ import annotations

import re
import sys

import casadi as ca
import numpy as np
import pytest

import redyn
from redyn.control.linearize import Linearization, _Compiled
from redyn.errors import InputError, SingularConfigurationError, UnreachableError
from redyn.mechanics.fast_path import NAMES
from redyn.native.cache import compiler
from redyn.native.direct import numpy_api, python_header
from redyn.native.function import direct

pytestmark = pytest.mark.skipif(compiler() is None or python_header() is None
                                or numpy_api() is None,
                                reason="needs a C compiler, Python's headers and numpy's C API")

BUILTIN = type(len)


@pytest.fixture(scope="module")
def forging():
    model = redyn.load_model("forging_manipulator")
    for name in NAMES:
        assert model._fast.build(name) is not None
    return model


def _args(model):
    q, qd, f = np.radians([-10.0, -80.0]), np.array([0.1, -0.05]), np.array([1e5, -2e4])
    d, dd = model.to_actuator(q, qd)
    return {"kinematics": (q,), "to_actuator": (q, qd), "joint_space": (q, qd),
            "forward_dynamics": (q, qd, f), "from_actuator": (d, dd),
            "actuator_space": (d, dd)}


def _fallback(call):
    return call.__self__[0]


def _same(a, b):
    a, b = (x if isinstance(x, tuple) else (x,) for x in (a, b))
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert type(x) is np.ndarray and x.dtype == np.float64 and x.shape == y.shape
        assert np.array_equal(x, y)


def test_compiled_methods_are_direct_and_equal_their_fallback(forging):
    for name, args in _args(forging).items():
        call = forging._fast._calls[name]
        assert type(call) is BUILTIN
        _same(call(*args), _fallback(call)(*args))
        _same(getattr(forging, name)(*args), _fallback(call)(*args))


def test_other_inputs_go_to_the_fallback_with_the_same_results(forging):
    """Lists, integers, float32, big-endian, non-contiguous and read-only arrays: all
    accepted as before (the checked path), with the same results."""
    for name, args in _args(forging).items():
        ref = getattr(forging, name)(*args)
        variants = [
            [a.tolist() for a in args],
            [a.astype(np.longdouble) for a in args],                     # (same values)
            [a.astype(">f8") for a in args],
            [np.repeat(a, 2)[::2] for a in args],                        # strided views
            [a.reshape(1, -1)[0] for a in args],
        ]
        frozen = [a.copy() for a in args]
        for a in frozen:
            a.flags.writeable = False
        variants.append(frozen)
        for v in variants:
            _same(getattr(forging, name)(*v), ref)


@pytest.mark.parametrize("method, args, error, match", [
    ("kinematics", ([0.1, 0.2, 0.3],), InputError, r"q must have shape \(2,\), got \(3,\)"),
    ("kinematics", (np.array([[0.1, 0.2]]),), InputError, r"got \(1, 2\)"),
    ("kinematics", (np.array([np.nan, 0.2]),), InputError, "q contains NaN or inf"),
    ("kinematics", (np.array([np.inf, 0.2]),), InputError, "q contains NaN or inf"),
    ("joint_space", (np.zeros(2), np.array([0.0, -np.inf])), InputError,
     "qdot contains NaN or inf"),
    ("forward_dynamics", (np.zeros(2), np.zeros(2), np.array([1.0, np.nan])), InputError,
     "f contains NaN or inf"),
    ("forward_dynamics", (np.zeros(2), np.zeros(2)), TypeError, "argument"),
    ("to_actuator", (np.zeros(2), np.zeros(3)), InputError, r"qdot must have shape"),
    ("forward_dynamics", (np.radians([-10.0, -80.0]), np.array([1e200, 1e200]), np.zeros(2)),
     SingularConfigurationError, "forward dynamics is not finite"),
    ("joint_space", (np.radians([-10.0, -80.0]), np.array([1e200, 1e200])),
     SingularConfigurationError, "joint-space dynamics is not finite"),
    ("from_actuator", (np.array([5.0, 5.0]), np.zeros(2)), UnreachableError,
     "cannot be reached"),
    ("actuator_space", (np.array([0.1, 5.0]), np.zeros(2)), UnreachableError,
     "cannot be reached"),
    ("actuator_space", (np.array([1.3, np.nan]), np.zeros(2)), InputError,
     "d contains NaN or inf"),
])
def test_refusals_are_the_checked_paths(forging, method, args, error, match):
    vm = redyn.load_model("forging_manipulator")
    vm._fast._calls = dict.fromkeys(NAMES)
    with pytest.raises(error, match=match):
        getattr(vm, method)(*args)                       # (the virtual machine's refusal)
    with pytest.raises(error, match=match):
        getattr(forging, method)(*args)
    with pytest.raises(error, match=match):
        forging._fast._calls[method](*args)


def test_singular_and_toggle_refusals_pass_through_the_fallback(forging):
    """A lever ratio below SINGULAR or a transmission angle below TOGGLE_ANGLE: the C
    entry hands over and the checked path raises, as the virtual machine does."""
    vm = redyn.load_model("forging_manipulator")
    vm._fast._calls = dict.fromkeys(NAMES)
    lo = np.array([c.lower for c in forging.mechanism.coordinates])
    hi = np.array([c.upper for c in forging.mechanism.coordinates])
    raised = 0
    for q in np.stack(np.meshgrid(*np.linspace(lo - 0.5, hi + 0.5, 25).T), -1).reshape(-1, 2):
        try:
            d, dd = vm.to_actuator(q, np.array([0.1, 0.1]))
        except SingularConfigurationError:
            continue
        for name in ("from_actuator", "actuator_space"):
            try:
                ref = getattr(vm, name)(d, dd)
            except (SingularConfigurationError, UnreachableError) as e:
                raised += 1
                with pytest.raises(type(e), match=re.escape(str(e).split(" at ")[0][:30])):
                    getattr(forging, name)(d, dd)
                continue
            got = getattr(forging, name)(d, dd)
            for x, y in zip(got, ref):
                np.testing.assert_allclose(x, y, rtol=1e-11, atol=1e-11 * np.abs(y).max())
    assert raised > 0


def test_without_the_direct_entry_the_checked_path_serves(forging, monkeypatch):
    from redyn.mechanics import fast_path

    monkeypatch.setattr(fast_path, "DIRECT", False)
    plain = redyn.load_model("forging_manipulator")
    for name, args in _args(forging).items():
        call = plain._fast.build(name)
        assert call is not None and type(call) is not BUILTIN
        _same(getattr(plain, name)(*args), getattr(forging, name)(*args))


def test_results_are_fresh_arrays(forging):
    for name, args in _args(forging).items():
        out = getattr(forging, name)(*args)
        out = out if isinstance(out, tuple) else (out,)
        again = getattr(forging, name)(*args)
        again = again if isinstance(again, tuple) else (again,)
        for x, y in zip(out, again):
            assert x.base is None and x.flags.owndata and x.flags.writeable
            assert x.flags.c_contiguous and not np.shares_memory(x, y)
            assert not any(np.shares_memory(x, a) for a in args)
        for x in out:
            x[...] = 7.0                   # the caller's to keep and change
        _same(getattr(forging, name)(*args), again)


def test_no_reference_leaks(forging):
    for name, args in _args(forging).items():
        call = forging._fast._calls[name]
        before = [sys.getrefcount(a) for a in args]
        for _ in range(2000):
            call(*args)
        assert [sys.getrefcount(a) for a in args] == before
        bad = list(args)
        bad[0] = bad[0] * np.nan

        def refused(k, call=call, bad=bad):
            for _ in range(k):
                try:
                    call(*bad)
                except InputError:
                    pass
            return [sys.getrefcount(a) for a in bad]
        assert refused(10) == refused(500)        # (no growth through the fallback)


def test_threads_share_a_direct_entry(forging):
    from concurrent.futures import ThreadPoolExecutor

    rng = np.random.default_rng(3)
    qs = [rng.uniform(-0.5, 0.5, 2) + np.radians([-10.0, -80.0]) for _ in range(300)]
    serial = [forging.joint_space(q, q) for q in qs]
    with ThreadPoolExecutor(4) as pool:
        parallel = list(pool.map(lambda q: forging.joint_space(q, q), qs * 3))
    for i, out in enumerate(parallel):
        _same(out, serial[i % len(qs)])


# -- linearize ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def compiled(forging):
    from redyn.control import trim
    from redyn.plant.system import HydraulicSystem

    system = HydraulicSystem(forging)
    d = forging.to_actuator(np.radians([-10.0, -80.0]), np.zeros(2))[0]
    return _Compiled(system), trim(system, d), system


def test_linearize_direct_equals_its_fallback(compiled):
    fast, op, system = compiled
    assert type(fast.call) is BUILTIN
    p = system.parameter_vector()
    for L in (fast(op.z, op.u), fast(op.z, op.u, p), fast(list(op.z), list(op.u)),
              fast.call(op.z, op.u), fast.call(op.z, op.u, None), fast.call(op.z, op.u, p)):
        ref = fast._checked(op.z, op.u, np.asarray(p, float))
        assert type(L) is Linearization
        for key in ("zdot", "A", "B", "C", "D", "z", "u"):
            assert np.array_equal(getattr(L, key), getattr(ref, key))
            assert type(getattr(L, key)) is np.ndarray
        assert (L.state_names, L.input_names, L.output_names) == \
            (ref.state_names, ref.input_names, ref.output_names)
        with pytest.raises(AttributeError):
            L.A = None                                       # still frozen
        assert L.discretize(1e-3)[0].shape == L.A.shape
    L1, L2 = fast(op.z, op.u), fast(op.z, op.u)
    assert all(not np.shares_memory(getattr(L1, k), getattr(L2, k))
               for k in ("zdot", "A", "B", "C", "D"))


def test_linearize_refusals(compiled):
    fast, op, _ = compiled
    with pytest.raises(InputError, match="needs z"):
        fast(op.z[:3], op.u)
    with pytest.raises(InputError, match="not finite"):
        fast(op.z * np.nan, op.u)
    with pytest.raises(InputError, match="needs p"):
        fast(op.z, op.u, np.zeros(2))
    z = op.z.copy()
    z[2] = -1e12                                         # a pressure far outside its range
    try:
        ref = fast._checked(z, op.u, fast._p)
    except InputError:
        with pytest.raises(InputError, match="not finite"):
            fast(z, op.u)
    else:
        assert np.array_equal(fast(z, op.u).A, ref.A)


# -- the generic entry -------------------------------------------------------------------
def test_direct_of_a_small_function():
    x, y = ca.SX.sym("x", 2), ca.SX.sym("y", 3)
    f = ca.Function("redyn_test_direct", [x, y],
                    [ca.vertcat(2 * x, ca.sqrt(y)), ca.vec(ca.mtimes(x, y.T).T)])
    seen = []

    def fallback(*args):
        seen.append(args)
        return "fallback"

    g = direct(f, fallback, [(0, 0, 2, None), (0, 2, 5, None), (1, 0, 6, (2, 3))],
               lower={0: 0.0}, echo=1)
    a, b = np.array([1.0, 2.0]), np.array([0.25, 4.0, 9.0])
    r = g(a, b)
    assert len(r) == 4 and r[3] is a
    _same(r[:3], (2 * a, np.sqrt(b), np.outer(a, b)))
    assert g(a, -b) == "fallback"                        # sqrt: NaN out
    assert g(-a, b) == "fallback"                        # below the lower bound of output 0
    assert g(a) == "fallback" and g([1.0, 2.0], b) == "fallback"
    assert len(seen) == 4
    one = direct(f, fallback, [(1, 0, 6, (3, 2))], single=True)
    _same(one(a, b), np.outer(a, b).reshape(3, 2))
    with pytest.raises(ValueError):
        direct(f, fallback, [(0, 0, 3, (2, 2))])


def test_linearize_after_its_warm_up_is_the_direct_call(forging):
    import gc

    from redyn.control import linearize, trim
    from redyn.control.linearize import _COMPILED, WARM_CALLS
    from redyn.plant.system import HydraulicSystem

    system = HydraulicSystem(forging)
    d = forging.to_actuator(np.radians([-10.0, -80.0]), np.zeros(2))[0]
    op = trim(system, d)
    slow = [linearize(system, op.z, op.u) for _ in range(WARM_CALLS)]
    assert _COMPILED[id(system)][2] is None
    fast = linearize(system, op.z, op.u)
    assert _COMPILED[id(system)][2] is not None
    for key in ("zdot", "A", "B", "C", "D"):
        np.testing.assert_allclose(getattr(fast, key), getattr(slow[-1], key), rtol=1e-12,
                                   atol=1e-12 * np.abs(getattr(slow[-1], key)).max())
    p = system.parameter_vector()
    assert np.array_equal(linearize(system, op.z, op.u, p).A, fast.A)
    with pytest.raises(InputError, match="needs z"):
        linearize(system, op.z[:3], op.u)
    key = id(system)
    del system, op, slow
    gc.collect()
    assert key not in _COMPILED                   # (gone with its system)
