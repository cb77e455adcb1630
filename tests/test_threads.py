"""Native code under threads: every native function and both integrators give, from many
threads at once, bitwise the results of serial calls; the compile cache survives
concurrent builders (threads and processes) on an empty cache."""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ThreadPoolExecutor

import casadi as ca
import numpy as np
import pytest

import redyn
from redyn.native.bdf import NativeBDF
from redyn.native.cache import cache_dir, compiler, shared_library
from redyn.native.function import NativeFunction
from redyn.plant.simulate import valve_inputs
from redyn.plant.simulator import Simulator
from redyn.plant.system import HydraulicSystem

pytestmark = pytest.mark.skipif(compiler() is None, reason="needs a C compiler")
THREADS = 8


def _parallel(work, jobs):
    with ThreadPoolExecutor(THREADS) as pool:
        return list(pool.map(work, jobs))


@pytest.fixture(scope="module")
def forging():
    return redyn.load_model("forging_manipulator")


def _states(model, k, seed=0):
    rng = np.random.default_rng(seed)
    lo = np.array([c.lower for c in model.mechanism.coordinates])
    hi = np.array([c.upper for c in model.mechanism.coordinates])
    return [(rng.uniform(lo, hi), rng.normal(0, 0.2, model.n), rng.normal(0, 1e5, model.n_act))
            for _ in range(k)]


def test_native_forward_dynamics_threads_bitwise(forging):
    fd = forging.native_forward_dynamics
    states = _states(forging, 400)
    serial = [fd(*s) for s in states]
    parallel = _parallel(lambda s: fd(*s), states * 1)
    for a, b in zip(serial, parallel):
        assert np.array_equal(a, b)
    Q, QD, F = (np.array([s[i] for s in states]) for i in range(3))
    batch = fd.batch(Q, QD, F)
    batches = _parallel(lambda _: fd.batch(Q, QD, F), range(THREADS))
    for b in batches:
        assert np.array_equal(b, batch)
    assert np.array_equal(batch, np.array(serial))


def test_native_function_fresh_cache_from_threads(tmp_path, monkeypatch):
    """An empty cache and many threads building the same library at once: all succeed."""
    monkeypatch.setenv("REDYN_CACHE", str(tmp_path / "cache"))
    x = ca.SX.sym("x", 3)
    f = ca.Function("threads_fresh", [x], [ca.vertcat(ca.sin(x[0]) * x[1], x[2] ** 2)])
    fns = _parallel(lambda _: NativeFunction(f), range(THREADS))
    ref = np.array(f([0.3, 2.0, -1.5])).ravel()
    for g in fns:
        assert np.array_equal(g([0.3, 2.0, -1.5]), ref)
    assert len(list((tmp_path / "cache").glob("*.so"))) == 1
    assert not list((tmp_path / "cache").glob(".build-*"))   # no temporary left behind


def _build_in_process(args):
    cache, tag = args
    os.environ["REDYN_CACHE"] = cache
    lib = shared_library("redyn_process_race", "process race " + tag,
                         lambda: "double redyn_race(double x) { return 2 * x; }\n")
    return str(lib)


def test_compile_cache_concurrent_processes(tmp_path):
    cache = str(tmp_path / "cache")
    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(4) as pool:
        libs = pool.map(_build_in_process, [(cache, "same")] * 8)
    assert len(set(libs)) == 1 and os.path.exists(libs[0])


def test_cache_key_names_the_compiler(tmp_path, monkeypatch):
    """Another compiler (here: another path to it) builds another library."""
    monkeypatch.setenv("REDYN_CACHE", str(tmp_path / "cache"))
    src = lambda: "double redyn_cc(double x) { return x; }\n"   # noqa: E731
    a = shared_library("redyn_cc_key", "same text", src)
    alias = tmp_path / "gcc-alias"
    alias.symlink_to(compiler())
    monkeypatch.setenv("CC", str(alias))
    b = shared_library("redyn_cc_key", "same text", src)
    assert a != b and a.exists() and b.exists()


def test_native_bdf_threads_bitwise():
    t, x, p = ca.SX.sym("t"), ca.SX.sym("x", 2), ca.SX.sym("p", 1)
    vdp = ca.Function("vdp_threads", [t, x, p],
                      [ca.vertcat(x[1], p[0] * (1 - x[0] ** 2) * x[1] - x[0])])
    bdf = NativeBDF(vdp)
    grid = np.linspace(0.1, 10, 50)
    jobs = [(2.0 + 0.1 * k, 5.0 + k) for k in range(16)]
    run = lambda j: bdf.solve([j[0], 0.0], [j[1]], grid, rtol=1e-7).x   # noqa: E731
    serial = [run(j) for j in jobs]
    for a, b in zip(serial, _parallel(run, jobs)):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("method", ["bdf", "cvodes"])
def test_one_simulator_from_many_threads_bitwise(forging, method):
    """One Simulator shared by many threads (the BDF in C on the stack; CVODES one
    integrator per thread) gives the serial results bit for bit."""
    system = HydraulicSystem(forging)
    sim = Simulator(system, valve_inputs(forging, None), 1e-6, None, method=method)
    overrides = [{"lift.coulomb_friction": 1000.0 + 400 * k} for k in range(8)]
    run = lambda o: redyn.simulate(forging, duration=2.0, simulator=sim,   # noqa: E731
                                   parameters=o).d
    serial = [run(o) for o in overrides]
    for a, b in zip(serial, _parallel(run, overrides)):
        assert np.array_equal(a, b)


def test_cache_dir_is_the_environment_setting(tmp_path, monkeypatch):
    monkeypatch.setenv("REDYN_CACHE", str(tmp_path))
    assert cache_dir() == tmp_path


@pytest.mark.parametrize("controller", ["pi", "python"])
def test_closed_loops_from_many_threads_bitwise(forging, controller):
    """Closed loops on one plant from many threads (each run with its own carried BDF
    memory and lean-call buffers) give the serial results bit for bit."""
    from redyn.control import simulate_closed_loop

    refs = [{"lift": f"1.30213126 - {0.005 * (k + 1)}*(1-cos(pi*t))"} for k in range(6)]
    ctrl = "pi" if controller == "pi" else (lambda t, y: 800.0 * (y.d_ref - y.d))
    run = lambda r: simulate_closed_loop(forging, ctrl, 1e-3, r, duration=0.3).d  # noqa: E731
    serial = [run(r) for r in refs]
    for a, b in zip(serial, _parallel(run, refs)):
        assert np.array_equal(a, b)


def test_model_fast_path_from_many_threads_bitwise(forging):
    """Model's compiled methods (mechanics/fast_path.py) from many threads at once."""
    for name in ("kinematics", "actuator_space"):
        forging._fast.build(name)
    states = _states(forging, 200, seed=7)
    d = [forging.kinematics(q)[0] for q, _, _ in states]
    work = lambda k: (forging.kinematics(states[k][0]),                       # noqa: E731
                      forging.actuator_space(d[k], states[k][1]))
    serial = [work(k) for k in range(len(states))]
    for a, b in zip(serial * 2, _parallel(work, list(range(len(states))) * 2)):
        for x, y in zip((*a[0], *a[1]), (*b[0], *b[1])):
            assert np.array_equal(x, y)
