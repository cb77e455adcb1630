"""Wall time of the paper's 12 s experiment through FMPy's co-simulation of the exported FMU
(1 ms communication step) against ``redyn.simulate`` in the same run.

Timed, medians of N runs, the kinds interleaved so that a drift of the machine's speed
affects all alike (rtol 1e-6 everywhere, redyn's default):

* ``redyn.simulate(model, simulator=sim, output_period=1 ms)``: the experiment with its
  continuous inputs, one BDF run in C over the whole 12 s, output every 1 ms: the baseline;
* the same with the inputs held every 1 ms (``redyn.export.fmu.hold.held``), the
  co-simulation's inputs (output every 1 ms);
* ``fmpy.simulate_fmu(fmu, "CoSimulation", output_interval=1 ms, input=signals)``: 12 000
  doStep calls, redyn's BDF carried from one to the next with the inputs held, plus FMPy's own
  per-step work in Python (input interpolation, setReal, getReal of the recorded outputs);
* the FMI loop without FMPy's simulate: per step setReal(u), doStep, getReal(outputs),
  each one ctypes call (tests/fmu_runtime.py);
* the same FMI loop in C (``fmi_harness.c``, one ctypes call for the whole run): what a
  controller integrator's C master sees, the honest co-simulation figure; and the time
  spent inside doStep alone, measured in that loop;
* FMPy's simulate_fmu of the same FMU recompiled with a do-nothing doStep
  (``fmi_harness.null_step_copy``): FMPy's own Python per step, the floor of any FMU it
  runs.

The ratios against the baseline make the FMI call overhead visible (doStep carries
redyn's BDF from one step to the next, its history re-based on each new input); the
agreement of the FMPy run with the held-input ``simulate`` is printed too.

    python benchmarks/bench_fmu.py                  # full run (builds the FMU, ~20 s)
    python benchmarks/bench_fmu.py --quick          # 2 s of the experiment, 1 run
    python benchmarks/bench_fmu.py --fmu FILE.fmu   # time an FMU built already
    python benchmarks/bench_fmu.py --machines       # every machine: export, FMPy validation,
                                                    # CS and ME against redyn.simulate
    python benchmarks/bench_fmu.py --machines --only slewing_rack --only slewing_twin
                                                    # the machines whose name contains these
    python benchmarks/bench_fmu.py --carried        # every built-in: the FMU at its default
                                                    # rtol, 1 ms steps (C master), against
                                                    # redyn.simulate and the converged run

``--machines`` exports every built-in and every model file of tests/data as an FMI 2.0 FMU
(both kinds) and reports, per machine, whether it exported and passed FMPy's validation
(or the refusal), and the largest deviation of the FMU's cylinder lengths from
``redyn.simulate`` on the file's experiment: co-simulation (10 ms held inputs, rtol 1e-8)
against simulate of the same held inputs, and model exchange (FMPy's CVode at rtol 1e-6
and 1e-8, the inputs held every 1 ms, each jump an input event: tests/fmu_compare.py
held_signals) against simulate of the same held inputs (rtol 1e-8); the duration is the
experiment's (2 s of it with --quick). Given FMPy the inputs sampled as a continuous signal
instead, it sets each new value inside a CVode step already past it, without
re-initializing CVode: late by that overshoot, and at rtol 1e-8 CVode gives up on the
machines with step inputs or a load-sensing pump (docs/fmu-model-exchange.md).
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _timing import fmt_time, median, table  # noqa: E402

MODEL = "forging_manipulator"
STEP = 1e-3        # s, the communication step
TIGHT = 1e-8       # the FMU's rtol in the second FMPy run
BASE = "redyn.simulate (continuous inputs, output every 1 ms)"
C_MASTER = "FMU: FMI calls from C (fmi_harness.c)"
NULL_STEP = "FMPy alone: simulate_fmu, do-nothing doStep"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 s of the experiment, 1 run (CI)")
    ap.add_argument("--runs", type=int, default=None, help="runs per kind (median)")
    ap.add_argument("--machines", action="store_true", help="every built-in and tests/data "
                    "machine: export, validation, CS and ME deviation from redyn.simulate")
    ap.add_argument("--only", action="append", default=None, metavar="NAME",
                    help="with --machines: only the machines whose name contains NAME "
                    "(repeatable)")
    ap.add_argument("--carried", action="store_true", help="every built-in: co-simulation at "
                    "the default rtol with 1 ms steps against the converged held-input run")
    ap.add_argument("--fmu", help="an FMU of the forging manipulator built already (FMI 2 "
                    "or 3, with co-simulation); default: build one in a temporary folder")
    args = ap.parse_args(argv)
    try:
        import fmpy  # noqa: PLC0415
    except ImportError:
        print("bench_fmu: FMPy is not installed (pip install -e '.[test]')")
        return 0
    sys.path.insert(0, str(HERE.parent / "tests"))
    from fmu_runtime import Instance, signals  # noqa: PLC0415
    from fmi_harness import Harness, null_step_copy  # noqa: PLC0415

    if args.machines:
        return machines(args.quick, args.only)
    if args.carried:
        return carried(args.quick)

    import redyn  # noqa: PLC0415
    from redyn.export.fmu import build_fmu  # noqa: PLC0415
    from redyn.export.fmu.hold import held  # noqa: PLC0415
    from redyn.plant.simulate import DEFAULT_RTOL, Simulator, simulate, valve_inputs  # noqa: PLC0415
    from redyn.plant.system import HydraulicSystem  # noqa: PLC0415

    runs = args.runs or (1 if args.quick else 7)
    model = redyn.load_model(MODEL)
    duration = 2.0 if args.quick else float(model.mechanism.experiment.duration)
    rtol = DEFAULT_RTOL
    tmp = tempfile.TemporaryDirectory(prefix="bench-fmu-")
    if args.fmu:
        fmu, build = Path(args.fmu), None
    else:
        build = build_fmu(model, Path(tmp.name) / f"{MODEL}.fmu", 2, "cs")
        fmu = build.path
    unzipped = Path(tmp.name) / "unzipped"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(unzipped)

    system = HydraulicSystem(model)
    inputs = valve_inputs(model, None)
    sim_cont = Simulator(system, inputs, rtol, None)
    sim_held = Simulator(system, list(held(model, STEP).values()), rtol, None)
    n = round(duration / STEP)
    t = np.arange(n + 1) * STEP
    names = [f"u_{a}" for a in model.actuator_names]
    u_table = np.column_stack([i.evaluate(t) for i in inputs])
    sig = signals(t, dict(zip(names, u_table.T)))
    outs = [f"{k}_{a}" for a in model.actuator_names for k in ("d", "p_cap", "p_rod")]

    def run_simulate():
        return simulate(model, duration=duration, rtol=rtol, output_period=STEP,
                        simulator=sim_cont)

    def run_held():
        return simulate(model, duration=duration, rtol=rtol, output_period=STEP,
                        simulator=sim_held)

    def run_fmpy(tol=rtol):
        return fmpy.simulate_fmu(str(unzipped), fmi_type="CoSimulation", stop_time=duration,
                                 output_interval=STEP, input=sig, start_values={"rtol": tol},
                                 output=outs)

    harness = Harness(tmp.name)
    null_fmu = null_step_copy(unzipped, Path(tmp.name) / "null-step")
    master = harness.master(unzipped, names, outs)
    inside = []                  # (loop, inside doStep) seconds timed in C, per run

    def run_c():
        y, loop_seconds, step_seconds = master.run(u_table[:n], STEP, rtol)
        inside.append((loop_seconds, step_seconds))
        return y.view([(k, float) for k in outs]).ravel()

    def run_fmpy_null():
        return fmpy.simulate_fmu(str(null_fmu), fmi_type="CoSimulation", stop_time=duration,
                                 output_interval=STEP, input=sig, start_values={"rtol": rtol},
                                 output=outs)

    def run_loop():
        inst = Instance(unzipped, "cs")
        inst.initialize({"rtol": rtol})
        rows = [inst.get(outs)]
        for k in range(n):
            inst.set(dict(zip(names, u_table[k])))
            inst.step(k * STEP, STEP)
            rows.append(inst.get(outs))
        inst.free()
        return np.array(rows)

    kinds = {BASE: run_simulate,
             "redyn.simulate, inputs held every 1 ms": run_held,
             "FMU: fmpy.simulate_fmu, CoSimulation, 1 ms": run_fmpy,
             "FMU: FMI calls from Python (ctypes, per step)": run_loop,
             C_MASTER: run_c,
             NULL_STEP: run_fmpy_null,
             f"FMU: fmpy.simulate_fmu, 1 ms, rtol {TIGHT:g}": lambda: run_fmpy(TIGHT)}
    results = {k: f() for k, f in kinds.items()}          # warm-up, and kept for the check
    times = {k: [] for k in kinds}
    for _ in range(runs):
        for k, f in kinds.items():
            start = time.perf_counter()
            f()
            times[k].append(time.perf_counter() - start)

    base = median(times[BASE])
    rows = [(k, fmt_time(median(v)), f"{median(v) / base:.2f}") for k, v in times.items()]
    loop_alone, step_alone = (median([r[i] for r in inside[1:]]) for i in (0, 1))
    rows[5:5] = [(f"  {what} (timed in C)", fmt_time(v), f"{v / base:.2f}") for what, v in
                 (("its loop alone", loop_alone), ("of which inside doStep", step_alone))]
    print(f"The paper's experiment, {duration:g} s of the forging manipulator, rtol {rtol:g}; "
          f"FMU communication step {STEP * 1e3:g} ms ({n} steps), median of {runs}:")
    print(table(rows, ("run", "wall", "ratio to redyn.simulate")))
    fmpy_floor = median(times[NULL_STEP])
    print(f"Per communication step: the C master {fmt_time(loop_alone / n).strip()}"
          f" (doStep {fmt_time(step_alone / n).strip()}), redyn.simulate "
          f"{fmt_time(base / n).strip()}; FMPy's own Python {fmt_time(fmpy_floor / n).strip()} "
          f"(its do-nothing doStep run alone is {fmpy_floor / base:.1f}x redyn.simulate"
          + (": FMPy cannot come within 2x, whatever the FMU does)" if fmpy_floor > 2 * base
             else ")"))
    # Accuracy: against the held-input run converged (rtol 1e-10; the FMU agrees with it
    # to 1e-10 m at that tolerance), each run's largest error over the run.
    truth = simulate(model, inputs=held(model, STEP), duration=duration, rtol=1e-10,
                     output_period=STEP)

    def error(run) -> tuple[str, str]:
        get = (lambda k, i, a: run[f"{k}_{a}"]) if isinstance(run, np.ndarray) else (
            lambda k, i, a: getattr(run, k)[:, i])
        pairs = list(enumerate(model.actuator_names))
        dd = max(float(np.abs(get("d", i, a) - truth.d[:, i]).max()) for i, a in pairs)
        dp = max(float(np.abs(get(k, i, a) - getattr(truth, k)[:, i]).max())
                 for i, a in pairs for k in ("p_cap", "p_rod"))
        return f"{dd:.2g}", f"{dp:.2g}"
    accuracy = [(f"redyn.simulate, inputs held every 1 ms, rtol {rtol:g}",
                 *error(results["redyn.simulate, inputs held every 1 ms"])),
                (f"FMU through FMPy, rtol {rtol:g}",
                 *error(results["FMU: fmpy.simulate_fmu, CoSimulation, 1 ms"])),
                (f"FMU through the C master, rtol {rtol:g}", *error(results[C_MASTER])),
                (f"FMU through FMPy, rtol {TIGHT:g}",
                 *error(results[f"FMU: fmpy.simulate_fmu, 1 ms, rtol {TIGHT:g}"]))]
    print("Error against the held-input run converged (redyn.simulate, rtol 1e-10); doStep "
          "carries the BDF across the steps, each communication point a step's end:")
    print(table(accuracy, ("run", "max |Δd| [m]", "max |Δp| [Pa]")))
    if build is not None:
        print(f"building the FMU: {build.generate_seconds:.1f} s generating C, "
              f"{build.compile_seconds:.1f} s compiling")
    tmp.cleanup()
    return 0


ME_RTOL = (1e-6, 1e-8)      # FMPy's CVode in the --machines report
BUILT_INS = ("forging_manipulator", "luffing_boom", "excavator_arm", "excavator", "wheel_loader")


def machines(quick: bool, only: list[str] | None = None) -> int:
    """The ``--machines`` report (module docstring); only: the machines whose name
    contains one of these (None: all)."""
    import fmpy  # noqa: PLC0415
    from fmpy.validation import validate_fmu  # noqa: PLC0415
    from fmu_compare import errors, experiment_signals, held_signals, outputs_of  # noqa: PLC0415

    import redyn  # noqa: PLC0415
    from redyn.errors import RedynError  # noqa: PLC0415
    from redyn.export.fmu import build_fmu  # noqa: PLC0415
    from redyn.export.fmu.hold import held  # noqa: PLC0415

    names = list(BUILT_INS) + sorted(str(p.relative_to(HERE.parent)) for p in
                                     (HERE.parent / "tests" / "data").glob("*.toml"))
    names = [n for n in names if only is None or any(o in n for o in only)]
    rows, tmp = [], tempfile.TemporaryDirectory(prefix="bench-fmu-machines-")
    for name in names:
        try:
            model = redyn.load_model(HERE.parent / name if name.endswith(".toml") else name)
        except RedynError:
            continue                                      # not a machine (reference data)
        try:
            b = build_fmu(model, Path(tmp.name) / f"{model.name}.fmu", 2, "both")
        except RedynError as exc:
            rows.append((name, "refused: " + str(exc)[:60] + "...", "", ""))
            continue
        valid = "valid" if validate_fmu(str(b.path)) == [] else "INVALID"
        exp = model.mechanism.experiment
        duration = min(2.0, exp.duration) if quick else exp.duration
        cs = fmpy.simulate_fmu(str(b.path), fmi_type="CoSimulation", stop_time=duration,
                               output_interval=0.01, start_values={"rtol": 1e-8},
                               input=experiment_signals(model, 0.01, duration),
                               output=outputs_of(model))
        ref = redyn.simulate(model, inputs=held(model, 0.01), rtol=1e-8, output_period=0.01,
                             duration=duration)
        cs_err = errors(cs, ref, model)["d"]
        ref = redyn.simulate(model, inputs=held(model, 1e-3), rtol=1e-8, output_period=1e-3,
                             duration=duration)
        me_err = []
        for tol in ME_RTOL:
            try:
                me = fmpy.simulate_fmu(str(b.path), fmi_type="ModelExchange",
                                       stop_time=duration, output_interval=1e-3,
                                       relative_tolerance=tol, record_events=False,
                                       output=outputs_of(model),
                                       input=held_signals(model, 1e-3, duration))
                me_err.append(f"{errors(me, ref, model)['d']:.2g}")
            except Exception as exc:  # noqa: BLE001 (FMPy's CVode gave up: reported, not fatal)
                where = re.search(r"At t = ([0-9.eE+-]+)", str(exc))
                me_err.append("CVode failed" + (f" at {float(where[1]):.5g} s" if where else ""))
        me_err = ", ".join(me_err)
        rows.append((name, f"exported, {valid}", f"{cs_err:.2g}", me_err))
    print(f"Every machine as an FMI 2.0 FMU, {'2 s of ' if quick else ''}its experiment; "
          "max |d_FMU - d_simulate| [m]:")
    print(table(rows, ("machine", "FMU", "CS (10 ms held)", "ME (CVode rtol 1e-6, 1e-8)")))
    tmp.cleanup()
    return 0


def carried(quick: bool) -> int:
    """The ``--carried`` report: each built-in's FMU (FMI 2.0 CS) at its default rtol,
    the BDF carried across 1 ms communication steps, run by the C master (fmi_harness.c),
    against ``redyn.simulate`` of the same held inputs at the default rtol and converged
    (rtol 1e-10); the wall times of the C master and of ``redyn.simulate`` (continuous
    inputs, output every 1 ms) in the same run (the experiment's duration, 2 s of it with
    --quick)."""
    from fmi_harness import Harness  # noqa: PLC0415

    import redyn  # noqa: PLC0415
    from redyn.errors import RedynError  # noqa: PLC0415
    from redyn.export.fmu import build_fmu  # noqa: PLC0415
    from redyn.export.fmu.hold import held  # noqa: PLC0415
    from redyn.plant.simulate import DEFAULT_RTOL, Simulator, simulate, valve_inputs  # noqa: PLC0415
    from redyn.plant.system import HydraulicSystem  # noqa: PLC0415

    rows, tmp = [], tempfile.TemporaryDirectory(prefix="bench-fmu-carried-")
    harness = Harness(tmp.name)
    for name in redyn.builtin_models():
        model = redyn.load_model(name)
        try:
            b = build_fmu(model, Path(tmp.name) / f"{name}.fmu", 2, "cs")
        except RedynError as exc:
            rows.append((name, "refused: " + str(exc)[:50], "", "", "", "", "", ""))
            continue
        with zipfile.ZipFile(b.path) as zf:
            zf.extractall(Path(tmp.name) / name)
        duration = min(2.0, model.mechanism.experiment.duration) if quick else \
            model.mechanism.experiment.duration
        n = round(duration / STEP)
        inputs = valve_inputs(model, None)
        u_table = np.column_stack([i.evaluate(np.arange(n) * STEP) for i in inputs])
        master = harness.master(Path(tmp.name) / name,
                                [f"u_{a}" for a in model.actuator_names],
                                [f"d_{a}" for a in model.actuator_names])
        sim = Simulator(HydraulicSystem(model), inputs, DEFAULT_RTOL, None)
        walls = {"c": [], "sim": []}
        simulate(model, duration=duration, output_period=STEP, simulator=sim)   # (warm-up)
        for _ in range(1 if quick else 3):
            got, loop_seconds, _ = master.run(u_table, STEP, DEFAULT_RTOL)
            walls["c"].append(loop_seconds)
            start = time.perf_counter()
            simulate(model, duration=duration, output_period=STEP, simulator=sim)
            walls["sim"].append(time.perf_counter() - start)
        ref = {tol: simulate(model, inputs=held(model, STEP), rtol=tol, output_period=STEP,
                             duration=duration).d for tol in (1e-10, DEFAULT_RTOL)}
        c, base = median(walls["c"]), median(walls["sim"])
        rows.append((name, f"{duration:g} s", f"{np.abs(got - ref[DEFAULT_RTOL]).max():.2g}",
                     f"{np.abs(got - ref[1e-10]).max():.2g}",
                     f"{np.abs(ref[DEFAULT_RTOL] - ref[1e-10]).max():.2g}",
                     fmt_time(c), fmt_time(base), f"{c / base:.2f}"))
    print(f"Each built-in's FMU at its default rtol {DEFAULT_RTOL:g}, {STEP * 1e3:g} ms steps "
          "by the C master, against redyn.simulate of the same held inputs:")
    print(table(rows, ("machine", "run", "max |d_FMU - d_simulate| [m]",
                       "FMU vs converged [m]", "simulate vs converged [m]", "C master wall",
                       "redyn.simulate wall", "ratio")))
    tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
