"""Designing an identification experiment: 16 s at 10 ms for the ten default parameters of
the forging manipulator (spool modelled, default limits), against one sensitivity
simulation of the designed plan measured in the same run (the designer's unit of work).

    .venv/bin/python benchmarks/bench_design.py [--quick] [--repeat R]

Target (issue 16): the design takes ≤ 60 s on this machine (sensitivities from compiled
code). A second row designs for the slewing excavator's twenty parameters (four drives,
the swing motor among them; 4 s, not with --quick; issue 26), in its own baseline
simulations. The libraries are compiled (and cached) before the clock starts; the ratio design /
one plan simulation says how many simulations' worth the search costs, independent of the
machine's load.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _timing import fmt_time, median, table, wall_s  # noqa: E402

TARGET_SECONDS = 60.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a 2 s design, one repeat (CI)")
    ap.add_argument("--repeat", type=int, help="repeats of the design (default 1)")
    args = ap.parse_args(argv)

    import redyn
    from redyn.identification.design import PLAN_RTOL, design_experiment, run_plan
    from redyn.identification.parameters import default_parameters
    from redyn.identification.plan import PlanModel
    from redyn.identification.synth import DEFAULT_SPOOL
    from redyn.plant.system import SystemOptions

    duration = 2.0 if args.quick else 16.0
    repeat = args.repeat or 1
    model = redyn.load_model("forging_manipulator")
    options = SystemOptions(spool=DEFAULT_SPOOL)
    start = time.perf_counter()
    pm = PlanModel(model, default_parameters(model), options=options, parameters=None,
                   noise=None, use_pressures=True, sample_period=0.01, samples=50,
                   rtol=PLAN_RTOL)                        # compiles (or loads) the library
    prepare = time.perf_counter() - start

    designs = []
    times = wall_s(lambda: designs.append(design_experiment(model, duration, 0.01,
                                                            options=options)), repeat)
    design = designs[-1]
    baseline = wall_s(lambda: run_plan(pm, design.excitation, pm.p_nominal), 3)
    t_design, t_base = median(times), median(baseline)
    rows = [("compile or load the plan library", fmt_time(prepare), ""),
            (f"baseline: one sensitivity simulation of the {duration:g} s plan",
             fmt_time(t_base), "1"),
            (f"design_experiment, {duration:g} s, ten parameters", fmt_time(t_design),
             f"{t_design / t_base:.0f}")]
    print(table(rows, ("what", "wall", "in baseline simulations")))
    print(f"segment integrations: {design.n_integrations} "
          f"({design.n_integrations / max(1, len(design.excitation.levels)):.0f} per segment)")
    print(f"design / baseline: {t_design / t_base:.1f}")

    if args.quick:        # ~20 s more on a loaded machine: not in the suite's quick run
        print("slewing excavator row: without --quick")
        return 0
    slewing = redyn.load_model("slewing_excavator")
    s_duration = 4.0
    s_pm = PlanModel(slewing, default_parameters(slewing), options=None, parameters=None,
                     noise=None, use_pressures=True, sample_period=0.01, samples=50,
                     rtol=PLAN_RTOL)
    s_designs = []
    s_time = median(wall_s(lambda: s_designs.append(
        design_experiment(slewing, s_duration, 0.01)), 1))
    s_base = median(wall_s(lambda: run_plan(s_pm, s_designs[-1].excitation,
                                            s_pm.p_nominal), 3))
    d = s_designs[-1]
    print(table([(f"baseline: one sensitivity simulation of the slewing {s_duration:g} s plan",
                  fmt_time(s_base), "1"),
                 (f"design_experiment slewing_excavator, {s_duration:g} s, "
                  f"{len(d.names)} parameters", fmt_time(s_time), f"{s_time / s_base:.0f}")],
                ("what", "wall", "in baseline simulations")))
    print(f"slewing: {d.n_integrations} integrations with sensitivities, {d.n_screened} "
          "without (screens)")
    verdict = "met" if t_design <= TARGET_SECONDS else "MISSED"
    print(f"target: design <= {TARGET_SECONDS:g} s: {verdict} ({t_design:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
