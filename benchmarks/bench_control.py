"""Benchmarks of redyn.control: per-call times of the fast model functions and closed loops.

    .venv/bin/python benchmarks/bench_control.py [--quick]

Targets (issue 13): each model function <= 5 us per call from Python (FastModel, against
Model's CasADi-backed methods measured in the same run); 12 s of the paper's experiment
at a 1 kHz control period: <= 1 s with a Python controller, >= 500x real time with a
built-in compiled controller. Ratios are printed against the same run's baselines.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _timing import fmt_time, median, per_call_ns, table  # noqa: E402

import redyn  # noqa: E402
from redyn.control import FastModel, simulate_closed_loop, trim  # noqa: E402

REFERENCE = {"lift": "1.30213126 - 0.02*(1-cos(pi*t/2))",
             "horizontal": "1.48235376 + 0.03*(1-cos(pi*t/1.5))"}


def main(quick: bool) -> None:
    model = redyn.load_model("forging_manipulator")
    fast = FastModel(model)
    q, qd, f = np.radians([-10.0, -80.0]), np.array([0.1, -0.05]), np.array([1e5, -2e4])
    d, dd = model.to_actuator(q, qd)
    op = trim(fast.system, d)
    calls = {
        "kinematics": ((q,), model.kinematics),
        "joint_space": ((q, qd), model.joint_space),
        "forward_dynamics": ((q, qd, f), model.forward_dynamics),
        "actuator_space": ((d, dd), model.actuator_space),
        "to_actuator": ((q, qd), model.to_actuator),
        "from_actuator": ((d, dd), model.from_actuator),
        "linearization": ((op.z, op.u), None),
    }
    number, repeat = (2000, 3) if quick else (20000, 5)
    rows = []
    for name, (args, slow) in calls.items():
        fn = getattr(fast, name)
        t_fast = median(per_call_ns(lambda: fn(*args), number, repeat)) * 1e-9
        t_slow = median(per_call_ns(lambda: slow(*args), number // 10, repeat)) * 1e-9 \
            if slow else float("nan")
        rows.append((name, fmt_time(t_fast), fmt_time(t_slow) if slow else "-",
                     f"{t_slow / t_fast:.1f}x" if slow else "-",
                     "ok" if t_fast <= 5e-6 else "MISSED (5 us)"))
    print(table(rows, ("function", "FastModel", "Model", "speed-up", "target")))

    duration = 4.0 if quick else 12.0
    gain = 1000.0

    def python_pi(t, y):
        return gain * (y.d_ref - y.d)

    out = []
    for label, ctrl in (("python P", python_pi), ("built-in pi", "pi"),
                        ("built-in model-based", "model-based")):
        simulate_closed_loop(model, ctrl, 1e-3, REFERENCE, duration=1.0)     # compile, warm
        start = time.perf_counter()
        r = simulate_closed_loop(model, ctrl, 1e-3, REFERENCE, duration=duration)
        total = time.perf_counter() - start
        loop = r.stats["wall_seconds"]
        scale = 12.0 / duration
        out.append((label, f"{loop * scale:.3f} s", f"{total * scale:.3f} s",
                    f"{duration / loop:.0f}x", f"{r.stats['nfev'] / (duration * 1e3):.1f}"))
    print()
    print(f"closed loop, 1 kHz, per 12 s of motion (measured over {duration:g} s):")
    print(table(out, ("controller", "loop", "with set-up", "real time", "f evals/period")))
    print("targets: python <= 1 s per 12 s; built-in >= 500x real time")


if __name__ == "__main__":
    main("--quick" in sys.argv)
