"""First builds (issue 27, point 2): the first ``redyn.simulate(model)``, closed loop
(``controller="pi"``) and ``identify`` (its sensitivities) of every built-in machine from
an empty compile cache, each in a fresh process.

    .venv/bin/python benchmarks/bench_first_build.py [--quick] [MACHINE ...]

Per row: wall time, the process's own CPU time and its compilers' CPU time (children's
user + system, ``resource.getrusage``), since this shared 2-core machine's wall times
include waits for a core; the same call again (cached: loads only) as the baseline of the
same run. Target: <= 5 s per first build on 2 cores.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _timing import table

WHAT = ("simulate", "closed loop", "identify")
MACHINES = ("forging_manipulator", "excavator", "excavator_arm", "wheel_loader",
            "luffing_boom", "loader_crane", "slewing_excavator")

_CHILD = r"""
import json, resource, sys, time
import redyn
name, what = sys.argv[1], sys.argv[2]
m = redyn.load_model(name)
if what == "identify":         # (the record's own build before the clock starts)
    # 0.5 s, or the 11 samples a record needs at least (the forging manipulator's 57 ms)
    duration = max(0.5, 10.5 * m.mechanism.experiment.sample_period)
    record, _ = redyn.synthesize(name, seed=1, duration=duration, spool=None)
    fit = [f"{a}.viscous_friction" for a in m.actuator_names]
def run():
    if what == "simulate":
        redyn.simulate(m, duration=0.2)
    elif what == "identify":
        redyn.identify(name, record, fit=fit, starts=1)
    else:
        redyn.simulate(m, controller="pi", control_period=1e-3, duration=0.2)
out = []
for _ in range(2):
    w, c = time.perf_counter(), time.process_time()
    k0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    run()
    k1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    out.append([time.perf_counter() - w, time.process_time() - c,
                k1.ru_utime + k1.ru_stime - k0.ru_utime - k0.ru_stime])
print(json.dumps(out))
"""


def first(name: str, what: str, cache: str) -> list:
    env = {**os.environ, "REDYN_CACHE": cache}
    env.pop("REDYN_OPT", None)                       # (the default optimization)
    proc = subprocess.run([sys.executable, "-c", _CHILD, name, what], env=env,
                          capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        return [[float("nan")] * 3] * 2 + [proc.stderr.strip().splitlines()[-1:]]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    quick = "--quick" in args
    names = [a for a in args if not a.startswith("--")] or (
        ("forging_manipulator", "excavator") if quick else MACHINES)
    rows = []
    for name in names:
        with tempfile.TemporaryDirectory(prefix="redyn-first-") as cache:
            for what in WHAT:                # (each after the builds of the ones before)
                r = first(name, what, cache)
                (w, c, k), (w2, _, _) = r[0], r[1]
                note = f" ({r[2][0]})" if len(r) > 2 and r[2] else ""
                rows.append((name, what, f"{w:.2f} s", f"{c:.2f} s", f"{k:.2f} s",
                             f"{w2 * 1e3:.0f} ms", ("ok" if w <= 5 else "MISSED") + note))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"first builds from an empty cache (each after the ones above it; identify: a 0.5 s "
          f"record (0.6 s for the forging manipulator), every viscous friction, one start; "
          f"load average {load:.2f} on {os.cpu_count()} CPUs):")
    print(table(rows, ("machine", "first call", "wall", "own CPU", "compilers' CPU",
                       "same call cached", "target 5 s (wall)")))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
