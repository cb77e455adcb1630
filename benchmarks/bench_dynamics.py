"""Per-call cost of redyn's closed-form dynamics: the forging manipulator and the excavator.

Times (median over repeats of ``time.perf_counter_ns`` loops) of

* ``model.forward_dynamics(q, q̇, f)``, ``model.actuator_space(d, ḋ)``,
  ``model.joint_space(q, q̇)`` — the public API with its Python checks;
* ``model._fd(q, q̇, f)`` — the raw CasADi Function (compiled closed form, no checks);
* ``model._fd.map(N)`` over a batch of N = 10 000 states, per state;
* ``redyn.load_model("forging_manipulator")`` itself.

Baseline, measured in the same run: the independent whole-system Lagrangian of the same
machine in tests/oracle.py, differentiated by CasADi AD (its q̈ is an SX Function built
from the unsimplified Lagrangian); for the excavator (closed loop: bucket four-bar) the
same Lagrangian on the bodies' positions with the closure solved in closed form
(benchmarks/lagrangian_baseline.py). Printed per machine: ratios redyn / baseline (< 1
means redyn is faster; the second machine's rows carry its name) and the operation counts
of both q̈ Functions.

    python benchmarks/bench_dynamics.py            # full run
    python benchmarks/bench_dynamics.py --quick    # a few seconds (CI)
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _timing import fmt_time, median, per_call_ns, table, wall_s  # noqa: E402

MODELS = ("forging_manipulator", "excavator")
BATCH = 10_000


def _oracle(model):
    """The baseline Lagrangian: tests/oracle.py's forging manipulator (independent of
    redyn), or the closed-loop Lagrangian of benchmarks/lagrangian_baseline.py."""
    tests = HERE.parent / "tests"
    if str(tests) not in sys.path:
        sys.path.insert(0, str(tests))
    from lagrangian_baseline import baseline  # noqa: PLC0415
    return baseline(model)


def _states(model, count: int, seed: int = 0):
    """count random states (q (2, N), q̇ (2, N), f (2, N)) inside the coordinate ranges."""
    rng = np.random.default_rng(seed)
    coords = model.mechanism.coordinates
    lo = np.array([c.lower for c in coords], float)
    hi = np.array([c.upper for c in coords], float)
    # keep a margin from the range ends (and away from any singular corner)
    span = hi - lo
    n, m = model.n, model.n_act
    q = lo[:, None] + span[:, None] * (0.1 + 0.8 * rng.random((n, count)))
    qd = rng.uniform(-0.3, 0.3, (n, count))
    f = rng.uniform(-2e5, 2e5, (m, count))
    return q, qd, f


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="few iterations (seconds), for CI")
    args = ap.parse_args(argv)
    number, repeat = (200, 5) if args.quick else (5000, 15)
    batch_repeat = 3 if args.quick else 11
    load_repeat = 3 if args.quick else 7

    for k, name in enumerate(MODELS):
        if k:
            print()
        _bench(name, args, number, repeat, batch_repeat, load_repeat, "" if k == 0 else f"{name}: ")
    return 0


def _bench(MODEL, args, number, repeat, batch_repeat, load_repeat, prefix) -> None:
    """Time one machine and print its tables; ``prefix`` labels its ratio rows."""
    import redyn  # noqa: PLC0415

    # -- load_model --------------------------------------------------------------------
    load_times = wall_s(lambda: redyn.load_model(MODEL), load_repeat)
    model = redyn.load_model(MODEL)
    start = time.perf_counter()
    orc = _oracle(model)
    oracle_build = time.perf_counter() - start

    Q, QD, F = _states(model, BATCH)
    q, qd, f = Q[:, 0].copy(), QD[:, 0].copy(), F[:, 0].copy()
    d, dd = model.to_actuator(q, qd)

    # agreement (sanity: the two must describe the same machine)
    fd_batch = model._fd.map(BATCH)
    or_batch = orc._f_qdd.map(BATCH)
    a = np.array(fd_batch(Q, QD, F))
    b = np.array(or_batch(Q, QD, F))
    agree = float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))

    # -- per-call timings ----------------------------------------------------------------
    t = {}
    t["forward_dynamics"] = per_call_ns(lambda: model.forward_dynamics(q, qd, f), number, repeat)
    t["joint_space"] = per_call_ns(lambda: model.joint_space(q, qd), number, repeat)
    t["actuator_space"] = per_call_ns(lambda: model.actuator_space(d, dd), number, repeat)
    t["_fd raw"] = per_call_ns(lambda: model._fd(q, qd, f), number, repeat)
    native = model.native_forward_dynamics
    Qr, QDr, Fr = (np.ascontiguousarray(x.T) for x in (Q, QD, F))
    assert np.allclose(native.batch(Qr, QDr, Fr), a.T, rtol=1e-12, atol=1e-12)
    t["native"] = per_call_ns(lambda: native(q, qd, f), number, repeat)
    t["native batch"] = [x / BATCH for x in
                         per_call_ns(lambda: native.batch(Qr, QDr, Fr), 1, batch_repeat)]
    t["oracle qddot (API)"] = per_call_ns(lambda: orc.qddot(q, qd, f), number, repeat)
    t["oracle _f_qdd raw"] = per_call_ns(lambda: orc._f_qdd(q, qd, f), number, repeat)
    t["_fd.map batch"] = [x / BATCH for x in
                          per_call_ns(lambda: fd_batch(Q, QD, F), 1, batch_repeat)]
    t["oracle map batch"] = [x / BATCH for x in
                             per_call_ns(lambda: or_batch(Q, QD, F), 1, batch_repeat)]
    med = {k: median(v) * 1e-9 for k, v in t.items()}

    rows = [
        ("redyn.load_model", fmt_time(median(load_times)), f"{len(load_times)} calls",
         f"min {fmt_time(min(load_times)).strip()}"),
        ("model.forward_dynamics", fmt_time(med["forward_dynamics"]), "per call", ""),
        ("model.joint_space", fmt_time(med["joint_space"]), "per call", ""),
        ("model.actuator_space", fmt_time(med["actuator_space"]), "per call", ""),
        ("model._fd (raw CasADi)", fmt_time(med["_fd raw"]), "per call", ""),
        ("model.native_forward_dynamics", fmt_time(med["native"]), "per call",
         "target <= 5 us"),
        (f"native .batch({BATCH})", fmt_time(med["native batch"]), "per state",
         f"batch {fmt_time(med['native batch'] * BATCH).strip()} (target <= 5 ms)"),
        (f"model._fd.map({BATCH})", fmt_time(med["_fd.map batch"]), "per state",
         f"batch {fmt_time(med['_fd.map batch'] * BATCH).strip()}"),
        ("baseline oracle.qddot (API)", fmt_time(med["oracle qddot (API)"]), "per call", ""),
        ("baseline oracle._f_qdd (raw)", fmt_time(med["oracle _f_qdd raw"]), "per call", ""),
        (f"baseline _f_qdd.map({BATCH})", fmt_time(med["oracle map batch"]), "per state",
         f"batch {fmt_time(med['oracle map batch'] * BATCH).strip()}"),
    ]
    print(f"bench_dynamics: {MODEL}, medians of {repeat} x {number} calls "
          f"(batch: {batch_repeat} x 1 map call){'  [--quick]' if args.quick else ''}")
    print(table(rows, ("what", "median", "unit", "note")))
    print()

    ratios = [
        ("raw per call: _fd / oracle _f_qdd", med["_fd raw"] / med["oracle _f_qdd raw"]),
        ("native per call / oracle _f_qdd (raw)", med["native"] / med["oracle _f_qdd raw"]),
        (f"native batch / oracle map ({BATCH})", med["native batch"] / med["oracle map batch"]),
        ("API per call: forward_dynamics / oracle.qddot",
         med["forward_dynamics"] / med["oracle qddot (API)"]),
        (f"batch per state: _fd.map / oracle map ({BATCH})",
         med["_fd.map batch"] / med["oracle map batch"]),
    ]
    ratios = [(prefix + k, v) for k, v in ratios]
    print(table([(k, f"{v:.3f}", f"{1 / v:.1f}x") for k, v in ratios],
                ("ratio redyn / baseline", "ratio", "speed-up")))
    print()

    ops = [
        ("redyn model._fd", model._fd.n_instructions(), model._fd.n_nodes()),
        ("baseline oracle _f_qdd", orc._f_qdd.n_instructions(), orc._f_qdd.n_nodes()),
    ]
    ops.append((prefix + "ratio redyn / baseline", f"{ops[0][1] / ops[1][1]:.3f}",
                f"{ops[0][2] / ops[1][2]:.3f}"))
    print(table(ops, ("q̈ Function", "n_instructions", "SX nodes")))
    print()
    print(f"agreement over {BATCH} states: max |Δq̈| / max(1, max |q̈|) = {agree:.2e}; "
          f"oracle build (not timed above) {oracle_build:.3f} s")
    load_ok = median(load_times) < 1.0
    print(f"load_model({MODEL!r}) median {median(load_times):.4f} s "
          f"({'well under' if load_ok else 'NOT under'} 1 s)")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
