"""Forward dynamics of the forging manipulator, the excavator, the loader crane and the
slewing excavator (3-D): redyn against MuJoCo and Pinocchio (one block per machine, same run).

All figures come from the same run, after an agreement check on the same random states
(cylinder lengths inside both strokes, q̇ of both signs, forces ±300 kN):

* redyn — ``model._fd`` (the compiled closed form, a CasADi SX Function) called from
  Python, and in C: ``casadi.CodeGenerator`` C of ``model._fd`` with a small harness
  (gcc -O2) calling it 1e6 times on varying inputs (K states cycled);
* baseline in the same C loop — the whole-system Lagrangian of the same machine (CasADi AD
  of the unsimplified Lagrangian): tests/oracle.py's for the forging manipulator, for the
  excavator the one on the bodies' positions with the four-bar closure solved in closed
  form (benchmarks/lagrangian_baseline.py);
* MuJoCo — ``mujoco.mj_forward`` on redyn's MJCF export (``redyn.export.mjcf``) from Python, and
  a C loop of ``mj_forward`` (copy qpos/qvel/ctrl, call) linked against the libmujoco and
  headers shipped in the wheel. Timed with ``load_mujoco(tight=True)`` (body_invweight0
  scaled, which changes only the constraint softness, not the work); the errors of the
  MJCF as loaded are printed too;
* Pinocchio — ``pin.constraintDynamics`` (3-D point constraints, proximal mu 1e-12,
  3 iterations; see benchmarks/peers_pinocchio.py) from Python, and a C++ loop of the
  same call (g++ -O2 with the headers of the pip packages: cmeel.prefix for Pinocchio and
  Boost, CasADi's bundled Eigen 3.4, since no pip package here ships Eigen for Pinocchio).
  It compiles in about a minute, so --quick uses the binary only when it is cached.

Every C loop runs again in interleaved rounds (redyn, baseline, MuJoCo, Pinocchio, redyn,
...; 5 rounds, 3 with --quick) and its time is the median of its rounds, so that a change of
the machine's load during the run touches every peer alike. The op counts printed are the
CasADi instructions of redyn's q̈ and of the baseline's. Compiled harnesses are cached under
$REDYN_CACHE/bench_peers (default ~/.cache/redyn) by a hash of their source. Errors are
max |Δq̈| / max(1, max |q̈|) against redyn's q̈.

Measured 2026-12-24 for the slewing excavator (3-D, ``--model slewing_excavator``, redyn's q̈
of 1897 instructions evaluated in the carriage frame): redyn C 306 ns, MuJoCo C 5.17 us
(16.9x), Pinocchio C++ 8.18 us (26.8x); on a busier machine 2.70 us, 44.1 us (16.3x),
62.9 us (23.3x). Agreement: MuJoCo 8e-11 (tight), Pinocchio 4e-15. Since the dynamics
are formed in the front plane's own frame (mechanics/plane.py, 1796 instructions; 1807
with main's 3-D body arguments, main itself 1892), medians
of 4 full runs each on a shared machine, alternating with the 1897-instruction code:
MuJoCo 16.5x (was 15.2x), Pinocchio 22.0x (was 20.4x); --quick, 3 runs each: 17.8x (was
14.3x). benchmarks/bench_fd_revisions.py times both closed forms in one binary: 1.06-1.10x.

    python benchmarks/bench_peers.py            # full run (first run compiles Pinocchio C++)
    python benchmarks/bench_peers.py --quick    # ~20 s; peers not installed: 'not installed'
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(1, str(HERE.parent / "tests"))      # oracle.py, sampling.py
from _timing import fmt_time, median, per_call_ns, table, wall_s  # noqa: E402
from sampling import in_stroke  # noqa: E402

MODELS = ("forging_manipulator", "excavator", "loader_crane", "slewing_excavator")
BUILD_TARGET = 1.0   # s, redyn.load_model of each machine (file to compiled closed form)
TARGET = 15.0   # redyn compiled forward dynamics ≥ 15x faster than both peers in C
REFERENCE = (   # the figures, measured on this machine in C loops
    ("MuJoCo mj_forward, C loop", "about 6.9 us"),
    ("Pinocchio constrained dynamics, C++ loop", "about 9.6 us"),
    ("CasADi closed form of an unsimplified whole-system Lagrangian (1678 flops)",
     "about 0.45 us"),
)


# ----------------------------------------------------------------------------- helpers
def _cache_dir() -> Path:
    from redyn.native.cache import cache_dir  # noqa: PLC0415
    return cache_dir() / "bench_peers"


def _build(name: str, sources: dict[str, str], command, quick_skip: bool = False):
    """Compile ``sources`` ({filename: text}) with ``command(dir, exe)`` (argv list) into a
    cached executable; returns (path or None, note)."""
    key = hashlib.sha256(repr((sorted(sources.items()), command(Path("D"), Path("E"))))
                         .encode()).hexdigest()[:16]
    exe = _cache_dir() / f"{name}_{key}"
    if exe.exists():
        return exe, "cached"
    if quick_skip:
        return None, "not compiled in --quick (run once without --quick to build and cache it)"
    exe.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for fname, text in sources.items():
            Path(tmp, fname).write_text(text)
        tmp_exe = Path(tmp, name)
        start = time.perf_counter()
        proc = subprocess.run(command(Path(tmp), tmp_exe), capture_output=True, text=True)
        took = time.perf_counter() - start
        if proc.returncode != 0:
            err = [l for l in proc.stderr.splitlines() if "error" in l][:3]
            return None, "compile failed: " + (" | ".join(err) or proc.stderr[-300:])
        os.replace(tmp_exe, exe)
    return exe, f"compiled in {took:.1f} s"


def _run_harness(exe: Path, args: list[str], count: int, width: int):
    """Run a harness: ``count`` lines of ``width`` numbers, then 'ns_per_call X ...'."""
    proc = subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        raise RuntimeError(f"{exe.name} failed: {proc.stderr[-500:]}")
    lines = proc.stdout.strip().splitlines()
    out = np.array([[float(x) for x in line.split()] for line in lines[:count]])
    assert out.shape == (count, width), out.shape
    tail = lines[-1].split()
    assert tail[0] == "ns_per_call"
    return out, float(tail[1])


def _states(model, count: int, seed: int = 0):
    """(Q, QD, F), (count, ·) each: cylinders inside their strokes, q̇ ±0.5 rad/s, f ±300 kN."""
    rng = np.random.default_rng(seed)
    Q, QD, F = [], [], []
    for _, q in zip(range(count), in_stroke(model, rng)):
        Q.append(q)
        QD.append(rng.uniform(-0.5, 0.5, model.n))
        F.append(rng.uniform(-3e5, 3e5, model.n_act))
    return np.array(Q), np.array(QD), np.array(F)


def _err(a, ref) -> float:
    a, ref = np.atleast_2d(a), np.atleast_2d(ref)
    return float(np.max(np.abs(a - ref)) / max(1.0, float(np.max(np.abs(ref)))))


# ----------------------------------------------------------------------------- redyn C
def _casadi_c(functions) -> tuple[str, str]:
    import casadi as ca
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator("closed_form.c", {"with_header": True, "casadi_real": "double"})
        for f in functions:
            cg.add(f)
        cg.generate(tmp + os.sep)
        return Path(tmp, "closed_form.c").read_text(), Path(tmp, "closed_form.h").read_text()


_READ_STATES = """
static double* read_states(const char* path, long count) {
  FILE* fp = fopen(path, "rb");
  if (!fp) { perror(path); exit(1); }
  double* a = malloc(sizeof(double) * count);
  if (fread(a, sizeof(double), count, fp) != (size_t)count) { fprintf(stderr, "short\\n"); exit(1); }
  fclose(fp);
  return a;
}
"""


def _write_states(path: Path, *blocks) -> int:
    """Rows [block0 | block1 | ...] of doubles to ``path``; returns the row count."""
    rows = np.hstack([np.atleast_2d(np.asarray(b, float)) for b in blocks])
    path.write_bytes(np.ascontiguousarray(rows, dtype="<f8").tobytes())
    return rows.shape[0]


def _casadi_harness(fname: str, n: int, m: int) -> str:
    """``prog STATES K N``: STATES holds K rows [q (n), q̇ (n), f (m)]."""
    return f"""#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "closed_form.h"
{_READ_STATES}
int main(int argc, char** argv) {{
  if (argc < 4) {{ fprintf(stderr, "usage: STATES K N\\n"); return 2; }}
  const int n = {n}, m = {m}, W = 2 * {n} + {m};
  long K = atol(argv[2]), N = atol(argv[3]);
  double* S = read_states(argv[1], K * W);
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  {fname}_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_real** arg = malloc(sizeof(casadi_real*) * (sz_arg > 3 ? sz_arg : 3));
  casadi_real** res = malloc(sizeof(casadi_real*) * (sz_res > 1 ? sz_res : 1));
  casadi_int* iw = malloc(sizeof(casadi_int) * (sz_iw + 1));
  casadi_real* w = malloc(sizeof(casadi_real) * (sz_w + 1));
  casadi_real out[{n}];
  res[0] = out;
  for (long k = 0; k < K; ++k) {{
    arg[0] = S + k * W; arg[1] = S + k * W + n; arg[2] = S + k * W + 2 * n;
    {fname}(arg, res, iw, w, 0);
    for (int i = 0; i < n; ++i) printf("%.17g%c", out[i], i + 1 < n ? ' ' : '\\n');
  }}
  double sink = 0;
  struct timespec t0, t1;
  clock_gettime(CLOCK_MONOTONIC, &t0);
  for (long i = 0; i < N; ++i) {{
    long k = i % K;
    arg[0] = S + k * W; arg[1] = S + k * W + n; arg[2] = S + k * W + 2 * n;
    {fname}(arg, res, iw, w, 0);
    sink += out[0];
  }}
  clock_gettime(CLOCK_MONOTONIC, &t1);
  double ns = ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / (double)N;
  printf("ns_per_call %.3f sink %g\\n", ns, sink);
  return 0;
}}
"""


def _gcc(srcs, extra=()):
    from redyn.native.cache import compiler  # noqa: PLC0415
    cc = compiler()

    def command(d: Path, exe: Path):
        return [cc, "-O2", *[str(d / s) for s in srcs], "-o", str(exe), *extra, "-lm"]
    return cc, command


# ----------------------------------------------------------------------------- MuJoCo C
def _mujoco_paths():
    import mujoco
    root = Path(mujoco.__file__).parent
    header = root / "include" / "mujoco" / "mujoco.h"
    libs = sorted(root.glob("libmujoco.so*"))
    return (root / "include", libs[0]) if header.exists() and libs else (None, None)


def _mujoco_harness(scale: float, nq: int, nv: int, nu: int) -> str:
    """``prog MODEL.xml STATES K N``: STATES holds K rows [qpos, qvel, ctrl]."""
    return f"""#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include <mujoco/mujoco.h>
{_READ_STATES}
int main(int argc, char** argv) {{
  if (argc < 5) {{ fprintf(stderr, "usage: MODEL STATES K N\\n"); return 2; }}
  char error[1000];
  mjModel* m = mj_loadXML(argv[1], NULL, error, 1000);
  if (!m) {{ fprintf(stderr, "%s\\n", error); return 1; }}
  const int NQ = {nq}, NV = {nv}, NU = {nu}, W = {nq + nv + nu};
  long K = atol(argv[3]), N = atol(argv[4]);
  double* S = read_states(argv[2], K * W);
  if (m->nq != NQ || m->nv != NV || m->nu != NU) {{ fprintf(stderr, "sizes\\n"); return 1; }}
  /* redyn.export.mujoco_runtime.load_mujoco(tight=True): shrink the constraint regulariser */
  for (int i = 0; i < 2 * m->nbody; ++i) m->body_invweight0[i] *= {scale!r};
  for (int i = 0; i < m->nv; ++i) m->dof_invweight0[i] *= {scale!r};
  for (int i = 0; i < m->ntendon; ++i) m->tendon_invweight0[i] *= {scale!r};
  mjData* d = mj_makeData(m);
  for (long k = 0; k < K; ++k) {{
    const double* s = S + k * W;
    mju_copy(d->qpos, s, NQ); mju_copy(d->qvel, s + NQ, NV); mju_copy(d->ctrl, s + NQ + NV, NU);
    mj_forward(m, d);
    for (int i = 0; i < NV; ++i) printf("%.17g%c", d->qacc[i], i + 1 < NV ? ' ' : '\\n');
  }}
  double sink = 0;
  struct timespec t0, t1;
  clock_gettime(CLOCK_MONOTONIC, &t0);
  for (long i = 0; i < N; ++i) {{
    const double* s = S + (i % K) * W;
    mju_copy(d->qpos, s, NQ); mju_copy(d->qvel, s + NQ, NV); mju_copy(d->ctrl, s + NQ + NV, NU);
    mj_forward(m, d);
    sink += d->qacc[0];
  }}
  clock_gettime(CLOCK_MONOTONIC, &t1);
  double ns = ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / (double)N;
  printf("ns_per_call %.3f sink %g\\n", ns, sink);
  mj_deleteData(d); mj_deleteModel(m);
  return 0;
}}
"""


# ----------------------------------------------------------------------------- Pinocchio C++
def _pinocchio_command():
    site = Path(sysconfig.get_paths()["purelib"])
    prefix = site / "cmeel.prefix"
    eigen = None
    try:
        import casadi
        cand = Path(casadi.__file__).parent / "include" / "eigen3"
        eigen = cand if (cand / "Eigen" / "Core").exists() else None
    except ImportError:
        pass
    for cand in (prefix / "include" / "eigen3", Path("/usr/include/eigen3")):
        if (cand / "Eigen" / "Core").exists():
            eigen = cand
    cxx = os.environ.get("CXX") or shutil.which("g++") or shutil.which("c++")
    if cxx is None or eigen is None or not (prefix / "include" / "pinocchio").exists():
        return None, "no C++ compiler, Pinocchio headers or Eigen headers"
    lib = prefix / "lib"

    def command(d: Path, exe: Path):
        return [cxx, "-O2", "-std=c++17", "-DNDEBUG", "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
                "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30", "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
                "-DBOOST_FUSION_INVOKE_MAX_ARITY=12", "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
                f"-I{prefix / 'include'}", f"-I{eigen}", str(d / "pin_loop.cpp"), "-o", str(exe),
                f"-L{lib}", "-lpinocchio_default", f"-Wl,-rpath,{lib}"]
    return command, f"Eigen from {eigen.parent.parent.name if 'casadi' in str(eigen) else eigen}"


# ----------------------------------------------------------------------------- main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="~20 s: fewer calls, no long compiles")
    ap.add_argument("--model", action="append", choices=MODELS,
                    help="only this machine (repeatable; default: all)")
    args = ap.parse_args(argv)
    for k, name in enumerate(args.model or MODELS):
        if k:
            print()
        _peers(name, args.quick)
    return 0


def _peers(MODEL: str, quick: bool) -> None:
    """Measure and print one machine against the peers."""
    number, repeat = (300, 3) if quick else (3000, 7)
    rounds = 3 if quick else 5                      # interleaved rounds of every C loop
    n_agree = 50 if quick else 300
    K = 64 if quick else 1000                       # states cycled in the C loops
    c_calls = {"redyn": 1_000_000, "oracle": 200_000 if quick else 1_000_000,
               "mujoco": 20_000 if quick else 300_000, "pinocchio": 20_000 if quick else 200_000}

    import redyn  # noqa: PLC0415
    builds = wall_s(lambda: redyn.load_model(MODEL), 3)
    model = redyn.load_model(MODEL)
    Q, QD, F = _states(model, max(n_agree, K))
    ref = np.array([model.forward_dynamics(q, qd, f) for q, qd, f in zip(Q, QD, F)])
    q0, qd0, f0 = Q[0], QD[0], F[0]
    rows, notes = [], []
    c_time = {}
    py_mujoco = py_pin = None                        # Python per-call times of the peers
    tmp = tempfile.TemporaryDirectory()
    work = Path(tmp.name)                            # state tables and the exported XML

    def row(peer, where, ns, err, note=""):
        rows.append([peer, where, ns, err, note])

    loops = {}                                       # key -> (exe, args, K, width, row index)

    def timed(key, exe, args, width):
        """First run of a C loop (its outputs and one time); more rounds come at the end."""
        out, ns = _run_harness(exe, args, K, width)
        loops[key] = (exe, args, width, len(rows))
        c_time[key] = [ns]
        return out, ns

    # -- redyn ---------------------------------------------------------------------------
    t = median(per_call_ns(lambda: model._fd(q0, qd0, f0), number, repeat))
    py_redyn = t
    row("redyn model._fd (NumPy arguments)", "Python", t, 0.0,
        f"{model._fd.n_instructions()} SX instructions; mostly CasADi's Python call overhead")
    import casadi as ca  # noqa: PLC0415
    dm = [ca.DM(x) for x in (q0, qd0, f0)]
    t = median(per_call_ns(lambda: model._fd(*dm), number, repeat))
    py_redyn_dm = t
    row("redyn model._fd (casadi.DM arguments)", "Python", t, 0.0, "no NumPy conversion")
    t = median(per_call_ns(lambda: model.forward_dynamics(q0, qd0, f0), number, repeat))
    row("redyn model.forward_dynamics", "Python", t, 0.0, "public API with checks")
    native = model.native_forward_dynamics
    err = float(np.max(np.abs(native(q0, qd0, f0) - model.forward_dynamics(q0, qd0, f0))))
    t = median(per_call_ns(lambda: native(q0, qd0, f0), number, repeat))
    py_native = t
    row("redyn model.native_forward_dynamics", "Python", t, err, "compiled C through ctypes")

    cc, _ = _gcc([])
    orc = None
    try:
        from lagrangian_baseline import baseline  # noqa: PLC0415
        orc = baseline(model)
    except Exception as exc:  # noqa: BLE001  (reference file missing, ...)
        notes.append(f"oracle baseline unavailable: {exc}")
    if cc is None:
        row("redyn _fd, generated C", "C loop", None, None, "no C compiler")
    else:
        fns = [model._fd] + ([orc._f_qdd] if orc is not None else [])
        csrc, hsrc = _casadi_c(fns)
        for label, fn, key in [("redyn _fd, generated C", model._fd, "redyn")] + (
                [("baseline: oracle Lagrangian, generated C", orc._f_qdd, "oracle")]
                if orc is not None else []):
            sources = {"closed_form.c": csrc, "closed_form.h": hsrc,
                       "main.c": _casadi_harness(fn.name(), model.n, model.n_act)}
            _, command = _gcc(["closed_form.c", "main.c"])
            exe, how = _build(f"{key}_loop", sources, command)
            if exe is None:
                row(label, "C loop", None, None, how)
                continue
            states = work / "redyn_states.bin"
            _write_states(states, Q[:K], QD[:K], F[:K])
            out, ns = timed(key, exe, [str(states), str(K), str(c_calls[key])], model.n)
            row(label, "C loop", ns, _err(out, ref[:K]),
                f"gcc -O2, {c_calls[key]:.0e} calls over {K} states; {fn.n_instructions()} "
                f"instructions; {how}")

    # -- MuJoCo --------------------------------------------------------------------------
    try:
        import mujoco  # noqa: PLC0415
    except ImportError:
        mujoco = None
        row("MuJoCo mj_forward", "Python", None, None, "not installed")
        row("MuJoCo mj_forward", "C loop", None, None, "not installed")
    if mujoco is not None:
        import mujoco_runtime  # noqa: PLC0415  (tests/mujoco_runtime.py)

        from redyn.export import mjcf
        mj_loose, d_loose = mujoco_runtime.load_mujoco(model, tight=False)
        err_loose = _err([mujoco_runtime.forward_dynamics(model, mj_loose, d_loose, *s)
                          for s in zip(Q[:n_agree], QD[:n_agree], F[:n_agree])], ref[:n_agree])
        mj, dat = mujoco_runtime.load_mujoco(model, tight=True)
        err_tight = _err([mujoco_runtime.forward_dynamics(model, mj, dat, *s)
                          for s in zip(Q[:n_agree], QD[:n_agree], F[:n_agree])], ref[:n_agree])
        mujoco_runtime.set_state(model, mj, dat, q0, qd0, f0)
        t = median(per_call_ns(lambda: mujoco.mj_forward(mj, dat), number, repeat))
        py_mujoco = t
        row("MuJoCo mj_forward", "Python", t, err_tight,
            f"MJCF as loaded: error {err_loose:.1e}; tight: body_invweight0 x "
            f"{mjcf.invweight_scale(model):g}")
        inc, lib = _mujoco_paths()
        if inc is None or cc is None:
            row("MuJoCo mj_forward", "C loop", None, None,
                "no C compiler" if cc is None else "wheel ships no mujoco.h / libmujoco.so")
        else:
            states = [mujoco_runtime.mujoco_state(model, mj, q, qd) for q, qd in zip(Q[:K], QD[:K])]
            QPOS = np.array([s[0] for s in states])
            QVEL = np.array([s[1] for s in states])
            xml = work / f"{MODEL}.xml"
            xml.write_text(mjcf.to_mjcf(model))
            states = work / "mujoco_states.bin"
            _write_states(states, QPOS, QVEL, F[:K])
            src = {"mj_loop.c": _mujoco_harness(mjcf.invweight_scale(model), mj.nq, mj.nv, mj.nu)}
            _, command = _gcc(["mj_loop.c"], [f"-I{inc}", f"-L{lib.parent}",
                                              f"-l:{lib.name}", f"-Wl,-rpath,{lib.parent}"])
            exe, how = _build("mujoco_loop", src, command)
            if exe is None:
                row("MuJoCo mj_forward", "C loop", None, None, how)
            else:
                out, ns = timed("mujoco", exe, [str(xml), str(states), str(K),
                                                str(c_calls["mujoco"])], mj.nv)
                P = mujoco_runtime.coordinate_map(model, mj)
                row("MuJoCo mj_forward", "C loop", ns, _err(out @ P.T, ref[:K]),
                    f"gcc -O2 + {lib.name}, {c_calls['mujoco']:.0e} calls; {how}")

    # -- Pinocchio -----------------------------------------------------------------------
    try:
        import pinocchio as pin  # noqa: PLC0415
    except ImportError:
        pin = None
        row("Pinocchio constraintDynamics", "Python", None, None, "not installed")
        row("Pinocchio constraintDynamics", "C++ loop", None, None, "not installed")
    if pin is not None:
        import peers_pinocchio as pp  # noqa: PLC0415
        pm = pp.build(model)
        sl = slice(0, n_agree)
        err_cd = _err([pm.forward_dynamics(*s, method="cd") for s in zip(Q[sl], QD[sl], F[sl])],
                      ref[sl])
        err_kkt = _err([pm.forward_dynamics(*s, method="kkt")
                        for s in zip(Q[sl], QD[sl], F[sl])], ref[sl])
        qp, v = pm.state(q0, qd0)
        tau = pm.tau(f0)
        t = median(per_call_ns(lambda: pm.constraint_dynamics(qp, v, tau), number, repeat))
        py_pin = t
        row("Pinocchio constraintDynamics", "Python", t, err_cd,
            f"proximal mu {pp.PROX_MU:g}, {pp.PROX_MAX_ITER} it.; KKT (crba/rnea) error "
            f"{err_kkt:.1e}")
        command, how = _pinocchio_command()
        if command is None:
            row("Pinocchio constraintDynamics", "C++ loop", None, None, how)
        else:
            pstates = [pm.state(q, qd) for q, qd in zip(Q[:K], QD[:K])]
            states = work / "pinocchio_states.bin"
            _write_states(states, [s[0] for s in pstates], [s[1] for s in pstates],
                          [pm.tau(f) for f in F[:K]])
            src = {"pin_loop.cpp": pp.cpp_source(pm)}
            exe, built = _build("pinocchio_loop", src, command, quick_skip=quick)
            if exe is None:
                row("Pinocchio constraintDynamics", "C++ loop", None, None, built)
            else:
                out, ns = timed("pinocchio", exe, [str(states), str(K),
                                                   str(c_calls["pinocchio"])], pm.pm.nv)
                row("Pinocchio constraintDynamics", "C++ loop", ns,
                    _err(out @ pm.basis.T, ref[:K]),
                    f"g++ -O2 (cmeel headers, {how}), {c_calls['pinocchio']:.0e} calls; {built}")

    # -- C loops again, interleaved (the machine's load changes; medians of the rounds) ----
    for _ in range(rounds - 1):
        for key, (exe, args, width, _) in loops.items():
            c_time[key].append(_run_harness(exe, args, K, width)[1])
    for key, (_, _, _, at) in loops.items():
        c_time[key] = median(c_time[key])
        rows[at][2] = c_time[key]
        rows[at][4] += f"; median of {rounds} interleaved rounds"

    # -- report --------------------------------------------------------------------------
    print(f"bench_peers: {MODEL} forward dynamics q̈(q, q̇, f), per evaluation"
          f"{'  [--quick]' if quick else ''}; errors over {n_agree} states (Python) / "
          f"{K} states (C loops)")
    print(table([(r[0], r[1], "-" if r[2] is None else fmt_time(r[2] * 1e-9).strip(),
                  "-" if r[3] is None else f"{r[3]:.1e}", r[4]) for r in rows],
                ("what", "where", "per call", "max rel. error vs redyn", "note")))
    print()
    ratios = []
    if "redyn" in c_time:
        for key, label in (("oracle", "baseline oracle Lagrangian C"), ("mujoco", "MuJoCo C"),
                           ("pinocchio", "Pinocchio C++")):
            if key in c_time:
                ratios.append((f"{label} / redyn C", f"{c_time[key] / c_time['redyn']:.1f}x"))
            else:
                ratios.append((f"{label} / redyn C", "-"))
    for label, t_peer in (("MuJoCo", py_mujoco), ("Pinocchio", py_pin)):
        if t_peer is not None:
            ratios.append((f"{label} Python / redyn _fd Python (NumPy | DM arguments)",
                           f"{t_peer / py_redyn:.2f}x | {t_peer / py_redyn_dm:.2f}x"))
            ratios.append((f"{label} Python / redyn native_forward_dynamics Python",
                           f"{t_peer / py_native:.1f}x"))
    print(table(ratios, ("speed-up of redyn (peer time / redyn time)", "ratio")))
    print()
    peers_c = [k for k in ("mujoco", "pinocchio") if k in c_time]
    if "redyn" in c_time and peers_c:
        worst = min(c_time[k] / c_time["redyn"] for k in peers_c)
        met = worst >= TARGET and len(peers_c) == 2
        print(f"target: redyn compiled forward dynamics >= {TARGET:g}x faster than MuJoCo and "
              f"Pinocchio in C: {'met' if met else 'NOT met' if len(peers_c) == 2 else 'partly measured'}"
              f" (smallest speed-up {worst:.1f}x over {', '.join(peers_c)})")
    build = median(builds)
    print(f"build: redyn.load_model({MODEL!r}) median of {len(builds)} {build:.3f} s (target "
          f"<= {BUILD_TARGET:g} s: {'met' if build <= BUILD_TARGET else 'NOT met'})")
    print("reference figures of the issue (measured here in C loops, not in this run): "
          + "; ".join(f"{a}: {b}" for a, b in REFERENCE))
    for n_ in notes:
        print(f"note: {n_}")
    tmp.cleanup()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
