"""The built-in controllers' 10 mm step (smooth 0.5 s ramp from t = 0.2 s) on every
machine, gains tuned from the linearized plant (issue 22 point 3): settling time (the
last time the error exceeds 0.5 mm, 5 % of the step), overshoot, the residual
oscillation over the last second and the largest valve input there (fraction of full
opening). Also whether trim finds the operating point at rest and at 1e-7 m/s.

    .venv/bin/python benchmarks/control_steps.py [pi|model-based] [--duration S]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import redyn
from redyn.control import simulate_closed_loop, trim
from redyn.control.circuit import valve_numbers
from redyn.errors import InputError
from redyn.plant.initial_state import initial_state
from redyn.plant.system import HydraulicSystem

DATA = Path(__file__).parent.parent / "tests" / "data"
MACHINES = ["forging_manipulator", "excavator", "excavator_arm", "wheel_loader",
            "luffing_boom", str(DATA / "crane_circuit.toml")]


def step(name: str, controller: str, duration: float) -> dict:
    model = redyn.load_model(name)
    system = HydraulicSystem(model)
    p = system.parameter_vector()
    d0 = np.asarray(system.output_function(0, initial_state(system).z,
                                           np.zeros(model.n_act), p)[0]).ravel()
    ref, sign = {}, []
    for i, (a, act) in enumerate(model.mechanism.actuators.items()):
        s = 1 if d0[i] + 0.02 < act.s_min + act.stroke else -1
        sign.append(s)
        ref[a] = f"{float(d0[i])!r} + {s * 0.005}*(1 - cos(pi*min(max(t - 0.2, 0)/0.5, 1)))"
    r = simulate_closed_loop(model, controller, 1e-3, ref, duration=duration)
    nums = valve_numbers(system, p)
    u_max = np.array([1 / nums[f"{a}.valve_gain"] for a in model.actuator_names])
    e = np.abs(r.error)
    settle = [float(r.t[np.nonzero(e[:, i] > 5e-4)[0][-1]]) - 0.2 if np.any(e[:, i] > 5e-4)
              else 0.0 for i in range(model.n_act)]
    over = ((r.d - r.d_ref[-1]) * np.array(sign)).max(axis=0)
    last = r.t >= duration - 1
    trims = []
    for v in (0.0, 1e-7):
        if v and system.coordinates == "joint":
            trims.append("rest only (joint space)")
            continue
        try:
            trim(system, d0, np.full(model.n_act, v))
            trims.append("yes")
        except InputError:
            trims.append("no")
    return {"machine": Path(name).stem, "settle": max(settle), "overshoot": 100 * over.max() / 0.01,
            "ptp": 1e3 * np.ptp(r.error[last], axis=0).max(),
            "u": float((np.abs(r.u[last]) / u_max).max()), "tuning": r.stats["tuning"],
            "trim": trims}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    controller = argv[0] if argv and not argv[0].startswith("-") else "pi"
    duration = float(argv[argv.index("--duration") + 1]) if "--duration" in argv else 8.0
    print(f"{controller}, 10 mm step, {duration:g} s at 1 kHz")
    print("| machine | settling (s) | overshoot (%) | last 1 s p-p (mm) | max |u|/u_max, last 1 s"
          " | trim at rest / 1e-7 m/s | lowest oil-column mode, crossover |")
    print("|---|---|---|---|---|---|---|")
    for name in MACHINES:
        try:
            row = step(name, controller, duration)
        except InputError as exc:
            print(f"| {Path(name).stem} | refused: {exc} |")
            continue
        mode = row["tuning"].split("mode ")[1].split(";")[0] if row["tuning"] else ""
        print(f"| {row['machine']} | {row['settle']:.2f} | {row['overshoot']:.1f} | "
              f"{row['ptp']:.3f} | {row['u']:.3f} | {' / '.join(row['trim'])} | {mode} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
