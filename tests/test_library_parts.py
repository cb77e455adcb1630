"""Libraries of several translation units compiled in parallel (native/cache.py,
``shared_library_parts``; issue 27, point 2): the parts link into one library, each at
its own optimization, a failing part is a warning and None (the virtual machine then),
and the BDF built so integrates as the single-file build did."""

import ctypes
import warnings

import casadi as ca
import numpy as np
import pytest

from redyn.native import cache
from redyn.native.bdf import NativeBDF


def test_two_parts_link_and_call_each_other(tmp_path, monkeypatch):
    monkeypatch.setenv("REDYN_CACHE", str(tmp_path))
    parts = [("double twice(double x);\ndouble redyn_test_four(double x) "
              "{ return twice(twice(x)); }\n", None),
             ("double twice(double x) { return 2 * x; }\n", "-O0")]
    lib = cache.shared_library_parts("redyn_test_parts", "k1", lambda: parts)
    assert lib is not None and lib.exists()
    fn = ctypes.CDLL(str(lib)).redyn_test_four
    fn.argtypes, fn.restype = [ctypes.c_double], ctypes.c_double
    assert fn(1.25) == 5.0
    again = cache.shared_library_parts("redyn_test_parts", "k1",
                                       lambda: pytest.fail("rebuilt a cached library"))
    assert again == lib


def test_a_failing_part_is_a_warning_and_none(tmp_path, monkeypatch):
    monkeypatch.setenv("REDYN_CACHE", str(tmp_path))
    monkeypatch.setattr(cache, "_FAILED", set())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        lib = cache.shared_library_parts("redyn_test_bad", "k2",
                                         lambda: [("int ok(void) { return 1; }\n", None),
                                                  ("this is not C\n", None)])
    assert lib is None
    assert any("compiling with" in str(w.message) for w in caught)
    assert not list(tmp_path.glob("*.so"))


def test_split_bdf_integrates_a_stiff_system_exactly(tmp_path, monkeypatch):
    monkeypatch.setenv("REDYN_CACHE", str(tmp_path))
    t, x, p = ca.SX.sym("t"), ca.SX.sym("x", 2), ca.SX.sym("p", 1)
    f = ca.Function("split_test", [t, x, p], [ca.vertcat(-p[0] * x[0], x[0] - x[1])])
    bdf = NativeBDF(f)
    assert list(tmp_path.glob("redyn_bdf_split_test_*.so"))
    ts = np.linspace(0.1, 2.0, 20)
    sol = bdf.solve(np.array([1.0, 0.0]), np.array([50.0]), ts, rtol=1e-10, atol=1e-12)
    a = 50.0
    x0 = np.exp(-a * ts)
    x1 = (np.exp(-ts) - np.exp(-a * ts)) / (a - 1)
    np.testing.assert_allclose(sol.x[:, 0], x0, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(sol.x[:, 1], x1, rtol=1e-6, atol=1e-9)
