"""``redyn weigh RECORD [--model MODEL] [--tare TARE_RECORD] [--com] [--param NAME=NUMBER]
[--out DIR]``: the
payload's mass from a record of cylinder positions and chamber pressures
(:mod:`redyn.identification.weigh`), with its report."""

from __future__ import annotations

import sys
from pathlib import Path

from redyn.cli.common import check_free, name_numbers, out_option

DEFAULT_OUT = "redyn-out"


def cmd_weigh(args) -> int:
    from redyn.cli.workflow import _model_and_measurement
    from redyn.identification.weigh import weigh
    from redyn.identification.weigh_report import output_paths, write_outputs
    from redyn.io.measurement import read_measurement

    parameters = name_numbers(args.param)     # checked by weigh, as simulate checks them
    model, record = _model_and_measurement(args.data, args.model)
    tare = read_measurement(args.tare, model.actuator_names) if args.tare else None
    out = Path(args.out)
    check_free(output_paths(out), args.force)
    print(f"weighing the payload of {model.name} in {args.data} (compiling on first "
          "use)...", file=sys.stderr)
    result = weigh(model, record, tare, com=args.com, window=args.window,
                   parameters=parameters or None)
    truth = record.metadata.get("true.payload.mass")
    files = write_outputs(result, out, overwrite=args.force,
                          truth=None if truth is None else float(truth))
    print(result.summary())
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


def register(subparsers) -> None:
    from redyn.identification.weigh import DEFAULT_WINDOW

    w = subparsers.add_parser("weigh", help="weigh the payload from cylinder positions and "
                              "chamber pressures during normal motion")
    w.add_argument("data", help="measurement CSV with pressures (t, u_*, d_*, p_cap_*, p_rod_*)")
    w.add_argument("--model", help="built-in name or model file with a [payload] (default: "
                   "the one named in the data's metadata)")
    w.add_argument("--tare", metavar="TARE_RECORD", help="a record of the machine without "
                   "payload: calibrates the empty machine first")
    w.add_argument("--com", action="store_true", help="estimate the payload's com too, "
                   "reported where the record determines it (a slewing machine's lateral "
                   "com_z as well)")
    w.add_argument("--window", type=float, default=DEFAULT_WINDOW,
                   help=f"s, the derivative filter's window (default {DEFAULT_WINDOW:g})")
    w.add_argument("--param", action="append", metavar="NAME=NUMBER",
                   help="a parameter's value in SI replacing the model file's, as for "
                   "simulate: e.g. swing.pinion_radius=0.31, links.bucket.mass=850 (repeatable)")
    w.add_argument("--out", type=out_option, default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    w.add_argument("--force", action="store_true", help="replace existing output files")
    w.set_defaults(func=cmd_weigh)
