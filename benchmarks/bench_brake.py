"""Wall time of the swing brake's events: the slewing excavator's 14 s trench-and-swing
cycle with the brake switched (five switches, each located by bisection to 1e-7 s:
plant/brake_events.py) against the same run with its state fixed at 0 (the sliding brake,
no events: the model before the brake had a state), in the same process, interleaved,
median of N runs with a reused Simulator (the integration loop, ``stats["wall_seconds"]``).

Measured 2026-12-24 (2 shared cores, -O1): switched 62.2 ms, fixed 35.1 ms, ratio 1.77;
the runs differ by 4.1e-4 rad of slew (the sliding brake's creep, locked away).

    python benchmarks/bench_brake.py            # 7 runs each
    python benchmarks/bench_brake.py --quick    # 2 runs each
"""

from __future__ import annotations

import argparse

import numpy as np

import redyn
from redyn.plant import reuse
from redyn.plant.simulate import DEFAULT_RTOL, valve_inputs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 runs each")
    args = ap.parse_args(argv)
    model = redyn.load_model("slewing_excavator")
    sim, _ = reuse.simulator(model, valve_inputs(model, None), DEFAULT_RTOL, None, None,
                             None, True, None)
    fixed = {"swing.brake_locked": 0.0}
    runs = 2 if args.quick else 7
    switched, sliding = [], []
    for _ in range(runs + 1):                  # the first of each: warm-up
        a = redyn.simulate(model, simulator=sim)
        b = redyn.simulate(model, simulator=sim, parameters=fixed)
        switched.append(a.stats["wall_seconds"])
        sliding.append(b.stats["wall_seconds"])
    ws, wf = float(np.median(switched[1:])), float(np.median(sliding[1:]))
    print(f"slewing_excavator 14 s cycle: brake switched {ws * 1e3:.1f} ms "
          f"({len(a.brake['events'])} switches), state fixed {wf * 1e3:.1f} ms: "
          f"ratio {ws / wf:.2f}; max |Δψ| {np.abs(a.q[:, 0] - b.q[:, 0]).max():.3g} rad"
          f"{'  [--quick]' if args.quick else ''}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
