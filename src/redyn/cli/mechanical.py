"""``redyn simulate`` of a machine without ``[hydraulics]``: the mechanism driven by
``--cylinder-force NAME=EXPR`` (N) and ``--joint-torque NAME=EXPR`` (N m)."""

from __future__ import annotations

import sys
from pathlib import Path

from redyn.cli.common import check_free, name_expressions
from redyn.errors import RedynError
from redyn.io.files import output_folder


def cmd_simulate_mechanism(args, model) -> int:
    from redyn.plant.mechanical import simulate_forces

    if args.input or args.controller or args.reference:
        raise RedynError(f"model '{model.name}' has no [hydraulics]: it has no valves, so "
                         "no --input, --controller or --reference; drive it with "
                         "--cylinder-force NAME=EXPR (N) and --joint-torque NAME=EXPR (N m)")
    # Options of the hydraulic run that the mechanism's would silently ignore.
    ignored = [flag for flag, given in (
        ("--param", args.param), ("--rod-pressure", args.rod_pressure is not None),
        ("--method", args.method), ("--coordinates", args.coordinates),
        ("--control-period", args.control_period is not None), ("--animate", args.animate),
        *((f"--{k}", getattr(args, k, None) is not None) for k in ("kp", "ki", "kd"))) if given]
    if ignored:
        raise RedynError(f"{', '.join(ignored)} cannot be given with --cylinder-force or "
                         "--joint-torque (the mechanism alone is simulated, without "
                         "hydraulics: those options would have no effect)")
    forces = name_expressions(args.cylinder_force, "--cylinder-force")   # before any folder
    torques = name_expressions(args.joint_torque, "--joint-torque")
    out = Path(args.out)
    csv_path = out / "simulation.csv"
    check_free([csv_path], args.force)
    r = simulate_forces(model, forces, args.duration, torques=torques,
                        output_period=args.output_period)
    output_folder(out)
    r.to_csv(csv_path, overwrite=args.force)
    print(f"simulated the mechanism of {model.name} (no [hydraulics]: cylinder forces as "
          f"inputs) for {r.t[-1]:g} s; wrote {csv_path}")
    for i, a in enumerate(r.actuators):
        print(f"  {a:12s} d {r.d[0, i]:.4f} -> {r.d[-1, i]:.4f} m")
    for w in r.warnings:
        print(f"warning: {w}", file=sys.stderr)
    return 0
