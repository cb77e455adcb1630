"""Benchmarks of control-oriented use (issue 13): model calls, linearization, closed loops,
repeated runs. Medians; every target also as a ratio against a baseline of the same run.

    .venv/bin/python benchmarks/bench_control.py [--quick]

Targets: each public model function <= 5 us per call from Python, median wall time of a
tight loop (the compiled path, the virtual machine's as the baseline; CPU time and the
fastest repeat beside it, since a shared machine's wall times include waits for a core);
12 s of the paper's experiment at a 1 kHz control period: <= 1 s with a Python
controller, >= 500x real time with a built-in compiled controller (the BDF restarted at
every sample, the former path, as the baseline); a repeated plain
``redyn.simulate(model)`` <= 1.5x the reused ``Simulator``.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _timing import fmt_time, median, table

import redyn
from redyn.control import FastModel, PIController, simulate_closed_loop, trim
from redyn.mechanics.fast_path import NAMES
from redyn.plant.reuse import plant as reused_plant
from redyn.plant.simulate import valve_inputs

REFERENCE = {"lift": "1.30213126 - 0.02*(1-cos(pi*t/2))",
             "horizontal": "1.48235376 + 0.03*(1-cos(pi*t/1.5))"}


def per_call(fn, number: int, repeat: int) -> tuple[float, float, float]:
    """(median wall, median CPU, fastest wall) seconds per call of fn()."""
    fn()
    wall, cpu = [], []
    for _ in range(repeat):
        w, c = time.perf_counter(), time.thread_time()
        for _ in range(number):
            fn()
        wall.append((time.perf_counter() - w) / number)
        cpu.append((time.thread_time() - c) / number)
    return median(wall), median(cpu), min(wall)


def _verdict(wall: float) -> str:
    """The target is the median wall time per call of a tight loop; CPU time and the
    fastest repeat are shown beside it to tell a slow call from a busy machine."""
    return "ok" if wall <= 5e-6 else "MISSED"


def model_calls(quick: bool) -> None:
    model = redyn.load_model("forging_manipulator")
    fast = FastModel(model)                      # every method compiled now
    vm = redyn.load_model("forging_manipulator")
    vm._fast._calls = dict.fromkeys(NAMES)       # the virtual machine's path, the baseline
    q, qd, f = np.radians([-10.0, -80.0]), np.array([0.1, -0.05]), np.array([1e5, -2e4])
    d, dd = model.to_actuator(q, qd)
    op = trim(fast.system, d)
    calls = {"kinematics": (q,), "joint_space": (q, qd), "forward_dynamics": (q, qd, f),
             "actuator_space": (d, dd), "to_actuator": (q, qd), "from_actuator": (d, dd)}
    number, repeat = (2000, 5) if quick else (20000, 9)
    unit = per_call(lambda: np.add(q, q), number, repeat)
    from redyn.control.linearize import _functions
    lin_vm, p = _functions(fast.system), fast.system.parameter_vector()
    jobs = [(f"model.{name}", getattr(model, name), getattr(vm, name), args)
            for name, args in calls.items()]
    jobs.append(("linearize", fast._lin, lambda z, u: lin_vm(z, u, p), (op.z, op.u)))
    from redyn.control.linearize import WARM_CALLS, linearize
    for _ in range(WARM_CALLS + 1):                        # (compiled after its warm-up)
        linearize(fast.system, op.z, op.u)
    jobs.append(("redyn.control.linearize", partial(linearize, fast.system),
                 lambda z, u: lin_vm(z, u, p), (op.z, op.u)))
    rows = []
    for label, fn, slow, args in jobs:
        wall, cpu, best = per_call(lambda fn=fn, args=args: fn(*args), number, repeat)
        base = per_call(lambda slow=slow, args=args: slow(*args), max(number // 20, 50),
                        repeat)[0]
        rows.append((label, fmt_time(wall), fmt_time(cpu), fmt_time(best), fmt_time(base),
                     f"{base / wall:.0f}x", f"{wall / unit[0]:.1f}", _verdict(wall)))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"model calls from Python, forging manipulator (medians of {repeat} x {number}; "
          f"np.add(q, q) takes {fmt_time(unit[0]).strip()} here; load average {load:.2f} on "
          f"{os.cpu_count()} CPUs):")
    print(table(rows, ("function", "wall", "CPU", "fastest", "virtual machine", "speed-up",
                       "np.add units", "target 5 us")))


def closed_loops(quick: bool) -> None:
    model = redyn.load_model("forging_manipulator")
    plant = reused_plant(model)
    duration = 4.0 if quick else 12.0
    repeat = 2 if quick else 3
    gain = 1000.0

    def python_p(t, y):
        return gain * (y.d_ref - y.d)

    rows = []
    # the built-in PI with the former fixed gains (the loop's speed, comparable across
    # sessions) and tuned at the start (its default since issue 22: more gain, the valve
    # saturated on this motion, more steps per period)
    fixed = PIController(kp=1000.0, ki=500.0)
    for label, ctrl in (("built-in pi (kp 1000, ki 500)", fixed), ("built-in pi (tuned)", "pi"),
                        ("built-in model-based", "model-based"),
                        ("Python P (callable)", python_p)):
        simulate_closed_loop(model, ctrl, 1e-3, REFERENCE, duration=0.5)    # compile, warm
        loops, totals, r = [], [], None
        for _ in range(repeat):
            start = time.perf_counter()
            r = simulate_closed_loop(model, ctrl, 1e-3, REFERENCE, duration=duration)
            totals.append(time.perf_counter() - start)
            loops.append(r.stats["wall_seconds"])
        loop, total = statistics.median(loops), statistics.median(totals)
        scale = 12.0 / duration
        rows.append((label, f"{loop * scale:.3f} s", f"{duration / loop:.0f}x",
                     f"{total * scale:.3f} s" if duration == 12.0 else f"{total:.3f} s "
                     f"({duration:g} s)", f"{r.stats['nfev'] / (duration * 1e3):.1f}"))
        if ctrl is fixed:     # the same held inputs integrated by the BDF restarted per sample
            r1 = simulate_closed_loop(model, ctrl, 1e-3, REFERENCE, duration=duration,
                                      output_period=1e-3)
            p = plant.system.parameter_vector()
            P = np.column_stack([np.tile(p, (len(r1.t) - 1, 1)), r1.u[:-1]])
            bdf, x0 = plant.bdf(plant.held_ode), r1.z[0] / plant.scale
            carried, restarted = (statistics.median(
                _timed(partial(bdf.solve_held, x0, P, r1.t, 1e-6, 1e-6, carry=carry))
                for _ in range(repeat)) for carry in (True, False))
            base_line = (len(r1.t) - 1, carried, restarted)
    print()
    print(f"closed loop, 1 kHz, per 12 s of motion (medians of {repeat}; measured over "
          f"{duration:g} s):")
    print(table(rows, ("controller", "loop", "real time", "whole call", "f evals/period")))
    print("(f evals: whole evaluations of eq. 33; each new input adds one of the rows that "
          "depend on it, held_jump)")
    n, carried, restarted = base_line
    print(f"the same held inputs ({n} periods of {(duration / n) * 1e3:g} ms, from Python): "
          f"BDF carried across the samples {carried * 1e3:.1f} ms, restarted at every "
          f"sample (the former path) {restarted * 1e3:.1f} ms: {restarted / carried:.1f}x")
    print("targets: built-in >= 500x real time; Python controller <= 1 s per 12 s")


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def repeated_simulate(quick: bool) -> None:
    model = redyn.load_model("forging_manipulator")
    duration = 4.0 if quick else None
    redyn.simulate(model, duration=duration)
    sim = redyn.Simulator(reused_plant(model), valve_inputs(model, None), 1e-6, None)
    redyn.simulate(model, simulator=sim, duration=duration)
    repeat = 3 if quick else 7
    plain = statistics.median(_timed(lambda: redyn.simulate(model, duration=duration))
                              for _ in range(repeat))
    reused = statistics.median(_timed(lambda: redyn.simulate(model, simulator=sim,
                                                             duration=duration))
                               for _ in range(repeat))
    print()
    print(f"repeated plain redyn.simulate(model): {plain * 1e3:.1f} ms, with a reused "
          f"Simulator {reused * 1e3:.1f} ms: {plain / reused:.2f}x (target <= 1.5x)")


def main(argv=None) -> int:
    quick = "--quick" in (sys.argv[1:] if argv is None else argv)
    model_calls(quick)
    closed_loops(quick)
    repeated_simulate(quick)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
