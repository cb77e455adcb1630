"""``redyn design-experiment`` and ``redyn compare-identifications``: designed experiments.

    redyn design-experiment [MODEL] --duration 16 --sample-period 0.01 --out DIR
                            [--param NAME ...] [--criterion D|E|A] [--spool-frequency HZ]
                            [--segment S] [--levels N] [--sets N] [--seed N]
                            [--stroke-margin M] [--pressure-floor PA] [--pressure-ceiling PA]
                            [--voltage V] [--bandwidth HZ] [--force]
    redyn compare-identifications LABEL=identification.csv ... --out DIR [--force]
"""

from __future__ import annotations

import sys
from pathlib import Path

from redyn.cli.common import Progress, check_free, out_option
from redyn.errors import RedynError


def cmd_design(args) -> int:
    from redyn.cli.workflow import _spool
    from redyn.identification.design import DesignLimits, design_experiment
    from redyn.identification.design_output import design_paths, write_design
    from redyn.io.load import load_model

    model = load_model(args.model)
    out = Path(args.out)
    check_free(design_paths(out), args.force)
    limits = DesignLimits(stroke_margin=args.stroke_margin, pressure_floor=args.pressure_floor,
                    pressure_ceiling=args.pressure_ceiling, voltage=args.voltage,
                    bandwidth=args.bandwidth)
    print(f"designing a {args.duration:g} s experiment for {model.name} (compiling on first "
          "use)...", file=sys.stderr)
    progress = Progress("designing")
    design = design_experiment(model, args.duration, args.sample_period, fit=args.param,
                               criterion=args.criterion, options=_spool(args), limits=limits,
                               segment=args.segment, levels=args.levels, sets=args.sets,
                               seed=args.seed, progress=progress, status=progress.note)
    files = write_design(design, out, overwrite=args.force)
    print(f"criterion {design.criterion} = {design.criterion_value:.6g}; "
          f"{design.n_integrations} segment integrations with sensitivities and "
          f"{design.n_screened} without, {design.wall_seconds:.1f} s")
    for row in design.rows():
        print(f"  {row['parameter']:32s} predicted ±{row['predicted_relative_percent']:.2f} % "
              f"(worst of {len(design.set_values)} sets ±{row['worst_case_relative_percent']:.2f}"
              f" %) {'certifiable' if row['certifiable_worst_case'] else 'NOT certifiable'}")
    for v in design.violations:
        print(f"  warning: {v}")
    if design.rejected:
        print(f"  note: {design.rejected} of {design.n_integrations + design.n_screened} "
              "candidate segments left "
              "the model's valid range (a solver failure) and were rejected")
    print(f"  start: {design.start}")
    print(f"  circuit: {design.circuit}")
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


def cmd_compare(args) -> int:
    from redyn.identification.report import (
        comparison_markdown,
        comparison_text,
        read_report,
    )
    from redyn.io.files import write_text

    experiments = []
    for spec in args.identifications:
        label, sep, path = spec.partition("=")
        if not sep or not label.strip() or not path:
            raise RedynError(f"expected LABEL=identification.csv, got '{spec}'")
        experiments.append((label.strip(), read_report(path)))
    out = Path(args.out)
    files = [out / "experiments.md", out / "experiments.csv"]
    check_free(files, args.force)
    write_text(files[0], comparison_markdown(experiments), args.force)
    write_text(files[1], comparison_text(experiments), args.force)
    for label, rows in experiments:
        n = sum(bool(r["identifiable"]) for r in rows)
        print(f"  {label}: {n} of {len(rows)} parameters identifiable")
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


def register(subparsers) -> None:
    """Add design-experiment and compare-identifications to an argparse subparsers object."""
    from redyn.cli.workflow import _spool_options
    from redyn.identification.design import CRITERIA, DesignLimits

    d = subparsers.add_parser("design-experiment", help="design valve inputs that determine "
                              "the hydraulic parameters (D-, E- or A-optimal within the "
                              "rig's limits)")
    d.add_argument("model", nargs="?", default="forging_manipulator",
                   help="built-in name or model file (default: forging_manipulator)")
    d.add_argument("--duration", type=float, default=16.0, help="s (default 16)")
    d.add_argument("--sample-period", type=float, default=0.01,
                   help="s, of the record (default 0.01)")
    d.add_argument("--param", action="extend", nargs="+", metavar="NAME",
                   help="parameters to determine (default: V01, V02, C_t, F_c, beta of "
                   "every cylinder)")
    d.add_argument("--criterion", default="D", type=str.upper, choices=CRITERIA,
                   help="D: log det of the information (default), E: its smallest "
                   "eigenvalue, A: sum of the relative variances")
    _spool_options(d, "default: none, the valves as the model file describes them; the "
                   "bandwidth limit is then --bandwidth")
    d.add_argument("--segment", type=float, default=0.5, help="s per level (default 0.5)")
    d.add_argument("--levels", type=int, default=3,
                   help="valve openings per direction among the candidates (default 3)")
    d.add_argument("--sets", type=int, default=4,
                   help="parameter sets in ±30 %% for the worst case (default 4)")
    d.add_argument("--seed", type=int, default=0, help="seed of the parameter sets")
    lim = DesignLimits()
    d.add_argument("--stroke-margin", type=float, default=lim.stroke_margin,
                   help=f"m kept free at both stroke ends (default {lim.stroke_margin:g})")
    d.add_argument("--pressure-floor", type=float, default=lim.pressure_floor,
                   help=f"Pa, lowest chamber pressure (default {lim.pressure_floor:g})")
    d.add_argument("--pressure-ceiling", type=float,
                   help="Pa, highest chamber pressure (default: the supply pressure)")
    d.add_argument("--voltage", type=float,
                   help="V, |u| limit (default: the full spool opening, 1/valve_gain)")
    d.add_argument("--bandwidth", type=float, help="Hz of the valve spool (default: "
                   "--spool-frequency, else the slowest spool of the model file's valves, "
                   "else 8)")
    d.add_argument("--out", type=out_option, required=True, help="output folder")
    d.add_argument("--force", action="store_true", help="replace existing output files")
    d.set_defaults(func=cmd_design)

    c = subparsers.add_parser("compare-identifications", help="compare what several "
                              "identifications determine, parameter by parameter")
    c.add_argument("identifications", nargs="+", metavar="LABEL=CSV",
                   help="a label and the identification.csv that `redyn identify` wrote")
    c.add_argument("--out", type=out_option, required=True, help="output folder (experiments.md, .csv)")
    c.add_argument("--force", action="store_true", help="replace existing output files")
    c.set_defaults(func=cmd_compare)
