"""The ``codegen`` and ``equations`` subcommands of the command line (thin: parse, call the
library, report what was written); ``export mjcf|fmu`` are in ``cli/mjcf.py``, ``cli/fmu.py``.

    redyn codegen [MODEL] --out DIR [--prefix redyn] [--force]
    redyn equations [MODEL] --latex [--out DIR] [--force]

``register(subparsers)`` adds them to the main parser; each sets ``func`` to a function of
the parsed arguments that returns the exit code. Errors are RedynError subclasses.
"""

from __future__ import annotations

import sys

from redyn.cli.common import out_option

DEFAULT_MODEL = "forging_manipulator"


def _size(path) -> str:
    n = path.stat().st_size
    return f"{n / 1024:.1f} KiB" if n >= 1024 else f"{n} B"


def cmd_codegen(args) -> int:
    from redyn.export.c import export_c, exported_functions
    from redyn.io.load import load_model

    model = load_model(args.model)
    exported = exported_functions(model, args.prefix)
    paths = export_c(model, args.out, prefix=args.prefix, overwrite=args.force,
                     exported=exported)
    functions, omitted, system = exported
    print(f"exported {model.name}: " + ", ".join(f"{p} ({_size(p)})" for p in paths))
    print("  functions: " + ", ".join([e.short for e in functions]
                                      + (["step (BDF integrator)"] if system else [])))
    for what, why in omitted.items():
        print(f"  not exported: {what}: {why}")
    return 0


def cmd_equations(args) -> int:
    from redyn.export.latex import equations_latex, write_equations
    from redyn.io.load import load_model

    model = load_model(args.model)
    if args.out is None:
        sys.stdout.write(equations_latex(model))
        return 0
    paths = write_equations(model, args.out, overwrite=args.force)
    print(f"wrote the equations of {model.name}: "
          + ", ".join(f"{p} ({_size(p)})" for p in paths))
    if not any(p.suffix == ".pdf" for p in paths):
        print("  (no pdflatex found: no PDF; compile the .tex with any LaTeX installation)")
    return 0


def register(subparsers) -> None:
    """Add the ``codegen`` and ``equations`` subcommands to ``subparsers``."""
    cg = subparsers.add_parser("codegen", help="export the closed-form model as self-contained "
                               "C code (header + source, libm only)")
    cg.add_argument("model", nargs="?", default=DEFAULT_MODEL,
                    help=f"built-in name or model file (default: {DEFAULT_MODEL})")
    cg.add_argument("--out", type=out_option, required=True, metavar="DIR", help="output folder")
    cg.add_argument("--prefix", default="redyn",
                    help="prefix of the file and function names (default: redyn)")
    cg.add_argument("--force", action="store_true", help="replace existing output files")
    cg.set_defaults(func=cmd_codegen)

    eq = subparsers.add_parser("equations", help="write the explicit equations of the model "
                               "(LaTeX document, PNG of the key equations, PDF if pdflatex)")
    eq.add_argument("model", nargs="?", default=DEFAULT_MODEL,
                    help=f"built-in name or model file (default: {DEFAULT_MODEL})")
    eq.add_argument("--latex", action="store_true",
                    help="LaTeX output (the only format, and the default)")
    eq.add_argument("--out", type=out_option, metavar="DIR",
                    help="output folder (default: print the LaTeX document on stdout)")
    eq.add_argument("--force", action="store_true", help="replace existing output files")
    eq.set_defaults(func=cmd_equations)
