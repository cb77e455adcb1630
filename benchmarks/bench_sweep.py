"""Sweeps on Dask: 1000 runs of the paper's 12 s experiment with varied friction and supply
pressure, on 1 and 2 local workers, against the same runs with one reused Simulator in this
process (measured in the same run; medians over repeats).

    .venv/bin/python benchmarks/bench_sweep.py [--quick] [--runs N] [--repeat R]

Targets: 2 workers >= 1.7x faster than 1 (on 2 free cores); the sweep's overhead per run on
1 worker <= 20 % over the reused Simulator. The clusters are started (and their workers
warmed: model built, library loaded) before the clock starts; their start-up is printed
apart.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _timing import fmt_time, median, table, wall_s  # noqa: E402

PARAMETERS = {"lift.coulomb_friction": "uniform(1e3, 5e3)",
              "supply_pressure": "uniform(18e6, 22e6)"}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="few short runs, one repeat (CI)")
    ap.add_argument("--runs", type=int, help="runs per sweep (default 1000; quick 16)")
    ap.add_argument("--repeat", type=int, help="repeats per figure (default 3; quick 1)")
    args = ap.parse_args(argv)
    from distributed import Client

    import redyn
    from redyn.plant.simulate import DEFAULT_RTOL, valve_inputs
    from redyn.plant.simulator import Simulator
    from redyn.plant.system import HydraulicSystem
    from redyn.sweep.api import sweep
    from redyn.sweep.engine import local_cluster
    from redyn.sweep.spec import design

    runs = args.runs or (16 if args.quick else 1000)
    repeat = args.repeat or (1 if args.quick else 3)
    duration = 2.0 if args.quick else 12.0
    model = redyn.load_model("forging_manipulator")
    names, X = design(PARAMETERS, n=runs, seed=0)

    sim = Simulator(HydraulicSystem(model), valve_inputs(model, None), DEFAULT_RTOL, None)

    def serial():
        for row in X:
            redyn.simulate(model, duration=duration, parameters=dict(zip(names, row)),
                           simulator=sim)

    kw = dict(parameters=PARAMETERS, n=runs, seed=0, duration=duration, reference=False)
    rows, setup, clusters, clients = [], {}, {}, {}
    for workers in (1, 2):
        start = time.perf_counter()
        clusters[workers] = local_cluster(workers)
        sweep(model, PARAMETERS, n=2 * workers, duration=0.1, reference=False,
              scheduler=clusters[workers], batch_size=1)      # warm every worker
        setup[workers] = time.perf_counter() - start
        clients[workers] = Client(clusters[workers])
    # Interleaved repeats (serial, 1 worker, 2 workers), so that drift of the machine's
    # speed falls on all three alike.
    walls, cpu = {0: [], 1: [], 2: []}, {1: 0.0, 2: 0.0}
    try:
        for _ in range(repeat):
            walls[0] += wall_s(serial, 1)
            for w in (1, 2):
                c0 = sum(clients[w].run(time.process_time).values())
                walls[w] += wall_s(lambda: sweep(model, scheduler=clusters[w], **kw), 1)
                cpu[w] += sum(clients[w].run(time.process_time).values()) - c0
    finally:
        for w in (1, 2):
            clients[w].close()
            clusters[w].close()
    t_serial = median(walls[0])
    times = {w: median(walls[w]) for w in (1, 2)}
    busy = {w: cpu[w] / (w * sum(walls[w])) for w in (1, 2)}
    rows.append(("one reused Simulator, this process", runs, fmt_time(t_serial),
                 fmt_time(t_serial / runs), "-", "-"))
    for w in (1, 2):
        rows.append((f"redyn.sweep on {w} local worker(s)", runs, fmt_time(times[w]),
                     fmt_time(times[w] / runs), fmt_time(setup[w]), f"{100 * busy[w]:.0f} %"))
    print(f"sweep of {runs} runs of {duration:g} s (forging manipulator, friction and supply "
          f"pressure drawn; median of {repeat})")
    print(table(rows, ("", "runs", "wall", "per run", "cluster start + warm-up",
                       "worker CPU / (workers x wall)")))
    overhead = times[1] / t_serial - 1
    print(f"overhead per run, 1 worker vs reused Simulator: {100 * overhead:+.1f} % "
          "(target <= 20 %)")
    print(f"scaling 1 -> 2 workers: {times[1] / times[2]:.2f}x (target >= 1.7x on 2 free "
          "cores)")
    print("(worker CPU below ~90 % means the cores were not free: other load on the machine)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
