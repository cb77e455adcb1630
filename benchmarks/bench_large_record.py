"""A 200 001-row record through ``redyn validate`` and ``redyn identify`` (issue 10, point 6).

The record is the paper's 12 s experiment on the synthetic rig (forging manipulator, seed 1)
sampled every 60 µs (16.7 kHz): 200 001 rows, 30 MB, built once by ``redyn.synthesize``
and cached under the temporary folder. Every measurement runs in a fresh Python process,
so that its peak memory (the process's maximum resident set, ``getrusage``) and its wall
time are those of a command-line run:

* reading the record (``read_measurement``) against ``numpy.loadtxt`` of the same file;
* ``validate``: reading, the comparison, the metrics CSV, the series CSV and the figure
  (PNG and SVG), as ``redyn validate`` does;
* ``identify``: reading and the fit of V01, V02, C_t, F_c, β of both cylinders from three
  starts (on block means, see ``redyn.identification.blocks``);
* the commands themselves once, ``redyn validate`` and ``redyn identify`` (with their
  reports), from the process start.

identify is also timed with OpenBLAS on one thread (``OPENBLAS_NUM_THREADS=1``): on a
shared machine its two threads wait for each other in every SVD of the optimizer (of
the 12 000 x 14 Jacobian), which then takes 10-30x as long.

Baselines in the same run: ``numpy.loadtxt``; the per-sample NumPy recursions of the
velocity estimators (the reference path of ``estimate``) and the exhaustive lag search,
both timed on a slice and scaled to the record; one evaluation of the residuals and
sensitivities on every sample (what each of identify's ~70 evaluations cost before).
A first run of each child on an empty compile cache (``REDYN_CACHE``) is reported apart:
it compiles the machine and the record's inputs, which are compiled into the model's C, as
for any new record; the rest are medians of ``--repeat`` runs on a warm cache.

    .venv/bin/python benchmarks/bench_large_record.py [--quick] [--repeat R]

Targets (issue 10): validate and identify each within 10 s and 1 GB on 200 001 rows.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _timing import median, table

TARGET_SECONDS, TARGET_BYTES = 10.0, 1024**3
SAMPLE_PERIOD = 6e-5          # s: 16.7 kHz, 200 001 rows over the paper's 12 s
FOLDER = Path(tempfile.gettempdir()) / f"redyn-bench-large-record-{os.getuid()}"


# -- the record ---------------------------------------------------------------------------
def record(duration: float) -> Path:
    """The cached measurement file of ``duration`` s at SAMPLE_PERIOD (built if missing)."""
    import redyn
    path = FOLDER / f"forging_{duration:g}s_{SAMPLE_PERIOD:g}.csv"
    if not path.exists():
        FOLDER.mkdir(parents=True, exist_ok=True)
        m, _ = redyn.synthesize("forging_manipulator", seed=1, sample_period=SAMPLE_PERIOD,
                                duration=duration)
        tmp = path.with_suffix(".tmp")
        redyn.write_measurement(tmp, m, overwrite=True)
        os.replace(tmp, path)
    return path


# -- the children: one measurement each, in a fresh process ----------------------------------
def _peak_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024     # Linux: kB


def child(kind: str, path: str, out: str) -> dict:
    """Run one measurement in this process; phases in s, peak resident memory in bytes."""
    start = time.perf_counter()
    phases = {}

    def lap(name, t0):
        phases[name] = time.perf_counter() - t0
        return time.perf_counter()

    if kind == "loadtxt":
        import numpy as np
        t0 = time.perf_counter()
        np.loadtxt(path, delimiter=",", comments="#", skiprows=1 + _header_line(path))
        lap("read", t0)
        return {"phases": phases, "total": time.perf_counter() - start, "peak": _peak_bytes()}
    import redyn
    t0 = lap("import", start)
    model = redyn.load_model("forging_manipulator")
    m = redyn.read_measurement(path, model.actuator_names)
    t0 = lap("read", t0)
    if kind == "validate":
        from redyn.identification.validate import write_outputs
        result = redyn.validate(model, m)
        t0 = lap("validate", t0)
        write_outputs(result, out, overwrite=True)
        lap("outputs", t0)
        extra = {"max_error_percent": result.max_error_percent}
    elif kind == "identify":
        result = redyn.identify(model, m)
        lap("identify", t0)
        extra = {"evaluations": result.n_evaluations, "block_size": result.block_size,
                 "compile": result.compile_seconds, "chi2": result.chi2_per_dof}
    elif kind == "evaluate_every_sample":      # baseline: one evaluation on every sample
        import numpy as np

        from redyn.identification.parameters import default_parameters
        from redyn.identification.sensitivities import Problem
        prob = Problem(model, m, default_parameters(model), max_fit_samples=None)
        t0 = lap("setup", t0)
        x = np.concatenate([prob.p_base[prob.index] / prob.scales, np.zeros(prob.n_nuisance)])
        prob.evaluate(x)
        lap("evaluation", t0)
        extra = {}
    else:
        raise SystemExit(f"unknown child {kind!r}")
    return {"phases": phases, "total": time.perf_counter() - start, "peak": _peak_bytes(),
            **extra}


def _header_line(path) -> int:
    """Number of '#' lines before the header."""
    with open(path) as fh:
        return next(i for i, line in enumerate(fh) if not line.startswith("#"))


def run_child(kind: str, path: Path, out: Path, one_blas_thread: bool = False,
              cache: Path | None = None) -> dict:
    env = dict(os.environ, **({"OPENBLAS_NUM_THREADS": "1"} if one_blas_thread else {}),
               **({"REDYN_CACHE": str(cache)} if cache else {}))
    proc = subprocess.run([sys.executable, __file__, "--child", kind, str(path), str(out)],
                          capture_output=True, text=True, env=env, check=False)
    if proc.returncode:
        raise RuntimeError(f"child {kind} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run_command(args: list[str]) -> tuple[float, int]:
    """(wall s, peak resident bytes) of ``python -m redyn args`` from its start."""
    start = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "redyn", *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    err = proc.stderr.read().decode()
    proc.stderr.close()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode:
        raise RuntimeError(f"redyn {' '.join(args)} failed:\n{err[-3000:]}")
    return wall, usage.ru_maxrss * 1024


# -- baselines in this process: the reference paths on slices --------------------------------
def reference_paths(path: Path, n_full: int, rows: int) -> list[tuple]:
    """(what, reference s scaled to n_full rows, fast s on all rows, ratio) rows."""
    import numpy as np

    import redyn
    from redyn.identification import estimate, lag

    m = redyn.read_measurement(path)
    t, d = m.t - m.t[0], np.asarray(m.d)
    kw = estimate._prepare(t, d, 5e-4, 3e-3, 1e-4, estimate.DEFAULT_INITIAL_STD)
    T, Y, _, R, q, P0 = kw
    out = []
    n = min(rows, len(t))
    start = time.perf_counter()
    estimate._smoother_reference(T[:n], Y[:n], R, q, P0)
    ref = (time.perf_counter() - start) * n_full / n
    start = time.perf_counter()
    redyn.rts_smoother(t, d, 5e-4, 3e-3, 1e-4)
    fast = time.perf_counter() - start
    out.append(("RTS smoother, 2 channels (filter + backward pass)", ref, fast))
    grid = np.logspace(-10, -1, 37)
    start = time.perf_counter()
    estimate._log_likelihood_reference(T[:n], np.tile(Y[:n], (1, 37)), np.tile(R, 37),
                                       np.repeat(grid, 2), P0)
    ref = (time.perf_counter() - start) * n_full / n
    from redyn.identification.validate import tune_jerk_psd
    start = time.perf_counter()
    tune_jerk_psd(t, d, 5e-4, 1e-4)
    fast = time.perf_counter() - start
    out.append(("jerk density tuned on 37 densities x 2 channels", ref, fast))
    # the lag of a position: exhaustive over ~`rows` samples of the window, scaled by the
    # window's samples (its cost is lags x samples)
    w = (t >= 1.0) & (t <= t[-1] - 0.5)
    tw, dw, model = t[w], d[w, 0], d[:, 0] + 1e-3
    used = int(np.sum((tw >= tw[0] + 0.5) & (tw <= tw[-1] - 0.5)))
    part = tw <= tw[0] + 1.0 + rows * (t[1] - t[0])
    k = int(np.sum((tw[part] >= tw[0] + 0.5) & (tw[part] <= tw[part][-1] - 0.5)))
    old, lag.LAG_BUDGET = lag.LAG_BUDGET, 10**15
    start = time.perf_counter()
    lag.best_lag(tw[part], dw[part], t, model, 0.5)
    ref = (time.perf_counter() - start) * used / k
    lag.LAG_BUDGET = old
    start = time.perf_counter()
    lag.best_lag(tw, dw, t, model, 0.5)
    fast = time.perf_counter() - start
    out.append(("lag of one signal, 1001 lags (exhaustive: scaled from a slice)", ref, fast))
    return [(w_, r, f, r / f) for w_, r, f in out]


def fmt_s(s: float) -> str:
    return f"{s:.2f} s" if s < 100 else f"{s:.0f} s"


def fmt_mb(b: float) -> str:
    return f"{b / 1024**2:.0f} MB"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a 4 s record (66 667 rows), one run")
    ap.add_argument("--repeat", type=int, help="runs per measurement (default 3; quick 1)")
    ap.add_argument("--child", nargs=3, metavar=("KIND", "PATH", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(*args.child)))
        return 0
    repeat = args.repeat or (1 if args.quick else 3)
    duration = 4.0 if args.quick else 12.0
    path = record(duration)
    with open(path) as fh:
        rows = sum(1 for _ in fh) - 1 - _header_line(path)
    out = Path(tempfile.mkdtemp(prefix="bench_large_record_"))
    print(f"record: {path} ({rows} rows, {path.stat().st_size / 1024**2:.0f} MB); "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start")

    empty = Path(tempfile.mkdtemp(prefix="bench_large_record_cache_"))
    first = {k: run_child(k, path, out, cache=empty / k) for k in ("validate", "identify")}
    for k in first:
        run_child(k, path, out)               # warm the cache the timed runs use
    runs = {k: [] for k in ("loadtxt", "validate", "identify", "identify, 1 BLAS thread")}
    for _ in range(repeat):
        for k, done in runs.items():          # interleaved: a drift of the machine hits all
            done.append(run_child(k.split(",")[0], path, out, k.endswith("thread")))
    every = None if args.quick else run_child("evaluate_every_sample", path, out)
    cli = {"validate": run_command(["validate", str(path), "--out", str(out / "v"),
                                    "--force"]),
           "identify": run_command(["identify", str(path), "--out", str(out / "i"),
                                    "--force"])}

    med = lambda k, f: median([f(r) for r in runs[k]])
    read = med("validate", lambda r: r["phases"]["read"])
    base = med("loadtxt", lambda r: r["phases"]["read"])
    rows_out = [("read_measurement", fmt_s(read), f"numpy.loadtxt {fmt_s(base)}",
                 f"{read / base:.2f}x loadtxt", "")]
    for k in ("validate", "identify", "identify, 1 BLAS thread"):
        total = med(k, lambda r: r["total"])
        peak = max(r["peak"] for r in runs[k])
        ok = total <= TARGET_SECONDS and peak <= TARGET_BYTES
        detail = ", ".join(f"{p} {fmt_s(med(k, lambda r, p=p: r['phases'][p]))}"
                           for p in runs[k][0]["phases"])
        rows_out.append((f"{k} (process: {detail})", fmt_s(total), "",
                         f"peak {fmt_mb(peak)}",
                         "meets 10 s, 1 GB" if ok else "MISSES 10 s / 1 GB"))
        if k in first:
            rows_out.append(("  on an empty compile cache", fmt_s(first[k]["total"]),
                             "", f"peak {fmt_mb(first[k]['peak'])}", ""))
    for k, (wall, peak) in cli.items():
        rows_out.append((f"redyn {k} (the command, once)", fmt_s(wall), "",
                         f"peak {fmt_mb(peak)}", ""))
    print(table(rows_out, ("what", "redyn", "baseline in the same run", "ratio / memory",
                           "target")))
    ident = runs["identify"][-1]
    print(f"\nidentify: {ident['evaluations']} evaluations on block means of "
          f"{ident['block_size']} samples, chi2/dof {ident['chi2']:.3g}")
    if every is not None:
        per_eval = every["phases"]["evaluation"]
        n_eval = median([r["evaluations"] for r in runs["identify"]])
        print(f"baseline: one evaluation on every sample {fmt_s(per_eval)} (peak "
              f"{fmt_mb(every['peak'])}); x {n_eval:.0f} evaluations = "
              f"{fmt_s(per_eval * n_eval)} against identify's "
              f"{fmt_s(med('identify', lambda r: r['phases']['identify']))}")
    ref_rows = reference_paths(path, rows, 2000 if args.quick else 10_000)
    print()
    print(table([(w, fmt_s(r), fmt_s(f), f"{x:.0f}x") for w, r, f, x in ref_rows],
                ("reference path (per sample, NumPy)", "reference, scaled", "redyn",
                 "ratio")))
    print(f"\ntargets: validate <= {TARGET_SECONDS:g} s and <= 1 GB, identify <= "
          f"{TARGET_SECONDS:g} s and <= 1 GB; load average {os.getloadavg()[0]:.1f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
