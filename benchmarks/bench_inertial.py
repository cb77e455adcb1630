"""Inertial parameters at run time (issue 24): what masses as parameters cost, and a sweep
over payloads without recompiling.

1. The state-space right-hand side ż = F(t, z, u, p) and its Jacobian ∂F/∂z (what the
   integrators call), compiled to C and called in a C loop over a batch of states: the
   masses, coms and inertias entries of p (today) against the same system with them as
   numbers, the form before issue 24 (the system built with its mechanics on the file's
   numbers), in the same run. The slewing excavator with every 3-D field (lateral coms,
   full tensors, the carriage) among the parameters. Target: ratio ≤ 1.3. Also the operation counts of both,
   and (full run) the whole simulation of the excavator's cycle in both forms.
2. 100 runs of the excavator's digging cycle with 100 payloads (``simulate(...,
   parameters={"payload.mass": m}, simulator=sim)``, one compiled library) against 100
   plain runs of the same Simulator, interleaved. Target: ratio ≈ 1; the compile cache
   must not grow.

    python benchmarks/bench_inertial.py            # full run
    python benchmarks/bench_inertial.py --quick    # 20 payloads of 0.5 s (CI)
    python benchmarks/bench_inertial.py --quick --machines slewing_excavator
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _timing import fmt_time, median, table  # noqa: E402

import redyn  # noqa: E402
from redyn.native.function import NativeFunction  # noqa: E402
from redyn.plant.simulate import Simulator, simulate, valve_inputs  # noqa: E402
from redyn.plant.system import HydraulicSystem  # noqa: E402


def _numbers_system(model) -> HydraulicSystem:
    """The system as it was built before issue 24: the mechanics on the file's numbers
    (the inertial entries of p are then unused)."""
    import redyn.plant.system as module
    saved = module.is_inertial
    module.is_inertial = lambda name: False
    try:
        return HydraulicSystem(model)
    finally:
        module.is_inertial = saved


def rhs_costs(name: str, batch: int, rounds: int):
    model = redyn.load_model(name)
    systems = {"parameters": HydraulicSystem(model), "numbers": _numbers_system(model)}
    fs, ops = {}, {}
    for k, s in systems.items():        # the plant's own rhs and Jacobian (dense out)
        args = [s.t, s.z, s.u, s.p]
        jac = ca.Function(f"{k}_jac", args, [ca.densify(s.jacobian(*args))])
        fs[k] = (NativeFunction(s.rhs), NativeFunction(jac))
        ops[k] = (s.rhs.n_instructions(), s.jacobian.n_instructions())
    system = systems["parameters"]
    z0, p0 = system.experiment_state(), system.parameter_vector()
    rng = np.random.default_rng(0)
    Z = z0 + 1e-3 * rng.standard_normal((batch, len(z0))) * np.abs(z0).clip(1e-3)
    T, U, P = np.zeros((batch, 1)), -np.ones((batch, model.n_act)), np.tile(p0, (batch, 1))
    for pair in fs.values():                # warm
        for f in pair:
            f.batch(T, Z, U, P)
    for j in range(2):                      # equal values
        a, b = (np.asarray(fs[k][j].batch(T, Z, U, P)) for k in ("parameters", "numbers"))
        assert np.allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(b).max()), "the forms differ"
    times = {k: [] for k in fs}
    for _ in range(rounds):                 # interleaved rounds
        for k, (rhs, jac) in fs.items():
            start = time.perf_counter()
            rhs.batch(T, Z, U, P)
            jac.batch(T, Z, U, P)
            times[k].append((time.perf_counter() - start) / batch)
    return {k: median(v) for k, v in times.items()}, ops


def _cache_files() -> int:
    """The compiled model libraries in the cache (its top level; not the FMU binaries of
    $REDYN_CACHE/fmu, which an export beside the benchmark may add)."""
    root = Path(os.environ.get("REDYN_CACHE", Path.home() / ".cache" / "redyn"))
    return sum(1 for _ in root.glob("*.so")) if root.exists() else 0


def payload_sweep(runs: int, duration: float):
    model = redyn.load_model("excavator")
    system = HydraulicSystem(model)
    sim = Simulator(system, valve_inputs(model, None), 1e-6, None)
    kw = dict(duration=duration, initial_rod_pressure=8e6, simulator=sim)
    payloads = np.linspace(0.0, 2000.0, runs)
    simulate(model, parameters={"payload.mass": 1000.0}, **kw)          # warm-up
    simulate(model, **kw)
    files = _cache_files()
    plain, swept, peak = [], [], []
    for m in payloads:                      # interleaved: plain run, payload run
        start = time.perf_counter()
        simulate(model, **kw)
        plain.append(time.perf_counter() - start)
        start = time.perf_counter()
        r = simulate(model, parameters={"payload.mass": float(m)}, **kw)
        swept.append(time.perf_counter() - start)
        peak.append(float(np.max(r.p_cap[:, 0])))
    grew = _cache_files() - files
    return sum(plain), sum(swept), grew, peak


def simulation_costs(runs: int, name: str = "excavator"):
    """The machine's experiment (the excavator's 12 s digging cycle, the slewing
    excavator's 14 s trench-and-swing cycle) simulated with masses as parameters and with
    the system built on numbers (a library of its own), interleaved: (median s, median s)."""
    model = redyn.load_model(name)
    sims = {k: Simulator(s, valve_inputs(model, None), 1e-6, None) for k, s in
            (("parameters", HydraulicSystem(model)), ("numbers", _numbers_system(model)))}
    ref = {k: simulate(model, simulator=sim) for k, sim in sims.items()}   # warm, compiled
    assert np.max(np.abs(ref["parameters"].d - ref["numbers"].d)) < 1e-6
    times = {k: [] for k in sims}
    for _ in range(runs):
        for k, sim in sims.items():
            start = time.perf_counter()
            simulate(model, simulator=sim)
            times[k].append(time.perf_counter() - start)
    return median(times["parameters"]), median(times["numbers"])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short run (CI)")
    ap.add_argument("--machines", nargs="+", metavar="MODEL",
                    default=["forging_manipulator", "excavator", "slewing_excavator"],
                    help="the machines of part 1 (default: all three)")
    args = ap.parse_args(argv)
    batch, rounds = (1000, 3) if args.quick else (20000, 15)
    runs, duration = (20, 0.5) if args.quick else (100, 12.0)

    rows, ratios = [], []
    for name in args.machines:
        t, ops = rhs_costs(name, batch, rounds)
        rows.append((f"{name}: rhs + Jacobian, masses as parameters", fmt_time(t["parameters"]),
                     "%d / %d" % ops["parameters"]))
        rows.append((f"{name}: rhs + Jacobian, masses as numbers (before)",
                     fmt_time(t["numbers"]), "%d / %d" % ops["numbers"]))
        ratios.append((f"{name}: parameters / numbers", t["parameters"] / t["numbers"]))
    print(table(rows, ("what", "per state (C loop)", "instructions: rhs / Jacobian")))
    for name in ([] if args.quick else          # compiles a second library once
                 [m for m in ("excavator", "slewing_excavator") if m in args.machines]):
        t_par, t_num = simulation_costs(15, name)
        print(table([(f"{name} experiment: masses as parameters", fmt_time(t_par)),
                     ("the same, masses as numbers (before)", fmt_time(t_num))],
                    ("simulate(model, simulator=sim), median", "wall")))
        ratios.append((f"{name} simulate: parameters / numbers", t_par / t_num))
    print()
    t_plain, t_swept, grew, peak = payload_sweep(runs, duration)
    print(table([(f"{runs} plain runs of the digging cycle ({duration:g} s)", fmt_time(t_plain)),
                 (f"{runs} runs with payload.mass 0..2000 kg", fmt_time(t_swept)),
                 ("compile-cache files added by the sweep", grew),
                 ("peak boom cap pressure, payload 0 / 2000 kg",
                  f"{peak[0] / 1e6:.2f} / {peak[-1] / 1e6:.2f} MPa")],
                ("what", "value")))
    ratios.append((f"{runs} payloads / {runs} plain runs", t_swept / t_plain))
    print()
    print(table([(k, f"{v:.3f}") for k, v in ratios], ("ratio", "value (targets: ≤ 1.3; ≈ 1)")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
