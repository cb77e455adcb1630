"""Sweeps on Dask: 1000 runs of the paper's 12 s experiment with varied friction and supply
pressure, on 1 and 2 local workers, against the same runs with one reused Simulator in this
process, all measured in the same run: interleaved rounds (the order rotating from round to
round, so that drift of the machine's speed falls on all three alike); the targets are
medians of the per-round ratios.

    .venv/bin/python benchmarks/bench_sweep.py [--quick] [--runs N] [--rounds R]

Targets: 2 workers >= 1.7x faster than 1 (on 2 free cores); the sweep's overhead per run on
1 worker <= 20 % over the reused Simulator. For scale, each round also times the same runs
split over 2 plain processes (multiprocessing, no Dask, each with its own reused
Simulator): the ceiling of the scaling on this machine ("plain 2 procs", its ratio to the
reused Simulator: "ceiling").

What is timed. Each sweep figure is the wall time of one real ``redyn.sweep(model,
PARAMETERS, n=1000, ...)`` call with ``scheduler=`` the cluster object, i.e. everything a
call does on a running cluster: the design, the job, connecting a new Client to the
scheduler, submitting the tasks, all 1000 runs on the workers, bringing the results back,
the table, closing the Client. Not timed (printed apart, as "cluster start + warm-up"): the
start of the LocalCluster (``engine.local_cluster``, the same cluster a sweep without
``scheduler=`` starts: one single-threaded worker process per worker, Dask's housekeeping
as ``engine.QUIET``) and one warm-up sweep of 2 runs per worker, in which each worker
process builds the model and loads the compiled library once (a sweep without
``scheduler=`` pays both, once per call). Likewise the reused Simulator is built before
its clock starts. The reference run is off (``reference=False``) in both.

Columns per round: "worker CPU": the workers' CPU time / (workers x wall) during the sweep;
"this process's CPU": the CPU time of this process during the sweep: the sweep call
itself, the Client, and the LocalCluster's scheduler and nannies, which live here and
share the 2 cores with the workers.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _timing import fmt_time, median, table  # noqa: E402

PARAMETERS = {"lift.coulomb_friction": "uniform(1e3, 5e3)",
              "supply_pressure": "uniform(18e6, 22e6)"}
_PLAIN = {}                   # in each plain process: model, names, Simulator


def _plain_start(names) -> None:
    """A plain process (no Dask) of the ceiling: its model and reused Simulator."""
    import redyn
    from redyn.plant.simulate import DEFAULT_RTOL, valve_inputs
    from redyn.plant.simulator import Simulator
    from redyn.plant.system import HydraulicSystem

    model = redyn.load_model("forging_manipulator")
    _PLAIN.update(model=model, names=names, sim=Simulator(
        HydraulicSystem(model), valve_inputs(model, None), DEFAULT_RTOL, None))


def _plain_runs(args) -> int:
    """Runs of the design rows X with the process's reused Simulator."""
    import redyn

    X, duration = args
    for row in X:
        redyn.simulate(_PLAIN["model"], duration=duration, simulator=_PLAIN["sim"],
                       parameters=dict(zip(_PLAIN["names"], row)))
    return len(X)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="few short runs, one round (CI)")
    ap.add_argument("--runs", type=int, help="runs per sweep (default 1000; quick 16)")
    ap.add_argument("--rounds", "--repeat", type=int,
                    help="interleaved rounds (default 7; quick 1)")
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
    rounds = args.rounds or (1 if args.quick else 7)
    duration = 2.0 if args.quick else 12.0
    model = redyn.load_model("forging_manipulator")
    names, X = design(PARAMETERS, n=runs, seed=0)

    sim = Simulator(HydraulicSystem(model), valve_inputs(model, None), DEFAULT_RTOL, None)

    def serial():
        for row in X:
            redyn.simulate(model, duration=duration, parameters=dict(zip(names, row)),
                           simulator=sim)

    kw = dict(parameters=PARAMETERS, n=runs, seed=0, duration=duration, reference=False)
    setup, clusters, clients = {}, {}, {}
    for workers in (1, 2):
        start = time.perf_counter()
        clusters[workers] = local_cluster(workers)
        sweep(model, PARAMETERS, n=2 * workers, duration=0.1, reference=False,
              scheduler=clusters[workers], batch_size=1)      # warm every worker
        setup[workers] = time.perf_counter() - start
        clients[workers] = Client(clusters[workers])       # to read the workers' CPU times

    import multiprocessing

    pool = multiprocessing.get_context("spawn").Pool(2, _plain_start, (names,))
    pool.map(_plain_runs, [(X[:1], 0.1)] * 2, chunksize=1)        # started, warm
    halves = [(X[:len(X) // 2], duration), (X[len(X) // 2:], duration)]

    def timed(w):
        """(wall, the workers' CPU / (w x wall), this process's CPU: client, scheduler,
        nannies) of one figure; w = 0: the reused Simulator; "plain": 2 plain processes."""
        if w in (0, "plain"):
            start = time.perf_counter()
            serial() if w == 0 else pool.map(_plain_runs, halves, chunksize=1)
            return time.perf_counter() - start, None, None
        c0, p0 = sum(clients[w].run(time.process_time).values()), time.process_time()
        start = time.perf_counter()
        sweep(model, scheduler=clusters[w], **kw)
        wall = time.perf_counter() - start
        p1, c1 = time.process_time(), sum(clients[w].run(time.process_time).values())
        return wall, (c1 - c0) / (w * wall), p1 - p0

    per_round = []
    try:
        for r in range(rounds):
            load = os.getloadavg()[0]
            order = [(0, 1, 2, "plain"), (2, "plain", 0, 1), ("plain", 1, 2, 0)][r % 3]
            got = {w: timed(w) for w in order}
            per_round.append((load, got))
    finally:
        pool.terminate()
        for w in (1, 2):
            clients[w].close()
            clusters[w].close()

    rows = []
    for i, (load, got) in enumerate(per_round):
        rows.append((i + 1, f"{load:.2f}", fmt_time(got[0][0]), fmt_time(got[1][0]),
                     fmt_time(got[2][0]), fmt_time(got["plain"][0]),
                     f"{100 * (got[1][0] / got[0][0] - 1):+.1f} %",
                     f"{got[1][0] / got[2][0]:.2f}x", f"{got[0][0] / got['plain'][0]:.2f}x",
                     f"{100 * got[1][1]:.0f} / {100 * got[2][1]:.0f} %",
                     f"{got[1][2]:.2f} / {got[2][2]:.2f} s"))
    print(f"sweep of {runs} runs of {duration:g} s (forging manipulator, friction and supply "
          f"pressure drawn), {rounds} interleaved round(s)")
    print(table(rows, ("round", "load 1 min", "reused Simulator", "1 worker", "2 workers",
                       "plain 2 procs", "overhead 1 w", "scaling", "ceiling",
                       "worker CPU 1 / 2 w", "this process's CPU 1 / 2 w")))
    times = {w: median([got[w][0] for _, got in per_round]) for w in (0, 1, 2)}
    overhead = median([got[1][0] / got[0][0] - 1 for _, got in per_round])
    scaling = median([got[1][0] / got[2][0] for _, got in per_round])
    ceiling = median([got[0][0] / got["plain"][0] for _, got in per_round])
    summary = [("one reused Simulator, this process", runs, fmt_time(times[0]),
                fmt_time(times[0] / runs), "-")]
    for w in (1, 2):
        summary.append((f"redyn.sweep on {w} local worker(s)", runs, fmt_time(times[w]),
                        fmt_time(times[w] / runs), fmt_time(setup[w])))
    print()
    print(table(summary, ("median", "runs", "wall", "per run",
                          "cluster start + warm-up (not timed)")))
    print(f"overhead per run, 1 worker vs reused Simulator (median of the rounds' ratios): "
          f"{100 * overhead:+.1f} % (target <= 20 %)")
    print(f"scaling 1 -> 2 workers (median of the rounds' ratios): {scaling:.2f}x "
          "(target >= 1.7x on 2 free cores)")
    print(f"ceiling: the same runs on 2 plain processes vs 1 (median of the rounds' "
          f"ratios): {ceiling:.2f}x")
    print("(worker CPU well below ~95 %, or a load above the workers' count, means the "
          "cores were not free: other load on the machine)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
