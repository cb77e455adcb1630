"""``redyn export fmu [MODEL] [--out FILE.fmu] [--fmi 2|3] [--kind both|cs|me] [--force]``:
write a machine as a Functional Mock-up Unit (thin: parse, call ``export_fmu``, report).

``register(export_subparsers)`` adds the ``fmu`` action to the subparsers of the
``export`` command. Errors are RedynError subclasses (the CLI prints one line, exit 2).
"""

from __future__ import annotations

import sys
from pathlib import Path

from redyn.cli.common import out_option
from redyn.io.files import output_name

DEFAULT_MODEL = "forging_manipulator"


def cmd_export_fmu(args) -> int:
    from redyn.export.fmu import build_fmu
    from redyn.io.load import load_model

    model = load_model(args.model)
    path = Path(args.out) if args.out else Path(f"{output_name(model.name)}.fmu")
    built = build_fmu(model, path, args.fmi, args.kind, overwrite=args.force,
                      announce=lambda text: print(text, file=sys.stderr))
    i = built.interface
    kinds = {"both": "co-simulation and model exchange", "cs": "co-simulation",
             "me": "model exchange"}[args.kind]
    size = path.stat().st_size / 1024
    print(f"wrote {path} ({size:.0f} KiB): FMI {built.fmi_version}.0 {kinds}, binary for "
          f"{built.platform}, C sources inside")
    print(f"  inputs: {', '.join(v.name for v in i.group('input'))} [V]")
    print(f"  outputs: {', '.join(v.name for v in i.group('output'))}")
    print(f"  parameters: {len(i.group('parameter'))} tunable (every hydraulic and friction "
          "parameter of the circuit, each with the range it accepts), "
          f"initial state {', '.join(v.name for v in i.group('initial'))}"
          + (", rtol (doStep)" if i.co_simulation else ""))
    if i.model_exchange:
        print(f"  states: {len(i.group('state'))} (eq. 33, with any spool and supply states; "
              "the exact Jacobian through the directional derivatives)")
    return 0


def register(export_subparsers) -> None:
    """Add the ``fmu`` action to the subparsers of the ``export`` command."""
    fm = export_subparsers.add_parser(
        "fmu", help="Functional Mock-up Unit (FMI 2.0 or 3.0): co-simulation with redyn's "
        "BDF and/or model exchange, binary and C sources inside")
    fm.add_argument("model", nargs="?", default=DEFAULT_MODEL,
                    help=f"built-in name or model file (default: {DEFAULT_MODEL})")
    fm.add_argument("--out", type=out_option, metavar="FILE.fmu", help="output file (default: MODEL_NAME.fmu)")
    fm.add_argument("--fmi", choices=("2", "3"), default="2", help="FMI version (default 2)")
    fm.add_argument("--kind", choices=("both", "cs", "me"), default="both",
                    help="co-simulation (cs), model exchange (me) or both (default)")
    fm.add_argument("--force", action="store_true", help="replace an existing file")
    fm.set_defaults(func=cmd_export_fmu)
