"""Where a closed loop's whole call spends its time (issue 27, point 1): per machine and PI
(self-tuned, fixed kp 1000 V/m, ki 500 V/(m s)) on ``bench_whole_call``'s references, 12 s
at 1 kHz.

    .venv/bin/python benchmarks/whole_call_budget.py [--quick] [--gains]

First the budget of the call: its CPU time, the C loop's (the kernel) and the rest (the
preparation and the result's series), the integrator's counters (f evaluations, steps,
LU factorizations, rejected steps per period; Jacobians per run). Then the evaluations by
what the plant does in each period, from a replay of the run's held inputs through the
same carried integrator, one period per call (its counters must equal the C loop's): a
period with a valve at its full opening, with a chamber below 1 bar (the oil column
cavitating), with no input change at all, and the rest; the number of saturation
episodes (entries into a valve's limit). Last, why the self-tuned PI saturates: per
cylinder moving alone at the reference's peak speed out and back and half of it
(trimmed), the damping ratio of its oil-column mode, the critical kp and the growth rate
of the loop closed by the tuned kp there (linearized; > 0: the loop is unstable in that
motion and ends in a limit cycle).
--gains: the forging manipulator's trade-off between the PI's gains (the tuned ratio
ki/kp), the integrator's work and the tracking of ``redyn control-demo``'s reference.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _timing import table
from bench_whole_call import at_limit as valve_at_limit
from bench_whole_call import reference, saturated

import redyn
from redyn.control import PIController
from redyn.control.closed_loop import MAX_STEPS
from redyn.plant import reuse

CAVITATING = 1e5      # Pa: a chamber below 1 bar


def replay(model, r):
    """Per-period f evaluations (N,) of r's held inputs through the plant's carried BDF,
    and that run's counters."""
    plant = reuse.plant(model, None, None)
    p = plant.system.parameter_vector()
    stepper = plant.sampled_loop().stepper(r.stats["rtol"], r.stats["atol"], MAX_STEPS)
    stepper.p[:len(p)] = p
    stepper.begin(0.0, r.z[0] / plant.scale)
    N, T = len(r.u) - 1, r.stats["control_period"]
    nfev, before = np.zeros(N), 0
    for k in range(N):
        stepper.p[len(p):] = r.u[k]
        if stepper.advance((k + 1) * T):
            raise RuntimeError(f"the replay failed in period {k}")
        nfev[k], before = stepper.stats[1] - before, stepper.stats[1]
    return nfev, stepper.info()


def budget(model, ctrl, ref, duration, repeat):
    """(row of the budget, row of the evaluations by period kind)."""
    simulate = lambda **k: redyn.simulate(model, controller=ctrl, control_period=1e-3,  # noqa: E731
                                          reference=ref, duration=duration, **k)
    simulate()                                                 # compile, trim, tune
    cpu, loop = [], []
    for _ in range(repeat):
        c = time.process_time()
        r = simulate()
        cpu.append(time.process_time() - c)
        loop.append(r.stats["cpu_seconds"])
    cpu, loop = statistics.median(cpu), statistics.median(loop)
    s, periods = r.stats, duration * 1e3
    head = (f"{cpu * 1e3:.0f} ms", f"{duration / cpu:.0f}x", f"{loop * 1e3:.0f} ms",
            f"{(cpu - loop) * 1e3:.1f} ms", f"{s['nfev'] / periods:.2f}",
            f"{s['steps'] / periods:.2f}", f"{s['nlu'] / periods:.2f}",
            f"{s['error_test_failures'] / periods:.2f}", s["njev"],
            f"{100 * saturated(model, r):.0f} %")
    full = simulate(output_period=1e-3)
    nfev, info = replay(model, full)
    assert info["nfev"] == full.stats["nfev"], "the replay is not the C loop's integration"
    u = full.u[:-1]
    at_limit = valve_at_limit(model, u)
    pressures = [k for k, n in enumerate(full.state_names) if n.startswith("p_")]
    low = full.z[1:, pressures].min(axis=1) < CAVITATING      # (at the period's end)
    still = np.r_[False, np.all(np.diff(u, axis=0) == 0, axis=1)]
    limit = at_limit.any(axis=1)
    episodes = int(np.sum(at_limit[1:] & ~at_limit[:-1]) + np.sum(at_limit[0]))
    kinds = {"valve at limit": limit, "chamber < 1 bar (valves inside)": low & ~limit,
             "no input change (neither)": still & ~limit & ~low,
             "the rest": ~limit & ~low & ~still}
    cells = [f"{100 * m.mean():.0f} % / {nfev[m].mean() if m.any() else 0:.2f}"
             for m in kinds.values()]
    return head, (episodes, *cells), tuple(kinds)


def tuned(r, gain: str) -> list[float]:
    """The self-tuned gain ("kp" or "ki", one per cylinder) of a run, from its
    stats["tuning"]."""
    return [float(x) for x in r.stats["tuning"].split(f"{gain} = [")[1].split("]")[0].split(",")]


def in_motion(model, ref):
    """Rows (cylinder, ḋ m/s, mode Hz, damping ratio, the valve's incremental velocity gain
    mm/(V s), tuned kp V/m, critical kp V/m, the
    oil columns' growth 1/s) of the tuned PI's loop linearized about the steady motions
    its tuning checks (``motion_margin.check_motions``: the reference's fastest speed each
    way and half of it; growth < 0: stable in that motion)."""
    from redyn.control.motion_margin import check_motions
    from redyn.control.trajectory import trajectory
    from redyn.control.tuning import GAIN_MARGIN
    r = redyn.simulate(model, controller="pi", control_period=1e-3, reference=ref,
                       duration=12.0, output_period=12.0)
    kp = np.array(tuned(r, "kp"))
    system = reuse.plant(model, None, None).system
    if system.coordinates != "actuator":
        return []
    t = np.linspace(0, 12, 1201)
    v = trajectory(model, ref).evaluate(t)[1]
    rows = []
    for c in check_motions(system, r.d[0], system.parameter_vector(), kp,
                           (v.min(axis=0), v.max(axis=0)), 4 * GAIN_MARGIN):
        ev = np.linalg.eigvals(c.A)
        osc = ev[np.abs(ev.imag) > 1.0]
        k = int(np.argmin(-osc.real / np.abs(osc))) if len(osc) else None
        rows.append((c.actuator, f"{c.velocity:+.4f}",
                     f"{abs(osc[k]) / (2 * np.pi):.2f}" if k is not None else "-",
                     f"{-osc[k].real / abs(osc[k]):.3f}" if k is not None else "-",
                     f"{c.velocity_gain() * 1e3:.2f}", f"{kp[c.i]:.0f}", f"{c.critical_kp:.0f}",
                     f"{c.oscillatory_growth(kp):+.2f}"))
    return rows


def trade_off() -> list[tuple]:
    """Rows (kp lift, kp horizontal, f evals/period, valve at limit, max/RMS error per
    cylinder) of PIs on the forging manipulator's demonstration, 12 s."""
    from redyn.control.demo import DEMANDING
    model = redyn.load_model("forging_manipulator")
    r = redyn.simulate(model, controller="pi", control_period=1e-3, reference=DEMANDING,
                       duration=0.01)
    kp, ki = tuned(r, "kp"), tuned(r, "ki")
    ratio = ki[0] / kp[0]
    rows = []
    for gains in (kp, (1600.0, kp[1]), (1000.0, kp[1]), (1000.0, 1000.0), (800.0, 800.0),
                  (600.0, 600.0)):
        c = PIController(kp=list(gains), ki=[g * ratio for g in gains])
        r = redyn.simulate(model, controller=c, control_period=1e-3, reference=DEMANDING,
                           duration=12.0)
        errors = [f"{e['max'] * 1e3:.2f} / {e['rms'] * 1e3:.2f}" for e in r.tracking().values()]
        rows.append((f"{gains[0]:.0f}", f"{gains[1]:.0f}", f"{r.stats['nfev'] / 12e3:.2f}",
                     f"{100 * saturated(model, r):.0f} %", *errors))
    return rows


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    quick = "--quick" in argv
    if "--gains" in argv:
        print("PI gains on the forging manipulator's demonstration (ki/kp as tuned), 12 s:")
        print(table(trade_off(), ("kp lift (V/m)", "kp horizontal (V/m)", "f evals/period",
                                  "valve at limit", "lift max / RMS (mm)",
                                  "horizontal max / RMS (mm)")))
        return 0
    duration, repeat = (4.0, 2) if quick else (12.0, 3)
    rows, kinds_rows, kinds = [], [], ()
    for name in ("forging_manipulator", "excavator"):
        model = redyn.load_model(name)
        ref = reference(model)
        for label, ctrl in (("pi (tuned)", "pi"),
                            ("pi (kp 1000, ki 500)", PIController(kp=1000.0, ki=500.0))):
            head, by_kind, kinds = budget(model, ctrl, ref, duration, repeat)
            rows.append((name, label, *head))
            kinds_rows.append((name, label, *by_kind))
    print(f"the whole call's budget, {duration:g} s at 1 kHz (medians of {repeat}, CPU time):")
    print(table(rows, ("machine", "controller", "call", "real time", "C loop", "outside",
                       "f evals/period", "steps/period", "LU/period", "rejected/period",
                       "Jacobians", "valve at limit")))
    print("\nf evaluations by what the plant does in the period (share of the periods / "
          "evaluations per period; replayed, the counters equal to the C loop's):")
    print(table(kinds_rows, ("machine", "controller", "saturation episodes", *kinds)))
    print("\nthe self-tuned PI's loop linearized in steady motion (each cylinder alone at "
          "the reference's peak speed each way and half of it, the others at rest):")
    motion = [(name, *row) for name in ("forging_manipulator", "excavator")
              for row in in_motion(redyn.load_model(name), reference(redyn.load_model(name)))]
    print(table(motion, ("machine", "cylinder", "ḋ (m/s)", "lightest mode (Hz)",
                         "its damping ratio", "K_v (mm/s per V)", "tuned kp (V/m)",
                         "critical kp (V/m)",
                         "oil columns' growth (1/s)")))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
