"""``redyn export mjcf [MODEL] [--out FILE] [--force]``: write a machine as a MuJoCo model.

``register(subparsers)`` adds the ``export`` command (sub-action ``mjcf``) to the
subparsers of ``redyn.cli.app.build_parser``. Writing needs no MuJoCo installation; the file
never replaces an existing one without ``--force``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from redyn.cli.common import out_option
from redyn.cli.fmu import register as register_fmu


def cmd_export_mjcf(args) -> int:
    from redyn.export.mjcf import describe_mjcf, to_mjcf
    from redyn.io.files import output_name, write_text
    from redyn.io.load import load_model

    model = load_model(args.model)
    if args.out == "-":
        sys.stdout.write(to_mjcf(model))
        return 0
    path = Path(args.out) if args.out else Path(f"{output_name(model.name)}.xml")
    text = to_mjcf(model)
    write_text(path, text, args.force)
    mech = model.mechanism
    swings = [a for a in mech.actuators if a not in mech.cylinders]   # a swing drive: torque
    print(f"wrote {path}: MuJoCo MJCF of {mech.name}: {describe_mjcf(text)}; "
          f"{len(mech.cylinders)} cylinder(s); qpos0 = the reference configuration, one "
          "motor per cylinder, ctrl = force in N"
          + "".join(f"; the swing drive {a}'s motor: ctrl = torque in N m" for a in swings))
    return 0


def register(subparsers) -> None:
    """Add ``export`` with its sub-action ``mjcf`` to an argparse subparsers object."""
    ex = subparsers.add_parser("export", help="export a machine to another simulator's format")
    esub = ex.add_subparsers(dest="format", required=True)
    mj = esub.add_parser("mjcf", help="MuJoCo MJCF (XML): links as a tree of hinged bodies, "
                         "loops and rod eyes closed by connect equalities")
    mj.add_argument("model", nargs="?", default="forging_manipulator",
                    help="built-in name or model file (default: forging_manipulator)")
    mj.add_argument("--out", type=out_option, help="output file (default: MODEL_NAME.xml; '-' writes to stdout)")
    mj.add_argument("--force", action="store_true", help="replace an existing file")
    mj.set_defaults(func=cmd_export_mjcf)
    register_fmu(esub)
