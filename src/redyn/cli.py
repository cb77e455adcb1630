"""The ``redyn`` command line: a thin layer that parses, calls the library, writes files.

Every error redyn raises on purpose is printed as one line on stderr with exit code 2;
nothing is overwritten without asking.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from .errors import RedynError


def _floats(text: str) -> list[float]:
    try:
        return [float(x) for x in text.replace(",", " ").split()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas, got '{text}'")


def cmd_model_show(args) -> int:
    from .model import load_model
    from .report import describe_model

    model = load_model(args.model)
    q = None if args.q is None else np.radians(args.q)
    qdot = None if args.qdot is None else np.asarray(args.qdot)
    for what, v in (("--q", q), ("--qdot", qdot)):
        if v is not None and v.shape != (model.n,):
            raise RedynError(f"{what} needs {model.n} values ({', '.join(model.coordinate_names)})")
    print(describe_model(model, q, qdot))
    return 0


def cmd_model_list(args) -> int:
    from .model import builtin_models

    print("\n".join(builtin_models()))
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="redyn", description="Reduced closed-form dynamics of "
                                "hydraulic manipulators with multi-closed-loop mechanisms.")
    sub = p.add_subparsers(dest="command", required=True)

    mp = sub.add_parser("model", help="inspect a machine")
    msub = mp.add_subparsers(dest="action", required=True)
    show = msub.add_parser("show", help="print the machine and its dynamic terms at a state")
    show.add_argument("model", nargs="?", default="forging_manipulator",
                      help="built-in name or model file (default: forging_manipulator)")
    show.add_argument("--q", type=_floats, help="coordinates in deg, e.g. -10,-80 "
                      "(default: the reference configuration)")
    show.add_argument("--qdot", type=_floats, help="coordinate rates in rad/s (default 0)")
    show.set_defaults(func=cmd_model_show)
    lst = msub.add_parser("list", help="list the built-in machines")
    lst.set_defaults(func=cmd_model_list)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except RedynError as exc:
        print(f"redyn: error: {exc}", file=sys.stderr)
        return 2
    except (ValueError, OSError) as exc:
        print(f"redyn: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("redyn: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
