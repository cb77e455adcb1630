"""The whole ``redyn.simulate(model, controller=..., control_period=1e-3, reference=...)``
call (issue 27, point 1), not the kernel: 12 s of motion at 1 kHz on the forging
manipulator and the excavator, per built-in controller.

    .venv/bin/python benchmarks/bench_whole_call.py [--quick]

Each row: the whole call's CPU time (time.process_time: this shared 2-core machine's wall
times include waits for a core) and wall time, as real-time factors; the C loop alone
(the kernel, its CPU time ``stats["cpu_seconds"]``) and the whole call's ratio to it; the
integrator's work per control period (f evaluations, steps, LU factorizations, rejected
steps) and its Jacobians per run; the periods with a valve at its limit; the same call
with a new reference each time (nothing of the preparation reused, ``prepared.py``)
and on the former preparation (also the feedforward march in Python and the reference
mapped by CasADi's virtual machine), measured in the same run, with the speed-up.
Targets: a built-in controller >= 500x real time (forging manipulator), >= 200x
(excavator); model-based >= 100x on both. Repeated calls (the first compiles, trims and
tunes once). ``benchmarks/whole_call_budget.py`` splits the evaluations by what the
plant does in each period.
"""

from __future__ import annotations

import importlib
import os
import statistics
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from unittest import mock

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _timing import table

import redyn
from redyn.control import PIController
from redyn.control.valve_inverse import march_compensated

cl_module = importlib.import_module("redyn.control.closed_loop")
ff_module = importlib.import_module("redyn.control.feedforward")
vi_module = importlib.import_module("redyn.control.valve_inverse")
tr_module = importlib.import_module("redyn.control.trajectory")

FORGING = {"lift": "1.30213126 - 0.02*(1-cos(pi*t/2))",
           "horizontal": "1.48235376 + 0.03*(1-cos(pi*t/1.5))"}
TARGET = {"forging_manipulator": 500.0, "excavator": 200.0}


def reference(model) -> dict:
    """The forging manipulator's demonstration; elsewhere a smooth 10 mm move and back of
    every cylinder about its initial length (periods 2-3 s)."""
    if model.name == "forging_manipulator":
        return FORGING
    from redyn.control.closed_loop import _lengths
    from redyn.plant.initial_state import initial_state
    from redyn.plant.system import HydraulicSystem
    system = HydraulicSystem(model)
    p = system.parameter_vector()
    d0 = _lengths(system, initial_state(system, p).z, p)       # the file's initial lengths
    return {a: f"{d0[i]:.9f} + 0.005*(1-cos(pi*t/{2 + 0.5 * i:g}))"
            for i, a in enumerate(model.actuator_names)}


@contextmanager
def new_reference():
    """Every call prepares its reference (and feedforward) anew, as for a new reference."""
    with mock.patch.object(cl_module, "reference_key", lambda reference: None):
        yield


@contextmanager
def former_preparation():
    """The preparation before issue 27: the march in Python, references by CasADi's map,
    nothing reused."""
    slow = lambda *a, **k: march_compensated(*a, compiled=False)   # noqa: E731
    with mock.patch.object(ff_module, "march_compensated", slow), \
            mock.patch.object(vi_module, "march_compensated", slow), \
            mock.patch.object(tr_module, "vectorized", lambda f: None), new_reference():
        yield


def timed(model, ctrl, ref, duration, repeat):
    """(median CPU s, median wall s, median loop CPU s, the last result) of the whole call."""
    cpu, wall, loop = [], [], []
    for _ in range(repeat):
        c, w = time.process_time(), time.perf_counter()
        r = redyn.simulate(model, controller=ctrl, control_period=1e-3, reference=ref,
                           duration=duration)
        wall.append(time.perf_counter() - w)
        cpu.append(time.process_time() - c)
        loop.append(r.stats["cpu_seconds"])
    return statistics.median(cpu), statistics.median(wall), statistics.median(loop), r


def full_opening(model) -> np.ndarray:
    """u_max (m,) V: each valve's input at its full opening (nominal parameters)."""
    from redyn.control.circuit import valve_numbers
    from redyn.plant.system import HydraulicSystem
    system = HydraulicSystem(model)
    nums = valve_numbers(system, system.parameter_vector())
    return np.array([1 / nums[f"{a}.valve_gain"] for a in model.actuator_names])


def at_limit(model, u) -> np.ndarray:
    """(N, m) bool: the inputs u (N, m) V at their valve's full opening."""
    return np.abs(u) >= full_opening(model) * (1 - 1e-9)


def saturated(model, r) -> float:
    """The fraction of r's samples with some valve input at its full opening."""
    return float(np.mean(np.any(at_limit(model, r.u), axis=1)))


def main(argv=None) -> int:
    quick = "--quick" in (sys.argv[1:] if argv is None else argv)
    duration, repeat = (4.0, 2) if quick else (12.0, 3)
    rows = []
    for name in ("forging_manipulator", "excavator"):
        model = redyn.load_model(name)
        ref = reference(model)
        for label, ctrl in (("pi (tuned)", "pi"),
                            ("pi (kp 1000, ki 500)", PIController(kp=1000.0, ki=500.0)),
                            ("model-based", "model-based")):
            redyn.simulate(model, controller=ctrl, control_period=1e-3, reference=ref,
                           duration=0.5)                        # compile, trim, tune
            cpu, wall, loop, r = timed(model, ctrl, ref, duration, repeat)
            with new_reference():
                new_cpu = timed(model, ctrl, ref, duration, repeat)[0]
            with former_preparation():
                old_cpu = timed(model, ctrl, ref, duration, repeat)[0]
            target = 100.0 if label == "model-based" else TARGET[name]
            s, periods = r.stats, duration * 1e3
            rows.append((name, label, f"{cpu * 1e3:.0f} ms", f"{duration / cpu:.0f}x",
                         f"{duration / wall:.0f}x", f"{duration / loop:.0f}x",
                         f"{cpu / loop:.2f}", f"{s['nfev'] / periods:.2f}",
                         f"{s['steps'] / periods:.2f}", f"{s['nlu'] / periods:.2f}",
                         f"{s['error_test_failures'] / periods:.2f}", s["njev"],
                         f"{100 * saturated(model, r):.0f} %",
                         f"{new_cpu * 1e3:.0f} ms", f"{old_cpu * 1e3:.0f} ms",
                         f"{old_cpu / cpu:.1f}x",
                         f">= {target:.0f}x: " + ("ok" if duration / cpu >= target else
                                                   "MISSED")))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"whole redyn.simulate(model, controller=..., control_period=1e-3, reference=...) "
          f"call, {duration:g} s of motion (medians of {repeat}; load average {load:.2f} on "
          f"{os.cpu_count()} CPUs; real-time factors = {duration:g} s / time):")
    print(table(rows, ("machine", "controller", "CPU", "real time (CPU)", "real time (wall)",
                       "C loop alone (CPU)", "call / loop", "f evals/period", "steps/period",
                       "LU/period", "rejected/period", "Jacobians", "valve at limit",
                       "new reference (CPU)", "former preparation (CPU)", "speed-up",
                       "target (CPU)")))
    print("(the target is judged on CPU time: the machine is shared; 'call / loop' is the "
          "whole call's CPU over the C loop's; 'valve at limit': the periods with a valve "
          "input at its full opening, of the last repeat's 10 ms output samples)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
