"""The exported C code (redyn.export.c) against the library, for both built-in machines.

The exported file is compiled with the system C compiler (-O1) as a shared library and called
through ctypes; every convenience function is compared with the library (Model.joint_space,
kinematics, forward_dynamics, actuator_space, from_actuator; HydraulicSystem.rhs/jacobian)
at random states to 1e-12 relative. A small C harness, written here, checks that the
header is usable on its own from strict C99.
"""

from __future__ import annotations

import ctypes
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from commands import run_command

import redyn
from redyn import OutputExistsError
from redyn.export.c import export_c
from redyn.native.cache import compiler
from redyn.plant.inputs import parse_input
from redyn.plant.simulate import simulate
from redyn.plant.system import HydraulicSystem

CC = compiler()
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler")
MODELS = ["forging_manipulator", "luffing_boom", "excavator", "wheel_loader", "loader_crane",
          "slewing_excavator"]
RTOL = 1e-12
N_STATES = 25
FLAGS = ["-O0", "-std=c99", "-Wall", "-Wno-unused-parameter", "-fPIC"]


def assert_close(a, b, what):
    """Entry-wise |a - b| <= 1e-12 |b|, entries below 1e-9 of the array's scale compared to
    that floor (so that structural near-zeros from cancellation do not count as relative)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape, what
    scale = np.maximum(np.abs(b), 1e-9 * np.max(np.abs(b)) + 1e-300)
    err = np.max(np.abs(a - b) / scale)
    assert err <= RTOL, f"{what}: relative error {err:.3g}"


class Library:
    """The compiled export of one model: calls wrappers by short name with numpy arrays."""

    def __init__(self, model, path: Path, base: str):
        self.model, self.lib, self.base = model, ctypes.CDLL(str(path)), base

    def has(self, short: str) -> bool:
        return hasattr(self.lib, f"{self.base}_{short}")

    def __call__(self, short: str, *inputs, out_sizes, scalars=()):
        fn = getattr(self.lib, f"{self.base}_{short}")
        args, outs = [], [np.zeros(k) for k in out_sizes]
        for i, x in enumerate(inputs):
            if i in scalars:
                args.append(ctypes.c_double(float(x)))
            else:
                a = np.ascontiguousarray(x, dtype=float)
                args.append(a.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
        fn.restype = ctypes.c_int
        code = fn(*args, *[o.ctypes.data_as(ctypes.POINTER(ctypes.c_double)) for o in outs])
        return code, outs


@pytest.fixture(scope="module", params=MODELS)
def exported(request, tmp_path_factory):
    model = redyn.load_model(request.param)
    out = tmp_path_factory.mktemp(f"c_{model.name}")
    paths = export_c(model, out)
    c_file = out / f"redyn_{model.name}.c"
    lib = out / f"libredyn_{model.name}.so"
    proc = subprocess.run([CC, *FLAGS, "-shared", str(c_file), "-o", str(lib), "-lm"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return model, paths, Library(model, lib, f"redyn_{model.name}")


def random_states(model, rng, count=N_STATES):
    lo = np.array([c.lower for c in model.mechanism.coordinates])
    hi = np.array([c.upper for c in model.mechanism.coordinates])
    for _ in range(count):
        q = lo + (hi - lo) * rng.uniform(0.05, 0.95, model.n)
        yield q, rng.normal(0, 0.5, model.n)


# ---------------------------------------------------------------------------------- the files

def test_files_and_overwrite_refusal(exported, tmp_path):
    model, paths, _ = exported
    assert [p.suffix for p in paths] == [".c", ".h"]
    assert all(p.stat().st_size > 1000 for p in paths)
    first = export_c(model, tmp_path)
    with pytest.raises(OutputExistsError) as exc:
        export_c(model, tmp_path)
    assert isinstance(exc.value, redyn.RedynError)
    again = export_c(model, tmp_path, overwrite=True)
    assert first == again
    # The prefix goes into every name.
    c2, h2 = export_c(model, tmp_path, prefix="ctl")
    assert c2.name == f"ctl_{model.name}.c"
    n = model.n
    assert f"int ctl_{model.name}_M(const double q[{n}], double M[{n * n}]);" in h2.read_text()


def test_header_documents_every_function(exported):
    model, (c_path, h_path), lib = exported
    text = h_path.read_text()
    n, m = model.n, model.n_act
    base = f"redyn_{model.name}"
    protos = [f"int {base}_M(const double q[{n}], double M[{n * n}]);",
              f"int {base}_Cqd(const double q[{n}], const double qdot[{n}], double Cqd[{n}]);",
              f"int {base}_G(const double q[{n}], double G[{n}]);",
              f"int {base}_J(const double q[{n}], double J[{m * n}]);",
              f"int {base}_H(const double q[{n}], double H[{n * n * m}]);",
              f"int {base}_q_to_d(const double q[{n}], double d[{m}]);",
              f"int {base}_forward_dynamics(const double q[{n}], const double qdot[{n}], "
              f"const double f[{m}], double qddot[{n}]);"]
    for p in protos:
        assert p in text
    assert "column-major" in text and "(kg m^2)" in text and "(rad)" in text
    system = HydraulicSystem(model)
    for name in system.parameter_names + system.state_names():
        assert name in text
    assert f"#define {base.upper()}_N_P {len(system.parameter_names)}" in text
    if model.fully_actuated:
        for short in ("d_to_q", "D_d", "Cd_dd", "G_d"):
            assert f"int {base}_{short}(" in text and lib.has(short)
    else:
        # The luffing boom has no actuator-space form: the header says so, and why.
        assert "Not exported for this machine" in text
        assert "not fully actuated" in text
        for short in ("d_to_q", "D_d", "Cd_dd", "G_d"):
            assert f"{base}_{short}(" not in text and not lib.has(short)


# ----------------------------------------------------------------------- against the library

def test_joint_space_functions(exported):
    model, _, lib = exported
    n, m = model.n, model.n_act
    rng = np.random.default_rng(1)
    system = HydraulicSystem(model)
    sy = system.symbolic
    fd_p = ca.Function("fd_p", [sy.q, sy.qdot, sy.f, system.p], [sy.qddot])
    mass = next(k for k in system.parameter_names if k.endswith(".mass"))
    for q, qd in random_states(model, rng):
        M, Cqd, G = model.joint_space(q, qd)
        d, J, H = model.kinematics(q)
        f = rng.normal(0, 5e4, m)
        checks = [("M", (q,), [n * n], [M.ravel(order="F")]),
                  ("Cqd", (q, qd), [n], [Cqd]),
                  ("G", (q,), [n], [G]),
                  ("joint_space", (q, qd), [n * n, n, n], [M.ravel(order="F"), Cqd, G]),
                  ("J", (q,), [m * n], [J.ravel(order="F")]),
                  ("H", (q,), [n * n * m], [np.concatenate([h.ravel(order="F") for h in H])]),
                  ("q_to_d", (q,), [m], [d]),
                  ("forward_dynamics", (q, qd, f), [n], [model.forward_dynamics(q, qd, f)])]
        # the mechanics at p's masses (issue 24): every built-in machine has hydraulics
        p = system.parameter_vector()
        heavy = system.parameter_vector({mass: 1.5 * system.nominal[mass]})
        checks += [("joint_space_p", (q, qd, p), [n * n, n, n], [M.ravel(order="F"), Cqd, G]),
                   ("forward_dynamics_p", (q, qd, f, p), [n],
                    [model.forward_dynamics(q, qd, f)]),
                   ("forward_dynamics_p", (q, qd, f, heavy), [n],
                    [np.array(fd_p(q, qd, f, heavy)).ravel()])]
        for short, inputs, sizes, expected in checks:
            code, outs = lib(short, *inputs, out_sizes=sizes)
            assert code == 0, short
            for o, e in zip(outs, expected):
                assert_close(o, e, f"{model.name} {short} at q = {q}")


def test_actuator_space_functions(exported):
    model, _, lib = exported
    if not model.fully_actuated:
        pytest.skip(f"{model.name} has no actuator-space form (and exports none)")
    m = model.n_act
    rng = np.random.default_rng(2)
    for q, qd in random_states(model, rng):
        d, dd = model.to_actuator(q, qd)
        D_d, Cd_dd, G_d = model.actuator_space(d, dd)
        q_back, _ = model.from_actuator(d, dd)
        for short, inputs, sizes, expected in [
                ("d_to_q", (d,), [model.n], [q_back]),
                ("D_d", (d,), [m * m], [D_d.ravel(order="F")]),
                ("Cd_dd", (d, dd), [m], [Cd_dd]),
                ("G_d", (d,), [m], [G_d])]:
            code, outs = lib(short, *inputs, out_sizes=sizes)
            assert code == 0, short
            for o, e in zip(outs, expected):
                assert_close(o, e, f"{short} at d = {d}")
        assert_close(q_back, q, "d_to_q(q_to_d(q)) = q")
    # Lengths the mechanism cannot reach: the wrapper says so (return code 2).
    code, (q_bad,) = lib("d_to_q", np.full(m, 10.0), out_sizes=[model.n])
    assert code == 2 and not np.all(np.isfinite(q_bad))


def test_state_space_functions(exported):
    model, _, lib = exported
    system = HydraulicSystem(model)
    nz, m = system.n_z, model.n_act
    p0 = system.parameter_vector()
    lo = system.nominal["tank_pressure"]
    hi = system.nominal.get("supply_pressure", system.nominal.get("supply.relief_setting"))
    rng = np.random.default_rng(3)
    for q, qd in random_states(model, rng):
        z = system.state(q, qd, rng.uniform(lo, hi, m), rng.uniform(lo, hi, m))
        u = rng.uniform(-10, 10, m)
        t = rng.uniform(0, 10)
        p = p0 * rng.uniform(0.8, 1.2, p0.size)
        for short, args, pv in [("rhs", (t, z, u, p), p), ("rhs_nominal", (t, z, u), p0)]:
            code, (zdot,) = lib(short, *args, out_sizes=[nz], scalars=(0,))
            assert code == 0
            assert_close(zdot, np.array(system.rhs(t, z, u, pv)).ravel(), f"{short} at z = {z}")
        for short, args, pv in [("jac_rhs", (t, z, u, p), p), ("jac_rhs_nominal", (t, z, u), p0)]:
            code, (jac,) = lib(short, *args, out_sizes=[nz * nz], scalars=(0,))
            assert code == 0
            ref = np.array(system.jacobian(t, z, u, pv))
            assert_close(jac, ref.ravel(order="F"), f"{short} at z = {z}")


def test_step_integrates_like_simulate(exported):
    """``step`` (the exported BDF, 10 ms periods with u held) reproduces redyn.plant.simulate
    with the same constant inputs to integration accuracy; a bad state or a step limit
    fails with the integrator's code and leaves z as it was."""
    model, _, lib = exported
    system = HydraulicSystem(model)
    fn = getattr(lib.lib, f"{lib.base}_step")
    fn.argtypes = [ctypes.c_void_p] * 3 + [ctypes.c_double, ctypes.c_double, ctypes.c_long]
    exp = model.mechanism.experiment
    # the inputs at t = 0, or where the experiment first moves (the loader crane's at 3 s)
    for t0 in (0.0, 0.25 * exp.duration):
        held = {a: float(parse_input(str(exp.inputs[a]), "u").evaluate(np.full(1, t0))[0])
                for a in model.actuator_names}
        if any(abs(v) > 0 for v in held.values()):
            break
    # (a swing brake's state fixed at 0, as the exported model has it: it does not switch)
    fixed = {k: 0.0 for k in system.parameter_names if k.endswith(".brake_locked")}
    ref = simulate(model, inputs=held, duration=2.0, parameters=fixed)
    u = np.array([held[a] for a in model.actuator_names])
    p = system.parameter_vector()
    z = ref.z[0].copy()
    states = [z.copy()]
    for _ in range(len(ref.t) - 1):
        assert fn(z.ctypes.data, u.ctypes.data, p.ctypes.data, 0.01, 1e-6, 0) == 0
        states.append(z.copy())
    states = np.array(states)
    position = [i for i, name in enumerate(system.state_names())
                if name.startswith("d_") or name in model.coordinate_names]
    # both integrate with rtol 1e-6: they agree to 1e-6 relative to the lengths (m)
    scale = max(1.0, np.abs(ref.z[:, position]).max())
    assert np.abs(states[:, position] - ref.z[:, position]).max() < 1e-6 * scale
    assert max(np.ptp(ref.z[:, i]) for i in position) > 1e-3             # it moved
    bad = z.copy()
    bad[0] = np.nan
    assert fn(bad.ctypes.data, u.ctypes.data, p.ctypes.data, 0.01, 1e-6, 0) == 4
    assert np.isnan(bad[0]) and np.array_equal(bad[1:], z[1:])
    before = z.copy()
    assert fn(z.ctypes.data, u.ctypes.data, p.ctypes.data, 1.0, 1e-6, 2) == 1
    assert fn(z.ctypes.data, u.ctypes.data, p.ctypes.data, 0.0, 1e-6, 0) == 4
    np.testing.assert_array_equal(z, before)


def test_c_harness_uses_the_header_alone(exported, tmp_path):
    """A strict C99 program that includes only the header and links the exported code."""
    model, (c_path, h_path), _ = exported
    base = f"redyn_{model.name}"
    harness = tmp_path / "harness.c"
    harness.write_text(f"""
#include <stdio.h>
#include "{h_path.name}"
int main(void) {{
  double q[{model.n}] = {{{', '.join(repr(float(x)) for x in model.mechanism.q_reference)}}};
  double M[{model.n * model.n}], G[{model.n}], z[{base.upper()}_N_Z], zdot[{base.upper()}_N_Z];
  double u[{base.upper()}_N_ACT] = {{0}};
  int i, rc = {base}_M(q, M) | {base}_G(q, G);
  for (i = 0; i < {base.upper()}_N_Z; ++i) z[i] = 0.0;
  for (i = 0; i < {model.n * model.n}; ++i) printf("%.17g\\n", M[i]);
  for (i = 0; i < {model.n}; ++i) printf("%.17g\\n", G[i]);
  printf("%s %.17g\\n", {base}_parameter_names[0], {base}_nominal_p[0]);
  (void) zdot; (void) u; (void) z;
  return rc;
}}
""")
    obj = tmp_path / "harness.o"
    strict = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", f"-I{h_path.parent}"]
    proc = subprocess.run([CC, *strict, "-c", str(harness), "-o", str(obj)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    exe = tmp_path / "harness"       # linked against the fixture's build of the same source
    folder = c_path.parent
    proc = subprocess.run([CC, str(obj), f"-L{folder}", f"-l{base}", f"-Wl,-rpath,{folder}",
                           "-o", str(exe), "-lm"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=30)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.split()
    values = np.array([float(x) for x in lines[:model.n * model.n + model.n]])
    M, _, G = model.joint_space(model.mechanism.q_reference, np.zeros(model.n))
    assert_close(values, np.concatenate([M.ravel(order="F"), G]), "harness M, G")
    system = HydraulicSystem(model)
    assert lines[-2] == system.parameter_names[0]
    assert float(lines[-1]) == system.parameter_vector()[0]


def test_cli_codegen(tmp_path, capsys):
    run = run_command
    assert run(["codegen", "luffing_boom", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "redyn_luffing_boom.c" in out and "not exported: actuator space" in out
    assert (tmp_path / "redyn_luffing_boom.h").exists()
    with pytest.raises(redyn.RedynError):
        run(["codegen", "luffing_boom", "--out", str(tmp_path)])
    assert run(["codegen", "luffing_boom", "--out", str(tmp_path), "--force"]) == 0
    with pytest.raises(SystemExit):   # --out is required
        run(["codegen"])
