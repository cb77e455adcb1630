"""Why FMPy's model exchange of the excavator, the wheel loader and the load-sensing crane
failed at rtol 1e-8, and what makes it work: the FMU's ME interface (FMI 2.0) driven with
the experiment's inputs held every 1 ms, the same way six times, each against
``redyn.simulate`` of the same held inputs converged (rtol 1e-10):

* ``simulate_fmu, sampled``: FMPy's simulate_fmu with the inputs sampled every 1 ms as a
  continuous signal (what bench_fmu --machines gave it before);
* ``simulate_fmu, staircase``: the same with the held inputs' jumps as repeated time
  stamps (tests/fmu_compare.py held_signals): FMPy's input events;
* ``CVode, as FMPy``: FMPy's own CVode wrapper (fmpy.sundials.CVodeSolver, FMPy's options:
  BDF, dense Jacobian by differences, atol = rtol x nominal, CV_NORMAL) driven by a small
  Python master exactly as simulate_fmu drives it: the new inputs set after each 1 ms
  step, CVode not told;
* ``CVode, nominals x 10``: the same with atol ten times larger (the FMU's nominals of
  the pressures 1e7 Pa instead of 1e6);
* ``CVode, ReInit at jumps``: the same master calling CVodeReInit where an input jumps;
* ``scipy BDF, per step``: scipy's BDF (atol = rtol x nominal) restarted each 1 ms on
  fmi2GetDerivatives.

    python benchmarks/fmu_me_evidence.py            # the three machines, rtol 1e-8
    python benchmarks/fmu_me_evidence.py --rtol 1e-6

Each machine runs past its first failure (the excavator's valve steps at 3 s, the wheel
loader's at 2 s, the crane's load-sensing regulator from 0.02 s).
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
import zipfile
from ctypes import c_double
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))
from _timing import table  # noqa: E402

H = 1e-3                                       # s, the inputs' hold period
MACHINES = {"excavator": 3.5, "wheel_loader": 2.5, "tests/data/fmu_crane_ls.toml": 1.0}


class _NoInput:
    """FMPy's Input as CVodeSolver sees it: the master below sets the inputs itself."""

    def apply(self, *args, **kwargs):
        pass


def _failure(exc: Exception) -> str:
    where = re.search(r"At t = ([0-9.eE+-]+) and h = ([0-9.eE+-]+)", str(exc))
    return (f"CVode failed at t = {float(where[1]):.6g} s, h = {float(where[2]):.2g} s"
            if where else f"failed: {str(exc)[:60]}")


def _master(unzipped, model, duration, rtol, how):
    """One run of the ME interface by the small master: (d (n + 1, n_a) or None, status,
    derivative calls)."""
    from fmpy.sundials import CVodeSolver  # noqa: PLC0415
    from fmu_runtime import Instance  # noqa: PLC0415
    from scipy.integrate import solve_ivp  # noqa: PLC0415

    from redyn.plant.simulate import valve_inputs  # noqa: PLC0415

    inst = Instance(unzipped, "me")
    inst.initialize(tolerance=rtol)
    names = [f"u_{a}" for a in model.actuator_names]
    outs = [f"d_{a}" for a in model.actuator_names]
    n, nx = round(duration / H), inst.n_states
    u = np.column_stack([i.evaluate(np.arange(n + 1) * H) for i in valve_inputs(model, None)])
    buf = (c_double * nx)()
    inst.fmu.getNominalsOfContinuousStates(buf, nx)
    nominal, calls, rows = np.array(buf), [0], [inst.get(outs)]
    scale = 10.0 if how == "nominals x 10" else 1.0

    def get_dx(p, k):
        calls[0] += 1
        inst.fmu.getDerivatives(p, k)

    def get_nominals(p, k):
        for i in range(k):
            p[i] = nominal[i] * scale

    status = "ok"
    if how.startswith(("as FMPy", "nominals", "ReInit")):
        solver = CVodeSolver(nx=nx, nz=0, get_x=inst.fmu.getContinuousStates,
                             set_x=inst.fmu.setContinuousStates, get_dx=get_dx,
                             get_z=inst.fmu.getEventIndicators, get_nominals=get_nominals,
                             set_time=inst.fmu.setTime, input=_NoInput(), startTime=0.0,
                             maxStep=duration / 50, relativeTolerance=rtol)
        t = 0.0
        try:
            for k in range(n):
                inst.set(dict(zip(names, u[k])))
                if how.startswith("ReInit") and k and np.any(u[k] != u[k - 1]):
                    solver.reset(t)                          # CVodeReInit at the jump
                _, _, t = solver.step(t, (k + 1) * H)
                inst.fmu.setTime(t)
                rows.append(inst.get(outs))
        except RuntimeError as exc:
            status = _failure(exc)
    else:
        x = inst.states()

        def f(t, x):
            calls[0] += 1
            inst.fmu.setTime(t)
            inst.set_states(x)
            return inst.derivatives()
        for k in range(n):
            inst.set(dict(zip(names, u[k])))
            sol = solve_ivp(f, (k * H, (k + 1) * H), x, method="BDF", rtol=rtol,
                            atol=rtol * nominal)
            if not sol.success:
                status = f"scipy failed at t = {k * H:g} s: {sol.message}"
                break
            x = sol.y[:, -1]
            inst.set_states(x)
            rows.append(inst.get(outs))
    inst.free()
    return (np.array(rows) if status == "ok" else None), status, calls[0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rtol", type=float, default=1e-8)
    args = ap.parse_args(argv)
    try:
        import fmpy  # noqa: PLC0415
    except ImportError:
        print("fmu_me_evidence: FMPy is not installed (pip install -e '.[test]')")
        return 0
    from fmu_compare import experiment_signals, held_signals  # noqa: PLC0415

    import redyn  # noqa: PLC0415
    from redyn.export.fmu import build_fmu  # noqa: PLC0415
    from redyn.export.fmu.hold import held  # noqa: PLC0415

    rows, tmp = [], tempfile.TemporaryDirectory(prefix="fmu-me-evidence-")
    for name, duration in MACHINES.items():
        model = redyn.load_model(HERE.parent / name if name.endswith(".toml") else name)
        b = build_fmu(model, Path(tmp.name) / f"{model.name}.fmu", 2, "me")
        unzipped = Path(tmp.name) / model.name
        with zipfile.ZipFile(b.path) as zf:
            zf.extractall(unzipped)
        ref = redyn.simulate(model, inputs=held(model, H), rtol=1e-10, output_period=H,
                             duration=duration).d
        outs = [f"d_{a}" for a in model.actuator_names]
        for how, sig in (("simulate_fmu, sampled", experiment_signals),
                         ("simulate_fmu, staircase", held_signals)):
            start = time.perf_counter()
            try:
                res = fmpy.simulate_fmu(str(unzipped), fmi_type="ModelExchange",
                                        stop_time=duration, output_interval=H,
                                        relative_tolerance=args.rtol, record_events=False,
                                        input=sig(model, H, duration), output=outs)
                d, status = np.column_stack([res[k] for k in outs]), "ok"
            except RuntimeError as exc:
                d, status = None, _failure(exc)
            wall = time.perf_counter() - start
            rows.append((model.name, how, status,
                         "" if d is None else f"{np.abs(d - ref).max():.2g}", "",
                         f"{wall:.2f}"))
        for how in ("as FMPy", "nominals x 10", "ReInit at jumps", "scipy BDF, per step"):
            start = time.perf_counter()
            d, status, calls = _master(unzipped, model, duration, args.rtol, how)
            wall = time.perf_counter() - start
            label = how if how.startswith("scipy") else f"CVode, {how}"
            rows.append((model.name, label, status,
                         "" if d is None else f"{np.abs(d - ref).max():.2g}", str(calls),
                         f"{wall:.2f}"))
    print(f"FMI 2.0 model exchange, inputs held every {H * 1e3:g} ms, rtol {args.rtol:g}; "
          f"max |d - d_simulate| against simulate of the held inputs at rtol 1e-10 "
          f"({', '.join(f'{n}: {d:g} s' for n, d in MACHINES.items())}):")
    print(table(rows, ("machine", "run", "status", "max |Δd| [m]", "derivative calls",
                       "wall [s]")))
    tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
